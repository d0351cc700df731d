"""The Lagrangian arm: terms against the energy, gravity sag with the motors off, J^T f at the joints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from plantkit import ideal_scene, run, scene_from_text

from virtual_rhino.physics import Plant
from virtual_rhino.physics.arm import ArmModel, tool_jacobian, tool_point_m
from virtual_rhino.physics.constants import ELBOW, MOTORS, SHOULDER, WAIST
from virtual_rhino.scene import Scene


def _lagrange_reference(arm: ArmModel, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mass matrix and bias C + G by finite differences of T + V (independent of arm.terms)."""

    def energy(qq: np.ndarray, vv: np.ndarray) -> float:
        return arm.energy_j(qq[0], qq[1], vv[0], vv[1], vv[2])

    def potential(qq: np.ndarray) -> float:
        return energy(qq, np.zeros(3))

    def kinetic(qq: np.ndarray, vv: np.ndarray) -> float:
        return energy(qq, vv) - potential(qq)

    eps = 1e-4  # nested central differences: truncation ~eps^2, round-off ~1e-16/eps^2
    eye = np.eye(3)
    mass = np.array(
        [[(kinetic(q, eye[i] + eye[j]) - kinetic(q, eye[i]) - kinetic(q, eye[j])) for j in range(3)] for i in range(3)]
    )

    def dT_dqd(qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
        return np.array(
            [(kinetic(qq, vv + eps * eye[i]) - kinetic(qq, vv - eps * eye[i])) / (2 * eps) for i in range(3)]
        )

    # d/dt (dT/dqd) at zero acceleration = d(dT/dqd)/dq . qd
    ddt = sum(qd[k] * (dT_dqd(q + eps * eye[k], qd) - dT_dqd(q - eps * eye[k], qd)) / (2 * eps) for k in range(3))
    dT_dq = np.array([(kinetic(q + eps * eye[i], qd) - kinetic(q - eps * eye[i], qd)) / (2 * eps) for i in range(3)])
    dV_dq = np.array([(potential(q + eps * eye[i]) - potential(q - eps * eye[i])) / (2 * eps) for i in range(3)])
    return mass, ddt - dT_dq + dV_dq


@pytest.mark.parametrize(
    "state", [(0.35, 2.5, 0.3, -0.4, 0.9), (1.1, 2.8, -1.2, 0.7, -1.5), (-0.3, 0.6, 2.0, 1.0, 0.2)]
)
def test_lagrangian_terms_match_energy(state: tuple[float, ...]) -> None:
    phi1, phi2, w1, w2, wpsi = state
    arm = ArmModel()
    d11, d12, d22, iz, h1, h2, hp = arm.terms(
        math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2), w1, w2, wpsi
    )
    mass, bias = _lagrange_reference(arm, np.array([phi1, phi2, 0.0]), np.array([w1, w2, wpsi]))
    np.testing.assert_allclose([[d11, d12, 0], [d12, d22, 0], [0, 0, iz]], mass, atol=1e-9)
    np.testing.assert_allclose([h1, h2, hp], bias, rtol=1e-6, atol=1e-7)


def test_jacobian_matches_forward_kinematics() -> None:
    q = (0.4, 2.3, 0.7)
    jac = np.array(tool_jacobian(*q))
    eps = 1e-6
    for k in range(3):
        dq = list(q)
        dq[k] += eps
        hi = np.array(tool_point_m(*dq))
        dq[k] -= 2 * eps
        lo = np.array(tool_point_m(*dq))
        np.testing.assert_allclose(jac[:, k], (hi - lo) / (2 * eps), atol=1e-8)


def _pose_scene(tmp_path: Path, elbow: float, shoulder: float, gravity: float = 9.80665) -> Scene:
    return scene_from_text(
        tmp_path,
        f'version = 1\nname = "pose"\n[arm]\ninitial_rad = [{elbow}, {shoulder}, 0, 0, 0, 0]\n'
        f"gravity_m_s2 = {gravity}\n",
    )


def test_gravity_sag_with_motors_off(tmp_path: Path) -> None:
    """Arm stretched out, 0 V (H-bridge braking): the shoulder sinks at (G - f_c) / B, the arm falls."""
    plant = Plant(_pose_scene(tmp_path, 2.75, 1.2), seed=0)
    arm = plant.arm
    start = plant.encoder_counts()
    z0 = plant.tool_point_m()[2]
    run(plant, np.zeros(6), 0.5)
    sag = plant.encoder_counts()
    # gravity torque b1 g sin(phi1) against friction, through the back-EMF brake B (after ~5 tau, the
    # speed is quasi-steady; the forearm's own torque is 0.53 N m < its friction: it rides along)
    m = MOTORS[SHOULDER]
    expect = (arm.b1g * math.sin(plant.joint_angles_rad()[SHOULDER]) - m.coulomb_nm) / m.damping_nm_s
    assert plant.joint_speeds_rad_s()[SHOULDER] == pytest.approx(expect, rel=0.05)
    assert sag[SHOULDER] - start[SHOULDER] > 20  # counts: the host sees the arm sinking
    assert plant.tool_point_m()[2] < z0 - 0.005  # measured: 8.7 mm in 0.5 s


def test_no_sag_where_friction_holds_and_none_without_gravity(tmp_path: Path) -> None:
    held = Plant(ideal_scene("free"), seed=0)  # nominal pose: gravity torques below the gear friction
    start = held.encoder_counts()
    run(held, np.zeros(6), 1.0)
    assert held.encoder_counts() == start
    weightless = Plant(_pose_scene(tmp_path, 2.75, 1.2, gravity=0.0), seed=0)
    start = weightless.encoder_counts()
    run(weightless, np.zeros(6), 1.0)
    assert weightless.encoder_counts() == start


def test_contact_force_enters_the_joints_through_j_transpose(tmp_path: Path) -> None:
    """Waist driven into a frictionless radial wall: stalled, the motor torque balances J^T f within friction."""
    psi_w = 0.2  # the wall contains the vertical axis and the radial line at psi_w: its force is purely tangential
    scene = scene_from_text(
        tmp_path,
        f"""
version = 1
name = "side_wall"
[[plane]]
name = "wall"
point_m = [0.0, 0.0, 0.0]
normal = [{math.sin(psi_w)!r}, {-math.cos(psi_w)!r}, 0.0]
stiffness_n_m = 2.0e4
damping_n_s_m = 50.0
""",
    )
    plant = Plant(scene, seed=0)
    volts = np.array([0.0, 0.0, 6.0, 0.0, 0.0, 0.0])
    start = plant.encoder_counts()
    run(plant, volts, 2.0)
    assert plant.joint_speeds_rad_s()[WAIST] == 0.0
    assert plant.encoder_counts()[:2] == start[:2]  # no radial or vertical force: the arm joints are untouched
    f = plant.tool_force_xyz_n()
    q = plant.joint_angles_rad()
    jac = tool_jacobian(q[SHOULDER], q[ELBOW], q[WAIST])
    tau = [sum(jac[row][col] * f[row] for row in range(3)) for col in range(3)]  # J^T f: shoulder, elbow, waist
    m = MOTORS[WAIST]
    assert tau[2] < -5.0
    assert abs(m.torque_per_volt_nm * 6.0 + tau[2]) <= m.coulomb_nm * 1.001
    # the penetration tilts the normal off e_psi by penetration / r: a small arm torque, held by friction
    assert abs(tau[0]) < 0.1 * MOTORS[SHOULDER].coulomb_nm and abs(tau[1]) < 0.1 * MOTORS[ELBOW].coulomb_nm
    # the normal force is the spring's: k x penetration (the wall is at rest, so no damper force)
    x, y, _ = plant.tool_point_m()
    penetration = -(math.sin(psi_w) * x - math.cos(psi_w) * y)
    assert math.hypot(*f) == pytest.approx(2.0e4 * penetration, rel=1e-3)
    assert plant.tool_force_n()[2] == pytest.approx(tau[2], rel=1e-9)
