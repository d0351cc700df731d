"""Exact sampled-data analysis: our batched state matrices against python-control's c2d and feedback."""

from __future__ import annotations

import control
import numpy as np
import pytest

from rhino_hil.analysis.sampled import SampledLoop, coupling_matrices, zoh_delay
from rhino_hil.control import kinematics as kin

T = 1e-3


def _pc_loop(mu: float, delay_periods: int) -> control.TransferFunction:
    """python-control: ZOH plant, backward-rectangle PI, whole-period delay, negative feedback with gain mu."""
    g = control.c2d(control.tf([0.1], [0.1, 1, 0]), T, "zoh")
    z = control.tf([1, 0], [1], T)
    c = 40 + 40 * T * z / (z - 1)
    delay = control.tf([1], [1] + [0] * delay_periods, T) if delay_periods else 1
    return mu * g * c * delay


@pytest.mark.parametrize("periods", [0, 1, 2])
def test_spectral_radius_matches_python_control_poles(periods: int) -> None:
    loop = SampledLoop(latency_s=periods * T)
    for mu in (1.0, 30.0, 150.0, 400.0):
        ours = float(loop.scalar_radius(np.array([mu]))[0])
        theirs = float(np.max(np.abs(control.poles(control.feedback(_pc_loop(mu, periods), 1)))))
        assert ours == pytest.approx(theirs, rel=1e-7)


def test_tracking_response_matches_python_control() -> None:
    w = np.logspace(-1, 3, 40)
    for periods in (0, 1):
        loop = SampledLoop(latency_s=periods * T)
        h = control.feedback(_pc_loop(1.0, periods), 1)
        assert loop.tracking_response(w) == pytest.approx(np.squeeze(h(np.exp(1j * w * T))), rel=1e-6)


def test_fractional_latency_is_continuous_in_the_delay() -> None:
    _, g0, g1, m = zoh_delay(0.1, 0.1, T, 0.4 * T)
    _, g_full, _, _ = zoh_delay(0.1, 0.1, T, 0.0)
    assert m == 0 and g0 + g1 == pytest.approx(g_full, rel=1e-12)  # the whole input still acts in one period
    mu = np.array([50.0, 150.0, 300.0])
    below = SampledLoop(latency_s=T * (1 - 1e-9)).scalar_radius(mu)
    at = SampledLoop(latency_s=T).scalar_radius(mu)
    assert below == pytest.approx(at, rel=1e-6)
    crit = [SampledLoop(latency_s=f * T).critical_gain() for f in (0.0, 0.3, 1.0)]
    assert crit == sorted(crit, reverse=True)  # more latency, less gain margin


def test_mimo_loop_with_jacobian_equals_scalar_loops_on_task_eigenvalues() -> None:
    loop = SampledLoop(latency_s=0.3e-3)
    jac = kin.jacobian([2.6, 1.0, 0.2, 0, 0, 0])
    k = np.diag([2000.0, 20.0, 180.0])
    p = np.diag([2.0, 1.0, 2.0])
    for ke_z in (10.0, 3e3, 5e3, 1e4):
        ke = np.diag([0.0, ke_z, 0.0])
        n_theta, _ = coupling_matrices(jac, k, ke, p)
        mimo = float(loop.mimo_radius(n_theta[None])[0])
        mu = np.linalg.eigvals(p @ (np.eye(3) + np.linalg.solve(k, ke)))
        scalar = float(np.max(loop.scalar_radius(mu)))
        assert mimo == pytest.approx(scalar, rel=1e-6)


def test_environment_damping_enters_through_omega() -> None:
    loop = SampledLoop()
    jac = kin.jacobian([2.6, 1.0, 0.0, 0, 0, 0])
    k = np.diag([20.0, 20.0, 20.0])
    ke = np.diag([0.0, 4000.0, 0.0])
    be = np.diag([0.0, 30.0, 0.0])
    n_theta, n_b = coupling_matrices(jac, k, ke, None, be)
    assert n_b is not None
    mimo = float(loop.mimo_radius(n_theta[None], n_b[None])[0])
    scalar = float(loop.scalar_radius(np.array([1 + 4000 / 20]), np.array([30 / 20]))[0])
    assert mimo == pytest.approx(scalar, rel=1e-6)


def test_continuous_poles_match_python_control() -> None:
    loop = SampledLoop()
    g = control.tf([0.1], [0.1, 1, 0])
    c = control.tf([40, 40], [1, 0])
    for mu in (1.0, 50.0):
        theirs = np.sort_complex(control.poles(control.feedback(mu * g * c, 1)))
        ours = np.sort_complex(loop.continuous_poles(np.array([mu]))[0])
        assert ours == pytest.approx(theirs, rel=1e-8)


def test_backdrive_model_reduces_to_the_thesis_model_for_stiff_motors() -> None:
    jac = kin.jacobian([2.6, 1.0, 0.0, 0, 0, 0])
    k = np.diag([200.0, 20.0, 180.0])[None].repeat(3, axis=0)
    ke = np.zeros((3, 3, 3))
    ke[:, 0, 0] = [1e3, 6e4, 1e6]
    p = np.diag([2.0, 1.0, 2.0])
    thesis = SampledLoop(latency_s=0.3e-3)
    n_theta, _ = coupling_matrices(jac, k, ke, p)
    stiff = SampledLoop(latency_s=0.3e-3, joint_damping_nms_per_rad=1e9).backdrive_radius(jac, k, ke, p)
    assert stiff == pytest.approx(thesis.mimo_radius(n_theta), rel=1e-9)
    real = SampledLoop(latency_s=0.3e-3, joint_damping_nms_per_rad=12.19).backdrive_radius(jac, k, ke, p)
    assert real == pytest.approx(thesis.mimo_radius(n_theta), abs=5e-3)  # J^T f matters little
