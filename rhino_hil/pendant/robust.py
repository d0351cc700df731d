"""The pendant's robustness line: is the current compliance proven safe on a stated surface?

This runs the singular value test of thesis chapter 3
(:func:`rhino_hil.analysis.robustness.robustness_test`) in the pendant's process,
never in the loop, for the gains the host reports, the arm's current configuration,
and an environment of stiffness ``K_E`` along one task axis (a table or a wall: a
spring along the surface normal, free along the surface, eq. 3-10 with ``M_E = 0``).
The tracking loop ``H(s)`` is each joint's PI regulator closed around the motor,
``H = g k / (1 + g k)`` with ``g(s) = 0.1 / (s (0.1 s + 1))`` rad/V and
``k(s) = 40 (s + 1) / s`` V/rad (DESIGN.md 1, thesis eq. 4-4 and §4.4).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["RIGID_STIFFNESS_N_M", "RobustnessLine", "check_robustness", "regulator_closed_loop"]

RIGID_STIFFNESS_N_M = 1.0e9
"""Stand-in for K = inf (a rigid axis, x_d = r) inside the test: no measurable compliance."""


@dataclass(frozen=True, slots=True)
class RobustnessLine:
    """The verdict shown under the compliance settings.

    Attributes
    ----------
    proven_safe
        True if the exact form of the test (eq. 3-11) holds at every frequency; None if it does not apply.
    text
        One line for the pendant.
    """

    proven_safe: bool | None
    text: str


def regulator_closed_loop(s: np.ndarray) -> np.ndarray:
    """``H(s)`` of one joint, as the analysis defines it (:func:`rhino_hil.analysis.thesis.joint_tracking_response`)."""
    from rhino_hil.analysis.thesis import joint_tracking_response  # python-control on first use, off the UI path

    return joint_tracking_response(s)


def check_robustness(
    gains: Mapping[str, Mapping[str, float]],
    axes: Sequence[str],
    compliant: Sequence[str],
    joint_rad: Sequence[float],
    frame: str,
    env_stiffness_n_m: float,
    env_axis: str = "z",
    impedance_on: bool = True,
) -> RobustnessLine:
    """Run the chapter-3 test for the current settings.

    Parameters
    ----------
    gains
        ``{axis: {stiffness, damping, mass, p_gain}}`` as the host reports them (N/m, N s/m, kg).
    axes
        Task axes in frame order.
    compliant
        Axes on which the reference model is compliant; the others are rigid.
    joint_rad
        Current joint angles in rad, motor order (the Jacobian is taken there).
    frame
        ``cylindrical`` or ``cartesian``.
    env_stiffness_n_m
        Stated environment stiffness along ``env_axis`` in N/m.
    env_axis
        Surface normal axis (``z``: a table).
    impedance_on
        With impedance off the force loop is open and the test does not apply.
    """
    if not impedance_on:
        return RobustnessLine(None, "impedance off: stiff position control, no force feedback to destabilise")
    try:
        from rhino_hil.analysis.robustness import robustness_test
        from rhino_hil.control.kinematics import jacobian
    except ImportError as exc:
        return RobustnessLine(None, f"robustness test unavailable ({exc})")
    n = len(axes)
    if env_axis not in axes:
        return RobustnessLine(None, f"axis {env_axis!r} is not an axis of the {frame} frame")
    k = np.zeros(n)
    b = np.zeros(n)
    m = np.zeros(n)
    p = np.ones(n)
    for i, axis in enumerate(axes):
        g = gains.get(axis, {})
        stiff = float(g.get("stiffness", math.inf))
        if axis not in compliant or not math.isfinite(stiff):
            stiff = RIGID_STIFFNESS_N_M
        k[i] = stiff
        b[i] = float(g.get("damping", 0.0))
        m[i] = float(g.get("mass", 0.0))
        p[i] = float(g.get("p_gain", 1.0))
    k_e = np.zeros((n, n))
    k_e[axes.index(env_axis), axes.index(env_axis)] = env_stiffness_n_m
    theta = list(joint_rad[:3]) + [0.0] * max(0, 3 - len(joint_rad))
    if not all(math.isfinite(t) for t in theta):
        return RobustnessLine(None, "no joint angles yet")
    jac = jacobian(theta, frame)
    try:
        result = robustness_test(np.diag(m), np.diag(b), np.diag(k), k_e, np.zeros((n, n)),
                                 regulator_closed_loop, jac, p_task=np.diag(p))
    except Exception as exc:  # an analysis error is shown, never allowed to take the pendant down
        return RobustnessLine(None, f"robustness test failed: {type(exc).__name__}: {exc}")
    direct = result.verdicts["direct"]
    cond_v = result.verdicts["cond"]
    where = f"K_E = {env_stiffness_n_m:g} N/m on {env_axis}"
    if not result.nominal_stable:
        return RobustnessLine(False, f"NOT proven for {where}: the nominal loop (H = I) is unstable")
    if direct.proven_safe:
        extra = "" if cond_v.proven_safe else "; the cond(J) bound (eq. 3-16) alone does not prove it"
        return RobustnessLine(True, f"PROVEN SAFE for {where} (eq. 3-11, margin x{direct.margin:.3g}{extra})")
    return RobustnessLine(
        False,
        f"NOT proven for {where}: fails at {direct.fail_omega_rad_s:.3g} rad/s (eq. 3-11; not proof of instability)",
    )
