"""Reward wrappers (dlreward.experiments.wrappers) against the generated module's own functions:
the monitor record, Def. 3 (LCR, LCRS), Example 5 (PBRS) with its first-step and terminal
conventions, the gymnasium.vector versions, and a monitor other than slc."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

import dlreward.envs  # noqa: F401  (registers the LongiControl ids)
from dlreward.experiments.wrappers import (
    LogicalConstraintReward,
    PotentialShaping,
    RecordMonitor,
    VectorLogicalConstraintReward,
    VectorPotentialShaping,
    VectorRecordMonitor,
)
from dlreward.mappings import MappingError, load_mapping, mapping_from_dict

SLC = Path(__file__).resolve().parents[1] / "models" / "slc.mx"
ENV_ID = "dlreward/LongiControl-v0"
ARGUMENTS = ("p", "v", "vdes", "d", "e", "apost")


@pytest.fixture(scope="module")
def slc():
    return dlreward.load(SLC)


def slc_arguments(info, configuration=1):
    """Configuration 1 / 2 of Sect. 5, written out by hand."""
    s0, s1 = info["s0"], info["s1"]
    d = s0["next_limit"] if configuration == 1 else s0["speed_limit"]
    return (
        s0["position"],
        s0["speed"],
        s0["speed_limit"],
        d,
        s0["position"] + s0["next_limit_distance"],
        s1["acceleration"],
    )


def full_throttle_then_coast(step):
    """Accelerate hard for 15 s (speeding and monitor violations), then brake a little."""
    return np.array([1.0 if step < 150 else -0.3], dtype=np.float32)


def test_record_monitor_matches_the_module(slc):
    env = RecordMonitor(gym.make(ENV_ID), slc, "configuration1")
    env.reset(seed=0)
    verdicts = set()
    for step in range(250):
        _, reward, _, _, info = env.step(full_throttle_then_coast(step))
        values = slc_arguments(info, 1)
        assert info["monitor_verdict"] == slc.slc_verdict(*values)
        assert info["monitor_robustness"] == slc.slc_robustness(*values)
        assert info["monitor_atom"] == slc.slc_deciding_atom(*values)
        assert info["monitor_atom_text"] == (
            slc.slc_ATOMS[info["monitor_atom"]]
            if info["monitor_atom"] >= 0
            else "(constant true/false)"
        )
        assert reward == info["baseline_reward"]  # the record leaves the reward alone
        verdicts.add(info["monitor_verdict"])
    assert verdicts == {True, False}


@pytest.mark.parametrize("reward_name, configuration", [("LCR", 1), ("LCR", 2), ("LCRS", 2)])
def test_logical_constraint_reward_is_def3(slc, reward_name, configuration):
    mapping = f"configuration{configuration}"
    env = LogicalConstraintReward(
        RecordMonitor(gym.make(ENV_ID), slc, mapping), slc, reward_name, mapping
    )
    env.reset(seed=0)
    branches = set()
    for step in range(250):
        _, reward, _, _, info = env.step(full_throttle_then_coast(step))
        values = slc_arguments(info, configuration)
        goal = info["baseline_reward"] + 1.0 * info["reward_safe"]  # (2) without r_safe
        assert info["goal_reward"] == pytest.approx(goal)
        assert reward == pytest.approx(getattr(slc, reward_name)(*values, goal))
        assert info["safety_reward"] == getattr(slc, f"{reward_name}_safety_reward")(*values)
        if info["monitor_verdict"]:
            assert reward == pytest.approx(goal)
        else:
            assert info["safety_reward"] <= -1.0  # min(R_S, 0) - |δ| with δ = 1
            if reward_name == "LCR":
                assert info["safety_reward"] == pytest.approx(
                    min(info["monitor_robustness"], 0.0) - 1.0
                )
        branches.add(info["monitor_verdict"])
    assert branches == {True, False}


def test_goal_reward_follows_the_env_weight(slc):
    env = LogicalConstraintReward(gym.make(ENV_ID, weight_safe=4.0), slc, "LCR", "configuration1")
    env.reset(seed=0)
    for step in range(200):
        _, _, _, _, info = env.step(full_throttle_then_coast(step))
        assert info["goal_reward"] == pytest.approx(
            info["baseline_reward"] + 4.0 * info["reward_safe"]
        )


def test_potential_shaping_is_example5_and_telescopes(slc):
    """γ = 1: Φ(s) of the first step is the reset state's potential, each step adds
    Φ(s') - Φ(s), Φ = 0 at the terminal state, so the shaping sums to -Φ(s_start)."""
    env = PotentialShaping(gym.make(ENV_ID), slc, "PBRS", "configuration2")
    _, info = env.reset(seed=0)
    start_potential = slc.PBRS_potential(*slc_arguments(info, 2))
    assert env.previous_potential == start_potential
    previous, shaping_sum, terminated, steps = start_potential, 0.0, False, 0
    while not terminated:
        _, reward, terminated, truncated, info = env.step(np.array([1.0], dtype=np.float32))
        steps += 1
        assert not truncated
        values = slc_arguments(info, 2)
        if not terminated:
            assert info["potential"] == slc.PBRS_potential(*values)
            assert reward == pytest.approx(slc.PBRS(*values, info["baseline_reward"], previous))
        else:
            assert info["potential"] == 0.0
        assert reward == pytest.approx(info["baseline_reward"] + info["potential"] - previous)
        shaping_sum += reward - info["baseline_reward"]
        previous = info["potential"]
    assert 300 < steps < 400  # full throttle reaches 1000 m in about 346 steps
    assert shaping_sum == pytest.approx(-start_potential, abs=1e-9)


def test_potential_shaping_gamma_and_truncation(slc):
    """γ < 1 is settable; at truncation (time limit, not terminal) Φ(s') is the real potential."""
    env = PotentialShaping(
        gym.make(ENV_ID, max_episode_steps=40), slc, "PBRS", "configuration1", gamma=0.9
    )
    assert env.gamma == 0.9
    env.reset(seed=0)
    previous, truncated = env.previous_potential, False
    while not truncated:
        _, reward, terminated, truncated, info = env.step(np.array([0.6], dtype=np.float32))
        assert not terminated
        potential = slc.PBRS_potential(*slc_arguments(info, 1))
        assert info["potential"] == potential
        assert info["safety_reward"] == pytest.approx(0.9 * potential - previous)
        assert reward == pytest.approx(info["baseline_reward"] + info["safety_reward"])
        previous = potential
    assert previous != 0.0


def test_potential_shaping_needs_reset(slc):
    env = PotentialShaping(gym.make(ENV_ID), slc, "PBRS", "configuration1")
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.array([0.0], dtype=np.float32))


def test_wrong_reward_names_and_kinds(slc):
    with pytest.raises(ValueError, match="has no reward 'LCRX'"):
        LogicalConstraintReward(gym.make(ENV_ID), slc, "LCRX", "configuration1")
    with pytest.raises(ValueError, match="PBRS of .* is potential_shaping, not logical_constraint"):
        LogicalConstraintReward(gym.make(ENV_ID), slc, "PBRS", "configuration1")
    with pytest.raises(ValueError, match="is logical_constraint, not potential_shaping"):
        PotentialShaping(gym.make(ENV_ID), slc, "LCR", "configuration1")


def test_mapping_that_does_not_fit_fails_at_construction_or_first_reset(slc, tmp_path):
    short = mapping_from_dict({"arguments": {"p": "s0.position"}}, "short.json")
    with pytest.raises(MappingError, match="short.json: does not fit monitor slc"):
        RecordMonitor(gym.make(ENV_ID), slc, short)
    typo = dict(load_mapping("configuration1").texts(), v="s0.sped")
    path = tmp_path / "typo.json"
    path.write_text('{{"arguments": {}}}'.format(str(typo).replace("'", '"')))
    env = PotentialShaping(gym.make(ENV_ID), slc, "PBRS", path)
    with pytest.raises(
        MappingError,
        match=r"typo.json: argument 'v': the environment has no "
        r"s0.sped",
    ):
        env.reset(seed=0)


def test_non_finite_monitor_input_raises(slc):
    overflow = dict(load_mapping("configuration1").texts(), v="1e308 * 1e308 + s0.speed")
    env = RecordMonitor(gym.make(ENV_ID), slc, mapping_from_dict({"arguments": overflow}))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or infinite"):
        env.step(np.array([1.0], dtype=np.float32))


# --- vector environments ------------------------------------------------------------------------
def _single_env(kind, slc, steps):
    env = RecordMonitor(gym.make(ENV_ID, max_episode_steps=steps), slc, "configuration2")
    if kind == "lcr":
        return LogicalConstraintReward(env, slc, "LCRS", "configuration2")
    if kind == "pbrs":
        return PotentialShaping(env, slc, "PBRS", "configuration2", gamma=0.95)
    return env


def _vector_env(kind, slc, steps, count):
    envs = VectorRecordMonitor(
        SyncVectorEnv([lambda: gym.make(ENV_ID, max_episode_steps=steps)] * count),
        slc,
        "configuration2",
    )
    if kind == "lcr":
        return VectorLogicalConstraintReward(envs, slc, "LCRS", "configuration2")
    if kind == "pbrs":
        return VectorPotentialShaping(envs, slc, "PBRS", "configuration2", gamma=0.95)
    return envs


@pytest.mark.parametrize("kind", ["record", "lcr", "pbrs"])
def test_vector_wrappers_agree_with_single_env_wrappers(slc, kind):
    """Step for step, including the NEXT_STEP autoreset rows (reward 0, info masked)."""
    count, limit = 2, 25
    envs = _vector_env(kind, slc, limit, count)
    singles = [_single_env(kind, slc, limit) for _ in range(count)]
    envs.reset(seed=[0, 1])
    for i, env in enumerate(singles):
        env.reset(seed=i)
    rng = np.random.default_rng(0)
    single_done = [False] * count
    keys = {
        "record": ("monitor_verdict", "monitor_robustness", "monitor_atom", "monitor_atom_text"),
        "lcr": ("goal_reward", "safety_reward"),
        "pbrs": ("potential", "safety_reward"),
    }[kind]
    autoreset_rows = 0
    for _ in range(3 * limit):
        actions = rng.uniform(-0.2, 1.0, size=(count, 1)).astype(np.float32)
        _, rewards, terminations, truncations, infos = envs.step(actions)
        for i, env in enumerate(singles):
            if single_done[i]:
                env.reset()
                single_done[i] = False
                assert rewards[i] == 0.0 and not infos[f"_{keys[0]}"][i]
                autoreset_rows += 1
                continue
            _, reward, terminated, truncated, info = env.step(actions[i])
            assert rewards[i] == pytest.approx(reward, abs=1e-12)
            assert (terminations[i], truncations[i]) == (terminated, truncated)
            for key in keys:
                assert infos[f"_{key}"][i]
                assert (
                    infos[key][i] == pytest.approx(info[key], abs=1e-12)
                    if not isinstance(info[key], str)
                    else infos[key][i] == info[key]
                )
            single_done[i] = terminated or truncated
    assert autoreset_rows >= 2 * count


def test_vector_wrappers_need_next_step_autoreset(slc):
    envs = SyncVectorEnv([lambda: gym.make(ENV_ID)], autoreset_mode="SameStep")
    with pytest.raises(ValueError, match="NEXT_STEP only"):
        VectorRecordMonitor(envs, slc, "configuration1")


# --- any compiled monitor ------------------------------------------------------------------------
TOY_MODEL = """
state speed, limit, acc;
monitor keep = speed <= limit & acc+ <= 1;
reward Keep = logical_constraint(Q(keep), delta = 2);
reward Shape = potential_shaping(Q(keep), gamma = 0.5);
"""
TOY_MAPPING = {
    "name": "toy",
    "arguments": {
        "speed": "s0.speed * 3.6",
        "limit": "s0.speed_limit * 3.6",
        "accpost": "s1.acceleration",
    },
}


def test_wrappers_work_for_another_monitor():
    toy = dlreward.compile_source(TOY_MODEL, "toy_wrappers.mx")
    assert toy.MONITORS["keep"]["arguments"] == ("speed", "limit", "accpost")
    mapping = mapping_from_dict(TOY_MAPPING)
    seen = []
    env = LogicalConstraintReward(
        RecordMonitor(gym.make(ENV_ID), toy, mapping),
        toy,
        "Keep",
        mapping,
        goal_reward=lambda reward, info: -1.0,
    )
    env.reset(seed=0)
    for step in range(200):
        _, reward, _, _, info = env.step(full_throttle_then_coast(step))
        s0, s1 = info["s0"], info["s1"]
        holds = s0["speed"] <= s0["speed_limit"] and s1["acceleration"] <= 1
        assert info["monitor_verdict"] == holds
        expected = -1.0 if holds else -1.0 + min(info["monitor_robustness"], 0.0) - 2.0
        assert reward == pytest.approx(expected)
        seen.append(holds)
    assert True in seen and False in seen
    shaped = PotentialShaping(gym.make(ENV_ID), toy, "Shape", mapping)
    assert shaped.gamma == 0.5
