"""LongiControl's step in jax.numpy, for training loops that run entirely inside `jax.jit`.

The same physics, preview and baseline reward (2) as the numba kernel of the Gymnasium
environment (`longicontrol.transition`), written as pure functions of an immutable `CarState`,
so that `jax.lax.scan` can drive thousands of steps without returning to Python
(`dlreward.experiments.jax_sac`). Every number comes from `vehicle.py`, `track.py` and
`longicontrol.py` (imported, not repeated); `tests/test_jax_longicontrol.py` checks the two step
for step, to rounding, on random action sequences over whole episodes.

Differences from the Gymnasium environment, by design: a fixed track (the deterministic one by
default; any `Track` can be given), the time limit counted in the state (`steps`) rather than by
a `TimeLimit` wrapper, and float64 arithmetic only where 64-bit mode is on (`jax.enable_x64`),
which the trainer turns on around its loop so that the reward sees what the numba code sees.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from dlreward.envs import MAX_EPISODE_STEPS
from dlreward.envs.longicontrol import (
    DEFAULT_WEIGHT_ENERGY,
    DEFAULT_WEIGHT_FORWARD,
    DEFAULT_WEIGHT_JERK,
    DEFAULT_WEIGHT_SAFE,
    ENERGY_FACTOR,
    MAX_JERK,
    OBSERVATION_MIN,
    OBSERVATION_RANGE,
)
from dlreward.envs.track import PREVIEW_DISTANCE_M, Track, deterministic_track
from dlreward.envs.vehicle import (
    ACCELERATION_TABLES,
    AIR_DENSITY_KG_M3,
    AUXILIARY_POWER_KW,
    COPPER_LOSS_KW_PER_KN2,
    DRAG_COEFFICIENT,
    FRONTAL_AREA_M2,
    GRAVITY_M_S2,
    MASS_KG,
    MAX_DRIVE_POWER_KW,
    MAX_TABULATED_SPEED,
    REGENERATION_EFFICIENCY,
    ROLLING_DRIVETRAIN_LOSS_KW,
    ROLLING_RESISTANCE,
    SPEED_CAP_ACCELERATION,
    TIME_STEP_S,
)

KMH_PER_MS = 3.6


class CarState(NamedTuple):
    """Where the car is: position (m), speed (m/s), the last step's acceleration (m/s^2) and the
    steps taken in this episode."""

    position: jnp.ndarray
    speed: jnp.ndarray
    acceleration: jnp.ndarray
    steps: jnp.ndarray


class Step(NamedTuple):
    """What one step did: the monitor's states of Fig. 1 (`s0` before the step, `s1` = s0 with
    the chosen acceleration, as dictionaries with the Gymnasium environment's state keys), the
    baseline reward (2) with its speeding term, and whether the episode ended."""

    s0: dict
    s1: dict
    speed: jnp.ndarray  # after the step
    speed_limit: jnp.ndarray  # in force after the step
    baseline_reward: jnp.ndarray
    reward_safe: jnp.ndarray
    terminated: jnp.ndarray  # the car reached the end of the track
    truncated: jnp.ndarray  # the time limit ended the episode first


class LongiControlJax(NamedTuple):
    """The environment's constants: the track and the weights of reward (2)."""

    sign_positions: np.ndarray
    speed_limits: np.ndarray
    length: float
    weight_forward: float = DEFAULT_WEIGHT_FORWARD
    weight_energy: float = DEFAULT_WEIGHT_ENERGY
    weight_jerk: float = DEFAULT_WEIGHT_JERK
    weight_safe: float = DEFAULT_WEIGHT_SAFE
    max_episode_steps: int = MAX_EPISODE_STEPS

    @classmethod
    def make(cls, track: Track | None = None, **options) -> LongiControlJax:
        track = track or deterministic_track()
        return cls(
            np.asarray(track.sign_positions),
            np.asarray(track.speed_limits),
            float(track.length),
            **options,
        )

    # --- the Gymnasium-like interface, as pure functions -----------------------------------------
    def reset(self) -> tuple:
        """(state, observation): the car standing at 0 m."""
        zero = jnp.zeros(())
        state = CarState(zero, zero, zero, jnp.zeros((), jnp.int32))
        return state, self.observation(state)

    def step(self, state: CarState, action) -> tuple:
        """(next state, observation, Step) for one action in [-1, 1] (clipped, as the kernel
        clips it)."""
        s0 = self.state_keys(state)
        acceleration = action_to_acceleration(action, state.speed)
        jerk = jnp.abs(acceleration - state.acceleration) / TIME_STEP_S
        power = battery_power(state.speed, acceleration)
        position = (
            state.position
            + state.speed * TIME_STEP_S
            + 0.5 * acceleration * TIME_STEP_S * TIME_STEP_S
        )
        speed = state.speed + acceleration * TIME_STEP_S
        after = CarState(position, speed, acceleration, state.steps + 1)
        limit = self.preview(position)[0]
        forward = jnp.abs(speed - limit) / limit
        safe = jnp.where(speed > limit, 1.0, 0.0)
        reward = -(
            self.weight_forward * forward
            + self.weight_energy * power / MAX_DRIVE_POWER_KW
            + self.weight_jerk * jerk / MAX_JERK
            + self.weight_safe * safe
        )
        terminated = position >= self.length
        truncated = (after.steps >= self.max_episode_steps) & ~terminated
        s1 = dict(s0, acceleration=acceleration)
        return (
            after,
            self.observation(after),
            Step(s0, s1, speed, limit, reward, safe, terminated, truncated),
        )

    # --- pieces -----------------------------------------------------------------------------------
    def preview(self, position) -> tuple:
        """`track.speed_limit_preview` in jnp: (current limit, next limit, next distance, second
        limit, second distance); signs farther than 150 m ahead are not seen."""
        signs, limits = jnp.asarray(self.sign_positions), jnp.asarray(self.speed_limits)
        count = len(self.sign_positions)
        current = jnp.clip(jnp.searchsorted(signs, position, side="right") - 1, 0, count - 1)
        following = jnp.minimum(current + 1, count - 1)
        after_that = jnp.minimum(current + 2, count - 1)
        current_limit = limits[current]
        next_distance = signs[following] - position
        next_seen = (current + 1 < count) & (next_distance <= PREVIEW_DISTANCE_M)
        next_limit = jnp.where(next_seen, limits[following], current_limit)
        next_distance = jnp.where(next_seen, next_distance, PREVIEW_DISTANCE_M)
        second_distance = signs[after_that] - position
        second_seen = next_seen & (current + 2 < count) & (second_distance <= PREVIEW_DISTANCE_M)
        second_limit = jnp.where(second_seen, limits[after_that], next_limit)
        second_distance = jnp.where(second_seen, second_distance, PREVIEW_DISTANCE_M)
        return current_limit, next_limit, next_distance, second_limit, second_distance

    def state_keys(self, state: CarState) -> dict:
        """The state as the monitor sees it, under the Gymnasium environment's `STATE_KEYS`."""
        current, following, distance, second, second_distance = self.preview(state.position)
        return {
            "position": state.position,
            "speed": state.speed,
            "acceleration": state.acceleration,
            "speed_limit": current,
            "next_limit": following,
            "next_limit_distance": distance,
            "second_limit": second,
            "second_limit_distance": second_distance,
        }

    def observation(self, state: CarState) -> jnp.ndarray:
        """`longicontrol.scale_observation`: the 8 min-max scaled values, float32."""
        keys = self.state_keys(state)
        raw = jnp.stack(
            [
                state.speed,
                state.acceleration,
                keys["speed_limit"],
                keys["next_limit"],
                keys["second_limit"],
                keys["next_limit_distance"],
                keys["second_limit_distance"],
                jnp.full_like(state.speed, ENERGY_FACTOR),
            ]
        )
        return ((raw - OBSERVATION_MIN) / OBSERVATION_RANGE).astype(jnp.float32)


def acceleration_bounds(speed) -> tuple:
    """`vehicle.acceleration_bounds`: (a_max, a_min, a_0) interpolated in the tables."""
    capped = speed > MAX_TABULATED_SPEED
    return tuple(
        jnp.where(
            capped, SPEED_CAP_ACCELERATION, jnp.interp(speed, ACCELERATION_TABLES.speeds, table)
        )
        for table in (
            ACCELERATION_TABLES.max_acceleration,
            ACCELERATION_TABLES.min_acceleration,
            ACCELERATION_TABLES.coasting_acceleration,
        )
    )


def action_to_acceleration(action, speed):
    """`vehicle.action_to_acceleration`: a_0 + |action| (a_lim - a_0), action clipped."""
    clipped = jnp.clip(action, -1.0, 1.0)
    maximum, minimum, coasting = acceleration_bounds(speed)
    limit = jnp.where(clipped > 0.0, maximum, minimum)
    return coasting + jnp.abs(clipped) * (limit - coasting)


def battery_power(speed, acceleration):
    """`vehicle.battery_power`: auxiliaries at standstill, else drivetrain and copper losses
    when driving, half the wheel power back when regenerating."""
    force_n = (
        MASS_KG * acceleration
        + 0.5 * DRAG_COEFFICIENT * FRONTAL_AREA_M2 * AIR_DENSITY_KG_M3 * speed * speed
        + ROLLING_RESISTANCE * MASS_KG * GRAVITY_M_S2
    )
    wheel_power = force_n * speed / 1000.0
    rolling_power = AUXILIARY_POWER_KW + ROLLING_DRIVETRAIN_LOSS_KW
    force_kn = force_n / 1000.0
    driving = rolling_power + wheel_power + COPPER_LOSS_KW_PER_KN2 * force_kn * force_kn
    regenerating = rolling_power + REGENERATION_EFFICIENCY * wheel_power
    moving = jnp.where(wheel_power >= 0.0, driving, regenerating)
    return jnp.where(speed <= 0.0, AUXILIARY_POWER_KW, moving)
