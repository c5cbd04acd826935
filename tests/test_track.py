"""Tracks and the speed-limit preview against docs/longicontrol.md, "Published figures / Track"."""

import numpy as np
import pytest

from dlreward.envs.track import (
    PREVIEW_DISTANCE_M,
    Track,
    deterministic_track,
    sample_stochastic_track,
    speed_limit_preview,
)

KMH = 1 / 3.6  # m/s per km/h


def preview(track, position):
    return speed_limit_preview(track.sign_positions, track.speed_limits, position)


def test_deterministic_track_signs():
    track = deterministic_track()
    np.testing.assert_array_equal(track.sign_positions, [0.0, 250.0, 500.0, 750.0])
    np.testing.assert_allclose(track.speed_limits_kmh, [50.0, 80.0, 40.0, 50.0])
    assert track.length == 1000.0


def test_limit_applies_from_its_sign_onward():
    track = deterministic_track()
    assert track.limit_at(249.99) == pytest.approx(50 * KMH)
    assert track.limit_at(250.0) == pytest.approx(80 * KMH)
    assert track.limit_at(999.0) == pytest.approx(50 * KMH)


@pytest.mark.parametrize(
    "position, expected_kmh_and_distances",
    [
        # no sign within 150 m: the current limit at 150 m, twice
        (0.0, (50, 50, 150.0, 50, 150.0)),
        # a sign exactly 150 m ahead is seen; nothing behind it: repeat it at 150 m
        (100.0, (50, 80, 150.0, 80, 150.0)),
        (200.0, (50, 80, 50.0, 80, 150.0)),
        # a sign at the car's own position is already the current one
        (250.0, (80, 80, 150.0, 80, 150.0)),
        (420.0, (80, 40, 80.0, 40, 150.0)),
        # after the last sign
        (900.0, (50, 50, 150.0, 50, 150.0)),
    ],
)
def test_preview_on_deterministic_track(position, expected_kmh_and_distances):
    current, next_kmh, next_distance, second, second_distance = expected_kmh_and_distances
    result = preview(deterministic_track(), position)
    expected = (current * KMH, next_kmh * KMH, next_distance, second * KMH, second_distance)
    assert result == pytest.approx(expected)


def test_preview_shows_two_signs_when_both_are_within_150_m():
    track = Track(sign_positions=[0.0, 100.0, 200.0, 300.0], speed_limits=[10.0, 20.0, 15.0, 25.0])
    assert preview(track, 60.0) == pytest.approx((10.0, 20.0, 40.0, 15.0, 140.0))
    # the third sign (240 m ahead) stays hidden
    assert preview(track, 60.0)[4] <= PREVIEW_DISTANCE_M


def test_stochastic_tracks_follow_the_sampling_rules():
    rng = np.random.default_rng(1234)
    counts = set()
    for _ in range(500):
        track = sample_stochastic_track(rng)
        positions, limits_kmh = track.sign_positions, np.round(track.speed_limits_kmh, 9)
        counts.add(positions.size - 1)
        assert positions[0] == 0.0
        assert 1 <= positions.size - 1 <= 9
        assert set(positions[1:]) <= set(np.arange(100.0, 1000.0, 100.0))
        assert np.all(np.diff(positions) > 0)
        assert np.all(limits_kmh % 10 == 0)
        assert np.all((20 <= limits_kmh) & (limits_kmh <= 100))
        changes = np.abs(np.diff(limits_kmh))
        assert np.all((changes > 0) & (changes <= 40))
    assert counts == set(range(1, 10))  # every sign count occurs


def test_stochastic_track_is_reproducible_from_the_seed():
    first = sample_stochastic_track(np.random.default_rng(7))
    again = sample_stochastic_track(np.random.default_rng(7))
    np.testing.assert_array_equal(first.sign_positions, again.sign_positions)
    np.testing.assert_array_equal(first.speed_limits, again.speed_limits)


def test_track_arrays_are_read_only():
    track = deterministic_track()
    with pytest.raises(ValueError):
        track.speed_limits[0] = 1.0


@pytest.mark.parametrize(
    "positions, limits, message",
    [
        ([10.0, 200.0], [10.0, 20.0], "first sign"),
        ([0.0, 200.0, 200.0], [10.0, 20.0, 30.0], "strictly increasing"),
        ([0.0, 200.0], [10.0, 0.0], "positive"),
        ([0.0, 200.0], [10.0], "equal length"),
    ],
)
def test_invalid_tracks_are_rejected(positions, limits, message):
    with pytest.raises(ValueError, match=message):
        Track(sign_positions=positions, speed_limits=limits)
