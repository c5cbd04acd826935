"""Vehicle physics against docs/longicontrol.md, "Published figures" ("Vehicle", "Action and
dynamics", "Energy")."""

import numpy as np
import pytest

from dlreward.envs.vehicle import (
    ACCELERATION_TABLES,
    TIME_STEP_S,
    acceleration_bounds,
    action_to_acceleration,
    battery_power,
    energy_kwh,
    road_load_acceleration,
    vehicle_step,
)

# docs/longicontrol.md, "Published figures / Vehicle": (v, a_max, a_min, a_0), to three decimals
REFERENCE_BOUNDS = [
    (1.0, 3.0, -3.0, -0.147),
    (20.0, 2.337, -1.994, -0.262),
    (30.0, 1.327, -1.560, -0.405),
    (37.0, 0.865, -1.477, -0.540),
]


@pytest.mark.parametrize("speed, a_max, a_min, a_0", REFERENCE_BOUNDS)
def test_acceleration_bounds_match_reference_values_to_given_digits(speed, a_max, a_min, a_0):
    computed = acceleration_bounds(speed)
    assert tuple(round(value, 3) for value in computed) == (a_max, a_min, a_0)


def test_road_load_formula_matches_tables_at_tabulated_speeds():
    speeds = ACCELERATION_TABLES.speeds[1:]
    np.testing.assert_allclose(
        ACCELERATION_TABLES.coasting_acceleration[1:], road_load_acceleration(speeds, 0.0)
    )


def test_standstill_point_of_the_tables():
    assert acceleration_bounds(0.0) == (1.0, 0.0, 0.0)


def test_bounds_are_interpolated_linearly_between_table_points():
    a_max, a_min, a_0 = acceleration_bounds(0.5)
    assert a_max == pytest.approx((1.0 + 3.0) / 2)
    assert a_min == pytest.approx((0.0 - 3.0) / 2)
    assert a_0 == pytest.approx((0.0 + road_load_acceleration(1.0, 0.0)) / 2)


def test_limits_leave_the_clip_where_the_published_tables_say():
    """a_max falls below 3 from about 17 m/s, a_min rises above -3 from about 13 m/s.

    Source: docs/longicontrol.md, "Published figures / Vehicle".
    """
    assert acceleration_bounds(16.0)[0] == 3.0 and acceleration_bounds(17.0)[0] < 3.0
    assert acceleration_bounds(12.0)[1] == -3.0 and acceleration_bounds(13.0)[1] > -3.0


def test_speed_cap_above_37_m_s():
    assert acceleration_bounds(37.01) == (-1e-6, -1e-6, -1e-6)


def test_action_selects_between_coasting_and_the_limits():
    speed = 20.0
    a_max, a_min, a_0 = acceleration_bounds(speed)
    assert action_to_acceleration(0.0, speed) == a_0  # action 0 is coasting, not a = 0
    assert action_to_acceleration(1.0, speed) == pytest.approx(a_max)
    assert action_to_acceleration(-1.0, speed) == pytest.approx(a_min)
    assert action_to_acceleration(0.5, speed) == pytest.approx(a_0 + 0.5 * (a_max - a_0))
    assert action_to_acceleration(-0.25, speed) == pytest.approx(a_0 + 0.25 * (a_min - a_0))


def test_actions_outside_unit_interval_are_clipped():
    assert action_to_acceleration(7.0, 10.0) == action_to_acceleration(1.0, 10.0)
    assert action_to_acceleration(-7.0, 10.0) == action_to_acceleration(-1.0, 10.0)


def test_vehicle_step_integrates_with_constant_acceleration():
    position, speed, previous = 12.0, 8.0, 0.4
    new_position, new_speed, acceleration, jerk, power = vehicle_step(
        position, speed, previous, 0.3
    )
    assert acceleration == action_to_acceleration(0.3, speed)
    assert new_position == pytest.approx(
        position + speed * TIME_STEP_S + 0.5 * acceleration * TIME_STEP_S**2
    )
    assert new_speed == pytest.approx(speed + acceleration * TIME_STEP_S)
    assert jerk == pytest.approx(abs(acceleration - previous) / TIME_STEP_S)
    assert power == battery_power(speed, acceleration)


def test_full_braking_never_reverses_and_full_power_stays_capped():
    """The v = 0 table point stops the car without rolling back; above 37 m/s the cap holds."""
    speed, position, acceleration = 5.0, 0.0, 0.0
    for _ in range(300):
        position, speed, acceleration, _, _ = vehicle_step(position, speed, acceleration, -1.0)
        assert speed >= 0.0
    assert speed < 1e-6
    speed = 0.0
    for _ in range(3000):
        position, speed, acceleration, _, _ = vehicle_step(position, speed, acceleration, 1.0)
    assert 36.9 < speed <= 37.0 + 3.0 * TIME_STEP_S


# docs/longicontrol.md, "Published figures / Energy": battery power (kW) of the original learned
# model, {(v m/s, a m/s^2): P kW}
ORIGINAL_POWER_TABLE = {
    (0, -3): -0.65, (0, 0): 0.81, (0, 1): 3.46, (0, 3): 9.64,
    (10, -3): -18.8, (10, 0): 4.76, (10, 1): 19.95, (10, 3): 55.1,
    (20, -3): -40.8, (20, 0): 9.78, (20, 1): 40.2, (20, 3): 102.0,
    (30, -3): -57.3, (30, 0): 17.7, (30, 1): 61.9, (30, 3): 133.6,
}  # fmt: skip

# Entries where a 10 % band does not make sense, and why:
POWER_ENTRIES_NOT_COMPARED = {
    # At standstill the wheels do no work, so a physics model gives the auxiliary 0.8 kW whatever
    # the acceleration. The learned model's standstill values are extrapolations (it even returns
    # -0.65 kW, recuperation without motion); a = -3 and a = 3 are unreachable there (a_min(0) = 0,
    # a_max(0) = 1), a = 1 is met for one step when pulling away.
    (0, -3): "standstill",
    (0, 1): "standstill",
    (0, 3): "standstill",
    # 147 kW at the wheels, twice the 75 kW the car has (a_max(30) = 1.33 m/s^2): the learned
    # model extrapolates there; the environment never gets there.
    (30, 3): "beyond the 75 kW drive limit",
}


@pytest.mark.parametrize("speed, acceleration", sorted(ORIGINAL_POWER_TABLE))
def test_battery_power_within_ten_percent_of_original_table(speed, acceleration):
    """The fitted powertrain loss model (see `battery_power`) is within 10 % of every entry that
    makes sense; the largest deviations are -9.4 % at (10, 3) and +9.5 % at (30, 0)."""
    key = (speed, acceleration)
    if key in POWER_ENTRIES_NOT_COMPARED:
        pytest.skip(POWER_ENTRIES_NOT_COMPARED[key])
    reference = ORIGINAL_POWER_TABLE[key]
    assert battery_power(float(speed), float(acceleration)) == pytest.approx(reference, rel=0.10)


def test_standstill_power_is_auxiliary_load_only():
    for acceleration in (-3.0, 0.0, 1.0, 3.0):
        assert battery_power(0.0, acceleration) == 0.8


def test_power_is_continuous_between_driving_and_regenerating():
    speed = 15.0
    coasting = acceleration_bounds(speed)[2]  # zero tractive force: P_w = 0
    assert battery_power(speed, coasting + 1e-9) == pytest.approx(
        battery_power(speed, coasting - 1e-9), abs=1e-6
    )


def test_energy_per_step_in_kwh():
    assert energy_kwh(36.0) == pytest.approx(36.0 * 0.1 / 3600)
    assert energy_kwh(-18.0) < 0.0  # recuperation
