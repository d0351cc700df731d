"""The compliance tab's verdict line (rhino_hil.pendant.robust) against the chapter-3 test itself."""

from __future__ import annotations

import math

import numpy as np

from rhino_hil.analysis.robustness import robustness_test
from rhino_hil.control.defaults import PRESETS
from rhino_hil.control.kinematics import jacobian
from rhino_hil.pendant.robust import check_robustness, regulator_closed_loop

AXES = ("r", "z", "psi")
THETA = [2.5, 0.35, 0.0]  # the virtual Rhino's power-up pose (elbow, shoulder, waist)


def gains(preset: str) -> dict[str, dict[str, float]]:
    return {
        a: {"stiffness": g.stiffness, "damping": g.damping, "mass": g.mass, "p_gain": g.p_gain}
        for a, g in zip(AXES, PRESETS[preset]["cylindrical"], strict=True)
    }


def test_regulator_closed_loop_is_unity_at_dc_and_rolls_off() -> None:
    h = regulator_closed_loop(1j * np.array([1e-4, 1e3]))
    assert abs(h[0] - 1.0) < 1e-6  # integral action: no static error
    assert abs(h[1]) < 0.05  # far above the loop's bandwidth


def test_line_agrees_with_the_library_test() -> None:
    g = gains("writing")
    for k_e in (1.0, 1e4):
        line = check_robustness(g, AXES, ("z",), THETA, "cylindrical", k_e)
        k = np.diag([1e9, g["z"]["stiffness"], 1e9])  # r and psi rigid (not compliant)
        k_env = np.diag([0.0, k_e, 0.0])
        zero = np.zeros((3, 3))
        p = np.diag([g[a]["p_gain"] for a in AXES])
        ref = robustness_test(zero, zero, k, k_env, zero, regulator_closed_loop, jacobian(THETA, "cylindrical"),
                              p_task=p)
        assert line.proven_safe is ref.verdicts["direct"].proven_safe, line.text
        assert f"K_E = {k_e:g} N/m on z" in line.text


def test_rigid_axes_are_proven_and_impedance_off_needs_no_proof() -> None:
    stiff = gains("stiff")
    assert all(math.isinf(v["stiffness"]) for v in stiff.values())
    assert check_robustness(stiff, AXES, (), THETA, "cylindrical", 1e5).proven_safe is True
    off = check_robustness(gains("writing"), AXES, ("z",), THETA, "cylindrical", 1e5, impedance_on=False)
    assert off.proven_safe is None and "impedance off" in off.text
    bad = check_robustness(gains("writing"), AXES, ("z",), THETA, "cylindrical", 1e5, env_axis="x")
    assert bad.proven_safe is None
