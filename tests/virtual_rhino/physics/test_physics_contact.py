"""Contact forces in each shipped scene, and the accuracy and stability of the contact numerics."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from plantkit import ideal_scene, ik, run, scene_from_text, servo

from virtual_rhino.physics import Plant
from virtual_rhino.physics.constants import ELBOW, MOTORS, SHOULDER, WAIST
from virtual_rhino.scene import Scene


def _press(plant: Plant, r_m: float, z_m: float, psi: float = 0.0) -> Callable[[Plant], np.ndarray]:
    phi1, phi2 = ik(r_m, z_m)
    return servo({ELBOW: phi2, SHOULDER: phi1, WAIST: psi})


def test_free_space_never_touches() -> None:
    plant = Plant("free", seed=1)
    for r, z in [(0.30, 0.0), (0.15, -0.05), (0.40, 0.20)]:
        run(plant, _press(plant, r, z), 1.0)
        assert plant.tool_force_xyz_n() == (0.0, 0.0, 0.0)


def test_table_height_is_seeded_within_an_inch_and_the_spring_pushes_back() -> None:
    scene = ideal_scene("table")
    nominal = scene.nominal["table_height_m"]
    heights = [Plant(scene, seed=s).surfaces[0].q0[2] for s in range(40)]
    assert all(abs(h - nominal) <= scene.nominal["height_uncertainty_m"] for h in heights)
    assert np.std(heights) > 0.005  # the offsets are spread over the band, not stuck at one value
    plant = Plant(scene, seed=7)
    h = plant.surfaces[0].q0[2]
    run(plant, _press(plant, 0.25, h - 0.01), 2.0)
    f_r, f_z, tau_psi = plant.tool_force_n()
    z = plant.tool_point_m()[2]
    k, mu = scene.planes[0].stiffness_n_m, scene.planes[0].friction
    assert f_z > 5.0
    # at rest: the spring, plus the 1e-4 share of the servo's push the contact takes within a step
    assert f_z == pytest.approx(k * (h - z), rel=1e-3)
    assert math.hypot(f_r, tau_psi) <= mu * f_z * (1 + 1e-9)  # Coulomb: inside the friction cone


def test_pad_slipped_under_the_paper_raises_the_surface_half_an_inch() -> None:
    shipped = ideal_scene("pad")
    step = shipped.planes[0].steps[0]
    assert step.at_s == shipped.nominal["pad_at_s"] and step.rise_m == shipped.nominal["pad_thickness_m"]
    # the shipped pad, slipped in at 2 s instead of 20 s to keep the test short
    early = replace(shipped.planes[0], steps=(replace(step, at_s=2.0),))
    scene = replace(shipped, planes=(early,))
    plant = Plant(scene, seed=7)
    h, k = plant.surfaces[0].q0[2], early.stiffness_n_m
    ctl = _press(plant, 0.25, h - 0.01)
    run(plant, ctl, 1.9)
    before = plant.tool_point_m()[2] + plant.tool_force_n()[1] / k  # where the spring says the surface is
    f_before = plant.tool_force_n()[1]
    run(plant, ctl, 1.5)
    after = plant.tool_point_m()[2] + plant.tool_force_n()[1] / k
    assert before == pytest.approx(h, abs=1e-5)
    assert after - before == pytest.approx(0.0127, abs=1e-5)
    assert plant.tool_force_n()[1] > f_before + 5.0  # the stiff servo pushes back harder on the pad


def test_frame_heaves_and_tilts_under_the_pen() -> None:
    scene = ideal_scene("frame")
    spec = scene.planes[0]
    motion = spec.motion
    assert motion is not None
    plant = Plant(scene, seed=3)
    k = spec.stiffness_n_m
    ctl = _press(plant, 0.25, 0.045)
    run(plant, ctl, motion.start_s)
    checked = 0
    for _ in range(16):
        run(plant, ctl, 0.5)
        tau = plant.time_s - motion.start_s
        heave = motion.heave_amplitude_m * math.sin(2 * math.pi * tau / motion.heave_period_s)
        theta = motion.tilt_amplitude_rad * math.sin(2 * math.pi * tau / motion.tilt_period_s)
        n = (0.0, -math.sin(theta), math.cos(theta))  # (0, 0, 1) tilted about the x axis
        _, y, z = plant.tool_point_m()
        f = plant.tool_force_xyz_n()
        fn = sum(a * b for a, b in zip(f, n, strict=True))
        dist = n[1] * y + n[2] * (z - spec.point_m[2] - heave)
        if dist < 0:
            # quasi-static: the spring (the damper adds c v, v <= 2 pi A / T = 16 mm/s, c = 10 N s/m)
            assert fn == pytest.approx(-k * dist, abs=0.5)
            ft = math.sqrt(max(sum(c * c for c in f) - fn * fn, 0.0))
            assert ft <= spec.friction * fn * 1.01  # 1 %: the plant saw the frame one substep earlier
            checked += 1
        else:
            assert f == (0.0, 0.0, 0.0)
    assert checked >= 8


def test_wall_pushes_back_with_its_stiffness() -> None:
    scene = ideal_scene("wall")
    plant = Plant(scene, seed=0)
    run(plant, _press(plant, 0.31, 0.10), 2.0)
    fx, fy, fz = plant.tool_force_xyz_n()
    x = plant.tool_point_m()[0]
    assert fx < -5.0
    assert -fx == pytest.approx(scene.planes[0].stiffness_n_m * (x - 0.30), rel=1e-3)
    assert math.hypot(fy, fz) <= scene.planes[0].friction * -fx * (1 + 1e-9)


def test_crank_turns_and_its_unknown_radius_shows_in_the_force() -> None:
    scene = ideal_scene("crank")
    assert scene.crank is not None
    plant = Plant(scene, seed=11)
    crank = plant.crank
    assert crank is not None
    lo, hi = scene.crank.radius_range_m
    assert lo <= crank.radius <= hi
    cx, cy, _ = scene.crank.center_m
    hx, hy = crank.handle_m()

    def go(x: float, y: float, z: float, seconds: float) -> None:
        phi1, phi2 = ik(math.hypot(x, y), z)
        run(plant, servo({ELBOW: phi2, SHOULDER: phi1, WAIST: math.atan2(y, x)}), seconds)

    go(hx, hy, 0.08, 1.5)  # above the handle
    go(hx, hy, 0.035, 1.0)  # down into the socket
    assert crank.engaged
    nominal_r = 0.06  # what the user believes; the truth differs
    a0 = crank.alpha
    for i in range(1, 61):  # a quarter turn along the believed circle, 3 s
        a = a0 - (math.pi / 2) * i / 60
        go(cx + nominal_r * math.cos(a), cy + nominal_r * math.sin(a), 0.035, 0.05)
    go(cx + nominal_r * math.cos(a0 - math.pi / 2), cy + nominal_r * math.sin(a0 - math.pi / 2), 0.035, 1.0)
    assert crank.engaged
    assert crank.alpha == pytest.approx(a0 - math.pi / 2, abs=0.1)
    fx, fy, _ = plant.tool_force_xyz_n()
    ex, ey = math.cos(crank.alpha), math.sin(crank.alpha)  # radial unit vector of the crank
    radial, tangential = fx * ex + fy * ey, -fx * ey + fy * ex
    assert abs(radial) > 3 * abs(tangential)
    assert math.copysign(1.0, radial) == math.copysign(1.0, crank.radius - nominal_r)  # pulled towards the handle


_WALL_TEXT = """
version = 1
name = "near_wall"
[[plane]]
name = "wall"
point_m = [{x}, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
stiffness_n_m = {k}
damping_n_s_m = 50.0
friction = 0.3
"""


def test_contact_at_1e5_n_per_m_converges_at_1_ms(tmp_path: Path) -> None:
    """A 1 ms caller step against a 20 us reference: the bounce off a 1e5 N/m wall is the same bounce."""
    scene = scene_from_text(tmp_path, _WALL_TEXT.format(k=1.0e5, x=0.23))
    volts = np.array([0.0, 4.0, 0.0, 0.0, 0.0, 0.0])
    traces = []
    for h in (1e-3, 2e-5):
        plant = Plant(scene, seed=0, max_substep_s=h)
        trace = []
        for _ in range(400):
            plant.step(volts, 1e-3)
            trace.append((plant.tool_force_xyz_n()[0], plant.tool_point_m()[0]))
        traces.append(np.array(trace))
    coarse, fine = traces
    peak = np.abs(fine[:, 0]).max()
    assert peak > 20.0
    assert np.abs(coarse[:, 0] - fine[:, 0]).max() < 0.08 * peak  # measured: 4 % (the impact instant within a step)
    assert np.abs(coarse[:, 1] - fine[:, 1]).max() < 2e-5  # m


def test_very_stiff_wall_gets_substeps_and_stays_accurate(tmp_path: Path) -> None:
    """1e7 N/m (100x the stiffest scene): the plant subdivides the 1 ms step and still matches the reference."""
    scene = scene_from_text(tmp_path, _WALL_TEXT.format(k=1.0e7, x=0.218))
    volts = np.array([0.0, 4.0, 0.0, 0.0, 0.0, 0.0])
    traces = []
    for h in (1e-3, 1e-5):
        plant = Plant(scene, seed=0, max_substep_s=h)
        trace = []
        for _ in range(250):
            plant.step(volts, 1e-3)
            trace.append(plant.tool_force_xyz_n()[0])
        traces.append(np.array(trace))
    coarse, fine = traces
    assert np.isfinite(coarse).all()
    peak = np.abs(fine).max()
    assert peak > 20.0
    assert np.abs(coarse - fine).max() < 0.1 * peak


def _pi_servo_against_wall(scene: Scene, max_substep_s: float, seconds: float) -> np.ndarray:
    """The thesis compensator k(s) = 40 (s + 1)/s V/rad (DESIGN §1) per joint at 1 kHz, target behind the wall."""
    plant = Plant(scene, seed=0, max_substep_s=max_substep_s)
    phi1, phi2 = ik(0.24, 0.10)  # 1 cm behind the wall at x = 0.23
    integral = {ELBOW: 0.0, SHOULDER: 0.0}
    trace = []
    for _ in range(round(seconds * 1e3)):
        counts = plant.encoder_counts()
        volts = np.zeros(6)
        for joint, target in ((ELBOW, phi2), (SHOULDER, phi1)):
            error = target - counts[joint] / MOTORS[joint].counts_per_rad
            integral[joint] += error * 1e-3
            volts[joint] = 40.0 * (error + integral[joint])
        plant.step(volts, 1e-3)
        trace.append(plant.tool_force_xyz_n()[0])
    return np.array(trace)


def test_closed_loop_on_a_stiff_wall_matches_a_finer_integration(tmp_path: Path) -> None:
    """A 1 kHz PI servo pressing a 1e5 N/m wall: the same force history with 20x finer integration.

    The force keeps changing (integral wind-up against the wall, stick-slip of the pen on it,
    encoder quantisation), so the comparison is of a live trajectory, not of a rest state.
    """
    scene = scene_from_text(tmp_path, _WALL_TEXT.format(k=1.0e5, x=0.23))
    coarse = _pi_servo_against_wall(scene, 1e-3, 1.5)
    fine = _pi_servo_against_wall(scene, 5e-5, 1.5)
    late = slice(700, None)
    assert fine[late].std() > 0.5
    assert coarse[late].mean() == pytest.approx(fine[late].mean(), rel=0.02)
    assert coarse[late].std() == pytest.approx(fine[late].std(), rel=0.05)


def test_a_sheet_does_not_touch_a_tool_that_came_round_behind_it(tmp_path: Path) -> None:
    """The frame's sheet is bounded: a pen brought under it round the edge is not shot up through it."""
    plant = Plant(ideal_scene("frame"), seed=0)
    sheet = plant.surfaces[0]
    phi1, phi2 = ik(0.40, 0.055)  # beyond the sheet's far edge (x 0.15..0.35), 5 mm below its plane
    run(plant, servo({ELBOW: phi2, SHOULDER: phi1}), 1.5)
    assert sheet.behind
    phi1, phi2 = ik(0.25, 0.055)  # slide in under the sheet
    run(plant, servo({ELBOW: phi2, SHOULDER: phi1}), 1.5)
    assert plant.tool_point_m()[0] == pytest.approx(0.25, abs=0.005)
    assert plant.tool_force_xyz_n() == (0.0, 0.0, 0.0)
    phi1, phi2 = ik(0.25, 0.045)  # and down, still under it: free
    run(plant, servo({ELBOW: phi2, SHOULDER: phi1}), 1.0)
    assert plant.tool_force_xyz_n() == (0.0, 0.0, 0.0)


def test_the_cells_read_the_contact_force_of_the_sample_instant_not_of_the_mid_step() -> None:
    """A rigid pen driven into an undamped table: each step's sensed force is the spring at the step's end.

    The substep's trapezoidal contact force is the mean over the substep; read as the sample it lags by half a
    substep (0.5 ms at 1 kHz), which moved the stiff-surface boundary from the exact analysis's mu = 450 to ~300.
    """
    scene = ideal_scene("table", plane__table__damping_n_s_m=0.0)
    plant = Plant(scene, seed=3)
    h = plant.surfaces[0].q0[2]
    k = scene.planes[0].stiffness_n_m
    run(plant, _press(plant, 0.25, h + 0.002), 1.5)  # just above the table
    pushing = np.zeros(6)
    pushing[SHOULDER] = 3.0  # the shoulder forward and down: the pen goes into the table and keeps going
    moving = []
    for _ in range(40):
        z_before = plant.tool_point_m()[2]
        plant.step(pushing, 1e-3)
        z = plant.tool_point_m()[2]
        if z < h:
            sensed = plant.sensed_force_xyz_n()[2]
            assert sensed == pytest.approx(k * (h - z), rel=1e-9, abs=1e-9)
            moving.append(k * (z_before - z))  # what half a step of lag would have been off by, twice over
    assert len(moving) > 10 and float(np.median(moving)) > 1e-3  # in contact and moving: a lag would show
