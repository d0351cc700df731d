"""Every quantitative claim of thesis chapters 2-4, as printed ("thesis says") and recomputed.

The printed values are the constants of this module, each beside its equation, table or
figure; the controller's own defaults (plant, compensator, the printed poles and phase
margin) come from :mod:`rhino_hil.control.defaults`.  :func:`thesis_report` recomputes each
claim from first principles (numpy, with python-control where it fits) and says whether
the two agree; where they do not it keeps the printed value and names the cause.

Table 3-1 was transcribed from the text copy of the thesis, in which some cells are
illegible (``None`` here: those cells are not invented).  Its sigma_max column is too
garbled to align, so only alpha, sigma_min and cond are transcribed; sigma_max is
recomputed from the printed closed form (eq. 3-21) instead.
"""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np

from rhino_hil.analysis.robustness import direct_norm
from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin

__all__ = [
    "BANDWIDTH_LIMIT_PRINTED_RAD_S",
    "BOUND_3_37_COND_COEF_PRINTED",
    "BOUND_3_37_LAMBDA_PRINTED",
    "D_MAX_PRINTED",
    "NEAR_ORIGIN_COND_PRINTED",
    "NEAR_ORIGIN_R_PRINTED",
    "TABLE_3_1_ALPHA_DEG",
    "TABLE_3_1_COND_PRINTED",
    "TABLE_3_1_SIGMA_MIN_PRINTED",
    "closed_loop_poles",
    "format_report",
    "joint_tracking_response",
    "motor_tf",
    "pi_tf",
    "sigma_closed_form_correct",
    "sigma_closed_form_printed",
    "table_3_1",
    "thesis_report",
]

# ----------------------------------------------------------------------- thesis says

TABLE_3_1_ALPHA_DEG: tuple[float, ...] = (0, 1, 2, 3, 4, 5, *range(10, 95, 5))
"""Rows of Table 3-1 (§3.4): alpha = phi1 - phi2 in degrees."""

TABLE_3_1_COND_PRINTED: tuple[float | None, ...] = (
    None, 229.2, 114.6, 76.42, 57.32, 45.87, 22.99, 15.39, 11.61, 9.36, 7.83,
    None, 6.06, 5.47, 5.02, None, 4.39, 4.17, 4.01, 3.88, None, None, 3.73,
)  # fmt: skip
"""cond(J(alpha)) column of Table 3-1 as printed; None where the text copy is illegible (alpha 0 is
presumably infinite; alpha 35, 55, 80, 85 are missing in the copy)."""

TABLE_3_1_SIGMA_MIN_PRINTED: tuple[float | None, ...] = (
    0.0, 0.0062, 0.0123, 0.0185, 0.0247, 0.0308, 0.0615, 0.0917, 0.1214, 0.1503, 0.1782,
    None, 0.2303, 0.2541, 0.2762, 0.2962, 0.3140, 0.3295, 0.3424, 0.3526, None, None, 0.3660,
)  # fmt: skip
"""sigma_min[J(alpha)] column of Table 3-1 as printed (d = 1); None where illegible."""

NEAR_ORIGIN_R_PRINTED = 0.17
"""§3.4: "if we allow the end-effector ... to come to within 0.17 units of the origin" (d = 1)."""

NEAR_ORIGIN_COND_PRINTED = 23.0
"""§3.4: "... the condition number of J could reach 23.0" (Table 3-1, alpha = 10, r(170) = 0.1743)."""

D_MAX_PRINTED = 1.0 / 3.0
"""Eq. 3-35: |d| = |h1(jw) - h2(jw)| = 1/3 at w = 1/(tau sqrt 2), for h1 = 1/(2 tau s + 1), h2 = 1/(tau s + 1)."""

BOUND_3_37_LAMBDA_PRINTED = math.sqrt(2.0)
"""Eq. 3-37: |(h1 + h2)/2 - 1| <= sqrt(2) ("approximate; the actual upper bound will be smaller")."""

BOUND_3_37_COND_COEF_PRINTED = 1.0 / 6.0
"""Eq. 3-37: ||J(H - I)J^-1|| <= sqrt(2) + (1/6) cond(J)."""

BANDWIDTH_LIMIT_PRINTED_RAD_S = 5.0
"""§4.4, Fig. 4-5: with k(s) = k "the bandwidth [does] not increase past 5 rad/sec"."""

_ALPHA_GRID = np.radians(np.linspace(0.0, 180.0, 3601))


def motor_tf() -> Any:
    """Normalised motor g(s) = 1 / (s (0.1 s + 1)) (eq. 4-4 with k = 1) as a python-control TF."""
    return control.tf([1.0], [td.MOTOR_TIME_CONSTANT_S, 1.0, 0.0])


def pi_tf(k: float = td.NORMALISED_PI_K, zero_rad_s: float = td.NORMALISED_PI_ZERO_RAD_S) -> Any:
    """Compensator k(s) = (k s + P)/s with P = k * zero (eq. 4-6)."""
    return control.tf([k, k * zero_rad_s], [1.0, 0.0])


def joint_tracking_response(s: Any) -> np.ndarray:
    """``H(s)`` of one joint: the thesis PI regulator closed around the motor, in physical units.

    ``H = g k / (1 + g k)`` with ``g(s) = 0.1 / (s (0.1 s + 1))`` rad/V and ``k(s) = 40 (s + 1) / s``
    V/rad (eq. 4-4, §4.4, DESIGN.md 1), evaluated in closed form at each ``s`` (rad/s, complex).
    The one definition of the tracking loop: the robustness test, ``analyze robustness --h pi``
    and the pendant's robustness line all use it.
    """
    s = np.asarray(s, dtype=complex)
    g = td.PLANT_GAIN_RAD_PER_VS / (s * (td.MOTOR_TIME_CONSTANT_S * s + 1.0))
    k = (td.PI_KP_V_PER_RAD * s + td.PI_KI_V_PER_RAD_S) / s
    gk = g * k
    return np.asarray(gk / (1.0 + gk), dtype=complex)


def closed_loop_poles(loop: Any, sign: int = -1) -> np.ndarray:
    """Poles of ``L / (1 - sign L)``: roots of ``den - sign num`` (negative feedback for sign = -1)."""
    num = np.atleast_1d(np.squeeze(loop.num[0][0]))
    den = np.atleast_1d(np.squeeze(loop.den[0][0]))
    n = max(num.size, den.size)
    poly = np.pad(den, (n - den.size, 0)) - sign * np.pad(num, (n - num.size, 0))
    return np.sort_complex(np.roots(poly))


def _pairs(z: np.ndarray) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in z]


def _agree(computed: float, printed: float, decimals: int) -> bool:
    """Agreement to the printed precision: within one unit of the last printed digit."""
    return abs(computed - printed) <= 10.0 ** (-decimals) + 1e-12


def sigma_closed_form_printed(alpha_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 3-21 and 3-20 as printed: ``[(2 +- sqrt(3 + cos^2 alpha)) / 2]^(1/2)`` (sigma_max, sigma_min)."""
    c2 = np.cos(alpha_rad) ** 2
    root = np.sqrt(3.0 + c2)
    return np.sqrt((2.0 + root) / 2.0), np.sqrt(np.clip((2.0 - root) / 2.0, 0.0, None))


def sigma_closed_form_correct(alpha_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Square roots of the eigenvalues of eq. 3-19, ``1 +- |cos alpha|``: ``[(2 +- sqrt(4 cos^2 alpha)) / 2]^(1/2)``."""
    c = np.abs(np.cos(alpha_rad))
    return np.sqrt(1.0 + c), np.sqrt(np.clip(1.0 - c, 0.0, None))


def _jacobian_sv(alpha_rad: np.ndarray, phi1_rad: float = 0.3) -> np.ndarray:
    """Singular values of eq. 2-9 (d = 1) at phi2 = phi1 - alpha, by SVD, shape (n, 2)."""
    jac = np.stack([kin.planar_jacobian(phi1_rad, phi1_rad - a) for a in alpha_rad])
    return np.linalg.svd(jac, compute_uv=False)


def table_3_1() -> list[dict[str, Any]]:
    """Table 3-1, every row: printed, the printed closed forms, the Jacobian's SVD and the correct closed form."""
    alpha = np.radians(np.asarray(TABLE_3_1_ALPHA_DEG, dtype=float))
    sv = _jacobian_sv(alpha)
    pmax, pmin = sigma_closed_form_printed(alpha)
    cmax, cmin = sigma_closed_form_correct(alpha)
    rows = []
    for i, a in enumerate(TABLE_3_1_ALPHA_DEG):
        smax, smin = float(sv[i, 0]), float(sv[i, 1])
        cond_c = smax / smin if smin > 1e-12 else math.inf
        cond_p = float(pmax[i] / pmin[i]) if pmin[i] > 1e-12 else math.inf
        printed = TABLE_3_1_COND_PRINTED[i]
        rows.append(
            {
                "alpha_deg": float(a),
                "r_alpha": 2.0 * math.cos(math.radians(a) / 2.0),
                "r_180_minus_alpha": 2.0 * math.sin(math.radians(a) / 2.0),
                "cond_thesis": printed,
                "sigma_min_thesis": TABLE_3_1_SIGMA_MIN_PRINTED[i],
                "sigma_max_eq_3_21": float(pmax[i]),
                "sigma_min_eq_3_20": float(pmin[i]),
                "cond_eq_3_20_21": cond_p,
                "sigma_max_computed": smax,
                "sigma_min_computed": smin,
                "cond_computed": cond_c,
                "sigma_max_correct_form": float(cmax[i]),
                "sigma_min_correct_form": float(cmin[i]),
                "thesis_matches_printed_forms": (
                    None if printed is None else _agree(cond_p, printed, 1 if printed > 10 else 2)
                ),
                "thesis_matches_jacobian": None if printed is None else bool(abs(cond_c - printed) < 0.01 * printed),
            }
        )
    return rows


def _chapter4() -> dict[str, Any]:
    g = motor_tf()
    # Fig. 4-5: k(s) = k; poles at k = 2 and the bandwidth limit
    poles_p = closed_loop_poles(td.NORMALISED_P_ONLY_K * g)
    rl_p = control.root_locus_map(g, gains=np.linspace(0.0, 50.0, 501))
    slowest = np.min(np.abs(rl_p.loci.real), axis=1)  # decay rate of the slowest pole per gain
    tau = td.MOTOR_TIME_CONSTANT_S
    k_break = 1.0 / (4.0 * tau)  # discriminant of tau s^2 + s + k = 0
    bw = {
        f"{k:g}": float(control.bandwidth(control.feedback(k * g, 1)))
        for k in (td.NORMALISED_P_ONLY_K, k_break, 10.0, 50.0)
    }
    # Fig. 4-6 / 4-7: PI with the zero at -1, k = 4
    loop = pi_tf() * g
    poles_pi = closed_loop_poles(loop)
    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(loop)
    # eq. 3-4 sign: H = GK (I - GK)^-1 (as printed first) versus GK (I + GK)^-1 (§3.4)
    poles_minus = closed_loop_poles(loop, sign=+1)
    h_minus_dc = float(np.real(control.minreal(loop / (1 - loop), verbose=False)(1e-9j)))
    h_plus_dc = float(np.real(control.feedback(loop, 1)(1e-9j)))
    return {
        "poles_p_k2": _pairs(poles_p),
        "poles_p_k2_thesis": [[p, 0.0] for p in td.THESIS_P_ONLY_POLES_AS_PRINTED],
        "poles_p_k2_agree": all(
            _agree(float(c.real), p, 1)
            for c, p in zip(sorted(poles_p.real), sorted(td.THESIS_P_ONLY_POLES_AS_PRINTED), strict=True)
        ),
        "bandwidth": {
            "thesis_rad_s": BANDWIDTH_LIMIT_PRINTED_RAD_S,
            "max_slowest_pole_decay_rad_s": float(np.max(slowest)),
            "breakaway_gain": k_break,
            "breakaway_point_rad_s": -1.0 / (2.0 * tau),
            "closed_loop_3db_bandwidth_rad_s_by_gain": bw,
            "note": (
                "True of the real part: past the breakaway (k = 2.5, s = -5) the poles move vertically, so no pole "
                "decays faster than 1/(2 tau) = 5 rad/s and one-pole roll-off is lost. The -3 dB bandwidth of the "
                "closed loop itself keeps growing with k (resonant, like sqrt(10 k))."
            ),
        },
        "poles_pi_k4": _pairs(poles_pi),
        "poles_pi_k4_thesis": _pairs(np.asarray(td.THESIS_PI_POLES_AS_PRINTED)),
        "poles_pi_k4_agree": all(
            _agree(float(c.real), p.real, 2) and _agree(abs(float(c.imag)), abs(p.imag), 2)
            for c, p in zip(
                sorted(poles_pi, key=lambda v: (v.real, v.imag)),
                sorted(td.THESIS_PI_POLES_AS_PRINTED, key=lambda v: (v.real, v.imag)),
                strict=True,
            )
        ),
        "phase_margin_deg": float(pm),
        "phase_margin_thesis_deg": td.THESIS_PHASE_MARGIN_DEG_AS_PRINTED,
        "phase_margin_agree": _agree(float(pm), td.THESIS_PHASE_MARGIN_DEG_AS_PRINTED, 0),
        "gain_crossover_rad_s": float(wgc),
        "gain_margin": None if not np.isfinite(gm) else float(gm),
        "phase_crossover_rad_s": None if not np.isfinite(wpc) else float(wpc),
        "eq_3_4_sign": {
            "poles_with_minus_sign": _pairs(poles_minus),
            "h_dc_with_minus_sign": h_minus_dc,
            "h_dc_with_plus_sign": h_plus_dc,
            "note": (
                "Eq. 3-4 prints H = GK (I - GK)^-1; §3.4 uses GK (I + GK)^-1. With the minus sign H(0) = -1 (not I, "
                "contradicting 'H should look like the identity at low frequencies') and H is unstable; the plus "
                "sign (negative feedback) is right."
            ),
        },
    }


def _chapter2_3() -> dict[str, Any]:
    rng = np.random.default_rng(0)
    phi = rng.uniform(-math.pi, math.pi, size=(2000, 2))
    d = td.LINK_LENGTH_M
    det_num = np.array([np.linalg.det(kin.planar_jacobian(a, b, d)) for a, b in phi])
    det_d2 = d * d * np.sin(phi[:, 0] - phi[:, 1])
    det_d1 = d * np.sin(phi[:, 0] - phi[:, 1])
    sing = [(0.7, 0.7), (0.7, 0.7 + math.pi)]
    sing_r = [float(np.hypot(*kin.planar_forward(a, b))) for a, b in sing]
    sing_smin = [float(np.linalg.svd(kin.planar_jacobian(a, b), compute_uv=False)[-1]) for a, b in sing]
    # smallest |det| over a dense grid of alpha: zeros only at alpha = 0, 180 deg
    det_alpha = np.abs(np.sin(_ALPHA_GRID))
    zeros_deg = np.degrees(_ALPHA_GRID[det_alpha < 1e-9]).tolist()

    # "0.17 units from the origin gives cond(J) = 23"
    r = NEAR_ORIGIN_R_PRINTED
    alpha_near = math.pi - 2.0 * math.asin(r / 2.0)  # r = 2 cos(alpha/2), alpha near 180 deg
    cond_near = float(kin.condition_number(kin.planar_jacobian(0.2, 0.2 - alpha_near)))
    pmax, pmin = sigma_closed_form_printed(np.array([alpha_near]))
    near = {
        "r": r,
        "alpha_deg": math.degrees(alpha_near),
        "cond_thesis": NEAR_ORIGIN_COND_PRINTED,
        "cond_computed": cond_near,
        "cond_from_printed_forms": float(pmax[0] / pmin[0]),
        "agree": _agree(cond_near, NEAR_ORIGIN_COND_PRINTED, 0),
        "note": "23 comes from eqs. 3-20/3-21 as printed; the Jacobian's own cond at r = 0.17 is about half.",
    }

    # eq. 3-35: |d| for h1 = 1/(2 tau s + 1), h2 = 1/(tau s + 1); tau = 1 without loss of generality
    w = np.logspace(-3, 3, 20001)
    s = 1j * w
    h1, h2 = 1.0 / (2.0 * s + 1.0), 1.0 / (s + 1.0)
    dabs = np.abs(h1 - h2)
    i = int(np.argmax(dabs))
    h1c, h2c = control.tf([1], [2, 1]), control.tf([1], [1, 1])
    dc = np.abs(np.squeeze((h1c - h2c)(1j / math.sqrt(2.0))))
    d_claim = {
        "d_max": float(dabs[i]),
        "d_max_thesis": D_MAX_PRINTED,
        "omega_tau_at_max": float(w[i]),
        "omega_tau_thesis": 1.0 / math.sqrt(2.0),
        "d_at_thesis_omega_python_control": float(dc),
        "agree": _agree(float(dabs[i]), D_MAX_PRINTED, 3),
    }
    # eq. 3-37
    lam_err = np.abs((h1 + h2) / 2.0 - 1.0)
    w_coarse = w[::10]
    bound = {}
    for c in (NEAR_ORIGIN_COND_PRINTED, cond_near):
        total = lam_err + c * dabs / 2.0
        alpha_c = 2.0 * math.atan(1.0 / c)  # planar cond = cot(alpha/2)
        # the exact norm sup_w sigma_max[J (H - I) J^-1] over the link orientation phi1 at this cond
        jac = np.stack([kin.planar_jacobian(p1, p1 - alpha_c) for p1 in np.linspace(-math.pi, math.pi, 73)])
        hd = np.zeros((w_coarse.size, 2, 2), complex)
        hd[:, 0, 0], hd[:, 1, 1] = h1[::10] - 1.0, h2[::10] - 1.0
        exact = float(np.max(direct_norm(np.asarray(hd + np.eye(2), dtype=complex), jac)))
        bound[f"{c:.4g}"] = {
            "printed_bound": BOUND_3_37_LAMBDA_PRINTED + BOUND_3_37_COND_COEF_PRINTED * c,
            "sup_of_eq_3_36_right_side": float(np.max(total)),
            "sup_exact_norm": exact,
        }
    bound_3_37 = {
        "sup_lambda_minus_1": float(np.max(lam_err)),
        "lambda_bound_thesis": BOUND_3_37_LAMBDA_PRINTED,
        "cond_coefficient_computed": float(np.max(dabs) / 2.0),
        "cond_coefficient_thesis": BOUND_3_37_COND_COEF_PRINTED,
        "by_cond": bound,
        "note": (
            "|lambda - 1| < 1 for first-order channels (each |1 - h_i| < 1), so sqrt(2) can be replaced by 1; the "
            "1/6 coefficient (half of eq. 3-35) is exact. The bound is a sum of two suprema at different frequencies, "
            "so the exact norm lies well below it."
        ),
    }
    # eq. 3-7 and eq. 3-2: the scalar curve A and the sign of B s
    m, b, k, ke, me = 1.0, 20.0, 100.0, 300.0, 0.1
    s1 = 1j * np.logspace(-1, 3, 400)
    direct = np.abs(1.0 + (m * s1**2 + b * s1 + k) / (ke + me * s1**2))
    derived = np.abs(((m + me) * s1**2 + b * s1 + k + ke) / (me * s1**2 + ke))
    as_copied = np.abs(((m + me) * s1 + b * s1**2 + k + ke) / (me * s1**2 + ke))
    minus_b = np.roots([m + me, -b, k + ke])
    eq_3_7 = {
        "max_rel_err_derived": float(np.max(np.abs(derived - direct) / direct)),
        "max_rel_err_as_copied": float(np.max(np.abs(as_copied - direct) / direct)),
        "poles_with_eq_3_2_minus_b": _pairs(minus_b),
        "note": (
            "Eq. 3-7 should read ((m + m_e) s^2 + b s + k + k_e) / (m_e s^2 + k_e) (checked against sigma_min[1 + "
            "P^-1] directly); the text copy has s and s^2 swapped. Eq. 3-2 prints M s^2 - B s + K, which with "
            "B > 0 puts the model's poles in the right half plane; eq. 3-9 and eq. 4-1 have + B s."
        ),
    }
    return {
        "eq_3_7": eq_3_7,
        "det_j": {
            "printed": "d sin(phi1 - phi2)",
            "computed": "d^2 sin(phi1 - phi2)",
            "max_err_d2_form": float(np.max(np.abs(det_num - det_d2))),
            "max_err_printed_form_at_d_m": float(np.max(np.abs(det_num - det_d1))),
            "note": (
                "A 2x2 determinant scales with d^2; the printed intermediate "
                "'-d[sin phi1 cos phi1 - cos phi2 sin phi1]' "
                "should read d^2 [sin phi1 cos phi2 - cos phi1 sin phi2]. Identical for d = 1."
            ),
            "singular_alpha_deg": zeros_deg,
            "singular_radii": sing_r,
            "sigma_min_at_singular": sing_smin,
            "singular_set": "phi2 = phi1 (r = 2d, arm straight) or phi2 = phi1 + 180 deg (r = 0, folded): agrees",
        },
        "table_3_1": table_3_1(),
        "table_3_1_note": (
            "J^T J of eq. 3-19 is [[1, c], [c, 1]], c = cos(alpha), with eigenvalues 1 +- c, so sigma = sqrt(1 +- |c|) "
            "and cond = |cot(alpha/2)| (<= 90 deg). Eqs. 3-20/3-21 print sqrt((2 +- sqrt(3 + c^2))/2): "
            "the discriminant "
            "of l^2 - 2 l + (1 - c^2) is 4 - 4(1 - c^2) = 4 c^2, and the thesis dropped the factor 4 of 4ac, getting "
            "3 + c^2. Table 3-1 follows the misprinted forms (its values match them), so it overstates cond(J) about "
            "2x near the singularities and gives 3.73 at 90 deg, where J has orthonormal columns and cond = 1."
        ),
        "near_origin": near,
        "eq_3_35": d_claim,
        "d_max": float(dabs[i]),
        "eq_3_37": bound_3_37,
    }


def _inertia_absolute(phi1: float, phi2: float, m1: float, m2: float, d: float) -> np.ndarray:
    """``D`` of Fig. 2-2 from its own kinematics (eq. 2-8, absolute link angles), point masses at the link ends.

    ``D = sum_i m_i J_i^T J_i`` with ``J_i`` the Jacobian of mass ``i``'s position (kinetic energy
    ``T = 1/2 phi'^T D phi'``), evaluated by central differences: an independent recomputation.
    """

    def pos(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p1 = d * np.array([math.sin(a[0]), math.cos(a[0])])
        return p1, p1 + d * np.array([math.sin(a[1]), math.cos(a[1])])

    h = 1e-6
    phi = np.array([phi1, phi2])
    j1 = np.zeros((2, 2))
    j2 = np.zeros((2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        (a1, a2), (b1, b2) = pos(phi + e), pos(phi - e)
        j1[:, k], j2[:, k] = (a1 - b1) / (2 * h), (a2 - b2) / (2 * h)
    return m1 * j1.T @ j1 + m2 * j2.T @ j2


def _corrections_2_14_3_30_3_34() -> dict[str, Any]:
    """Eq. 2-14 (relative vs absolute angles), eq. 3-30 (a missing ``1 -``) and eq. 3-34 (``tau_1`` for ``tau``)."""
    rng = np.random.default_rng(1)
    m1, m2, d = 0.7, 0.4, td.LINK_LENGTH_M
    err_printed = err_abs = err_rel = 0.0
    for phi1, phi2 in rng.uniform(-math.pi, math.pi, size=(200, 2)):
        dd = _inertia_absolute(float(phi1), float(phi2), m1, m2, d)
        printed = d * d * np.array([[m1 + 2 * m2 + 2 * m2 * math.cos(phi2), m2 * (1 + math.cos(phi2))],
                                    [m2 * (1 + math.cos(phi2)), m2]])
        absolute = d * d * np.array([[m1 + m2, m2 * math.cos(phi1 - phi2)], [m2 * math.cos(phi1 - phi2), m2]])
        q2 = float(phi2 - phi1)  # the elbow's angle relative to link 1
        t = np.array([[1.0, 0.0], [1.0, 1.0]])  # (phi1, phi2) = T (q1, q2)
        rel_from_abs = t.T @ dd @ t
        rel_printed = d * d * np.array([[m1 + 2 * m2 + 2 * m2 * math.cos(q2), m2 * (1 + math.cos(q2))],
                                        [m2 * (1 + math.cos(q2)), m2]])
        scale = float(np.max(np.abs(dd)))
        err_printed = max(err_printed, float(np.max(np.abs(printed - dd))) / scale)
        err_abs = max(err_abs, float(np.max(np.abs(absolute - dd))) / scale)
        err_rel = max(err_rel, float(np.max(np.abs(rel_printed - rel_from_abs))) / scale)
    eq_2_14 = {
        "printed": "D11 = d^2 (m1 + 2 m2 + 2 m2 cos phi2), D12 = d^2 m2 (1 + cos phi2), D22 = d^2 m2",
        "computed": "D11 = d^2 (m1 + m2), D12 = d^2 m2 cos(phi1 - phi2), D22 = d^2 m2 (absolute angles)",
        "max_rel_err_printed_in_fig_2_2_angles": err_printed,
        "max_rel_err_absolute_form": err_abs,
        "max_rel_err_printed_in_relative_angles": err_rel,
        "note": (
            "Eq. 2-14's D terms are those of the relative elbow angle q2 = phi2 - phi1 (the usual textbook "
            "form), but Fig. 2-2 and eq. 2-8 measure both links from the vertical (absolute angles). In those "
            "angles the inertia matrix is D11 = d^2 (m1 + m2), D12 = d^2 m2 cos(phi1 - phi2), D22 = d^2 m2 "
            "(recomputed from eq. 2-8 with point masses at the link ends); the printed form is right only "
            "after the change of variables (phi1, phi2) = (q1, q1 + q2)."
        ),
    }
    w = np.logspace(-3, 3, 20001)
    s = 1j * w
    h1, h2 = 1.0 / (2.0 * s + 1.0), 1.0 / (s + 1.0)  # eq. 3-33, tau = 1
    lhs = np.abs(0.5 * (1 - h1) + 0.5 * (1 - h2))
    printed_rhs = (h1 + h2) / 2.0
    eq_3_30 = {
        "printed": "|1/2 (1 - h1) + 1/2 (1 - h2)| = (h1 + h2) / 2",
        "computed": "|1/2 (1 - h1) + 1/2 (1 - h2)| = |1 - (h1 + h2) / 2| = |lambda - 1|",
        "max_err_printed": float(np.max(np.abs(lhs - printed_rhs))),
        "max_err_computed": float(np.max(np.abs(lhs - np.abs(1 - (h1 + h2) / 2.0)))),
        "note": "Eq. 3-30 drops the '1 -' (and the bars) of its right side: the left side is |lambda - 1| of eq. 3-29.",
    }
    tau = 1.0
    tau1 = 2.0 * tau  # eq. 3-32 with eq. 3-33: h1 = 1/(tau1 s + 1) = 1/(2 tau s + 1)
    diff = np.abs(h1 - h2)
    printed_34 = np.abs(tau1 * s / ((tau1 * s + 1) * (2 * tau1 * s + 1)))
    fixed_34 = np.abs(tau * s / ((tau * s + 1) * (2 * tau * s + 1)))
    eq_3_34 = {
        "printed": "tau1 j w / ((tau1 j w + 1)(2 tau1 j w + 1))",
        "computed": "tau j w / ((tau j w + 1)(2 tau j w + 1)), tau = tau2 = tau1 / 2",
        "max_err_printed": float(np.max(np.abs(printed_34 - diff))),
        "max_err_computed": float(np.max(np.abs(fixed_34 - diff))),
        "omega_tau_at_max_printed_form": float(w[int(np.argmax(printed_34))]),
        "omega_tau_at_max_difference": float(w[int(np.argmax(diff))]),
        "note": (
            "Eq. 3-34's last form uses tau1, which eq. 3-32/3-33 define as 2 tau; with it the maximum "
            "(still 1/3) falls at omega = 1/(2 sqrt(2) tau), not at the 1/(sqrt(2) tau) of eq. 3-35. The "
            "subscript must go (tau = tau2). The middle form also subtracts h1 from h2 (harmless in magnitude)."
        ),
    }
    return {"eq_2_14": eq_2_14, "eq_3_30": eq_3_30, "eq_3_34": eq_3_34}


THESIS_CORRECTIONS: tuple[tuple[str, str], ...] = (
    ("eq. 2-10", "det J = d sin(phi1 - phi2) should be d^2 sin(phi1 - phi2) (and the intermediate's cos/sin pairs)"),
    ("eq. 2-14", "the D terms are printed in the relative elbow angle against the absolute angles of Fig. 2-2"),
    ("eq. 3-2", "M s^2 - B s + K: the sign of B s (eq. 3-9 and eq. 4-1 have + B s)"),
    ("eq. 3-4", "H = GK (I - GK)^-1: the sign (§3.4 uses I + GK)"),
    ("eq. 3-7", "s and s^2 swapped in the text copy of curve A"),
    ("eqs. 3-20/3-21", "sigma_max,min drop the 4 of 4ac (3 + c^2 for 4 c^2)"),
    ("Table 3-1", "follows eqs. 3-20/3-21: cond(J) about 2x too large, 3.73 instead of 1 at 90 deg"),
    ("§3.4", "'0.17 units from the origin gives cond(J) = 23': 11.7 (same cause)"),
    ("eq. 3-30", "the right side lacks '1 -': |1 - (h1 + h2)/2| = |lambda - 1|"),
    ("eq. 3-34", "tau1 where tau (= tau2 = tau1/2) is meant: the maximum then falls at the wrong frequency"),
    ("eq. 3-37", "sqrt(2) + cond/6 holds but is loose: 1 + cond/6 (the 1/6 is exact)"),
    ("§4.5", "curve A 'really sigma_min[I + (P M F)^-1]': P sits inside the loop, curve A is sigma_min[I + E^-1], "
             "E = P (I + M F) - I (mu = p (1 + k_E/k)); the printed form is a heuristic for P != I"),
)
"""Every place where the thesis text and a recomputation disagree (README "Thesis corrections")."""


def thesis_report() -> dict[str, Any]:
    """All claims, printed beside recomputed, as a JSON-ready dict (keys per the issue)."""
    out = _chapter2_3()
    out.update(_chapter4())
    out.update(_corrections_2_14_3_30_3_34())
    out["corrections"] = [{"where": a, "what": b} for a, b in THESIS_CORRECTIONS]
    return out


def _mark(ok: bool | None) -> str:
    return "  ?" if ok is None else (" ok" if ok else " XX")


def format_report(rep: dict[str, Any]) -> str:
    """Human-readable table: claim, thesis value, computed value, agreement (ok / XX, ? = illegible)."""

    def fz(p: list[float]) -> str:
        return f"{p[0]:.3f}{p[1]:+.3f}j" if abs(p[1]) > 1e-9 else f"{p[0]:.3f}"

    lines = ["claim                                    thesis            computed           agree"]
    lines.append(
        f"P-control poles, k=2 (§4.4)          {', '.join(fz(p) for p in rep['poles_p_k2_thesis']):>16}  "
        f"{', '.join(fz(p) for p in rep['poles_p_k2']):>18} {_mark(rep['poles_p_k2_agree'])}"
    )
    bw = rep["bandwidth"]
    lines.append(
        f"bandwidth limit k(s)=k (Fig. 4-5)    {bw['thesis_rad_s']:>13.3g} rad/s  "
        f"{bw['max_slowest_pole_decay_rad_s']:>12.4g} rad/s {_mark(_agree(bw['max_slowest_pole_decay_rad_s'], 5.0, 1))}"
    )
    lines.append(
        f"PI poles, zero -1, k=4 (Fig. 4-6)    {', '.join(fz(p) for p in sorted(rep['poles_pi_k4_thesis'])):>16}  "
        f"{_mark(rep['poles_pi_k4_agree'])}"
    )
    lines.append(f"    computed: {', '.join(fz(p) for p in sorted(rep['poles_pi_k4']))}")
    lines.append(
        f"phase margin (Fig. 4-7)              {rep['phase_margin_thesis_deg']:>15.3g} deg "
        f"{rep['phase_margin_deg']:>13.4g} deg {_mark(rep['phase_margin_agree'])}"
    )
    dj = rep["det_j"]
    lines.append(
        f"det J (eq. 2-10)                     {dj['printed']:>16}  {dj['computed']:>18} {_mark(False)}  (same for d=1)"
    )
    radii = "r = {:.3g}, {:.3g}".format(*dj["singular_radii"])
    lines.append(f"singular set (eq. 2-10)              {'r = 0 or 2d':>16}  {radii:>18} {_mark(True)}")
    nr = rep["near_origin"]
    lines.append(
        f"cond(J) at r = 0.17 (§3.4)           {nr['cond_thesis']:>16.3g}  {nr['cond_computed']:>18.4g}"
        f" {_mark(nr['agree'])}"
    )
    e35 = rep["eq_3_35"]
    lines.append(
        f"|d| (eq. 3-35)                       {e35['d_max_thesis']:>16.4f}  {e35['d_max']:>18.4f}"
        f" {_mark(e35['agree'])}"
    )
    e37 = rep["eq_3_37"]
    lines.append(
        f"|lambda - 1| bound (eq. 3-37)        {e37['lambda_bound_thesis']:>16.4f}  {e37['sup_lambda_minus_1']:>18.4f} "
        f"{_mark(e37['sup_lambda_minus_1'] <= e37['lambda_bound_thesis'])}  (holds, loose)"
    )
    lines.append(
        f"cond coefficient (eq. 3-37)          {e37['cond_coefficient_thesis']:>16.4f}  "
        f"{e37['cond_coefficient_computed']:>18.4f} {_mark(_agree(e37['cond_coefficient_computed'], 1 / 6, 3))}"
    )
    lines.append("")
    lines.append(
        "Table 3-1  alpha  cond thesis  cond eq.3-20/21  cond J (SVD)  sigma_min thesis  sigma_min J  sigma_max J"
    )
    for row in rep["table_3_1"]:
        ct = "-" if row["cond_thesis"] is None else f"{row['cond_thesis']:.4g}"
        st = "-" if row["sigma_min_thesis"] is None else f"{row['sigma_min_thesis']:.4f}"
        lines.append(
            f"          {row['alpha_deg']:5.0f}  {ct:>11}  {row['cond_eq_3_20_21']:>15.4g}"
            f"  {row['cond_computed']:>12.4g}"
            f"  {st:>16}  {row['sigma_min_computed']:>11.4f}  {row['sigma_max_computed']:>11.4f}"
        )
    lines.append("")
    for key in ("table_3_1_note",):
        lines.append(rep[key])
    lines.append(rep["near_origin"]["note"])
    lines.append(rep["det_j"]["note"])
    lines.append(rep["bandwidth"]["note"])
    lines.append(rep["eq_3_4_sign"]["note"])
    lines.append(rep["eq_3_7"]["note"])
    lines.append(rep["eq_3_37"]["note"])
    for key in ("eq_2_14", "eq_3_30", "eq_3_34"):
        c = rep[key]
        name = key.replace("_", " ", 1).replace("_", "-")
        lines.append(f"{name}: printed {c['printed']}; recomputed {c['computed']}")
        lines.append(c["note"])
    lines.append("")
    lines.append(f"thesis corrections ({len(rep['corrections'])}):")
    for c in rep["corrections"]:
        lines.append(f"  {c['where']:15s} {c['what']}")
    return "\n".join(lines)
