"""The reference model of eq. 2-29: exact discretisation, the stiffness-only case, bumpless changes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from rhino_hil.control import defaults as td
from rhino_hil.control.defaults import AxisImpedance
from rhino_hil.control.reference_model import ReferenceModel, axis_model
from rhino_hil.control.regulator import GainError

T = td.LOOP_PERIOD_S
RIGID = AxisImpedance(math.inf)


def test_second_order_step_matches_the_analytic_solution_at_sample_instants() -> None:
    m, b, k = 0.5, 3.0, 200.0  # wn = 20 rad/s, zeta = 0.15: underdamped
    r, f = 0.02, 1.5  # step in reference and force at t = 0
    model = ReferenceModel([AxisImpedance(k, b, m), RIGID, RIGID], T)
    model.reset([0.0, 0.0, 0.0])
    wn, zeta = math.sqrt(k / m), b / (2.0 * math.sqrt(k * m))
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    x_ss = r + f / k
    for n in range(1, 801):
        x = model.step([r, 0.0, 0.0], [f, 0.0, 0.0])[0]
        t = n * T
        exact = x_ss * (
            1.0 - math.exp(-zeta * wn * t) * (math.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t))
        )
        assert x == pytest.approx(exact, abs=1e-12), n
    v_exact = x_ss * wn / math.sqrt(1 - zeta**2) * math.exp(-zeta * wn * t) * math.sin(wd * t)
    assert model.v_d[0] == pytest.approx(v_exact, abs=1e-10)


def test_first_order_and_pure_damper_cases_are_exact() -> None:
    # M = 0, B > 0: B x' + K (x - r) = f.
    model = ReferenceModel([AxisImpedance(40.0, damping=10.0), AxisImpedance(0.0, damping=20.0), RIGID], T)
    model.reset([0.0, 0.0, 0.0])
    assert model.kinds == ("first", "first", "rigid")
    r, f = 0.01, 0.4
    for n in range(1, 301):
        x = model.step([r, 5.0, 0.0], [f, 2.0, 0.0])
        t = n * T
        assert x[0] == pytest.approx((r + f / 40.0) * (1.0 - math.exp(-40.0 / 10.0 * t)), abs=1e-13)
        assert x[1] == pytest.approx(2.0 / 20.0 * t, abs=1e-13)  # generalized damper: x' = f / B, r ignored
    assert model.v_d[1] == pytest.approx(0.1)


def test_stiffness_only_equals_k_inverse_f_every_cycle() -> None:
    k = np.array([2000.0, 20.0, 180.0])
    model = ReferenceModel([AxisImpedance(float(v)) for v in k], T)
    model.reset([0.3, 0.05, 0.1])
    assert model.kinds == ("static",) * 3
    rng = np.random.default_rng(1)
    for _ in range(50):
        r, f = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(model.step(r, f), r + f / k, rtol=0, atol=1e-15)  # eq. 4-2
    np.testing.assert_array_equal(model.v_d, 0.0)


def test_impedance_off_is_position_control_and_toggles_continuously() -> None:
    model = ReferenceModel([AxisImpedance(20.0)] * 3, T, enabled=False)
    model.reset([0.0, 0.0, 0.0])
    np.testing.assert_array_equal(model.step([0.1, 0.2, 0.3], [5.0, 5.0, 5.0]), [0.1, 0.2, 0.3])
    model.set_enabled(True)
    first = model.step([0.1, 0.2, 0.3], [5.0, 5.0, 5.0])
    # x_d does not jump by f / K = 0.25 m; it blends in with tau = REFERENCE_BUMPLESS_TAU_S.
    np.testing.assert_allclose(first, [0.1, 0.2, 0.3], atol=0.25 * T / td.REFERENCE_BUMPLESS_TAU_S * 1.01)
    for _ in range(int(10 * td.REFERENCE_BUMPLESS_TAU_S / T)):
        x = model.step([0.1, 0.2, 0.3], [5.0, 5.0, 5.0])
    np.testing.assert_allclose(x, np.array([0.1, 0.2, 0.3]) + 0.25, atol=0.25 * math.exp(-9.9))
    model.set_enabled(False)
    after = model.step([0.1, 0.2, 0.3], [5.0, 5.0, 5.0])
    assert np.max(np.abs(after - x)) < 0.25 * 2 * T / td.REFERENCE_BUMPLESS_TAU_S


def test_gain_changes_keep_x_d_continuous() -> None:
    model = ReferenceModel([AxisImpedance(100.0, 20.0, 1.0), AxisImpedance(50.0), RIGID], T)
    model.reset([0.0, 0.0, 0.0])
    r, f = [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]
    for _ in range(2000):
        prev = model.step(r, f)
    # dynamic -> static, static -> other K, rigid -> dynamic, all at once and then one by one
    model.set_axis(0, mass=0.0, damping=0.0, stiffness=10.0)
    model.set_axis(1, stiffness=5.0)
    model.set_axis(2, stiffness=10.0, damping=5.0)
    nxt = model.step(r, f)
    assert np.max(np.abs(nxt - prev)) < 0.01 * 0.2  # << the 0.1-0.2 m a naive switch would jump
    for _ in range(6000):  # 12 time constants of the slowest (first-order, K/B = 2/s) axis
        x = model.step(r, f)
    np.testing.assert_allclose(x, [0.1, 0.2, 0.1], rtol=1e-4)  # new laws reached
    assert model.gains[1] == AxisImpedance(5.0)


def test_expm_is_never_called_per_cycle(monkeypatch: pytest.MonkeyPatch) -> None:
    model = ReferenceModel([AxisImpedance(100.0, 20.0, 1.0), AxisImpedance(10.0, damping=1.0), AxisImpedance(5.0)], T)
    model.reset([0.0, 0.0, 0.0])

    def forbidden(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("expm called in the cycle")

    monkeypatch.setattr(scipy.linalg, "expm", forbidden)
    for _ in range(10):
        model.step([0.1, 0.1, 0.1], [0.0, 0.0, 0.0])
    with pytest.raises(AssertionError):
        model.set_axis(0, mass=2.0)  # a new parameter set does need it


def test_reset_in_contact_starts_at_the_given_pose() -> None:
    model = ReferenceModel([AxisImpedance(20.0)] * 3, T)
    model.reset([0.3, 0.0, 0.0], r=[0.3, 0.0, 0.0], f=[0.0, 1.0, 0.0])
    x = model.step([0.3, 0.0, 0.0], [0.0, 1.0, 0.0])
    assert x[1] == pytest.approx(0.05 * (1 - math.exp(-T / td.REFERENCE_BUMPLESS_TAU_S)), rel=1e-9)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(GainError):
        axis_model(AxisImpedance(0.0), T)  # M = B = K = 0: x_d undefined
    with pytest.raises(GainError):
        axis_model(AxisImpedance(-1.0), T)
    with pytest.raises(GainError):
        axis_model(AxisImpedance(1.0, damping=math.inf), T)
    with pytest.raises(GainError):
        ReferenceModel([RIGID, RIGID], T)
    with pytest.raises(GainError):
        ReferenceModel().set_axis(3, stiffness=1.0)


def test_every_preset_discretises_in_both_frames() -> None:
    for name, frames in td.PRESETS.items():
        for frame, axes in frames.items():
            kinds = [axis_model(a, T).kind for a in axes]
            assert len(kinds) == 3, (name, frame)
    assert [axis_model(a, T).kind for a in td.PRESETS["writing"]["cylindrical"]] == ["static"] * 3
    assert [axis_model(a, T).kind for a in td.PRESETS["free"]["cartesian"]] == ["first"] * 3
    assert [axis_model(a, T).kind for a in td.PRESETS["stiff"]["cartesian"]] == ["rigid"] * 3
