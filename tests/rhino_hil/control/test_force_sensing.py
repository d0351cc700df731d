"""Load cells: counts -> grams -> tool force -> task frame, tare on request and on grip, saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol import DeviceKind
from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.control.forces import ForceSensor, task_force
from rhino_hil.control.regulator import GainError
from rhino_hil.device import DeviceDescription
from rhino_hil.vocabulary import G_TO_N

CPG = np.array(td.CELL_COUNTS_PER_G)


def _device(names: tuple[str, ...] = td.CELL_NAMES, cpg: np.ndarray = CPG) -> DeviceDescription:
    return DeviceDescription(
        kind=DeviceKind.VIRTUAL,
        lockstep=True,
        firmware=(1, 0, 0),
        serial="TEST",
        proto_version=(1, 0),
        joint_names=td.JOINT_NAMES,
        counts_per_rad=np.full(6, 500.4),
        cell_names=names,
        counts_per_gram=cpg,
        cell_range_g=np.array(td.CELL_RANGE_G),
        rates_hz=(1000,),
        voltage_limit_mv=12000,
        watchdog_default_ms=50,
    )


def _raw(grams_by_name: dict[str, float], names: tuple[str, ...] = td.CELL_NAMES, cpg: np.ndarray = CPG) -> list[int]:
    return [round(grams_by_name.get(n, 0.0) * c) for n, c in zip(names, cpg, strict=True)]


def test_counts_to_grams_and_tool_force_with_info_scales() -> None:
    sensor = ForceSensor.from_device(_device(), auto_tare=False)
    reading = sensor.update(_raw({"Lz": 30.0, "Rz": 20.0, "Lx": -5.0, "Rx": 2.0, "Ly": 300.0, "Ry": -290.0}))
    np.testing.assert_allclose(reading.cell_g, [30.0, -5.0, 300.0, 20.0, 2.0, -290.0])
    # L + R per axis (x_g, y_g, z_g); the 295 g grip squeeze cancels in y.
    np.testing.assert_allclose(reading.tool_g, [-3.0, 10.0, 50.0])
    np.testing.assert_allclose(reading.tool_n, np.array([-3.0, 10.0, 50.0]) * G_TO_N)
    assert reading.squeeze_g == pytest.approx(295.0)
    assert reading.saturated == ()


def test_channel_order_comes_from_the_names() -> None:
    names = ("Rz", "Rx", "Ry", "Lz", "Lx", "Ly")
    cpg = np.array([40.0, 40.0, 10.0, 40.0, 40.0, 10.0])
    sensor = ForceSensor.from_device(_device(names, cpg), auto_tare=False)
    reading = sensor.update(_raw({"Lz": 30.0, "Rz": 20.0, "Lx": 4.0}, names, cpg))
    np.testing.assert_allclose(reading.tool_g, [4.0, 0.0, 50.0])
    with pytest.raises(GainError):
        ForceSensor(cell_names=("a", "b", "c", "d", "e", "f"))


def test_task_frame_forces() -> None:
    theta = np.concatenate([kin.inverse([0.3, 0.05, 0.7]), np.zeros(3)])
    tool = np.array([1.0, 2.0, 3.0])  # radial, tangential, up
    r = kin.forward(theta)[0]
    np.testing.assert_allclose(task_force(tool, theta, "cylindrical"), [1.0, 3.0, 2.0 * r])  # tau_psi = f_t r
    c, s = math.cos(0.7), math.sin(0.7)
    np.testing.assert_allclose(task_force(tool, theta, "cartesian"), [c - 2 * s, s + 2 * c, 3.0])
    # A gripper turned a quarter turn: its x_g points along e_psi.
    np.testing.assert_allclose(
        task_force([1.0, 0.0, 0.0], theta, "cylindrical", wristrot_rad=math.pi / 2), [0.0, 0.0, r], atol=1e-15
    )
    # Work done agrees between frames: f . dx is frame independent for a small waist rotation.
    dpsi = 1e-7
    moved = theta.copy()
    moved[2] += dpsi
    dx = kin.forward(moved, "cartesian") - kin.forward(theta, "cartesian")
    assert task_force(tool, theta, "cartesian") @ dx == pytest.approx(task_force(tool, theta)[2] * dpsi, rel=1e-5)


def test_force_frame_conversion_agrees_with_task_force() -> None:
    theta = np.concatenate([kin.inverse([0.25, 0.0, -1.2]), np.zeros(3)])
    tool = np.array([0.3, -0.7, 1.1])
    x = kin.forward(theta)
    cyl, cart = task_force(tool, theta, "cylindrical"), task_force(tool, theta, "cartesian")
    np.testing.assert_allclose(kin.convert_task_force(cyl, "cylindrical", "cartesian", x[0], x[2]), cart)
    np.testing.assert_allclose(kin.convert_task_force(cart, "cartesian", "cylindrical", x[0], x[2]), cyl)
    with pytest.raises(kin.KinematicsError):
        kin.convert_task_force(cyl, "cylindrical", "cartesian", 0.0, 0.0)


def test_tare_on_request_averages_exactly_n_cycles() -> None:
    sensor = ForceSensor(tare_cycles=4, auto_tare=False)
    offsets = {"Lz": 12.0, "Rz": -3.0, "Lx": 1.5}
    sensor.request_tare()
    assert sensor.tare_pending
    noisy = [0.25, -0.25, 0.5, -0.5]  # zero-mean sequence of z noise on Lz
    for k, n in enumerate(noisy):
        reading = sensor.update(_raw({**offsets, "Lz": offsets["Lz"] + n}))
        if k < 3:
            assert reading.tool_g[2] == pytest.approx(9.0 + n)  # old (zero) offsets until the average completes
    assert not sensor.tare_pending and sensor.tare_count == 1
    np.testing.assert_allclose(sensor.offsets_g[:2], [12.0, 1.5])
    reading = sensor.update(_raw({**offsets, "Lz": 12.0 + 40.0}))  # a 40 g contact after the tare
    np.testing.assert_allclose(reading.tool_g, [0.0, 0.0, 40.0])
    sensor.clear_tare()
    np.testing.assert_array_equal(sensor.offsets_g, 0.0)


def test_auto_tare_when_an_object_is_gripped_and_released() -> None:
    sensor = ForceSensor(tare_cycles=10, grip_settle_cycles=5)
    free = {"Lz": 2.0}
    gripped = {"Lz": 2.0 + 7.0, "Rz": -1.0, "Ly": 400.0, "Ry": -380.0}  # non-parallel jaws: offsets
    for _ in range(20):
        sensor.update(_raw(free))
    assert sensor.tare_count == 0 and not sensor.gripped
    for _ in range(4):
        sensor.update(_raw(gripped))
    assert not sensor.gripped  # not settled yet
    for _ in range(1 + 10):
        reading = sensor.update(_raw(gripped))
    assert sensor.gripped and sensor.tare_count == 1
    np.testing.assert_allclose(reading.tool_g, 0.0, atol=1e-12)
    for _ in range(5 + 10):
        reading = sensor.update(_raw(free))
    assert not sensor.gripped and sensor.tare_count == 2
    np.testing.assert_allclose(reading.tool_g, 0.0, atol=1e-12)


def test_saturation_is_detected_per_channel() -> None:
    sensor = ForceSensor(auto_tare=False)
    at = 1.10 * 500.0 * 40.0
    reading = sensor.update([int(at), 0, 0, 0, -int(at), -32768])
    assert reading.saturated == (0, 4, 5)
    assert sensor.update([int(at) - 1, 0, 0, 0, 0, 0]).saturated == ()
