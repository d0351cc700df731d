"""Kinematics of the XR-1: forward map, analytic Jacobians vs finite differences, det, cond, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin

D = td.LINK_LENGTH_M
RNG = np.random.default_rng(20260513)
POSES = [np.concatenate([RNG.uniform(-3.0, 3.0, 3), np.zeros(3)]) for _ in range(40)]


def _fd_jacobian(theta: np.ndarray, frame: str, h: float = 1e-6) -> np.ndarray:
    jac = np.zeros((3, 3))
    for j in range(3):
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        jac[:, j] = (kin.forward(tp, frame) - kin.forward(tm, frame)) / (2 * h)
    return jac


def test_forward_matches_design_conventions_at_hand_poses() -> None:
    # Upper arm vertical (phi1 = 0), forearm horizontal (phi2 = 90 deg): r = d, z = h_s + d - tool.
    theta = np.array([math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(kin.forward(theta), [D, td.SHOULDER_HEIGHT_M + D - td.TOOL_OFFSET_M, 0.0], atol=1e-12)
    theta[2] = math.pi / 2  # waist a quarter turn: the tool moves to +y
    np.testing.assert_allclose(
        kin.forward(theta, "cartesian"), [0.0, D, td.SHOULDER_HEIGHT_M + D - td.TOOL_OFFSET_M], atol=1e-12
    )
    # Home (all zero): arm straight up.
    np.testing.assert_allclose(kin.forward(np.zeros(6)), [0.0, td.SHOULDER_HEIGHT_M + 2 * D - td.TOOL_OFFSET_M, 0.0])


@pytest.mark.parametrize("frame", kin.TASK_FRAMES)
def test_analytic_jacobian_matches_finite_differences(frame: str) -> None:
    for theta in POSES:
        x, jac = kin.forward_jacobian(theta, frame)
        np.testing.assert_allclose(x, kin.forward(theta, frame), atol=1e-15)
        np.testing.assert_allclose(jac, _fd_jacobian(theta, frame), atol=1e-8)
        np.testing.assert_allclose(kin.jacobian(theta, frame), jac)


def test_planar_thesis_jacobian_matches_finite_differences_and_det_formula() -> None:
    d = 0.7
    for phi1, phi2 in RNG.uniform(-3.0, 3.0, (40, 2)):
        h = 1e-6
        fd = np.column_stack(
            [
                (kin.planar_forward(phi1 + h, phi2, d) - kin.planar_forward(phi1 - h, phi2, d)) / (2 * h),
                (kin.planar_forward(phi1, phi2 + h, d) - kin.planar_forward(phi1, phi2 - h, d)) / (2 * h),
            ]
        )
        jac = kin.planar_jacobian(phi1, phi2, d)
        np.testing.assert_allclose(jac, fd, atol=1e-8)
        # eq. 2-10 recomputed: d^2 sin(phi1 - phi2) (the thesis prints d sin(...); equal for d = 1).
        assert np.linalg.det(jac) == pytest.approx(d * d * math.sin(phi1 - phi2), abs=1e-12)
        assert kin.planar_det(phi1, phi2, d) == pytest.approx(np.linalg.det(jac), abs=1e-12)
    # Singular exactly on the circles of eq. 2-10: elbow straight (r = 2d) or folded (origin).
    assert kin.planar_det(0.4, 0.4, d) == 0.0
    assert abs(kin.planar_det(0.4, 0.4 + math.pi, d)) < 1e-15
    np.testing.assert_allclose(np.hypot(*kin.planar_forward(0.4, 0.4, d)), 2 * d)
    np.testing.assert_allclose(kin.planar_forward(0.4, 0.4 + math.pi, d), [0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("frame", kin.TASK_FRAMES)
def test_det_and_solve_agree_with_numpy(frame: str) -> None:
    for theta in POSES:
        jac = kin.jacobian(theta, frame)
        assert kin.jacobian_det(theta, frame) == pytest.approx(np.linalg.det(jac), abs=1e-12)
        e = RNG.normal(size=3)
        if abs(np.linalg.det(jac)) > 1e-6:
            np.testing.assert_allclose(kin.solve_jacobian(theta, e, frame), np.linalg.solve(jac, e), rtol=1e-9)


def test_solve_raises_on_an_exactly_singular_jacobian() -> None:
    with pytest.raises(kin.KinematicsError):
        kin.solve_jacobian(np.zeros(6), [0.01, 0.0, 0.0])  # home: arm straight up


def test_condition_numbers_closed_form_vs_svd() -> None:
    for theta in POSES:
        phi2, phi1 = theta[0], theta[1]
        assert kin.planar_condition(phi1, phi2) == pytest.approx(
            kin.condition_number(kin.planar_jacobian(phi1, phi2, D)), rel=1e-7
        )
        assert kin.task_condition(theta, "cylindrical") == pytest.approx(kin.planar_condition(phi1, phi2))
        assert kin.task_condition(theta, "cartesian") == pytest.approx(
            kin.condition_number(kin.jacobian(theta, "cartesian")), rel=1e-7
        )
        smax, smin = kin.planar_singular_values(phi1, phi2, D)
        np.testing.assert_allclose(
            [smax, smin], np.linalg.svd(kin.planar_jacobian(phi1, phi2, D), compute_uv=False), rtol=1e-9, atol=1e-12
        )


def test_planar_condition_is_cot_half_angle_not_table_3_1() -> None:
    # cond = |cot(alpha/2)|: 114.6 at alpha = 1 deg, 11.43 at 10 deg, 1 at 90 deg.  Table 3-1 prints
    # 229.2, 22.99 and 3.73 there: it used eqs. 3-20/3-21, which are not the eigenvalues of eq. 3-19.
    for alpha_deg, expected in [(1.0, 114.59), (10.0, 11.430), (90.0, 1.0)]:
        a = math.radians(alpha_deg)
        assert kin.planar_condition(a, 0.0) == pytest.approx(expected, rel=1e-4)
        assert kin.planar_condition(0.0, a) == pytest.approx(expected, rel=1e-4)
    assert kin.planar_condition(0.3, 0.3) == math.inf


def test_singularity_margins() -> None:
    straight = np.array([0.7, 0.7, 0.0])
    m = kin.singularity_margins(straight)
    assert m.reach_m == pytest.approx(0.0, abs=1e-15)
    assert m.fold_m == pytest.approx(2 * D)
    folded = np.array([0.7 + math.pi, 0.7, 0.0])
    assert kin.singularity_margins(folded).fold_m == pytest.approx(0.0, abs=1e-12)
    bent = np.array([2.4, 1.0, 0.0])
    m = kin.singularity_margins(bent)
    x = kin.forward(bent)
    wrist = np.array([x[0], x[1] + td.TOOL_OFFSET_M - td.SHOULDER_HEIGHT_M])
    assert m.fold_m == pytest.approx(np.hypot(*wrist))
    assert m.axis_m == pytest.approx(abs(x[0]))
    assert m.nearest_m == min(m.reach_m, m.fold_m)


@pytest.mark.parametrize("frame", kin.TASK_FRAMES)
def test_inverse_round_trip_for_planning(frame: str) -> None:
    for r in (0.15, 0.25, 0.35):
        for z in (0.0, 0.05, 0.15):
            x_cyl = np.array([r, z, 0.3])
            x = kin.convert_task(x_cyl, "cylindrical", frame)
            assert kin.reachable(x, frame, margin_m=0.02)
            theta = kin.inverse(x, frame)
            assert theta[1] < theta[0]  # elbow up: phi1 < phi2
            np.testing.assert_allclose(kin.forward(theta, frame), x, atol=1e-12)
    with pytest.raises(kin.KinematicsError):
        kin.inverse([0.6, 0.0, 0.0])
    assert not kin.reachable([0.6, 0.0, 0.0])


def test_frame_conversion_round_trip_and_unknown_frame() -> None:
    x = np.array([0.3, 0.1, 3.0])
    back = kin.cartesian_to_cylindrical(kin.cylindrical_to_cartesian(x), psi_near_rad=3.0)
    np.testing.assert_allclose(back, x, atol=1e-12)
    with pytest.raises(kin.KinematicsError):
        kin.forward(np.zeros(3), "polar")
    with pytest.raises(kin.KinematicsError):
        kin.check_frame("polar")


def test_writing_area_is_inside_the_soft_joint_limits() -> None:
    # Tool heights of the table scenes (0.05 m +- 1 in, a 0.5 in pad, 10 mm of preload) from r = 0.25 m
    # to 0.38 m and psi +-1 rad are reachable elbow-up without a soft limit, and well conditioned.
    lower, upper = np.array(td.JOINT_SOFT_LOWER_RAD), np.array(td.JOINT_SOFT_UPPER_RAD)
    for z in (0.015, 0.05, 0.09):
        for r in np.linspace(0.25, 0.38, 5):
            for psi in (-1.0, 0.0, 1.0):
                theta = kin.inverse([r, z, psi])
                assert np.all(theta > lower[:3]) and np.all(theta < upper[:3]), (r, z, psi, theta)
                assert kin.task_condition(theta) < td.COND_J_LIMIT
    # Closer in, the elbow's soft limit (forearm 168 deg) is what stops the reach.
    theta = kin.inverse([0.18, 0.05, 0.0])
    assert theta[0] > td.JOINT_SOFT_UPPER_RAD[0]


def test_soft_limits_trip_before_the_virtual_robots_limit_switches() -> None:
    constants = pytest.importorskip("virtual_rhino.physics.constants")
    for j, motor in enumerate(constants.MOTORS[:5]):  # the gripper's travel depends on the gripped tool
        switch_lo = motor.lower_rad + constants.LIMIT_SWITCH_MARGIN_RAD
        switch_hi = motor.upper_rad - constants.LIMIT_SWITCH_MARGIN_RAD
        assert td.JOINT_SOFT_LOWER_RAD[j] - td.JOINT_LIMIT_TRIP_MARGIN_RAD > switch_lo, motor.name
        assert td.JOINT_SOFT_UPPER_RAD[j] + td.JOINT_LIMIT_TRIP_MARGIN_RAD < switch_hi, motor.name
        assert motor.name == td.JOINT_NAMES[j]
    assert math.isclose(constants.LINK_M, td.LINK_LENGTH_M)
    assert math.isclose(constants.SHOULDER_HEIGHT_M, td.SHOULDER_HEIGHT_M)
    assert math.isclose(constants.TOOL_LENGTH_M, td.TOOL_OFFSET_M)


@pytest.mark.bench
def test_bench_kinematics_and_controller_per_call() -> None:
    import timeit

    from rhino_hil.control.impedance import ImpedanceController

    theta = np.concatenate([kin.inverse([0.3, 0.05, 0.2]), np.zeros(3)])
    jac = kin.jacobian(theta, "cartesian")
    e = np.ones(3)
    ctl = ImpedanceController(preset="writing", mode="task")
    ctl.reset(theta)
    f = np.zeros(3)
    n = 20000

    def per_call(fn: object) -> float:
        return float(np.median(timeit.repeat(fn, number=n, repeat=7))) / n  # type: ignore[arg-type]

    base = per_call(lambda: np.linalg.solve(jac, e))
    rows = {
        "forward_jacobian (cartesian)": per_call(lambda: kin.forward_jacobian(theta, "cartesian")),
        "solve_jacobian (cartesian)": per_call(lambda: kin.solve_jacobian(theta, e, "cartesian")),
        "task_condition (cartesian)": per_call(lambda: kin.task_condition(theta, "cartesian")),
        "ImpedanceController.step (task mode)": per_call(lambda: ctl.step(theta, f)),
    }
    print(f"\nbaseline np.linalg.solve 3x3: {base * 1e6:.2f} us (median of 7 x {n})")
    for name, t in rows.items():
        print(f"{name:40s} {t * 1e6:7.2f} us  {t / base:5.2f}x baseline")


@pytest.mark.parametrize("frame", kin.TASK_FRAMES)
def test_fused_loop_path_equals_the_separate_functions(frame: str) -> None:
    p = [2.0, 0.5, 1.5]
    for theta in POSES:
        if abs(kin.jacobian_det(theta, frame)) < 1e-6:
            continue
        x_d = kin.forward(theta, frame) + RNG.normal(scale=0.01, size=3)
        x, e_x, e_theta, cond = kin.resolve_task_error(theta.tolist(), x_d.tolist(), p, frame)
        np.testing.assert_allclose(x, kin.forward(theta, frame), atol=1e-15)
        np.testing.assert_allclose(e_x, x_d - kin.forward(theta, frame), atol=1e-15)
        np.testing.assert_allclose(e_theta, kin.solve_jacobian(theta, np.array(e_x) * p, frame), rtol=1e-9, atol=1e-15)
        assert cond == pytest.approx(kin.task_condition(theta, frame), rel=1e-9)
    with pytest.raises(kin.KinematicsError):
        kin.resolve_task_error([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], p, frame)
