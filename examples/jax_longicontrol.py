"""A pure-JAX environment step with the compiled JAX reward inside `jax.jit` and `jax.vmap`.

A small LongiControl-like car, written in jax.numpy: 4096 cars on the 50/80/40/50 km/h track,
each step a random acceleration command, the logical constraint reward LCR of `models/slc.mx`
(Def. 3, Configuration 1) computed by the module `dlreward` compiles for JAX, all in one jitted
`lax.scan`. Run from the repository root:

    python examples/jax_longicontrol.py
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import jax.numpy as jnp

import dlreward

jax.config.update("jax_enable_x64", True)
ROOT = Path(__file__).resolve().parents[1]
reward = dlreward.load(ROOT / "models" / "slc.mx", target="jax")

ENVS, STEPS, DT = 4096, 600, 0.1
SIGNS = jnp.array([0.0, 250.0, 500.0, 750.0])  # m
LIMITS = jnp.array([50.0, 80.0, 40.0, 50.0]) / 3.6  # m/s


def limits_at(position):
    """(current limit, next limit, distance to the next sign) at `position`."""
    index = jnp.clip(jnp.searchsorted(SIGNS, position, side="right") - 1, 0, 3)
    following = jnp.minimum(index + 1, 3)
    distance = jnp.where(index < 3, SIGNS[following] - position, 1000.0 - position)
    return LIMITS[index], LIMITS[following], distance


def step(state, key):
    """One step of every car: the acceleration the action commands, the LCR of (s0, s1)."""
    position, speed = state
    command = jax.random.uniform(key, (ENVS,), minval=-0.3, maxval=1.0)  # eager drivers
    acceleration = 3.0 * command  # a toy drivetrain: +-3 m/s^2 at full command
    limit, next_limit, distance = limits_at(position)
    goal = -jnp.abs(speed - limit) / limit  # a goal reward: stay near the limit
    # s0 = (position, speed, limits), s1 = s0 with the chosen acceleration (Fig. 1)
    lcr = jax.vmap(reward.LCR)(
        position, speed, limit, next_limit, position + distance, acceleration, goal
    )
    verdict = jax.vmap(reward.slc_verdict)(
        position, speed, limit, next_limit, position + distance, acceleration
    )
    speed = jnp.clip(speed + acceleration * DT, 0.0, 40.0)
    position = jnp.minimum(position + speed * DT, 999.0)
    return (position, speed), (lcr, verdict)


@jax.jit
def rollout(key):
    state = (jnp.zeros(ENVS), jnp.zeros(ENVS))
    _, (rewards, verdicts) = jax.lax.scan(step, state, jax.random.split(key, STEPS))
    return rewards, verdicts


if __name__ == "__main__":
    rewards, verdicts = rollout(jax.random.PRNGKey(0))  # compiles
    rewards.block_until_ready()
    started = time.perf_counter()
    rewards, verdicts = rollout(jax.random.PRNGKey(1))
    rewards.block_until_ready()
    elapsed = time.perf_counter() - started
    print(
        f"{ENVS} cars x {STEPS} steps in {elapsed:.3f} s "
        f"({elapsed / (ENVS * STEPS) * 1e9:.1f} ns per car-step, reward included)"
    )
    print(
        f"mean LCR {float(rewards.mean()):.3f}; the monitor held on "
        f"{100 * float(verdicts.mean()):.1f} % of the transitions"
    )
