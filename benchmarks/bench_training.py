"""Steps per second of the paper's SAC setup: stable-baselines3 (CPU torch), SBX (JAX) and the
jitted loop of `--library jax` (environment, reward and SAC in one `jax.lax.scan`).

Run as `python benchmarks/bench_training.py [STEPS]` from the repository root (a few minutes).
All train the LCR(1) agent (LongiControl, the monitor record, the compiled LCR reward of
`models/slc.mx`) with the hyperparameters of `TrainConfig` (the paper's): 64x64 ReLU actor and
critics, batch 256, one gradient step per environment step, γ 0.99, τ 0.01, target entropy -1.
Each library
first fills `WARM_UP` random steps and runs a short learning phase (SBX and the jitted loop
compile there; the jitted loop's is one scan of `jax_sac.CHUNK` steps, the length it is timed
in), then the timed phase trains STEPS (default 5,000) more steps: the steady state of a
training run after its 100,000 warm-up steps. It leaves out what a run adds, the evaluation
of 10 episodes every 10,000 steps. One core each (torch threads 1, XLA single
threaded), and the process pinned to one CPU: unpinned, the jitted loop's process moved
between this machine's two cores and ran at about 1,000 steps/s against 1,600-1,700 pinned.
The environment alone (random actions, same wrappers) is the floor.

The table is printed and written to `benchmarks/results_training.md`; the ratio column is against
stable-baselines3 measured in the same run.
"""

from __future__ import annotations

import os

os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import dataclasses  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from dlreward.experiments.agents import make_env  # noqa: E402
from dlreward.experiments.config import TrainConfig  # noqa: E402
from dlreward.experiments.sac import build_sac  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results_training.md"
WARM_UP = 1_000
COMPILE_STEPS = 500


def environment_alone(config: TrainConfig, steps: int) -> float:
    env = make_env(config)
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def run(count: int) -> None:
        for _ in range(count):
            action = rng.uniform(-1, 1, size=(1,)).astype(np.float32)
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    run(WARM_UP)  # the reward module's functions are compiled on their first call
    started = time.perf_counter()
    run(steps)
    return steps / (time.perf_counter() - started)


def training(config: TrainConfig, steps: int) -> float:
    """Steps/s of the timed learning phase (after warm-up and the first updates)."""
    env = make_env(config)
    model = build_sac(config, env)
    model.learn(total_timesteps=WARM_UP + COMPILE_STEPS)
    started = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - started)


def jitted_loop(config: TrainConfig, steps: int, seeds: int = 0, evaluation: bool = False) -> float:
    """Steps/s of `--library jax`: environment, reward and update in one `lax.scan`; with
    `seeds`, that many runs stepped together by `jax.vmap` (`--seeds-together`), counted as
    environment steps of all of them per second. With `evaluation`: instead, the seconds of
    one evaluation (`eval_episodes` episodes of the deterministic policy, jitted), the median
    of five after a first, compiling one."""
    import jax

    from dlreward.envs.jax_longicontrol import LongiControlJax
    from dlreward.experiments.jax_sac import CHUNK, compile_loop, init_carry, stack_carries
    from dlreward.experiments.jax_train import agent_reward, hyper_of
    from dlreward.experiments.sac import numerics

    with numerics("jax"):
        env = LongiControlJax.make()
        agent, hyper = agent_reward(config), hyper_of(config)
        loop = compile_loop(env, agent, hyper, seeds=seeds)
        carries = [
            init_carry(config.seed + k, hyper, tuple(config.hidden_layers), env, agent)
            for k in range(max(seeds, 1))
        ]
        carry = stack_carries(carries) if seeds else carries[0]
        del carries
        # the scan's length is static: compile the one of CHUNK steps here, and time whole
        # chunks only (an untimed scan of another length left the compile in the timed phase)
        carry = loop.learn(loop.warm_up(carry, WARM_UP), CHUNK)
        jax.block_until_ready(carry)
        if evaluation:
            actor = carry.learner.networks.actor
            jax.block_until_ready(loop.evaluate(actor))
            times = []
            for _ in range(5):
                started = time.perf_counter()
                jax.block_until_ready(loop.evaluate(actor))
                times.append(time.perf_counter() - started)
            return sorted(times)[2]
        steps = -(-steps // CHUNK) * CHUNK
        started = time.perf_counter()
        carry = jax.block_until_ready(loop.learn(carry, steps))
        return max(seeds, 1) * steps / (time.perf_counter() - started)


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5_000
    if hasattr(os, "sched_setaffinity"):  # Linux: "one core" is one core, not any free one
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    torch.set_num_threads(1)
    base = TrainConfig(agent="lcr1", learning_starts=WARM_UP, progress_bar=False).resolved()
    rows = [("environment alone (random actions)", environment_alone(base, steps))]
    sb3 = training(dataclasses.replace(base, library="sb3"), steps)
    sbx = training(dataclasses.replace(base, library="sbx"), steps)
    jax_config = dataclasses.replace(base, library="jax", algorithm="sac")
    paper = dataclasses.replace(base, library="jax", algorithm="sac-v1")
    rows += [
        ("stable-baselines3 SAC, CPU torch", sb3),
        ("SBX SAC, JAX", sbx),
        (
            "one jitted loop (`--library jax --algorithm sac`): env, reward, SB3's SAC",
            jitted_loop(jax_config, steps),
        ),
        (
            "one jitted loop, the paper's SAC (`--algorithm sac-v1`, the study's)",
            jitted_loop(paper, steps),
        ),
    ]
    rows += [
        (
            f"jitted loop, {k} seeds together (`--seeds-together {k}`), all seeds' steps",
            jitted_loop(jax_config, steps, seeds=k),
        )
        for k in (2, 4)
    ]
    evaluation = jitted_loop(paper, steps, evaluation=True)
    import jax
    import sbx
    import stable_baselines3

    from dlreward.experiments.jax_sac import CHUNK

    lines = [
        "# Training benchmark (`python benchmarks/bench_training.py`)",
        "",
        f"{platform.machine()}; Python {platform.python_version()}, stable-baselines3 "
        f"{stable_baselines3.__version__}, torch {torch.__version__}, sbx "
        f"{sbx.__version__}, jax {jax.__version__}; one core (pinned); {steps} timed "
        f"steps after {WARM_UP} warm-up and {COMPILE_STEPS} untimed learning steps "
        f"(the jitted loop: one untimed scan of {CHUNK}); agent LCR(1); "
        "replay buffer 10^6 (the paper's). The 3M-step column extrapolates each row's "
        "rate (for several seeds together: the time per run's 3M steps).",
        "",
        "| what | steps/s | 1,000 steps | 3M-step run | vs stable-baselines3 |",
        "|---|---|---|---|---|",
    ]
    for name, rate in rows:
        lines.append(
            f"| {name} | {rate:,.0f} | {1000 / rate:.2f} s | "
            f"{3e6 / rate / 3600:.1f} h | {rate / sb3:.2f}x |"
        )
    v1 = rows[4][1]
    every = base.eval_every_epochs * base.epoch_steps
    lines += [
        "",
        f"One evaluation of the jitted loop ({base.eval_episodes} episodes of the "
        f"deterministic policy, one `vmap`ped scan, the median of 5): {evaluation:.2f} s, "
        f"the time of {evaluation * v1:,.0f} learning steps of `sac-v1`; at one every "
        f"{every:,} steps (the paper's protocol) it adds "
        f"{100 * evaluation * v1 / every:.1f}% to a run. A 3.1M-step run of the paper's "
        f"SAC and protocol: {3.1e6 / v1 / 3600:.2f} h on a quiet core, evaluations "
        f"included {(3.1e6 / v1 + 3000 / base.eval_every_epochs * evaluation) / 3600:.2f} h.",
    ]
    table = "\n".join(lines) + "\n"
    print(table)
    RESULTS.write_text(table, "utf-8")


if __name__ == "__main__":
    main()
