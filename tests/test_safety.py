"""The monitor as a guard and as a cost (issue 9): `dlreward.safety.Shield` and `MonitorCost`."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dlreward.envs  # noqa: F401  (registers the LongiControl ids)
from dlreward.safety import MonitorCost, Shield

ROOT = Path(__file__).resolve().parents[1]
SLC = ROOT / "models" / "slc.mx"


def run(env, policy, episodes: int, seed: int = 0) -> dict:
    totals = dict(steps=0, violations=0, interventions=0, no_accepted=0, rejected_run=0)
    rng = np.random.default_rng(seed)
    for episode in range(episodes):
        env.reset(seed=episode)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(policy(rng))
            done = terminated or truncated
            totals["steps"] += 1
            totals["violations"] += info["cost"] > 0
            totals["interventions"] += bool(info.get("shield_intervened", False))
            totals["no_accepted"] += bool(info.get("shield_no_accepted_action", False))
            if info["cost"] > 0 and not info.get("shield_no_accepted_action", False):
                totals["rejected_run"] += 1
    return totals


def shielded(**options):
    env = gym.make("dlreward/LongiControl-v0")
    return MonitorCost(Shield(env, SLC, "configuration1", **options), SLC, "configuration1")


def test_a_random_policy_under_the_shield_never_violates_the_monitor():
    """The issue's check: Configuration 1, a uniformly random policy, 20 episodes."""
    totals = run(shielded(), lambda rng: rng.uniform(-1, 1, 1).astype(np.float32), 20)
    assert totals["steps"] == 20 * 1800
    assert totals["violations"] == 0 and totals["no_accepted"] == 0


def test_the_shield_lets_no_rejected_action_through_while_an_accepted_one_exists():
    """Full throttle violates slc without the shield; with it, a violation happens only where no
    action at all is accepted. Those exist: slc assumes braking at B = 3 m/s^2, which the car
    cannot do above about 13 m/s, so once e - p <= S only a+ = -B would be accepted."""
    full = lambda rng: np.ones(1, dtype=np.float32)  # noqa: E731
    unshielded = run(
        MonitorCost(gym.make("dlreward/LongiControl-v0"), SLC, "configuration1"), full, 1
    )
    assert unshielded["violations"] > 100
    env = shielded()
    totals = run(env, full, 1)
    assert totals["interventions"] > 100 and totals["rejected_run"] == 0
    assert totals["violations"] == totals["no_accepted"] < unshielded["violations"] / 5
    for state in env.env.no_accepted_states:  # reported: above the speed where -3 is possible
        assert state["speed"] > 13.0


def test_a_fixed_fallback_action_is_used_as_given():
    env = shielded(fallback=np.array([-1.0]))
    env.reset(seed=0)
    seen = set()
    for _ in range(400):
        _, _, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
        if info["shield_intervened"]:
            seen.add(float(info["shield_action"][0]))
        if terminated or truncated:
            break
    assert seen == {-1.0}


def test_the_most_robust_action_maximises_q_among_accepted_ones():
    base = Shield(gym.make("dlreward/LongiControl-v0"), SLC, "configuration1")
    base.reset(seed=0)
    for _ in range(150):
        base.step(np.ones(1, dtype=np.float32))
    action, accepted, q = base.most_robust()
    grid = np.linspace(-1, 1, 2001).reshape(-1, 1)
    ok, robustness = base.judge(grid)
    assert accepted == ok.any()
    if accepted:
        assert q >= robustness[ok].max() - 1e-9  # refined beyond the dense grid's best
        assert base.judge(np.asarray(action).reshape(1, 1))[0][0]


# The wrapped environment is the one under test; check_env's advice to check the raw one is moot.
@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
def test_the_shielded_environment_is_a_gymnasium_environment():
    env = Shield(gym.make("dlreward/LongiControl-v0").unwrapped, SLC, "configuration1")
    check_env(env, skip_render_check=True)


def test_sampling_fallback_on_a_two_dimensional_action_space():
    """An environment with a 2-D action: the shield samples, and keeps the accepted one."""

    class Plane(gym.Env):
        observation_space = gym.spaces.Box(-10, 10, (1,))
        action_space = gym.spaces.Box(-1, 1, (2,))

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.x = 0.0
            return np.zeros(1, np.float32), {"s0": {"x": 0.0}, "s1": {"x": 0.0}}

        def control_choice(self, actions):
            actions = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
            return {"x": self.x}, {"x": self.x + actions[:, 0] + actions[:, 1]}

        def step(self, action):
            s0, s1 = self.control_choice(action)
            self.x = float(np.asarray(s1["x"]).reshape(-1)[0])
            info = {"s0": s0, "s1": {"x": self.x}}
            return np.array([self.x], np.float32), 0.0, False, False, info

    module = dlreward.compile_source("state x;\nmonitor stay = -1 <= x+ & x+ <= 1;\n", "plane.mx")
    mapping = {"name": "plane", "arguments": {"xpost": "s1.x"}}
    from dlreward.mappings import mapping_from_dict

    env = Shield(Plane(), module, mapping_from_dict(mapping), monitor="stay")
    env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step(np.array([1.0, 1.0], np.float32))
        assert -1.0 <= env.env.x <= 1.0 and not info["shield_no_accepted_action"]


def test_cost_is_one_where_the_monitor_rejects_and_margins_per_conjunct():
    """Row 3 of the slc acceptance table: (p, v, vdes, d, e, a+) = (100, 15, 13.89, 22.22, 250,
    0.5) violates slc with Q = -0.5 from `a+ <= 0` of the second disjunct (v >= vdes); its five
    conjuncts have Q = vdes, v - vdes, a+ + B, -a+, e - p - S, so the margins are 0 but 0.5."""
    module = dlreward.load(SLC)

    class Fixed(gym.Env):
        observation_space = gym.spaces.Box(0, 1, (1,))
        action_space = gym.spaces.Box(-1, 1, (1,))

        def reset(self, *, seed=None, options=None):
            return np.zeros(1, np.float32), {}

        def step(self, action):
            s0 = {
                "position": 100.0,
                "speed": 15.0,
                "speed_limit": 13.89,
                "next_limit": 22.22,
                "next_limit_distance": 150.0,
                "acceleration": 0.0,
            }
            return (
                np.zeros(1, np.float32),
                0.0,
                False,
                False,
                {"s0": s0, "s1": dict(s0, acceleration=float(action[0]))},
            )

    env = MonitorCost(Fixed(), module, "configuration1")
    env.reset()
    _, _, _, _, info = env.step(np.array([0.5]))
    assert info["cost"] == 1.0 and info["cost_disjunct"] == 1
    np.testing.assert_allclose(info["costs"], [0.0, 0.0, 0.0, 0.5, 0.0])
    _, _, _, _, info = env.step(np.array([-0.5]))
    assert info["cost"] == 0.0 and not np.any(info["costs"])


def test_the_training_environment_of_train_shield_is_shielded():
    """`train --shield` trains on `agents.make_env(config)`: behind the shield, a policy that
    would violate the monitor (full throttle) is replaced wherever an accepted action exists;
    without it, the same policy violates the monitor on hundreds of steps."""
    from dlreward.experiments.agents import make_env
    from dlreward.experiments.config import TrainConfig

    def drive(shield: bool) -> dict:
        env = make_env(TrainConfig(agent="lcr2", shield=shield).resolved())
        env.reset(seed=0)
        counts = dict(violations=0, interventions=0, unexplained=0)
        for _ in range(600):
            _, _, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
            violated = not info["monitor_verdict"]
            counts["violations"] += violated
            counts["interventions"] += bool(info.get("shield_intervened", False))
            counts["unexplained"] += violated and not info.get("shield_no_accepted_action", False)
            if terminated or truncated:
                break
        return counts

    unshielded, shielded_run = drive(False), drive(True)
    assert unshielded["violations"] > 100 and unshielded["interventions"] == 0
    assert shielded_run["interventions"] > 100 and shielded_run["unexplained"] == 0
    assert shielded_run["violations"] < unshielded["violations"] / 5


def test_train_under_the_shield_records_its_interventions(tmp_path):
    """`dlreward train --shield` trains behind the shield and says how often it intervened."""
    import json

    pytest.importorskip("stable_baselines3", reason="needs the train extra (stable-baselines3)")

    from dlreward.cli import main

    out = tmp_path / "run"
    status = main(
        [
            "train",
            "--agent",
            "lcr1",
            "--seed",
            "0",
            "--steps",
            "300",
            "--out",
            str(out),
            "--learning-starts",
            "100",
            "--epoch-steps",
            "100",
            "--eval-every-epochs",
            "3",
            "--eval-episodes",
            "1",
            "--max-episode-steps",
            "100",
            "--no-progress-bar",
            "--shield",
        ]
    )
    assert status == 0
    training = json.loads((out / "training.json").read_text())
    assert isinstance(training["session_shield_interventions"], int)
    assert 0 <= training["session_shield_interventions"] <= 300
