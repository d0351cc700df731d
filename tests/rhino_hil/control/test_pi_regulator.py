"""The joint PI regulator against the discretised plant g(s) = 0.1 / (s (0.1 s + 1)) (thesis §4.4)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from rhino_hil.control import defaults as td
from rhino_hil.control.regulator import GainError, PIRegulator

T = td.LOOP_PERIOD_S


def _closed_loop(
    plant_factory: type, reg: PIRegulator, target: float, seconds: float, disturbance_v: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    plant = plant_factory(np.zeros(reg.n), disturbance_v=disturbance_v)
    theta = plant.theta.copy()
    out = np.zeros((int(seconds / T), reg.n))
    volts = np.zeros((len(out), reg.n))
    for k in range(len(out)):
        volts[k] = reg.step(target - theta)
        theta = plant.step(volts[k])
        out[k] = theta
    return out, volts


def _continuous_step(kp: float, ki: float, t: np.ndarray) -> np.ndarray:
    """Unit step response of theta/theta_ref for g(s) k(s), k(s) = (kp s + ki)/s, via the state-space exponential."""
    g, tau = td.PLANT_GAIN_RAD_PER_VS, td.MOTOR_TIME_CONSTANT_S
    # states: theta, omega, integral of error; u = kp (1 - theta) + ki q
    a = np.array([[0.0, 1.0, 0.0], [-g * kp / tau, -1.0 / tau, g * ki / tau], [-1.0, 0.0, 0.0]])
    b = np.array([0.0, g * kp / tau, 1.0])
    aug = np.zeros((4, 4))
    aug[:3, :3], aug[:3, 3] = a, b
    return np.array([(scipy.linalg.expm(aug * ti) @ np.array([0, 0, 0, 1.0]))[0] for ti in t])


def test_pi_k4_tracks_the_continuous_thesis_loop_and_its_dominant_pole(plant_factory: type) -> None:
    reg = PIRegulator(n=1)
    step = 0.1  # rad: 4 V at the first sample, inside the 12 V limit (linear)
    out, volts = _closed_loop(plant_factory, reg, step, 6.0)
    assert np.max(np.abs(volts)) < td.VOLTAGE_LIMIT_V
    t = (np.arange(len(out)) + 1) * T
    samples = [200, 500, 1000, 2000, 4000]
    expected = step * _continuous_step(td.PI_KP_V_PER_RAD, td.PI_KI_V_PER_RAD_S, t[samples])
    np.testing.assert_allclose(out[samples, 0], expected, atol=0.01 * step)
    # The slow tail decays with the dominant closed-loop pole (thesis: -1.45 rad/s).
    err = step - out[:, 0]
    i3, i5 = int(3.0 / T), int(5.0 / T)
    slope = np.log(abs(err[i5]) / abs(err[i3])) / (t[i5] - t[i3])
    assert slope == pytest.approx(np.roots([0.1, 1.0, 4.0, 4.0]).real.max(), rel=0.03)
    assert slope == pytest.approx(td.THESIS_PI_POLES_AS_PRINTED[0].real, rel=0.03)
    assert abs(err[-1]) < 0.005 * step  # settles


def test_integral_action_removes_a_friction_like_disturbance(plant_factory: type) -> None:
    # Fig. 4-3: a constant disturbance enters before the plant's integrator.  P-only (k = 2) keeps
    # a steady error d / kp; the PI (k = P = 4) drives it to zero.
    d_v = -1.5
    p_only = PIRegulator(n=1, kp_v_per_rad=td.P_ONLY_KP_V_PER_RAD, ki_v_per_rad_s=0.0)
    out_p, _ = _closed_loop(plant_factory, p_only, 0.2, 3.0, disturbance_v=d_v)
    assert 0.2 - out_p[-1, 0] == pytest.approx(-d_v / td.P_ONLY_KP_V_PER_RAD, rel=0.02)
    out_pi, _ = _closed_loop(plant_factory, PIRegulator(n=1), 0.2, 7.0, disturbance_v=d_v)
    assert abs(0.2 - out_pi[-1, 0]) < 1e-4


def test_p_only_k2_poles_settle_without_overshoot(plant_factory: type) -> None:
    # s^2 + 10 s + 20: real poles -2.76, -7.24 (thesis: -2.8, -7.2): no overshoot.
    reg = PIRegulator(n=1, kp_v_per_rad=td.P_ONLY_KP_V_PER_RAD, ki_v_per_rad_s=0.0)
    out, _ = _closed_loop(plant_factory, reg, 0.1, 4.0)
    assert out[:, 0].max() <= 0.1 + 1e-9
    assert out[-1, 0] == pytest.approx(0.1, rel=1e-3)


def test_anti_windup_limits_overshoot_after_saturation(plant_factory: type) -> None:
    big = 2.0  # rad: saturates 12 V for about 1.6 s
    with_aw, v_aw = _closed_loop(plant_factory, PIRegulator(n=1), big, 7.0)
    without, _ = _closed_loop(plant_factory, PIRegulator(n=1, anti_windup=False), big, 7.0)
    assert np.max(np.abs(v_aw)) == pytest.approx(td.VOLTAGE_LIMIT_V)
    over_aw = with_aw[:, 0].max() - big
    over_no = without[:, 0].max() - big
    assert over_no > 1.0  # the wound-up integral throws the joint far past the target
    assert over_aw < 0.1 * over_no
    assert abs(with_aw[-1, 0] - big) < 0.01


def test_bumpless_gain_change_while_running(plant_factory: type) -> None:
    reg = PIRegulator(n=1)
    plant = plant_factory(np.zeros(1))
    theta = plant.theta.copy()
    volts = []
    for k in range(3000):
        target = 0.2 * k * T  # a ramp keeps a steady tracking error
        if k == 1500:
            e_before = float(reg.last_error_rad[0])
            reg.set_gains(kp_v_per_rad=80.0, ki_v_per_rad_s=20.0)
        volts.append(float(reg.step(np.array([target]) - theta)[0]))
        if k == 1500:
            e_after = float(reg.last_error_rad[0])
        theta = plant.step(np.array([volts[-1]]))
    jump = abs(volts[1500] - volts[1499])
    naive = abs((80.0 - 40.0) * e_before)  # what switching kp without transfer would add
    assert naive > 0.04
    # Bumpless: the step across the change is only what the new gains make of this cycle's new error.
    assert jump <= 80.0 * abs(e_after - e_before) + 20.0 * T * abs(e_after) + 1e-12
    assert jump < 0.05 * naive


def test_per_joint_gain_change_and_reset() -> None:
    reg = PIRegulator(n=3)
    reg.step(np.array([0.1, 0.1, 0.1]))
    before = reg.kp_v_per_rad * reg.last_error_rad + reg.integral_v
    reg.set_gains(kp_v_per_rad=10.0, joint=1)
    np.testing.assert_allclose(reg.kp_v_per_rad, [40.0, 10.0, 40.0])
    np.testing.assert_allclose(reg.kp_v_per_rad * reg.last_error_rad + reg.integral_v, before)
    reg.reset()
    np.testing.assert_array_equal(reg.integral_v, 0.0)
    np.testing.assert_array_equal(reg.step(np.zeros(3)), 0.0)


def test_bad_gains_are_refused() -> None:
    with pytest.raises(GainError):
        PIRegulator(n=2, kp_v_per_rad=[1.0, -1.0])
    with pytest.raises(GainError):
        PIRegulator(n=2, ki_v_per_rad_s=[1.0, 2.0, 3.0])
    with pytest.raises(GainError):
        PIRegulator(n=1).set_gains(kp_v_per_rad=float("nan"))
    with pytest.raises(GainError):
        PIRegulator(n=1).set_gains(kp_v_per_rad=1.0, joint=4)
