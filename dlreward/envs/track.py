"""LongiControl tracks: where the speed-limit signs stand and what they say.

Follows docs/longicontrol.md, "Published figures / Track". A track is 1000 m long; each sign
sets the speed limit from its position onward. Internally limits are m/s and positions m.

Reading order:

1. `Track`: the sign positions and limits of one track.
2. `deterministic_track`: the fixed 50/80/40/50 km/h track.
3. `sample_stochastic_track`: a random track drawn from a seeded numpy generator.
4. `speed_limit_preview`: the current limit and the next two signs within 150 m (numba-compiled,
   as it runs inside the environment's step kernel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

TRACK_LENGTH_M = 1000.0
PREVIEW_DISTANCE_M = 150.0
KMH_PER_MS = 3.6

# Deterministic track (docs/longicontrol.md, "Published figures / Track"): 50 km/h from 0 m,
# 80 from 250 m, 40 from 500 m, 50 from 750 m.
DETERMINISTIC_SIGN_POSITIONS_M = (0.0, 250.0, 500.0, 750.0)
DETERMINISTIC_LIMITS_KMH = (50.0, 80.0, 40.0, 50.0)

# Stochastic track (docs/longicontrol.md, "Published figures / Track"): 1 to 9 extra signs on
# distinct positions of a 100 m grid, limits are multiples of 10 km/h in [20, 100], at most
# 40 km/h away from the previous limit and never equal to it.
STOCHASTIC_SIGN_GRID_M = np.arange(100.0, 1000.0, 100.0)
STOCHASTIC_MIN_EXTRA_SIGNS = 1
STOCHASTIC_MAX_EXTRA_SIGNS = 9
STOCHASTIC_LIMIT_STEP_KMH = 10
STOCHASTIC_MIN_LIMIT_KMH = 20
STOCHASTIC_MAX_LIMIT_KMH = 100
STOCHASTIC_MAX_LIMIT_CHANGE_KMH = 40


@dataclass(frozen=True)
class Track:
    """Speed-limit signs of one track.

    `sign_positions` (m, strictly increasing, the first at 0 m) and `speed_limits` (m/s, > 0) are
    read-only float64 arrays of equal length; sign i's limit holds on [sign_positions[i],
    sign_positions[i+1]).
    """

    sign_positions: np.ndarray
    speed_limits: np.ndarray
    length: float = TRACK_LENGTH_M

    def __post_init__(self):
        positions = np.array(self.sign_positions, dtype=np.float64)
        limits = np.array(self.speed_limits, dtype=np.float64)
        _check_track(positions, limits, self.length)
        positions.setflags(write=False)
        limits.setflags(write=False)
        # frozen dataclass: store the validated private copies through object.__setattr__
        object.__setattr__(self, "sign_positions", positions)
        object.__setattr__(self, "speed_limits", limits)

    @property
    def speed_limits_kmh(self) -> np.ndarray:
        """The limits in km/h, as the signs show them."""
        return self.speed_limits * KMH_PER_MS

    def limit_at(self, position: float) -> float:
        """Speed limit (m/s) in force at `position` (m)."""
        return speed_limit_preview(self.sign_positions, self.speed_limits, float(position))[0]


def _check_track(positions: np.ndarray, limits: np.ndarray, length: float) -> None:
    """Raise ValueError unless the arrays describe a valid track."""
    if positions.ndim != 1 or positions.shape != limits.shape or positions.size == 0:
        raise ValueError(
            f"a track needs 1-d sign positions and limits of equal length, got shapes "
            f"{positions.shape} and {limits.shape}"
        )
    if positions[0] != 0.0:
        raise ValueError(f"the first sign must stand at 0 m, got {positions[0]}")
    if np.any(np.diff(positions) <= 0.0):
        raise ValueError(f"sign positions must be strictly increasing, got {positions}")
    if not np.all(np.isfinite(limits)) or np.any(limits <= 0.0):
        raise ValueError(f"speed limits must be finite and positive (m/s), got {limits}")
    if not length > positions[-1]:
        raise ValueError(f"track length {length} m must exceed the last sign at {positions[-1]} m")


def deterministic_track() -> Track:
    """The fixed LongiControl track: 50, 80, 40, 50 km/h from 0, 250, 500, 750 m.

    Source: docs/longicontrol.md, "Published figures / Track".
    """
    return Track(
        sign_positions=np.array(DETERMINISTIC_SIGN_POSITIONS_M),
        speed_limits=np.array(DETERMINISTIC_LIMITS_KMH) / KMH_PER_MS,
    )


def sample_stochastic_track(rng: np.random.Generator) -> Track:
    """Draw a random track from `rng` (docs/longicontrol.md, "Published figures / Track").

    A sign at 0 m plus 1 to 9 more (count uniform) at distinct positions drawn from
    {100, 200, ..., 900} m. Each limit is a multiple of 10 km/h in [max(20, prev-40),
    min(100, prev+40)] that differs from the previous one, drawn uniformly. No rule is published
    for the first sign's limit; it is drawn uniformly from {20, 30, ..., 100} km/h.
    """
    extra_signs = int(rng.integers(STOCHASTIC_MIN_EXTRA_SIGNS, STOCHASTIC_MAX_EXTRA_SIGNS + 1))
    extra_positions = np.sort(rng.choice(STOCHASTIC_SIGN_GRID_M, size=extra_signs, replace=False))
    positions = np.concatenate(([0.0], extra_positions))

    limits_kmh = [_draw_limit_kmh(rng, STOCHASTIC_MIN_LIMIT_KMH, STOCHASTIC_MAX_LIMIT_KMH, None)]
    for _ in range(extra_signs):
        previous = limits_kmh[-1]
        lowest = max(STOCHASTIC_MIN_LIMIT_KMH, previous - STOCHASTIC_MAX_LIMIT_CHANGE_KMH)
        highest = min(STOCHASTIC_MAX_LIMIT_KMH, previous + STOCHASTIC_MAX_LIMIT_CHANGE_KMH)
        limits_kmh.append(_draw_limit_kmh(rng, lowest, highest, previous))
    return Track(sign_positions=positions, speed_limits=np.array(limits_kmh, float) / KMH_PER_MS)


def _draw_limit_kmh(rng: np.random.Generator, lowest: int, highest: int, excluded) -> int:
    """A multiple of 10 km/h in [lowest, highest], uniformly, never equal to `excluded`."""
    candidates = [
        limit
        for limit in range(lowest, highest + 1, STOCHASTIC_LIMIT_STEP_KMH)
        if limit != excluded
    ]
    return candidates[int(rng.integers(len(candidates)))]


@njit
def speed_limit_preview(sign_positions, speed_limits, position):
    """Current limit and the preview of the next two signs at `position`.

    Source: docs/longicontrol.md, "Published figures / Track".

    Returns (current_limit, next_limit, next_distance, second_limit, second_distance) in m/s and
    m. Only signs at most 150 m ahead are seen. A sign farther away (or no sign at all) is
    reported as the current limit at 150 m; if the next sign is seen but the one after it is not,
    the second preview repeats the next sign's limit at 150 m. A sign exactly at `position`
    already applies (a limit holds from its sign onward), so it is the current one, not a preview.
    """
    # index of the last sign at or before `position`; the first sign stands at 0 m
    current_index = np.searchsorted(sign_positions, position, side="right") - 1
    if current_index < 0:
        current_index = 0
    current_limit = speed_limits[current_index]

    next_limit, next_distance = current_limit, PREVIEW_DISTANCE_M
    next_index = current_index + 1
    next_seen = False
    if next_index < sign_positions.size:
        distance = sign_positions[next_index] - position
        if distance <= PREVIEW_DISTANCE_M:
            next_limit, next_distance = speed_limits[next_index], distance
            next_seen = True

    second_limit, second_distance = next_limit, PREVIEW_DISTANCE_M
    second_index = current_index + 2
    if next_seen and second_index < sign_positions.size:
        distance = sign_positions[second_index] - position
        if distance <= PREVIEW_DISTANCE_M:
            second_limit, second_distance = speed_limits[second_index], distance

    return current_limit, next_limit, next_distance, second_limit, second_distance
