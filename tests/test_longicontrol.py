"""The LongiControl Gymnasium environment (issue 3): API, info contract, reference returns."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dlreward.envs import (
    LONGICONTROL_ID,
    LONGICONTROL_STOCHASTIC_ID,
    MAX_EPISODE_STEPS,
    register_envs,
)
from dlreward.envs.longicontrol import STATE_KEYS, STEP_KEYS, LongiControlEnv
from dlreward.envs.track import Track

register_envs()

ENV_IDS = (LONGICONTROL_ID, LONGICONTROL_STOCHASTIC_ID)


def run_episode(env, policy, seed=0):
    """Run one episode with `policy(info) -> action value`; return (return, steps, last info)."""
    _, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        action = np.array([policy(info)], dtype=np.float32)
        _, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        if terminated or truncated:
            return total, steps, info


# --- reference returns (docs/longicontrol.md, "Published figures / Baseline reward") -------------
COMFORT_DECELERATION = 0.3  # m/s^2, the braking curve the controller plans with
PROPORTIONAL_GAIN = 0.5  # action per m/s of speed error


def proportional_controller_with_preview(info):
    """Proportional speed controller with preview, designed for the reference return.

    Target speed: the lowest of the current limit and, for each previewed sign at distance d with
    limit v_sign, the speed from which braking at 0.3 m/s^2 just reaches v_sign at the sign,
    `sqrt(v_sign^2 + 2 * 0.3 * d)`. A sign farther than 150 m reports the current limit, so it
    never lowers the target. Action = 0.5 * (target - v), clipped to [-1, 1] by the environment.
    Gain and deceleration were tuned (gain 0.3..0.6, deceleration 0.3..0.5 all land within 7 %)
    to -128.3 over 774 steps against the published "about -128 over 778 steps"
    (docs/longicontrol.md, "Published figures / Baseline reward").
    """
    target = min(
        info["speed_limit"],
        math.sqrt(info["next_limit"] ** 2 + 2 * COMFORT_DECELERATION * info["next_limit_distance"]),
        math.sqrt(
            info["second_limit"] ** 2 + 2 * COMFORT_DECELERATION * info["second_limit_distance"]
        ),
    )
    return PROPORTIONAL_GAIN * (target - info["speed"])


@pytest.mark.parametrize(
    "name, policy, reference_return, reference_steps",
    [
        ("always coast (action 0)", lambda info: 0.0, -1810.0, 1800),
        ("always full power (action +1)", lambda info: 1.0, -823.0, 346),
        ("proportional controller with preview", proportional_controller_with_preview, -128.0, 778),
    ],
)
def test_reference_returns_on_deterministic_track(name, policy, reference_return, reference_steps):
    env = gym.make(LONGICONTROL_ID)
    total, steps, _ = run_episode(env, policy)
    assert total == pytest.approx(reference_return, rel=0.10), name
    assert steps == pytest.approx(reference_steps, rel=0.10), name


def test_coasting_car_never_moves_and_is_truncated_by_the_time_limit():
    env = gym.make(LONGICONTROL_ID)
    _, steps, info = run_episode(env, lambda info: 0.0)
    assert steps == MAX_EPISODE_STEPS
    assert info["position"] == 0.0 and info["speed"] == 0.0


def test_full_power_terminates_at_the_end_of_the_track():
    env = gym.make(LONGICONTROL_ID)
    env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.ones(1, np.float32))
    assert terminated and not truncated
    assert info["position"] >= 1000.0


# --- registration and Gymnasium API ---------------------------------------------------------------
def test_registration_is_idempotent_and_uses_one_time_limit():
    register_envs()
    register_envs()
    for env_id in ENV_IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == MAX_EPISODE_STEPS
        assert spec.entry_point == "dlreward.envs.longicontrol:LongiControlEnv"
    # the environment itself never truncates: the TimeLimit is the only time limit
    env = LongiControlEnv()
    env.reset(seed=0)
    for _ in range(MAX_EPISODE_STEPS + 10):
        _, _, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
        assert not truncated and not terminated


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_env_checker_passes(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)


def test_spaces():
    env = gym.make(LONGICONTROL_ID)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert env.observation_space.shape == (8,) and env.observation_space.dtype == np.float32


def test_reset_observation_is_min_max_scaled():
    env = gym.make(LONGICONTROL_ID)
    observation, _ = env.reset(seed=0)
    limit = 50 / 3.6
    expected = [0.0, 0.5, limit / 37, limit / 37, limit / 37, 1.0, 1.0, 1.0 / 5.0]
    np.testing.assert_allclose(observation, expected, rtol=1e-6)
    assert observation.dtype == np.float32


def test_observation_tracks_the_state_during_an_episode():
    env = gym.make(LONGICONTROL_ID)
    env.reset(seed=0)
    for _ in range(300):
        observation, _, _, _, info = env.step(np.ones(1, np.float32))
    raw = [
        info["speed"],
        info["acceleration"],
        info["speed_limit"],
        info["next_limit"],
        info["second_limit"],
        info["next_limit_distance"],
        info["second_limit_distance"],
        1.0,
    ]
    low = np.array([0, -3, 0, 0, 0, 0, 0, 0])
    high = np.array([37, 3, 37, 37, 37, 150, 150, 5])
    np.testing.assert_allclose(observation, (np.array(raw) - low) / (high - low), rtol=1e-6)
    assert observation in env.observation_space


# --- info contract --------------------------------------------------------------------------------
def test_info_after_reset_has_all_keys_and_zero_step_quantities():
    env = gym.make(LONGICONTROL_ID)
    _, info = env.reset(seed=0)
    assert set(info) == set(STATE_KEYS) | set(STEP_KEYS) | {"s0", "s1"}
    assert all(info[key] == 0.0 for key in STEP_KEYS)
    assert info["s0"] == info["s1"] == {key: info[key] for key in STATE_KEYS}
    assert all(type(info[key]) is float for key in STATE_KEYS + STEP_KEYS)


def test_info_s0_is_the_previous_state_and_s1_holds_the_control_choice():
    env = gym.make(LONGICONTROL_ID)
    _, previous = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(400):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, size=1).astype(np.float32))
        assert set(info) == set(STATE_KEYS) | set(STEP_KEYS) | {"s0", "s1"}
        assert all(type(info[key]) is float for key in STATE_KEYS + STEP_KEYS)
        assert info["s0"] == {key: previous[key] for key in STATE_KEYS}
        assert info["s1"] == dict(info["s0"], acceleration=info["acceleration"])
        assert info["baseline_reward"] == reward
        previous = info


def test_reward_is_the_weighted_sum_of_its_components():
    weights = {"weight_forward": 2.0, "weight_energy": 0.1, "weight_jerk": 3.0, "weight_safe": 5.0}
    env = LongiControlEnv(**weights)
    env.reset(seed=0)
    for action in [1.0] * 200 + [-1.0] * 5:
        _, reward, _, _, info = env.step(np.array([action], np.float32))
    expected = -(
        2.0 * info["reward_forward"]
        + 0.1 * info["reward_energy"]
        + 3.0 * info["reward_jerk"]
        + 5.0 * info["reward_safe"]
    )
    assert reward == pytest.approx(expected)
    limit, speed = info["speed_limit"], info["speed"]
    assert info["reward_forward"] == pytest.approx(abs(speed - limit) / limit)
    assert info["reward_energy"] == pytest.approx(info["power"] / 75)
    assert info["reward_jerk"] == pytest.approx(info["jerk"] / 60)
    assert info["reward_safe"] == (1.0 if speed > limit else 0.0)
    assert info["energy"] == pytest.approx(info["power"] * 0.1 / 3600)


def test_recuperation_is_an_energy_bonus():
    env = LongiControlEnv()
    env.reset(seed=0)
    for _ in range(100):  # about 24 m/s, below the 37 m/s cap where braking stops working
        env.step(np.ones(1, np.float32))
    _, _, _, _, info = env.step(-np.ones(1, np.float32))
    assert info["power"] < 0.0 and info["reward_energy"] < 0.0 and info["energy"] < 0.0


def test_vector_env_stacks_the_nested_s0_s1_dicts():
    for vector_env in (
        gym.make_vec(LONGICONTROL_STOCHASTIC_ID, num_envs=3, vectorization_mode="sync"),
        gym.vector.SyncVectorEnv([lambda: gym.make(LONGICONTROL_ID) for _ in range(2)]),
    ):
        num_envs = vector_env.num_envs
        vector_env.reset(seed=0)
        actions = np.full((num_envs, 1), 0.5, np.float32)
        _, _, _, _, infos = vector_env.step(actions)
        for state in ("s0", "s1"):
            for key in STATE_KEYS:
                assert infos[state][key].shape == (num_envs,)
        assert infos["speed"].shape == (num_envs,)
        np.testing.assert_array_equal(infos["s1"]["acceleration"], infos["acceleration"])
        np.testing.assert_array_equal(infos["s0"]["speed"], np.zeros(num_envs))
        vector_env.close()


# --- actions --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad_action, named",
    [
        (np.array([np.nan], np.float32), "nan"),
        (np.array([np.inf], np.float32), "inf"),
        (float("-inf"), "-inf"),
        (np.zeros(2, np.float32), "shape"),
        (np.zeros((1, 1), np.float32), "shape"),
        (np.zeros(0, np.float32), "shape"),
        ("fast", "fast"),
    ],
)
def test_bad_actions_raise_a_clear_value_error(bad_action, named):
    env = LongiControlEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=named):
        env.step(bad_action)


def test_actions_outside_the_box_are_clipped():
    clipped, unclipped = LongiControlEnv(), LongiControlEnv()
    clipped.reset(seed=0)
    unclipped.reset(seed=0)
    for action in (4.0, -9.0, 1.5):
        a = clipped.step(np.array([action], np.float32))
        b = unclipped.step(np.array([np.clip(action, -1, 1)], np.float32))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1] and a[4] == b[4]


def test_plain_float_action_is_accepted():
    env = LongiControlEnv()
    env.reset(seed=0)
    assert env.step(0.5)[4]["acceleration"] > 0.0


# --- tracks and seeding ---------------------------------------------------------------------------
def test_track_is_exposed_on_the_unwrapped_env():
    env = gym.make(LONGICONTROL_ID)
    env.reset(seed=0)
    track = env.unwrapped.track
    np.testing.assert_array_equal(track.sign_positions, [0, 250, 500, 750])
    np.testing.assert_allclose(track.speed_limits * 3.6, [50, 80, 40, 50])


def trajectory(env, seed, steps=150):
    """(sign positions, limits, observations) of `steps` random steps after a seeded reset."""
    observation, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations = [observation]
    for _ in range(steps):
        observations.append(env.step(env.action_space.sample())[0])
    track = env.unwrapped.track
    return track.sign_positions.copy(), track.speed_limits.copy(), np.array(observations)


def test_seeded_reset_reproduces_stochastic_track_and_trajectory():
    env = gym.make(LONGICONTROL_STOCHASTIC_ID)
    first = trajectory(env, seed=42)
    trajectory(env, seed=3)  # something else in between
    again = trajectory(env, seed=42)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    fresh_env = gym.make(LONGICONTROL_STOCHASTIC_ID)
    for a, b in zip(first, trajectory(fresh_env, seed=42), strict=True):
        np.testing.assert_array_equal(a, b)


def test_stochastic_track_is_resampled_at_every_reset():
    env = gym.make(LONGICONTROL_STOCHASTIC_ID)
    env.reset(seed=0)
    tracks = set()
    for _ in range(20):
        env.reset()
        track = env.unwrapped.track
        tracks.add((tuple(track.sign_positions), tuple(track.speed_limits)))
    assert len(tracks) > 10


def test_custom_track():
    track = Track(sign_positions=[0.0, 300.0], speed_limits=[20.0, 10.0])
    env = LongiControlEnv(track=track)
    _, info = env.reset(seed=0)
    assert env.track is track and info["speed_limit"] == 20.0


def test_unknown_track_kind_is_rejected():
    with pytest.raises(ValueError, match="bumpy"):
        LongiControlEnv(track="bumpy")


# --- rendering ------------------------------------------------------------------------------------
def test_rgb_array_rendering():
    env = gym.make(LONGICONTROL_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(150):
        env.step(np.ones(1, np.float32))
    later = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape == later.shape
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 10  # not a blank picture
    assert not np.array_equal(first, later)  # the car moved
    env.close()
