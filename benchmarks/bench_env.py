"""Steps per second of LongiControl: the raw numba step kernel and the env via gymnasium.make.

Run as `python benchmarks/bench_env.py` from the repository root (about 15 s). Everything runs in
one process on one core. Three figures are printed:

- raw kernel: `dlreward.envs.longicontrol.transition` called from a Python loop, i.e. physics,
  preview and reward (2) without observation scaling, info dictionaries or wrappers;
- unwrapped env: `LongiControlEnv.step` directly;
- gymnasium.make: the registered `dlreward/LongiControl-v0` with gymnasium's default wrappers
  (TimeLimit, OrderEnforcing, PassiveEnvChecker);

and the ratio raw kernel / gymnasium.make. Target: at least 100,000 raw steps/s.
"""

from __future__ import annotations

import pathlib
import sys
import time

import gymnasium as gym
import numpy as np

# allow running from a checkout without installing the package
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from dlreward.envs import LONGICONTROL_ID, register_envs  # noqa: E402
from dlreward.envs.longicontrol import transition  # noqa: E402
from dlreward.envs.track import deterministic_track  # noqa: E402

MEASURE_SECONDS = 3.0
ACTIONS = np.random.default_rng(0).uniform(-0.2, 1.0, size=4096)  # mostly forward, some braking


def steps_per_second(run_steps, batch: int) -> float:
    """Call `run_steps(batch)` until MEASURE_SECONDS have passed; return steps per second."""
    run_steps(batch)  # warm-up: compilation and caches
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < MEASURE_SECONDS:
        run_steps(batch)
        steps += batch
    return steps / (time.perf_counter() - start)


def raw_kernel_steps(count: int) -> None:
    """`count` kernel steps on the deterministic track, restarting at the end of the track."""
    track = deterministic_track()
    positions, limits = track.sign_positions, track.speed_limits
    position = speed = acceleration = 0.0
    for index in range(count):
        result = transition(
            position,
            speed,
            acceleration,
            ACTIONS[index % ACTIONS.size],
            positions,
            limits,
            1.0,
            0.5,
            1.0,
            1.0,
        )
        position, speed, acceleration = result[0], result[1], result[2]
        if position >= track.length:
            position = speed = acceleration = 0.0


def env_steps(env):
    """A runner of `count` env steps with a fixed action sequence, resetting at episode end."""
    actions = [np.array([value], np.float32) for value in ACTIONS]
    env.reset(seed=0)

    def run(count: int) -> None:
        for index in range(count):
            _, _, terminated, truncated, _ = env.step(actions[index % len(actions)])
            if terminated or truncated:
                env.reset()

    return run


def main() -> None:
    register_envs()
    raw = steps_per_second(raw_kernel_steps, batch=20_000)
    unwrapped = steps_per_second(env_steps(gym.make(LONGICONTROL_ID).unwrapped), batch=5_000)
    made = steps_per_second(env_steps(gym.make(LONGICONTROL_ID)), batch=5_000)
    print(f"raw step kernel      : {raw:12,.0f} steps/s")
    print(f"unwrapped env.step   : {unwrapped:12,.0f} steps/s")
    print(f"gymnasium.make step  : {made:12,.0f} steps/s")
    print(f"ratio raw / make     : {raw / made:12.1f}")
    print(f"raw target 100,000   : {'met' if raw >= 100_000 else 'NOT met'}")


if __name__ == "__main__":
    main()
