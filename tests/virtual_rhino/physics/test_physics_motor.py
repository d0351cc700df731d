"""Gear motors: time constant and gain of eq. 4-4, friction deadband, saturation, encoders, stops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plantkit import NO_TOOL_ZERO_G, ideal_scene, run, scene_from_text

from virtual_rhino.physics import Plant
from virtual_rhino.physics.constants import (
    JOINT_NAMES,
    LIMIT_SWITCH_MARGIN_RAD,
    MOTORS,
    PLANT_GAIN_RAD_PER_V_S,
    TAU_MECH_S,
    WAIST,
)
from virtual_rhino.physics.motor import encoder_count
from virtual_rhino.scene import Scene


@pytest.fixture(scope="module")
def zero_g(tmp_path_factory: pytest.TempPathFactory) -> Scene:
    return scene_from_text(tmp_path_factory.mktemp("scene"), NO_TOOL_ZERO_G)


@pytest.mark.parametrize("joint", range(6), ids=JOINT_NAMES)
def test_step_response_time_constant_and_gain_from_encoder_counts(zero_g: Scene, joint: int) -> None:
    """theta(t) = k u_eff (t - tau (1 - exp(-t/tau))): the asymptote's intercept is tau, its slope k u_eff."""
    plant = Plant(zero_g, seed=1)
    volts = np.zeros(6)
    volts[joint] = 4.0
    res = MOTORS[joint].counts_per_rad
    start = plant.encoder_counts()[joint]
    t, counts = [], []
    for i in range(1000):
        plant.step(volts, 1e-3)
        t.append((i + 1) * 1e-3)
        counts.append(plant.encoder_counts()[joint])
    tt, th = np.array(t), (np.array(counts) - start) / res
    late = tt >= 0.6  # 6 tau: the transient is exp(-6) = 0.25 % of tau
    slope, intercept = np.polyfit(tt[late], th[late], 1)
    tau = -intercept / slope
    u_eff = 4.0 - MOTORS[joint].deadband_v  # Coulomb friction enters before the integrator (Fig. 4-3)
    assert tau == pytest.approx(TAU_MECH_S, rel=0.05)
    assert slope / u_eff == pytest.approx(PLANT_GAIN_RAD_PER_V_S, rel=0.02)


def test_time_constant_from_true_speed_63_percent() -> None:
    """The waist in the normal (gravity) scene: 63.2 % of the final speed after one time constant."""
    plant = Plant(ideal_scene("free"), seed=1)
    volts = np.array([0.0, 0.0, 6.0, 0.0, 0.0, 0.0])
    w = []
    for _ in range(800):
        plant.step(volts, 1e-3)
        w.append(plant.joint_speeds_rad_s()[WAIST])
    speed = np.array(w)
    t63 = np.interp(0.632 * speed[-1], speed, np.arange(1, 801)) * 1e-3
    assert t63 == pytest.approx(TAU_MECH_S, rel=0.05)
    assert speed[-1] == pytest.approx(0.1 * (6.0 - MOTORS[WAIST].deadband_v), rel=0.01)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_friction_deadband(zero_g: Scene, sign: float) -> None:
    """Below the Coulomb deadband the joint sticks exactly; above it, speed = k (u - u_dead)."""
    dead = MOTORS[WAIST].deadband_v
    below = Plant(zero_g, seed=2)
    run(below, np.array([0, 0, sign * 0.95 * dead, 0, 0, 0]), 1.0)
    assert below.encoder_counts()[WAIST] == 0
    assert below.joint_speeds_rad_s()[WAIST] == 0.0
    above = Plant(zero_g, seed=2)
    run(above, np.array([0, 0, sign * (dead + 0.5), 0, 0, 0]), 1.0)
    assert above.joint_speeds_rad_s()[WAIST] == pytest.approx(sign * 0.1 * 0.5, rel=0.01)
    assert sign * above.encoder_counts()[WAIST] > 10


def test_voltage_saturates_at_12_v(zero_g: Scene) -> None:
    a, b, c = (Plant(zero_g, seed=3) for _ in range(3))
    run(a, np.full(6, 12.0), 0.3)
    run(b, np.full(6, 40.0), 0.3)
    run(c, np.full(6, 11.0), 0.3)
    assert a.joint_angles_rad() == b.joint_angles_rad()
    assert a.joint_angles_rad()[WAIST] > c.joint_angles_rad()[WAIST]


def test_encoder_counts_per_radian_are_integers(zero_g: Scene) -> None:
    """Counts are Python ints, nearest to angle x resolution, and change by integer steps."""
    plant = Plant(zero_g, seed=4)
    volts = np.array([3.0, -3.0, 2.0, 5.0, -4.0, -2.0])
    prev = plant.encoder_counts()
    for _ in range(600):
        plant.step(volts, 1e-3)
        counts = plant.encoder_counts()
        assert all(type(c) is int for c in counts)
        assert all(abs(c - p) <= 2 for c, p in zip(counts, prev, strict=True))  # < 2 counts per ms at ~1 rad/s
        prev = counts
    angles = plant.joint_angles_rad()
    for j in range(6):
        res = MOTORS[j].counts_per_rad
        assert prev[j] == encoder_count(angles[j], res)
        assert abs(prev[j] / res - angles[j]) <= 0.5 / res
    assert [m.counts_per_rad_milli for m in plant.motor_table()] == [500400, 500400, 416670, 724600, 229183, 500400]


def test_hard_stop_and_limit_switch(zero_g: Scene) -> None:
    plant = Plant(zero_g, seed=5)
    upper = MOTORS[WAIST].upper_rad
    run(plant, np.array([0, 0, 12.0, 0, 0, 0]), 3.0)
    assert plant.joint_angles_rad()[WAIST] == upper
    assert plant.joint_speeds_rad_s()[WAIST] == 0.0
    assert plant.limit_bits() == 1 << (2 * WAIST + 1)
    run(plant, np.array([0, 0, -12.0, 0, 0, 0]), 0.2)
    assert plant.joint_angles_rad()[WAIST] < upper - LIMIT_SWITCH_MARGIN_RAD
    assert plant.limit_bits() == 0


def test_step_rejects_nan_and_wrong_length() -> None:
    plant = Plant("free", seed=0)
    with pytest.raises(ValueError, match="6 voltages"):
        plant.step(np.zeros(5), 1e-3)
    with pytest.raises(ValueError, match="finite"):
        plant.step(np.array([0.0, math.nan, 0.0, 0.0, 0.0, 0.0]), 1e-3)
    assert plant.time_s == 0.0


def test_derived_constants_reproduce_eq_4_4_and_the_field_notes() -> None:
    from virtual_rhino.physics.constants import describe_motors

    for m in MOTORS:
        assert m.gain_rad_per_v_s == pytest.approx(PLANT_GAIN_RAD_PER_V_S, rel=1e-12)
        assert m.tau_s == pytest.approx(TAU_MECH_S, rel=1e-12)
        assert m.rotor_inertia_kg_m2 > 0 and m.kt_nm_per_a > 0
    # gear ratios: the XR-1 encoder scales (field notes) at 6 counts per motor revolution (thesis §4.2)
    ratios = [m.gear_ratio for m in MOTORS[:5]]
    assert ratios == pytest.approx([524.0, 524.0, 436.3, 758.8, 240.0], abs=0.1)
    for m in MOTORS:
        assert m.counts_per_rad * 2 * math.pi / m.gear_ratio == pytest.approx(6.0, rel=1e-12)
    assert describe_motors().count("\n") == len(MOTORS) - 1
