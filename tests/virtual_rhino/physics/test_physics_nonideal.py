"""Issue 13's non-idealities, each alone: every test starts from ideal physics and turns on one."""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest
from plantkit import NO_TOOL_ZERO_G, ideal_scene, ik, run, scene_from_text, servo

from protocol.errors import FileFormatError
from virtual_rhino.physics import Plant
from virtual_rhino.physics.constants import ELBOW, MOTORS, SHOULDER, WAIST
from virtual_rhino.physics.plant import delayed_volts_general
from virtual_rhino.scene import BUILTIN_SCENES, Scene, load_scene, override_scene, parse_scene_sets


def _zero_g(tmp_path: Path, sets: str = "") -> Scene:
    return override_scene(scene_from_text(tmp_path, NO_TOOL_ZERO_G), parse_scene_sets(sets))


def _pose(tmp_path: Path, elbow: float, shoulder: float, sets: str) -> Scene:
    text = f'version = 1\nname = "pose"\n[arm]\ninitial_rad = [{elbow}, {shoulder}, 0, 0, 0, 0]\n'
    return override_scene(scene_from_text(tmp_path, text), parse_scene_sets(sets))


# --- drive: backlash and compliance between motor (encoder) and link -------------------------
@pytest.mark.parametrize("backlash", [0.01, 0.0])
def test_backlash_dead_zone_in_a_reversal(tmp_path: Path, backlash: float) -> None:
    """Driving, the motor leads the link by half the play; coasting to rest, the link runs ahead by half."""
    scene = _zero_g(
        tmp_path,
        f"drive.rigid=false,drive.backlash_rad={backlash},drive.stiffness_nm_per_rad=5000,"
        "drive.damping_nm_s_per_rad=7.3",
    )  # 30 % of critical, as the defaults
    plant = Plant(scene, seed=0)
    drive = np.array([2.0, 0, 0, 0, 0, 0])
    run(plant, drive, 0.5)
    lead = plant.motor_angles_rad()[ELBOW] - plant.joint_angles_rad()[ELBOW]
    run(plant, -drive, 0.5)
    lag = plant.motor_angles_rad()[ELBOW] - plant.joint_angles_rad()[ELBOW]
    dead = lead - lag
    if backlash:
        assert dead == pytest.approx(backlash, rel=0.05)
        # the encoder (on the motor) misreads the link by half the play, with the sign of the motion
        assert abs(lead - backlash / 2) < 0.05 * backlash and abs(lag + backlash / 2) < 0.05 * backlash
    else:
        assert abs(dead) < 1e-4


@pytest.mark.parametrize("stiffness", [500.0, 1000.0])
def test_drive_compliance_sags_the_link_under_gravity_unseen_by_the_encoder(tmp_path: Path, stiffness: float) -> None:
    scene = _pose(
        tmp_path, 2.5, 0.35, f"ideal=true,drive.rigid=false,drive.backlash_rad=0,drive.stiffness_nm_per_rad={stiffness}"
    )
    plant = Plant(scene, seed=0)
    run(plant, np.zeros(6), 0.5)  # motors off; the gear friction holds the motor side
    q, qm = plant.joint_angles_rad(), plant.motor_angles_rad()
    gravity_nm = plant.arm.b1g * math.sin(q[SHOULDER])  # pulls phi1 up: the gears hold it back
    assert q[SHOULDER] - qm[SHOULDER] == pytest.approx(gravity_nm / stiffness, rel=0.02)
    counts = plant.encoder_counts()[SHOULDER]
    assert counts == math.floor(qm[SHOULDER] * MOTORS[SHOULDER].counts_per_rad + 0.5)  # the motor, not the link
    rigid = Plant(_pose(tmp_path, 2.5, 0.35, "ideal=true"), seed=0)
    run(rigid, np.zeros(6), 0.5)
    assert rigid.encoder_counts()[SHOULDER] == math.floor(
        rigid.joint_angles_rad()[SHOULDER] * MOTORS[SHOULDER].counts_per_rad + 0.5
    )


# --- friction: static above sliding (stick-slip), sliding growing with load ---------------------------
def _stick_episodes(tmp_path: Path, static_ratio: float) -> int:
    plant = Plant(_zero_g(tmp_path, f"friction.static_ratio={static_ratio}"), seed=0)
    stops, moving = 0, False
    kp = 200.0  # V/rad on the true angle (not the encoder: its counts would make steps of their own)
    start = 0.9 * static_ratio * MOTORS[WAIST].coulomb_nm / MOTORS[WAIST].torque_per_volt_nm / kp
    for i in range(3000):
        ref = start + 0.003 * i * 1e-3  # a slow ramp, 3 mrad/s, far below (F_s - F_k) / B
        err = ref - plant.joint_angles_rad()[WAIST]
        plant.step((0.0, 0.0, kp * err, 0.0, 0.0, 0.0), 1e-3)
        v = plant.joint_speeds_rad_s()[WAIST]
        if moving and v == 0.0:
            stops += 1
        moving = v != 0.0
    return stops


def test_static_friction_above_sliding_makes_a_slow_servo_stick_and_slip(tmp_path: Path) -> None:
    assert _stick_episodes(tmp_path, 1.5) >= 2  # stick-slip: the joint breaks away, overshoots the ramp, sticks
    assert _stick_episodes(tmp_path, 1.0) == 0  # equal levels: it breaks away once and follows smoothly


@pytest.mark.parametrize("load", [0.0, 0.1])
def test_sliding_friction_grows_with_the_load_it_carries(tmp_path: Path, load: float) -> None:
    """Motors off, arm stretched: the shoulder sinks at ((1 - load) G - f_c) / B."""
    plant = Plant(_pose(tmp_path, 2.75, 1.2, f"ideal=true,friction.load_coefficient={load}"), seed=0)
    run(plant, np.zeros(6), 0.5)
    m = MOTORS[SHOULDER]
    g = plant.arm.b1g * math.sin(plant.joint_angles_rad()[SHOULDER])
    expect = ((1.0 - load) * g - m.coulomb_nm) / m.damping_nm_s
    assert plant.joint_speeds_rad_s()[SHOULDER] == pytest.approx(expect, rel=0.05)


# --- load cells: flexure mode (ringing) and the held mass's inertia (eq. 2-2) --------------------------
def test_cell_rings_at_its_natural_frequency_on_an_impact() -> None:
    scene = ideal_scene("free", cell__ideal=False, cell__natural_hz=200.0, cell__damping_ratio=0.03)
    plant = Plant(scene, seed=0)
    plant._force = (0.0, 0.0, 1.0)  # a 1 N impact held from t = 0 (the cell model's input)
    plant._set_dt(1e-4)
    z = []
    for _ in range(100):
        plant._sense(1e-4)  # sample the cell at 10 kHz to see the waveform
        z.append(plant.sensed_force_xyz_n()[2])
    sensed = np.array(z)
    overshoot = 1.0 + math.exp(-0.03 * math.pi / math.sqrt(1 - 0.03**2))
    assert sensed.max() == pytest.approx(overshoot, rel=0.03)  # rings almost to twice the force
    crossings = np.flatnonzero(np.diff(np.sign(sensed - 1.0)) != 0)
    freq = (len(crossings) - 1) / 2 / ((crossings[-1] - crossings[0]) * 1e-4)
    assert freq == pytest.approx(200.0 * math.sqrt(1 - 0.03**2), rel=0.05)
    ideal = Plant(ideal_scene("free"), seed=0)
    ideal._force = (0.0, 0.0, 1.0)
    assert ideal.sensed_force_xyz_n() == (0.0, 0.0, 1.0)  # ideal cells read the contact force at once


def test_held_mass_inertia_appears_in_the_sensed_force() -> None:
    """Eq. 2-2: accelerating the pen in free space, the cells read -m_E a (m_E = pen + outboard jaw)."""
    scene = ideal_scene("free", cell__inertia=True, cell__outboard_mass_g=5.0)
    plant = Plant(scene, seed=0)
    m_e = (scene.tool.mass_g + 5.0) * 1e-3
    volts = np.array([6.0, -6.0, 8.0, 0, 0, 0])
    pts = [plant.tool_point_m()]
    sensed = []
    for _ in range(60):
        plant.step(volts, 1e-3)
        pts.append(plant.tool_point_m())
        sensed.append(plant.sensed_force_xyz_n())
    p = np.array(pts)
    acc = (p[2:] - 2 * p[1:-1] + p[:-2]) / 1e-6  # acceleration from positions, m/s^2
    f = np.array(sensed)[1:]
    assert np.abs(f).max() > 1e-3  # millinewtons: tenths of a gram, above the cells' resolution
    np.testing.assert_allclose(f[5:40], -m_e * acc[5:40], rtol=0.1, atol=2e-4)
    still = Plant(ideal_scene("free"), seed=0)
    run(still, volts, 0.06)
    assert still.sensed_force_xyz_n() == (0.0, 0.0, 0.0)


# --- compute delay and multiplexed output ------------------------------------------------------------
def test_compute_delay_of_a_full_period_shifts_the_response_by_one_step(tmp_path: Path) -> None:
    volts = (3.0, 2.0, -2.0, 0.0, 0.0, 0.0)
    ideal, late = Plant(_zero_g(tmp_path), seed=0), Plant(_zero_g(tmp_path, "device.compute_delay_us=1000"), seed=0)
    a, b = [], []
    for _ in range(50):
        ideal.step(volts, 1e-3)
        late.step(volts, 1e-3)
        a.append(ideal.joint_angles_rad())
        b.append(late.joint_angles_rad())
    assert b[0] == late.scene.arm.initial_rad  # nothing moved in the first period
    np.testing.assert_allclose(np.array(b[1:]), np.array(a[:-1]), rtol=0, atol=1e-12)


def test_partial_delay_and_mux_slots_average_the_first_period(tmp_path: Path) -> None:
    """Motor i waits 250 + 250 i us: over the first period it sees (0.75, 0.5, 0.25) of the new voltage."""
    mux = Plant(_zero_g(tmp_path, "device.compute_delay_us=250,device.mux_slot_us=250"), seed=0)
    ideal = Plant(_zero_g(tmp_path), seed=0)
    mux.step((8.0, 8.0, 8.0, 0.0, 0.0, 0.0), 1e-3)
    ideal.step((6.0, 4.0, 2.0, 0.0, 0.0, 0.0), 1e-3)
    np.testing.assert_allclose(mux.joint_speeds_rad_s(), ideal.joint_speeds_rad_s(), rtol=1e-12, atol=1e-15)
    mux.step((8.0, 8.0, 8.0, 0.0, 0.0, 0.0), 1e-3)
    ideal.step((8.0, 8.0, 8.0, 0.0, 0.0, 0.0), 1e-3)  # from the second period on, both drive 8 V
    np.testing.assert_allclose(mux.joint_speeds_rad_s(), ideal.joint_speeds_rad_s(), rtol=1e-12, atol=1e-15)


# --- the pen tip in series with the surface ------------------------------------------------------------
@pytest.mark.parametrize("rigid", [True, False])
def test_pen_tip_is_a_spring_in_series_with_the_surface(rigid: bool) -> None:
    scene = ideal_scene("plate", pen__rigid=rigid, pen__stiffness_n_m=3000.0, plane__plate__stiffness_n_m=2.0e4)
    plant = Plant(scene, seed=0)
    phi1, phi2 = ik(0.25, 0.05 - 0.004)  # the reference 4 mm into the plate
    run(plant, servo({ELBOW: phi2, SHOULDER: phi1}, kp_v_per_rad=120.0), 2.0)
    depth = 0.05 - plant.tool_point_m()[2]
    k_seen = plant.tool_force_n()[1] / depth
    expect = 2.0e4 if rigid else 3000.0 * 2.0e4 / (3000.0 + 2.0e4)
    assert k_seen == pytest.approx(expect, rel=0.02)


# --- scenes and overrides ---------------------------------------------------------------------------
def test_builtin_surfaces_are_undamped_and_the_plate_is_hard() -> None:
    for name in BUILTIN_SCENES:
        assert all(p.damping_n_s_m == 0.0 for p in load_scene(name).planes), name
    plate = load_scene("plate").planes[0]
    assert plate.normal == (0.0, 0.0, 1.0) and plate.stiffness_n_m == 1e5 and plate.offset_range_m == 0.0


def test_scene_set_overrides_and_their_errors() -> None:
    sets = parse_scene_sets("plane.table.damping_n_s_m=7, drive.backlash_rad[2]=0.01")
    scene = override_scene(load_scene("table"), sets)
    assert scene.planes[0].damping_n_s_m == 7.0 and scene.physics.drive.backlash_rad[2] == 0.01
    both = override_scene(scene, parse_scene_sets("device.compute_delay_us=5,ideal=true"))
    assert both.physics.drive.rigid and both.physics.device.compute_delay_us == 5.0  # ideal applies first
    bad = [
        "nope=1",
        "plane.wall.stiffness_n_m=1",
        "pen.rigid=maybe",
        "friction.static_ratio=0.5",
        "pen.stiffness_n_m",
        "plane.table.colour=1",
    ]
    for text in bad:
        with pytest.raises(FileFormatError, match="--scene-set"):
            override_scene(load_scene("table"), parse_scene_sets(text))


def test_virtual_rhino_scene_set_option(capsys: pytest.CaptureFixture[str]) -> None:
    from virtual_rhino.cli import build_parser, main

    args = build_parser().parse_args(["--scene-set", "pen.rigid=true", "--scene-set", "ideal=1"])
    assert args.scene_set == ["pen.rigid=true", "ideal=1"]
    assert main(["--scene", "plate", "--scene-set", "plane.plate.colour=1"]) == 1  # before any pty is opened
    assert "--scene-set: plane.plate.colour" in capsys.readouterr().err


def test_every_non_ideality_on_is_still_bit_reproducible() -> None:
    scene = override_scene(load_scene("pad"), parse_scene_sets("device.mux_slot_us=20,friction.static_ratio=1.5"))

    def trace() -> list[tuple[object, ...]]:
        plant = Plant(scene, seed=5)
        out: list[tuple[object, ...]] = []
        for i in range(800):
            t = i * 1e-3
            volts = (3 * math.sin(5 * t), 4 * math.sin(3 * t) + 3, math.cos(t), 1.0, -1.0, 0.0)
            plant.step(volts, 1e-3)
            out.append((plant.encoder_counts(), plant.cell_raw(), plant.tool_force_xyz_n()))
        return out

    assert trace() == trace()


_delayed_volts_loop = delayed_volts_general
"""The general per-motor loop of Plant._delayed_volts (the reference its one-set fast path must equal)."""


def test_delayed_volts_fast_path_is_the_loop_bit_for_bit() -> None:
    """One pending set, no mux slot: every case (not reached, reached inside, reached before) and signed zeros."""
    rng = random.Random(11)
    plant = Plant("table", seed=0)
    for _ in range(3000):
        h = rng.choice((1e-3, 2.5e-4, 3e-5, rng.uniform(1e-6, 1e-3)))
        ta = rng.uniform(0.0, 5.0)
        t_set = ta + rng.choice((-h, -0.5 * h, 0.0, 0.3 * h, h, 2 * h)) - rng.uniform(0.0, 2e-4)
        d = rng.choice((0.0, 1e-4, 5e-4, rng.uniform(0.0, 2e-3)))
        pool = (0.0, -0.0, 12.0, -12.0)
        applied = [rng.choice(pool) if rng.random() < 0.3 else rng.uniform(-12, 12) for _ in range(6)]
        cmd = [rng.choice(pool) if rng.random() < 0.3 else rng.uniform(-12, 12) for _ in range(6)]
        plant._applied, plant._pending, plant._delay_s, plant._slot_s = list(applied), [(t_set, cmd)], d, 0.0
        fast = plant._delayed_volts(ta, h)
        ref_applied = list(applied)
        ref = _delayed_volts_loop(ref_applied, [(t_set, cmd)], d, 0.0, ta, h)
        assert [(x, math.copysign(1.0, x)) for x in fast] == [(x, math.copysign(1.0, x)) for x in ref]
        assert plant._applied == ref_applied
        assert plant._pending == ([] if t_set + d < ta + h else [(t_set, cmd)])
