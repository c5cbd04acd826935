"""LongiControl as a Gymnasium environment, from its published figures (docs/longicontrol.md).

A car drives a 1000 m track with posted speed limits; the agent chooses one action in [-1, 1] per
0.1 s step and is rewarded by the baseline reward (2) of the paper for driving close to, but not
above, the limit while saving energy and avoiding jerk. Numbers come from docs/longicontrol.md,
"Published figures"; vehicle physics live in `vehicle.py`, tracks and the preview of upcoming
signs in `track.py`, pictures in `render.py`.

Reading order:

1. `reward_components` and `transition`: the numba step kernel, one step of physics, preview and
   reward (2) without the Python interpreter.
2. `scale_observation`: the 8 min-max scaled observation values.
3. `LongiControlEnv`: the `gymnasium.Env` around the kernel, including the `info` dictionary that
   reward wrappers read (the post-step state, plus the pre-step state `s0` and the control choice
   `s1` of Fig. 1 of the paper, see docs/semantics.md, "States").

Episodes terminate at the end of the track; the 1800-step time limit is added by gymnasium's
`TimeLimit` at registration (`dlreward.envs.register_envs`), not by this class.
"""

from __future__ import annotations

import math
from numbers import Real

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from dlreward.envs.render import TrackRenderer
from dlreward.envs.track import (
    Track,
    deterministic_track,
    sample_stochastic_track,
    speed_limit_preview,
)
from dlreward.envs.vehicle import (
    MAX_ACCELERATION,
    MAX_DRIVE_POWER_KW,
    MAX_TABULATED_SPEED,
    MIN_ACCELERATION,
    TIME_STEP_S,
    action_to_acceleration,
    energy_kwh,
    vehicle_step,
)

# --- Baseline reward (2) (docs/longicontrol.md, "Published figures / Baseline reward") -----------
DEFAULT_WEIGHT_FORWARD = 1.0
DEFAULT_WEIGHT_ENERGY = 0.5
DEFAULT_WEIGHT_JERK = 1.0
DEFAULT_WEIGHT_SAFE = 1.0
# largest possible jerk: from -3 to +3 m/s^2 within one step, (3 - (-3)) / 0.1 = 60 m/s^3
MAX_JERK = (MAX_ACCELERATION - MIN_ACCELERATION) / TIME_STEP_S


@njit
def reward_components(speed, speed_limit, power, jerk):
    """Unweighted terms of the baseline reward (2), evaluated on the post-step state.

    `r_forward = |v - v_lim| / v_lim`, `r_energy = P / 75` (negative, i.e. a bonus, when
    recuperating), `r_jerk = jerk / 60`, `r_safe = 1 if v > v_lim else 0`.
    """
    forward = abs(speed - speed_limit) / speed_limit
    energy = power / MAX_DRIVE_POWER_KW
    jerk_term = jerk / MAX_JERK
    safe = 1.0 if speed > speed_limit else 0.0
    return forward, energy, jerk_term, safe


@njit
def transition(
    position,
    speed,
    previous_acceleration,
    action,
    sign_positions,
    speed_limits,
    weight_forward,
    weight_energy,
    weight_jerk,
    weight_safe,
):
    """One environment step: physics, preview of the new position and reward (2).

    `action` must already be a finite float (the environment validates it); it is clipped to
    [-1, 1] by `vehicle.action_to_acceleration`. Returns a flat tuple of 16 floats:
    (position, speed, acceleration, jerk, power kW, energy kWh, current limit, next limit,
    next distance, second limit, second distance, r_forward, r_energy, r_jerk, r_safe, reward),
    where the positions, speeds and limits are those after the step.
    """
    new_position, new_speed, acceleration, jerk, power = vehicle_step(
        position, speed, previous_acceleration, action
    )
    current_limit, next_limit, next_distance, second_limit, second_distance = speed_limit_preview(
        sign_positions, speed_limits, new_position
    )
    forward, energy, jerk_term, safe = reward_components(new_speed, current_limit, power, jerk)
    reward = -(
        weight_forward * forward
        + weight_energy * energy
        + weight_jerk * jerk_term
        + weight_safe * safe
    )
    return (
        new_position,
        new_speed,
        acceleration,
        jerk,
        power,
        energy_kwh(power),
        current_limit,
        next_limit,
        next_distance,
        second_limit,
        second_distance,
        forward,
        energy,
        jerk_term,
        safe,
        reward,
    )


# --- Observation (docs/longicontrol.md, "Published figures / Observation and reset") -------------
# velocity, previous acceleration, current limit, next limit, second limit, next distance, second
# distance, energy factor; each min-max scaled with these bounds.
OBSERVATION_MIN = np.array([0.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
OBSERVATION_MAX = np.array([37.0, 3.0, 37.0, 37.0, 37.0, 150.0, 150.0, 5.0])
OBSERVATION_RANGE = OBSERVATION_MAX - OBSERVATION_MIN
ENERGY_FACTOR = 1.0  # a constant observation in the original, kept for compatibility

# Every scaled value lies in [0, 1] except the speed: the speed cap (vehicle.py) only acts above
# 37 m/s, so one step at most 3 m/s^2 can overshoot it by 0.3 m/s.
SCALED_SPEED_MAX = (MAX_TABULATED_SPEED + MAX_ACCELERATION * TIME_STEP_S) / OBSERVATION_RANGE[0]
OBSERVATION_HIGH = np.array([SCALED_SPEED_MAX, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], np.float32)


def scale_observation(
    speed, acceleration, current_limit, next_limit, second_limit, next_distance, second_distance
) -> np.ndarray:
    """The 8 observation values, min-max scaled, as a new float32 array."""
    raw = np.array(
        [
            speed,
            acceleration,
            current_limit,
            next_limit,
            second_limit,
            next_distance,
            second_distance,
            ENERGY_FACTOR,
        ]
    )
    return ((raw - OBSERVATION_MIN) / OBSERVATION_RANGE).astype(np.float32)


# --- info dictionary -----------------------------------------------------------------------------
# keys of a state as a monitor sees it (s0, s1 and the post-step state s2 at the top level of info)
STATE_KEYS = (
    "position",
    "speed",
    "acceleration",
    "speed_limit",
    "next_limit",
    "next_limit_distance",
    "second_limit",
    "second_limit_distance",
)
# further keys at the top level of info, describing the step that led to s2
STEP_KEYS = (
    "jerk",
    "power",
    "energy",
    "reward_forward",
    "reward_energy",
    "reward_jerk",
    "reward_safe",
    "baseline_reward",
)

TRACK_KINDS = ("deterministic", "stochastic")


class LongiControlEnv(gym.Env):
    """Longitudinal control of an electric car along a track with speed limits.

    Constructor arguments:

    track
        "deterministic" (50/80/40/50 km/h), "stochastic" (a new track from the seeded
        `np_random` at every reset) or a fixed `dlreward.envs.track.Track`.
    render_mode
        None or "rgb_array".
    weight_forward, weight_energy, weight_jerk, weight_safe
        weights of reward (2), 1.0, 0.5, 1.0, 1.0 by default.

    Spaces: action Box(-1, 1, (1,), float32); observation Box of 8 float32 values (see
    `scale_observation`). `step` returns (obs, reward, terminated, truncated, info); `terminated`
    is True once the car reaches the end of the track, `truncated` is always False here (the time
    limit comes from gymnasium's TimeLimit wrapper). `info` holds the post-step state under
    `STATE_KEYS`, the step quantities under `STEP_KEYS` (all plain floats) and the dictionaries
    `s0` (state before the step) and `s1` (`s0` with the acceleration the action produced).
    `self.track` is the current track.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / TIME_STEP_S)}

    def __init__(
        self,
        track: str | Track = "deterministic",
        render_mode: str | None = None,
        weight_forward: float = DEFAULT_WEIGHT_FORWARD,
        weight_energy: float = DEFAULT_WEIGHT_ENERGY,
        weight_jerk: float = DEFAULT_WEIGHT_JERK,
        weight_safe: float = DEFAULT_WEIGHT_SAFE,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._stochastic, self.track = _initial_track(track)
        self.weights = {
            "forward": float(weight_forward),
            "energy": float(weight_energy),
            "jerk": float(weight_jerk),
            "safe": float(weight_safe),
        }
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(
            low=np.zeros(8, np.float32), high=OBSERVATION_HIGH, dtype=np.float32
        )
        self._state: dict[str, float] | None = None  # post-step state of the last step (s2)
        self._renderer: TrackRenderer | None = None
        self._driven_positions: list[float] = []
        self._driven_speeds: list[float] = []

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Put the car at 0 m, standing, on a new track if stochastic.

        Source: docs/longicontrol.md, "Published figures / Observation and reset".
        """
        super().reset(seed=seed)
        if self._stochastic:
            self.track = sample_stochastic_track(self.np_random)
        preview = speed_limit_preview(self.track.sign_positions, self.track.speed_limits, 0.0)
        self._state = _state_dict(0.0, 0.0, 0.0, *preview)
        self._start_trajectory()

        observation = _observation_from_state(self._state)
        info: dict[str, object] = dict(self._state)
        info.update(dict.fromkeys(STEP_KEYS, 0.0))
        info["s0"] = dict(self._state)
        info["s1"] = dict(self._state)
        return observation, info

    def step(self, action):
        """Apply `action` for 0.1 s; returns (obs, reward, terminated, truncated, info)."""
        if self._state is None:
            raise RuntimeError("LongiControlEnv.step() called before reset()")
        action_value = validated_action(action)
        before = self._state
        (
            position,
            speed,
            acceleration,
            jerk,
            power,
            energy,
            current_limit,
            next_limit,
            next_distance,
            second_limit,
            second_distance,
            forward,
            energy_term,
            jerk_term,
            safe,
            reward,
        ) = transition(
            before["position"],
            before["speed"],
            before["acceleration"],
            action_value,
            self.track.sign_positions,
            self.track.speed_limits,
            self.weights["forward"],
            self.weights["energy"],
            self.weights["jerk"],
            self.weights["safe"],
        )
        after = _state_dict(
            position,
            speed,
            acceleration,
            current_limit,
            next_limit,
            next_distance,
            second_limit,
            second_distance,
        )
        self._state = after
        self._record_trajectory(position, speed)

        info = dict(after)
        info["jerk"] = jerk
        info["power"] = power
        info["energy"] = energy
        info["reward_forward"] = forward
        info["reward_energy"] = energy_term
        info["reward_jerk"] = jerk_term
        info["reward_safe"] = safe
        info["baseline_reward"] = reward
        # Fig. 1 of the paper: s0 is the state before the step, s1 = s0 with the control choice.
        info["s0"] = before
        info["s1"] = dict(before, acceleration=acceleration)

        terminated = position >= self.track.length
        return _observation_from_state(after), reward, terminated, False, info

    def control_choice(self, action):
        """(s0, s1) of the transition `action` would start, without taking it (Fig. 1): s0 is
        the current state, s1 is s0 with the acceleration the action would produce. `action`
        may be an array of candidate actions: s1's acceleration is then an array. A shield
        (`dlreward.safety.Shield`) asks this before it lets an action through."""
        if self._state is None:
            raise RuntimeError("LongiControlEnv.control_choice() called before reset()")
        actions = np.asarray(action, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(actions)):
            raise ValueError(f"actions must be finite, got {action!r}")
        speed = self._state["speed"]
        accelerations = np.array([action_to_acceleration(a, speed) for a in actions])
        acceleration = (
            accelerations if np.ndim(action) > 1 or len(actions) > 1 else float(accelerations[0])
        )
        return dict(self._state), dict(self._state, acceleration=acceleration)

    def render(self):
        """Return an (H, W, 3) uint8 picture in "rgb_array" mode, None without a render mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._state is None:
            raise RuntimeError("LongiControlEnv.render() called before reset()")
        if self._renderer is None:
            self._renderer = TrackRenderer()
        return self._renderer.draw(
            self.track,
            self._state["position"],
            self._state["speed"],
            self._driven_positions,
            self._driven_speeds,
        )

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- helpers ---------------------------------------------------------------------------------
    def _start_trajectory(self) -> None:
        """Forget the old episode's speed profile (kept only when rendering)."""
        self._driven_positions = [0.0]
        self._driven_speeds = [0.0]

    def _record_trajectory(self, position: float, speed: float) -> None:
        if self.render_mode is not None:
            self._driven_positions.append(position)
            self._driven_speeds.append(speed)


def _initial_track(track: str | Track) -> tuple[bool, Track]:
    """(is the track resampled at every reset?, the track until the first reset)."""
    if isinstance(track, Track):
        return False, track
    if track == "deterministic":
        return False, deterministic_track()
    if track == "stochastic":
        # replaced at the first reset; until then show something valid
        return True, deterministic_track()
    raise ValueError(f"track must be one of {TRACK_KINDS} or a Track, got {track!r}")


def _state_dict(
    position,
    speed,
    acceleration,
    speed_limit,
    next_limit,
    next_limit_distance,
    second_limit,
    second_limit_distance,
) -> dict[str, float]:
    """A state as the monitor sees it, keyed by `STATE_KEYS`, as plain Python floats."""
    return {
        "position": float(position),
        "speed": float(speed),
        "acceleration": float(acceleration),
        "speed_limit": float(speed_limit),
        "next_limit": float(next_limit),
        "next_limit_distance": float(next_limit_distance),
        "second_limit": float(second_limit),
        "second_limit_distance": float(second_limit_distance),
    }


def _observation_from_state(state: dict[str, float]) -> np.ndarray:
    return scale_observation(
        state["speed"],
        state["acceleration"],
        state["speed_limit"],
        state["next_limit"],
        state["second_limit"],
        state["next_limit_distance"],
        state["second_limit_distance"],
    )


def validated_action(action) -> float:
    """The single action value as a float; ValueError for NaN, inf or anything but one number.

    Accepted: a number or an array-like of shape (1,) (the action space's shape). Values outside
    [-1, 1] are not an error; the kernel clips them (docs/longicontrol.md, "Published figures /
    Action and dynamics").
    """
    if isinstance(action, Real) and not isinstance(action, bool):
        value = float(action)
    else:
        try:
            array = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(
                f"action must be a number or a shape-(1,) array, got {action!r}"
            ) from error
        if array.shape not in ((), (1,)):
            raise ValueError(
                f"action must have shape (1,) (one acceleration command), got shape "
                f"{array.shape}: {action!r}"
            )
        value = float(array.reshape(()))
    if not math.isfinite(value):
        raise ValueError(f"action must be finite, got {value!r} (from {action!r})")
    return value
