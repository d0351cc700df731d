"""The thesis numbers in thesis_defaults, recomputed from first principles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rhino_hil.control import defaults as td


def test_physical_pi_gains_reproduce_the_normalised_thesis_loop() -> None:
    # k(s) g(s) with g = 0.1 / (s (0.1 s + 1)) and k(s) = 40 (s + 1)/s equals 4 (s + 1) / (s^2 (0.1 s + 1)).
    assert math.isclose(td.PI_KP_V_PER_RAD * td.PLANT_GAIN_RAD_PER_VS, td.NORMALISED_PI_K)
    assert math.isclose(td.PI_KI_V_PER_RAD_S / td.PI_KP_V_PER_RAD, td.NORMALISED_PI_ZERO_RAD_S)
    assert math.isclose(td.P_ONLY_KP_V_PER_RAD * td.PLANT_GAIN_RAD_PER_VS, td.NORMALISED_P_ONLY_K)


def test_printed_closed_loop_poles_agree_with_the_recomputed_ones() -> None:
    tau, k = td.MOTOR_TIME_CONSTANT_S, td.NORMALISED_PI_K
    # s^2 (tau s + 1) + k (s + z) = 0
    pi_poles = np.sort_complex(np.roots([tau, 1.0, k, k * td.NORMALISED_PI_ZERO_RAD_S]))
    printed = np.sort_complex(np.array(td.THESIS_PI_POLES_AS_PRINTED))
    np.testing.assert_allclose(pi_poles, printed, atol=0.01)  # -1.449, -4.276 +- 3.055j
    p_poles = np.sort(np.roots([tau, 1.0, td.NORMALISED_P_ONLY_K]).real)
    np.testing.assert_allclose(p_poles, [-5 - math.sqrt(5), -5 + math.sqrt(5)])
    np.testing.assert_allclose(p_poles, sorted(td.THESIS_P_ONLY_POLES_AS_PRINTED), atol=0.05)


def test_force_limits_sit_below_load_cell_saturation() -> None:
    for rng in td.CELL_RANGE_G:
        assert td.FORCE_LIMIT_FRACTION * rng < td.CELL_SATURATION_FRACTION * rng
    assert td.TOOL_FORCE_LIMIT_G < 500.0  # the z/x range: a crushed pen trips before 500 g
    assert td.TOOL_FORCE_LIMIT_G > 200.0  # and writing forces (up to 200 g) never do
    # Saturation in counts fits the i16 ADC word.
    for rng, cpg in zip(td.CELL_RANGE_G, td.CELL_COUNTS_PER_G, strict=True):
        assert td.CELL_SATURATION_FRACTION * rng * cpg < 32767


def test_writing_preset_is_compliant_vertically_and_stiff_laterally() -> None:
    r, z, psi = td.PRESETS["writing"]["cylindrical"]
    x, y, zc = td.PRESETS["writing"]["cartesian"]
    assert z.stiffness == zc.stiffness < r.stiffness == x.stiffness == y.stiffness
    # Tangential stiffness at the writing radius equals the radial one: K_psi = K_t r^2.
    assert psi.stiffness / td.WRITING_RADIUS_M**2 == pytest.approx(r.stiffness)
    # §4.5: P "small" (the design value 1) in the compliant direction, "large" (2) elsewhere.
    assert (r.p_gain, z.p_gain, psi.p_gain) == (2.0, 1.0, 2.0)
    # 2 in of table uncertainty plus the 0.5 in pad (63.5 mm) with a 10 mm preload stays in 10-200 g.
    grams_per_m = z.stiffness / 9.80665e-3
    assert grams_per_m * 0.010 >= 10.0 and grams_per_m * (0.010 + 0.0635) <= 200.0


def test_geometry_and_period() -> None:
    assert math.isclose(td.LINK_LENGTH_M, 9 * 0.0254)
    assert td.LOOP_PERIOD_S == 1e-3
    assert len(td.JOINT_SOFT_LOWER_RAD) == len(td.JOINT_SOFT_UPPER_RAD) == td.N_JOINTS
    assert all(lo < hi for lo, hi in zip(td.JOINT_SOFT_LOWER_RAD, td.JOINT_SOFT_UPPER_RAD, strict=True))


def test_printed_phase_margin_agrees_with_the_recomputed_one() -> None:
    # L(jw) = k (jw + z) / ((jw)^2 (tau jw + 1)); find the crossover on a fine grid, then the margin.
    w = np.logspace(-1, 2, 200001)
    s = 1j * w
    k, z, tau = td.NORMALISED_PI_K, td.NORMALISED_PI_ZERO_RAD_S, td.MOTOR_TIME_CONSTANT_S
    loop = k * (s + z) / (s**2 * (tau * s + 1))
    i = int(np.argmin(np.abs(np.abs(loop) - 1.0)))
    margin_deg = 180.0 + math.degrees(np.angle(loop[i]))
    assert w[i] == pytest.approx(3.85, abs=0.02)
    assert margin_deg == pytest.approx(td.THESIS_PHASE_MARGIN_DEG_AS_PRINTED, abs=0.5)  # 54.3 deg
