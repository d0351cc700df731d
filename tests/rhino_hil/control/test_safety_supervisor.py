"""The safety supervisor: every limit trips (or clamps) in a test, and a trip latches until reset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol import DeviceKind
from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.control.supervisor import Supervisor, SupervisorLimits
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import RhinoHilError, SafetyTrip

OK_THETA = np.concatenate([kin.inverse([0.3, 0.05, 0.0]), np.zeros(3)])


def _trip_reason(fn: object, *args: object, **kwargs: object) -> str:
    with pytest.raises(SafetyTrip) as info:
        fn(*args, **kwargs)  # type: ignore[operator]
    assert isinstance(info.value, RhinoHilError)
    return info.value.reason


def test_voltage_clamp_limits_without_tripping() -> None:
    sup = Supervisor()
    out = sup.filter_volts([20.0, -13.0, 5.0, 0.0, 12.0, -12.0], OK_THETA)
    np.testing.assert_array_equal(out, [12.0, -12.0, 5.0, 0.0, 12.0, -12.0])
    np.testing.assert_array_equal(sup.clamped, [True, True, False, False, False, False])
    assert not sup.tripped


def test_nonfinite_command_trips() -> None:
    assert _trip_reason(Supervisor().filter_volts, [0.0, math.nan, 0.0, 0.0, 0.0, 0.0], OK_THETA) == "nonfinite_command"


def test_soft_joint_limit_holds_outward_commands_then_trips_beyond_the_margin() -> None:
    sup = Supervisor()
    theta = OK_THETA.copy()
    theta[2] = td.JOINT_SOFT_UPPER_RAD[2] + 0.01  # waist just past its soft limit
    sup.check(theta)  # inside the margin: no trip
    out = sup.filter_volts([1.0, 1.0, 3.0, 1.0, 1.0, 1.0], theta)
    assert out[2] == 0.0 and sup.held[2]  # pushing further out: held
    assert sup.filter_volts([0.0, 0.0, -3.0, 0.0, 0.0, 0.0], theta)[2] == -3.0  # back toward the range: passes
    theta[2] = td.JOINT_SOFT_UPPER_RAD[2] + td.JOINT_LIMIT_TRIP_MARGIN_RAD + 0.01
    assert _trip_reason(sup.check, theta) == "joint_limit"
    low = OK_THETA.copy()
    low[5] = td.JOINT_SOFT_LOWER_RAD[5] - 0.2
    assert _trip_reason(Supervisor().check, low) == "joint_limit"


def test_cell_force_limit_trips_below_saturation() -> None:
    limits = SupervisorLimits()
    assert all(lim < 1.1 * rng for lim, rng in zip(limits.cell_limit_g, td.CELL_RANGE_G, strict=True))
    cells = np.zeros(6)
    cells[2] = 0.89 * 2000.0  # Ly (grip axis), 89 % of its range
    Supervisor().check(OK_THETA, cell_g=cells)
    cells[2] = 0.91 * 2000.0
    assert _trip_reason(Supervisor().check, OK_THETA, cell_g=cells) == "cell_force"


def test_tool_force_limit_trips_a_crushed_pen_split_over_both_jaws() -> None:
    # 500 g of pen force shared 250/250 by the jaws passes every cell limit but not the tool limit.
    cells = np.array([250.0, 0.0, 0.0, 250.0, 0.0, 0.0])
    sup = Supervisor()
    assert _trip_reason(sup.check, OK_THETA, cell_g=cells, tool_g=[0.0, 0.0, 500.0]) == "tool_force"
    Supervisor().check(OK_THETA, cell_g=cells / 2.5, tool_g=[0.0, 0.0, 200.0])


def test_cond_limit_trips_near_a_singularity() -> None:
    straightish = np.array([0.52, 0.50, 0.0, 0.0, 0.0, 0.0])  # elbow 1.1 deg from straight
    cond = kin.task_condition(straightish)
    assert cond > td.COND_J_LIMIT
    assert _trip_reason(Supervisor().check, straightish, cond=cond) == "cond_limit"
    assert _trip_reason(Supervisor().check, straightish, cond=math.inf) == "cond_limit"
    Supervisor().check(OK_THETA, cond=kin.task_condition(OK_THETA))


def test_trip_latches_until_reset() -> None:
    sup = Supervisor()
    cells = np.array([480.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert _trip_reason(sup.check, OK_THETA, cell_g=cells) == "cell_force"
    assert sup.tripped and sup.reason == "cell_force" and "Lz" in (sup.detail or "")
    # Latched: a clean state and a harmless command still raise the same trip.
    assert _trip_reason(sup.check, OK_THETA) == "cell_force"
    assert _trip_reason(sup.filter_volts, np.zeros(6), OK_THETA) == "cell_force"
    assert _trip_reason(sup.trip, "stop", "user") == "cell_force"
    assert sup.trip_count == 1
    sup.reset()
    assert not sup.tripped
    sup.check(OK_THETA, cell_g=np.zeros(6))
    np.testing.assert_array_equal(sup.filter_volts(np.ones(6), OK_THETA), np.ones(6))


def test_limits_from_the_device_description() -> None:
    device = DeviceDescription(
        kind=DeviceKind.VIRTUAL,
        lockstep=True,
        firmware=(1, 0, 0),
        serial="T",
        proto_version=(1, 0),
        joint_names=td.JOINT_NAMES,
        counts_per_rad=np.full(6, 500.4),
        cell_names=td.CELL_NAMES,
        counts_per_gram=np.array(td.CELL_COUNTS_PER_G),
        cell_range_g=np.array([400.0, 400.0, 1000.0, 400.0, 400.0, 1000.0]),
        rates_hz=(1000,),
        voltage_limit_mv=10000,
        watchdog_default_ms=50,
    )
    limits = SupervisorLimits.from_device(device, cond_limit=10.0)
    assert limits.voltage_limit_v == (10.0,) * 6
    assert limits.cell_limit_g == pytest.approx((360.0, 360.0, 900.0, 360.0, 360.0, 900.0))
    assert limits.cond_limit == 10.0
    np.testing.assert_array_equal(Supervisor(limits).filter_volts([11.0] * 6, OK_THETA), [10.0] * 6)
