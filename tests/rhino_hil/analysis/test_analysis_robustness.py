"""The singular value test: each curve against its closed form and against python-control."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from rhino_hil.analysis import robustness as rb
from rhino_hil.control import kinematics as kin

W = np.logspace(-2, 3, 300)


def test_curve_a_scalar_is_eq_3_7_with_s_squared_on_the_masses() -> None:
    m, b, k, ke, me = 1.0, 20.0, 100.0, 300.0, 0.1
    one = np.eye(1)
    a = rb.curve_a(m * one, b * one, k * one, ke * one, me * one, W)
    s = 1j * W
    closed = np.abs(((m + me) * s**2 + b * s + k + ke) / (me * s**2 + ke))
    assert a == pytest.approx(closed, rel=1e-10)


def test_curve_a_general_path_equals_diagonal_path() -> None:
    rng = np.random.default_rng(3)
    k = np.diag(rng.uniform(10, 100, 3))
    ke = np.diag([0.0, 500.0, 50.0])
    b = np.diag(rng.uniform(1, 10, 3))
    m = np.eye(3) * 0.5
    me = np.eye(3) * 0.02
    p = np.diag([2.0, 1.0, 0.5])
    fast = rb.curve_a(m, b, k, ke, me, W, p)
    rot = np.array([[1, 1e-12, 0], [0, 1, 0], [0, 0, 1]])  # breaks exact diagonality: the general solver
    slow = rb.curve_a(m, b, k @ rot, ke, me, W, p)
    assert fast == pytest.approx(slow, rel=1e-8)


def test_curve_a_free_directions_impose_nothing() -> None:
    z = np.zeros((2, 2))
    assert np.all(np.isinf(rb.curve_a(z, z, np.eye(2), z, z, W)))
    # chapter 4: M(s) = K^-1, F = K_E: curve A = 1 + k / k_E, flat
    a = rb.curve_a(z, z, np.diag([20.0, 20.0]), np.diag([0.0, 200.0]), z, W)
    assert a == pytest.approx(np.full(W.size, 1 + 20 / 200))


def test_curve_b_one_pole_is_eq_3_8_and_matches_python_control() -> None:
    tau = 0.05
    h = control.tf([1], [tau, 1])
    hw = rb.response(h, W)
    assert rb.curve_b(hw) == pytest.approx(np.abs(tau * 1j * W / (tau * 1j * W + 1)), rel=1e-10)
    hm = control.tf([[[1], [0]], [[0], [1]]], [[[2 * tau, 1], [1]], [[1], [tau, 1]]])
    ours = rb._sigma_max(rb.response(hm, W))
    sv = control.singular_values_response(hm, W)
    assert ours == pytest.approx(np.abs(sv.magnitude[0, 0] if sv.magnitude.ndim == 3 else sv.magnitude[0]), rel=1e-8)


def test_sigma_max_closed_form_2x2_equals_svd() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(500, 2, 2)) + 1j * rng.normal(size=(500, 2, 2))
    assert rb._sigma_max(a) == pytest.approx(np.linalg.svd(a, compute_uv=False)[:, 0], rel=1e-10)


def test_bounds_are_ordered_direct_refined_cond() -> None:
    rng = np.random.default_rng(1)
    hw = np.zeros((W.size, 2, 2), complex)
    hw[:, 0, 0] = 1 / (0.02 * 1j * W + 1)
    hw[:, 1, 1] = 1 / (0.01 * 1j * W + 1)
    jac = np.stack([kin.planar_jacobian(a, a - d) for a, d in rng.uniform([-3, 0.1], [3, 3.0], (20, 2))])
    c = rb.cond(jac)
    direct = rb.direct_norm(hw, jac)
    refined = rb.refined_bound(hw, c)
    cond_b = c[:, None] * rb.curve_b(hw)[None, :]
    assert np.all(direct <= refined + 1e-12)  # eq. 3-23
    assert np.all(direct <= cond_b + 1e-12)  # eq. 3-15
    # eq. 3-26: lambda is the mean for two diagonal channels
    lam = rb._lambda_min_spread(hw)
    assert lam == pytest.approx((hw[:, 0, 0] + hw[:, 1, 1]) / 2)


def test_lambda_three_channels_minimises_the_spread() -> None:
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(40, 3)) + 1j * rng.normal(size=(40, 3))
    hw = np.zeros((40, 3, 3), complex)
    for i in range(3):
        hw[:, i, i] = pts[:, i]
    lam = rb._lambda_min_spread(hw)
    radius = np.max(np.abs(pts - lam[:, None]), axis=1)
    gx, gy = np.meshgrid(np.linspace(-4, 4, 161), np.linspace(-4, 4, 161))
    cand = (gx + 1j * gy).ravel()
    brute = np.min(np.max(np.abs(pts[:, :, None] - cand[None, None, :]), axis=1), axis=1)
    assert np.all(radius <= brute + 1e-9)


def test_scaled_cond_never_worse_and_scaling_invariant() -> None:
    jac = kin.jacobian([2.6, 1.0, 0.0, 0, 0, 0])
    base = float(rb.cond(jac))
    best = float(rb.min_scaled_cond(jac))
    assert 1.0 <= best <= base
    d = np.diag([3.0, 0.2, 7.0])
    assert float(rb.min_scaled_cond(d @ jac)) == pytest.approx(best, rel=1e-3)


def _pi_h() -> control.TransferFunction:
    return control.feedback(control.tf([0.1], [0.1, 1, 0]) * control.tf([40, 40], [1, 0]), 1)


def test_chapter4_boundary_is_one_over_peak_sensitivity_minus_one() -> None:
    h = _pi_h()
    ms = float(np.max(np.abs(1 - np.squeeze(h(1j * np.logspace(-2, 3, 4000))))))
    z = np.zeros((1, 1))
    k = 20.0
    ratio = 1 / (ms - 1)
    w = np.logspace(-2, 3, 4000)
    safe = rb.robustness_test(z, z, k * np.eye(1), 0.99 * ratio * k * np.eye(1), z, h, np.eye(1), w)
    fail = rb.robustness_test(z, z, k * np.eye(1), 1.01 * ratio * k * np.eye(1), z, h, np.eye(1), w)
    assert safe.verdicts["direct"].proven_safe and safe.nominal_stable
    v = fail.verdicts["direct"]
    assert not v.proven_safe and v.fail_omega_rad_s is not None and 1.0 < v.fail_omega_rad_s < 20.0
    assert "not proven" in v.text and "proven safe" in safe.verdicts["cond"].text


def test_callable_and_discrete_h_are_accepted() -> None:
    hd = control.c2d(control.tf([1], [0.05, 1]), 1e-3)
    w = np.logspace(-1, 3, 50)
    hw = rb.response(hd, w)
    assert hw.shape == (50, 1, 1)
    assert hw[:, 0, 0] == pytest.approx(np.squeeze(hd(np.exp(1j * w * 1e-3))))
    with pytest.raises(rb.AnalysisError):
        rb.response(lambda s: np.ones((3, 2)), w)
    with pytest.raises(rb.AnalysisError):
        rb.robustness_test(np.eye(2), np.eye(2), np.eye(2), np.eye(2), np.eye(2), lambda s: 1 / (s + 1), np.eye(3))


def test_nominal_poles_of_the_model_loop() -> None:
    m, b, k, ke, me = 1.0, 2.0, 10.0, 5.0, 0.5
    poles = rb.nominal_poles(m * np.eye(1), b * np.eye(1), k * np.eye(1), ke * np.eye(1), me * np.eye(1))
    assert sorted(poles, key=lambda z: z.imag) == pytest.approx(
        sorted(np.roots([m + me, b, k + ke]), key=lambda z: z.imag)
    )
    assert math.isfinite(rb.frequency_grid_rad_s()[0])
