"""The jnp LongiControl and the jitted training loop against the Gymnasium harness (issue 10).

The jitted loop (`--library jax`) trains on its own copy of the environment and the reward; these
tests hold it to the Gymnasium environment and the numba reward wrappers step for step, and show
that its checkpoints resume a run exactly."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil

import gymnasium as gym
import numpy as np
import pytest

jax = pytest.importorskip("jax")
import jax.numpy as jnp  # noqa: E402

import dlreward.envs  # noqa: E402, F401  (registers the LongiControl ids)
from dlreward.envs.jax_longicontrol import LongiControlJax  # noqa: E402
from dlreward.experiments.agents import AGENTS, make_env  # noqa: E402
from dlreward.experiments.commands import main  # noqa: E402
from dlreward.experiments.config import TrainConfig  # noqa: E402
from dlreward.experiments.jax_train import agent_reward  # noqa: E402
from dlreward.experiments.sac import numerics  # noqa: E402


def actions(seed: int, count: int = 2000) -> np.ndarray:
    """A drive with a random bias and noise, beyond [-1, 1] at times (the kernel clips)."""
    rng = np.random.default_rng(seed)
    bias = rng.uniform(-0.3, 0.9)
    return np.clip(bias + rng.normal(0.0, 0.5, count), -1.2, 1.2).astype(np.float32)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_jnp_environment_is_the_gymnasium_one(seed):
    env, jenv = gym.make("dlreward/LongiControl-v0"), LongiControlJax.make()
    with numerics("jax"):
        step = jax.jit(jenv.step)
        observation, _ = env.reset(seed=seed)
        state, jax_observation = jenv.reset()
        assert np.array_equal(observation, np.asarray(jax_observation))
        for action in actions(seed):
            observation, reward, terminated, truncated, info = env.step(np.array([action]))
            state, jax_observation, result = step(state, jnp.float64(action))
            assert float(result.baseline_reward) == pytest.approx(reward, rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(np.asarray(jax_observation), observation, rtol=1e-6)
            for key in info["s0"]:
                assert float(result.s0[key]) == pytest.approx(info["s0"][key], rel=1e-12, abs=1e-9)
                assert float(result.s1[key]) == pytest.approx(info["s1"][key], rel=1e-12, abs=1e-9)
            assert (bool(result.terminated), bool(result.truncated)) == (terminated, truncated)
            if terminated or truncated:
                break
    assert terminated or truncated


@pytest.mark.parametrize("agent", list(AGENTS))
def test_the_loop_s_reward_is_the_wrappers_reward(agent):
    """Every agent's reward (baseline (2), LCR, LCRS, PBRS with its potentials) and the recorded
    verdict, computed by the jnp environment and the JAX module, equal what the Gymnasium
    wrappers compute with the numba module, over a whole episode."""
    config = TrainConfig(agent=agent).resolved()
    env = make_env(config)
    jenv = LongiControlJax.make()
    with numerics("jax"):
        reward_of = agent_reward(config)
        step = jax.jit(jenv.step)
        judge = jax.jit(reward_of.__call__)
        env.reset(seed=0)
        state, _ = jenv.reset()
        potential = reward_of.start_potential(jenv, state)
        for action in actions(7):
            _, reward, terminated, truncated, info = env.step(np.array([action]))
            state, _, result = step(state, jnp.float64(action))
            jax_reward, potential, verdict, valid = judge(result, potential)
            assert bool(valid)
            assert float(jax_reward) == pytest.approx(reward, rel=1e-9, abs=1e-9)
            assert bool(verdict) == info["monitor_verdict"]
            if terminated or truncated:
                break


# A run of 300 steps: 100 warm-up steps, then evaluations (and checkpoints) after 100 and 200
# learning steps. The replay buffer holds 200 transitions, as many rows as the 200-step first
# session of the resume test below gets (`jax_train.hyper_of`), and a buffer's rows are part of
# the compiled scans: so both sessions of that run and every single-seed run here are the same
# programs, compiled once per test run (JAX's persistent cache, `conftest.py`). The buffer
# wraps after step 200.
TINY = [
    "--steps",
    "300",
    "--learning-starts",
    "100",
    "--epoch-steps",
    "50",
    "--eval-every-epochs",
    "2",
    "--eval-episodes",
    "2",
    "--checkpoint-every-epochs",
    "2",
    "--buffer-size",
    "200",
    "--batch-size",
    "32",
    "--max-episode-steps",
    "300",
    "--no-progress-bar",
    "--library",
    "jax",
]


def rows(run) -> list:
    with open(run / "metrics.csv", newline="") as file:
        return [
            {k: v for k, v in row.items() if k != "wall_seconds"} for row in csv.DictReader(file)
        ]


@pytest.fixture(scope="module")
def pbrs2_seed0(tmp_path_factory):
    """PBRS(2), seed 0, trained by `dlreward train` with the `TINY` settings in one session:
    the run that the resume test and the seeds-together test compare with (read only)."""
    run = tmp_path_factory.mktemp("alone") / "pbrs2-seed0"
    assert main(["train", "--out", str(run), "--agent", "pbrs2", *TINY]) == 0
    return run


def test_a_jax_run_resumes_exactly_and_evaluates_in_the_gymnasium_environment(
    pbrs2_seed0, tmp_path, capsys
):
    whole, split = tmp_path / "whole", tmp_path / "split"
    shutil.copytree(pbrs2_seed0, whole)  # `evaluate` below writes into the run folder
    assert (
        main(
            [
                "train",
                "--out",
                str(split),
                "--agent",
                "pbrs2",
                *TINY[:-3],
                "--steps",
                "200",
                "--no-progress-bar",
                "--library",
                "jax",
            ]
        )
        == 0
    )
    assert (
        "step 101: 100 warm-up steps of random actions done, learning begins"
        in capsys.readouterr().out
    )
    assert main(["train", "--out", str(split), "--resume", "--steps", "300"]) == 0
    # the checkpoint holds the whole loop (buffer, optimisers, random key): the same numbers;
    # epochs count after the 100 warm-up steps (the paper's protocol): evaluations at 200, 300
    assert rows(split) == rows(whole)
    assert [r["step"] for r in rows(whole)] == ["200", "300"]
    assert json.loads((whole / "training.json").read_text())["library"] == "jax"
    assert main(["evaluate", str(whole), "--episodes", "1"]) == 0
    evaluation = json.loads((whole / "evaluation.json").read_text())
    # dlreward evaluate plays model.npz in the Gymnasium environment with the numba reward: the
    # loop's own evaluation at step 300 saw the same episode (up to the 300-step time limit)
    last = rows(whole)[-1]
    assert evaluation["trained_steps"] == 300
    assert evaluation["mean"]["baseline_return"] == pytest.approx(
        float(last["eval_baseline_return"]), rel=1e-6
    )
    assert evaluation["mean"]["training_return"] == pytest.approx(
        float(last["eval_return"]), rel=1e-6
    )


def test_unsupported_settings_are_refused(tmp_path, capsys):
    assert (
        main(
            [
                "train",
                "--out",
                str(tmp_path / "s"),
                *TINY,
                "--env-id",
                "dlreward/LongiControlStochastic-v0",
            ]
        )
        == 1
    )
    assert "trains on dlreward/LongiControl-v0 only" in capsys.readouterr().err
    assert dataclasses.replace(TrainConfig(), library="jax").resolved().library == "jax"


def test_seeds_trained_together_match_each_trained_alone(pbrs2_seed0, tmp_path):
    """`sweep --seeds-together 2`: seeds 0 and 1 of PBRS(2) in one vmapped loop end with the
    metrics that each run alone has (vmap batches the same float operations; allow float32
    rounding of reordered sums), and each run folder is complete."""
    settings = TINY[:-3]  # no --no-progress-bar (a sweep has none), no --library
    assert (
        main(
            [
                "sweep",
                "--agents",
                "pbrs2",
                "--seeds",
                "0",
                "1",
                "--seeds-together",
                "2",
                "--workers",
                "1",
                "--library",
                "jax",
                "--out",
                str(tmp_path / "together"),
                *settings,
            ]
        )
        == 0
    )
    alone = {0: pbrs2_seed0, 1: tmp_path / "alone1"}
    assert main(["train", "--agent", "pbrs2", "--seed", "1", "--out", str(alone[1]), *TINY]) == 0
    for seed in (0, 1):
        together = tmp_path / "together" / f"pbrs2-seed{seed}"
        assert (together / "model.npz").is_file() and (together / "training.json").is_file()
        got, want = rows(together), rows(alone[seed])
        assert [r["step"] for r in got] == [r["step"] for r in want] == ["200", "300"]
        for a, b in zip(got, want, strict=True):
            assert float(a["eval_return"]) == pytest.approx(float(b["eval_return"]), rel=1e-4)
    # the two seeds are two runs, not one run twice
    assert rows(tmp_path / "together" / "pbrs2-seed0") != rows(
        tmp_path / "together" / "pbrs2-seed1"
    )


def test_seeds_together_needs_the_jax_library(tmp_path, capsys):
    assert (
        main(
            [
                "sweep",
                "--agents",
                "lcr1",
                "--seeds",
                "0",
                "1",
                "--seeds-together",
                "2",
                "--out",
                str(tmp_path),
                "--steps",
                "10",
            ]
        )
        != 0
    )
    assert "--seeds-together needs --library jax" in capsys.readouterr().err
