"""Vehicle physics of LongiControl: a BMW i3 (2014) driving along a straight road.

Everything here follows the published LongiControl figures (Dohmen et al., ICAART 2021) as
restated in docs/longicontrol.md, "Published figures", sub-sections "Vehicle", "Action and
dynamics" and "Energy". Speeds are m/s, accelerations m/s^2, powers kW, times s.

Reading order:

1. `road_load_acceleration`: the acceleration a(v, P) that electric power P buys at speed v.
2. `build_acceleration_tables`: a_max, a_min and a_0 tabulated at v = 0..37 m/s.
3. `acceleration_bounds`: linear interpolation in those tables (with the speed cap above 37 m/s).
4. `action_to_acceleration`: how an action in [-1, 1] selects an acceleration.
5. `battery_power`: the energy model (wheel power plus fitted powertrain losses).
6. `vehicle_step`: one time step of 0.1 s, the physics part of the environment's step kernel.

The functions used inside the step are compiled with numba (`njit`), so that the environment's
kernel (see `dlreward.envs.longicontrol.transition`) runs without the Python interpreter. They are
deliberately not cached on disk (`cache=True`): numba's cache of the kernel does not notice edits
to the functions it calls in other modules (this one, `track.py`) and would silently keep the old
physics. Compiling costs about 2 s once per process, at the first reset/step.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

# --- Vehicle constants (docs/longicontrol.md, "Published figures / Vehicle") ---------------------
MASS_KG = 1443.0
FRONTAL_AREA_M2 = 2.38
DRAG_COEFFICIENT = 0.29
AIR_DENSITY_KG_M3 = 1.2
ROLLING_RESISTANCE = 0.015
GRAVITY_M_S2 = 9.81

MAX_DRIVE_POWER_KW = 75.0
MAX_REGENERATION_POWER_KW = -50.0
MAX_ACCELERATION = 3.0
MIN_ACCELERATION = -3.0
MAX_TABULATED_SPEED = 37.0

# --- Dynamics constants (docs/longicontrol.md, "Published figures / Action and dynamics") ---------
TIME_STEP_S = 0.1

# The tables get an extra point at v = 0 (docs/longicontrol.md, "Published figures / Vehicle"):
# there the car can at most pull away at 1 m/s^2 and can neither brake nor roll backwards, so
# a_min = a_0 = 0 and a standing car stays put.
STANDSTILL_MAX_ACCELERATION = 1.0
STANDSTILL_MIN_ACCELERATION = 0.0
STANDSTILL_COASTING_ACCELERATION = 0.0

# Above 37 m/s all three bounds are about -1e-6 (docs/longicontrol.md, "Published figures /
# Vehicle"): whatever the action, the car slowly loses speed again, which caps the speed just
# above 37 m/s.
SPEED_CAP_ACCELERATION = -1e-6

# --- Energy model constants (fitted, see `battery_power`) ----------------------------------------
# The published energy figures: docs/longicontrol.md, "Published figures / Energy".
AUXILIARY_POWER_KW = 0.8
ROLLING_DRIVETRAIN_LOSS_KW = 1.0
COPPER_LOSS_KW_PER_KN2 = 0.11
REGENERATION_EFFICIENCY = 0.5


def road_load_acceleration(speed, power_kw):
    """Acceleration that `power_kw` produces at `speed` > 0 against drag and rolling resistance.

    Facts file: `a(v, P) = 1000*P/(v*m) - (c_w*A_f*rho*v^2/(2*m) + f_r*g)`. Works on floats and on
    numpy arrays alike. Undefined at v = 0 (infinite acceleration), which is why the tables below
    treat v = 0 as a separate point.
    """
    propulsion = 1000.0 * power_kw / (speed * MASS_KG)
    drag = DRAG_COEFFICIENT * FRONTAL_AREA_M2 * AIR_DENSITY_KG_M3 * speed**2 / (2.0 * MASS_KG)
    rolling = ROLLING_RESISTANCE * GRAVITY_M_S2
    return propulsion - (drag + rolling)


class AccelerationTables(NamedTuple):
    """a_max, a_min and coasting a_0 (m/s^2) at the tabulated speeds (m/s)."""

    speeds: np.ndarray
    max_acceleration: np.ndarray
    min_acceleration: np.ndarray
    coasting_acceleration: np.ndarray


def build_acceleration_tables() -> AccelerationTables:
    """Tabulate the acceleration bounds at v = 0, 1, ..., 37 m/s.

    Source: docs/longicontrol.md, "Published figures / Vehicle".

    For v >= 1: `a_max = min(a(v, +75 kW), +3)`, `a_min = max(a(v, -50 kW), -3)`, `a_0 = a(v, 0)`.
    The point v = 0 is added by hand (a_max 1, a_min 0, a_0 0) as the original does.
    """
    moving_speeds = np.arange(1.0, MAX_TABULATED_SPEED + 1.0)
    max_acceleration = np.minimum(
        road_load_acceleration(moving_speeds, MAX_DRIVE_POWER_KW), MAX_ACCELERATION
    )
    min_acceleration = np.maximum(
        road_load_acceleration(moving_speeds, MAX_REGENERATION_POWER_KW), MIN_ACCELERATION
    )
    coasting_acceleration = road_load_acceleration(moving_speeds, 0.0)
    tables = AccelerationTables(
        speeds=np.concatenate(([0.0], moving_speeds)),
        max_acceleration=np.concatenate(([STANDSTILL_MAX_ACCELERATION], max_acceleration)),
        min_acceleration=np.concatenate(([STANDSTILL_MIN_ACCELERATION], min_acceleration)),
        coasting_acceleration=np.concatenate(
            ([STANDSTILL_COASTING_ACCELERATION], coasting_acceleration)
        ),
    )
    for table in tables:
        table.setflags(write=False)  # module-wide constants: nobody may change them in place
    return tables


ACCELERATION_TABLES = build_acceleration_tables()

# numba freezes global arrays into the compiled code; name them once so the kernels read well.
_TABLE_SPEEDS = ACCELERATION_TABLES.speeds
_TABLE_MAX = ACCELERATION_TABLES.max_acceleration
_TABLE_MIN = ACCELERATION_TABLES.min_acceleration
_TABLE_COASTING = ACCELERATION_TABLES.coasting_acceleration


@njit
def acceleration_bounds(speed):
    """(a_max, a_min, a_0) at `speed`, linearly interpolated in the tables.

    Source: docs/longicontrol.md, "Published figures / Vehicle".

    Above 37 m/s all three are -1e-6 (the speed cap). The speed never becomes negative (a_min
    and a_0 vanish at v = 0), so no branch below v = 0 is needed; np.interp would hold the v = 0
    values there anyway.
    """
    if speed > MAX_TABULATED_SPEED:
        return SPEED_CAP_ACCELERATION, SPEED_CAP_ACCELERATION, SPEED_CAP_ACCELERATION
    return (
        np.interp(speed, _TABLE_SPEEDS, _TABLE_MAX),
        np.interp(speed, _TABLE_SPEEDS, _TABLE_MIN),
        np.interp(speed, _TABLE_SPEEDS, _TABLE_COASTING),
    )


@njit
def action_to_acceleration(action, speed):
    """Acceleration (m/s^2) that `action` selects at `speed`.

    Source: docs/longicontrol.md, "Published figures / Action and dynamics".

    The action is clipped to [-1, 1]. `acc = a_0 + |action| * (a_lim - a_0)` with a_lim = a_max for
    a positive action and a_min otherwise: action 0 means coasting (not a = 0), +1 full power,
    -1 full regenerative braking.
    """
    clipped = min(max(action, -1.0), 1.0)
    max_acceleration, min_acceleration, coasting_acceleration = acceleration_bounds(speed)
    limit = max_acceleration if clipped > 0.0 else min_acceleration
    return coasting_acceleration + abs(clipped) * (limit - coasting_acceleration)


@njit
def tractive_force_n(speed, acceleration):
    """Force (N) the wheels must deliver for `acceleration` at `speed`: inertia, drag, rolling."""
    inertia = MASS_KG * acceleration
    drag = 0.5 * DRAG_COEFFICIENT * FRONTAL_AREA_M2 * AIR_DENSITY_KG_M3 * speed * speed
    rolling = ROLLING_RESISTANCE * MASS_KG * GRAVITY_M_S2
    return inertia + drag + rolling


@njit
def battery_power(speed, acceleration):
    """Electric battery power (kW) while driving at `speed` with `acceleration`; < 0 recuperates.

    The published approximation (docs/longicontrol.md, "Published figures / Energy") is roughly
    `P_w/0.9 + 0.8` (driving) and `0.5*P_w + 0.8` (regenerating). Against the published table of
    the original learned model that misses several reachable points by more than 10 % (v=10,
    a=0: -24 %; v=30, a=0: +15 %; v=30, a=1: +10.5 %).
    A standard powertrain loss model fits the whole reachable table within 10 % instead:

    - standstill (v = 0): the wheels do no work, only the auxiliaries draw 0.8 kW;
    - rolling: auxiliaries 0.8 kW plus a constant drivetrain loss of 1.0 kW (inverter, gearbox),
      plus, when driving (P_w >= 0), the wheel power and the motor's copper (I^2 R) loss, which
      grows with the square of the tractive force: 0.11 kW per kN^2;
    - regenerating (P_w < 0): half of the wheel power comes back, as published.

    The two branches meet at P_w = 0 (there the tractive force is 0), so the power is continuous
    in the acceleration while rolling. Deviations from the table: see `tests/test_vehicle.py` and
    `docs/longicontrol.md`.
    """
    if speed <= 0.0:
        return AUXILIARY_POWER_KW
    force_n = tractive_force_n(speed, acceleration)
    wheel_power = force_n * speed / 1000.0
    rolling_power = AUXILIARY_POWER_KW + ROLLING_DRIVETRAIN_LOSS_KW
    if wheel_power >= 0.0:
        force_kn = force_n / 1000.0
        return rolling_power + wheel_power + COPPER_LOSS_KW_PER_KN2 * force_kn * force_kn
    return rolling_power + REGENERATION_EFFICIENCY * wheel_power


@njit
def vehicle_step(position, speed, previous_acceleration, action):
    """Advance the car by one time step of 0.1 s under `action`.

    Source: docs/longicontrol.md, "Published figures / Action and dynamics".

    Constant acceleration within the step: `p += v*dt + a*dt^2/2`, then `v += a*dt`. The battery
    power is evaluated at the speed at the start of the step and the applied acceleration, i.e.
    at the (v, a) pair the car is in while the step's energy is spent.

    Returns (new_position m, new_speed m/s, acceleration m/s^2, jerk m/s^3, battery power kW).
    """
    acceleration = action_to_acceleration(action, speed)
    jerk = abs(acceleration - previous_acceleration) / TIME_STEP_S
    power = battery_power(speed, acceleration)
    new_position = position + speed * TIME_STEP_S + 0.5 * acceleration * TIME_STEP_S * TIME_STEP_S
    new_speed = speed + acceleration * TIME_STEP_S
    return new_position, new_speed, acceleration, jerk, power


@njit
def energy_kwh(power_kw):
    """Energy (kWh) of one step at constant `power_kw`: `P*dt/3600`.

    Source: docs/longicontrol.md, "Published figures / Energy".
    """
    return power_kw * TIME_STEP_S / 3600.0
