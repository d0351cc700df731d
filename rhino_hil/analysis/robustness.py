"""The singular value robustness test of thesis chapter 3, as a vectorised library function.

The loop of Fig. 3-5 is ``x = J H J^-1 x_d``, ``x_d = -M(s) F(s) x`` with the reference
model ``M(s) = [M s^2 + B s + K]^-1`` (eq. 3-9), the environment ``F(s) = K_E + s^2 M_E``
(eq. 3-10) and the tracking regulator's closed loop ``H(s)`` in joint space (eq. 3-4, with
the sign of §3.4: ``H = GK (I + GK)^-1``).  With the nominal loop (``H = I``) stable and ``H``
stable, the loop is stable if, at every frequency (eq. 3-5 / 3-11)::

    sigma_max[J H J^-1 - I] < sigma_min[I + (P M F)^-1]            (curve A on the right)

The thesis bounds the left side by ``cond(J) sigma_max[H - I]`` (eq. 3-16, curve C = cond x
curve B) and refines it by ``|lambda - 1| + cond(J) sigma_max[B(s)]`` with ``H = lambda I + B``
(eq. 3-27).  This module evaluates every curve over frequency and over a set of
configurations at once, and gives a verdict per form of the test.

``P`` (the work-space gain of Fig. 4-2) sits *inside* the loop: the host computes
``e_theta = J^-1 P (x_d - x)``, so with ``x_d = r - M F x`` the loop's return difference is
``I + J q J^-1 P (I + M F)`` (``q = g k`` per joint).  Factoring out ``I + J q J^-1`` exactly as
the thesis does for ``P = I`` gives ``det(I + J q J^-1) det(I + J H J^-1 E)`` with
``E = P (I + M F) - I`` (per channel ``mu - 1``, ``mu = p (1 + k_E / k)``, the multiplier of
:mod:`.sampled`), so the test is a proof for any positive diagonal ``P``::

    sigma_max[J H J^-1 - I] < sigma_min[I + E^-1] = 1 / sigma_max[I - (Z + F)^-1 Z P^-1]

(``Z = M s^2 + B s + K``).  For ``P = I`` this is the thesis's ``sigma_min[I + (M F)^-1]``;
§4.5's ``sigma_min[I + (P M F)^-1]`` (P applied to the force path only) is not the loop the
host runs when ``P != I``: it misses the ``p`` on the position feedback and is at best a
heuristic.  The right-hand form stays finite when ``K_E`` is singular (a smooth surface,
§2.3); a free direction (``F = 0``) constrains the loop only when its ``p != 1``
(``|p / (p - 1)|``: the free-space loop with gain ``p`` must be stable too).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rhino_hil.errors import AnalysisError

__all__ = [
    "TESTS",
    "AnalysisError",
    "RobustnessResult",
    "Verdict",
    "cond",
    "curve_a",
    "curve_b",
    "direct_norm",
    "frequency_grid_rad_s",
    "min_scaled_cond",
    "nominal_poles",
    "refined_bound",
    "response",
    "robustness_test",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
HLike = Callable[[ComplexArray], ArrayLike] | Any
"""``H(s)``: a python-control LTI system (continuous or discrete) or a callable of ``s``."""

TESTS: tuple[str, ...] = ("cond", "refined", "direct")
"""Forms of the test, most conservative first: eq. 3-16, eq. 3-27, eq. 3-11 evaluated exactly."""


def frequency_grid_rad_s(omega_min_rad_s: float = 1e-2, omega_max_rad_s: float = 1e3, n: int = 400) -> FloatArray:
    """Logarithmic frequency grid in rad/s (the thesis plots span 0.01 to 1000 rad/s)."""
    if not 0 < omega_min_rad_s < omega_max_rad_s or n < 2:
        raise AnalysisError(f"bad frequency grid {omega_min_rad_s}..{omega_max_rad_s} rad/s, n={n}")
    return np.logspace(np.log10(omega_min_rad_s), np.log10(omega_max_rad_s), n)


def response(h: HLike, omega_rad_s: ArrayLike) -> ComplexArray:
    """Frequency response of ``H`` as an array ``(n_w, n, n)``.

    Parameters
    ----------
    h
        A python-control ``StateSpace``/``TransferFunction`` (evaluated at ``s = j w``, or at
        ``z = exp(j w dt)`` when discrete), or a callable taking the complex array ``s``
        (shape ``(n_w,)``) and returning ``(n_w,)`` (a scalar channel, taken as ``h I``
        of size 1) or ``(n_w, n, n)``.
    omega_rad_s
        Frequencies in rad/s.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    if hasattr(h, "ninputs") and hasattr(h, "dt"):
        dt = h.dt
        arg = np.exp(1j * w * float(dt)) if dt not in (0, None) and dt is not True else 1j * w
        if dt is True:
            raise AnalysisError("discrete system without a sample time: give dt")
        system: Any = h
        out = np.asarray(system(arg, squeeze=False), dtype=complex)  # (n_out, n_in, n_w)
        if out.shape[0] != out.shape[1]:
            raise AnalysisError(f"H must be square, got {out.shape[0]}x{out.shape[1]}")
        return np.ascontiguousarray(np.moveaxis(out, -1, 0))
    if not callable(h):
        raise AnalysisError(f"H must be a python-control system or a callable of s, got {type(h).__name__}")
    val = np.asarray(h(1j * w), dtype=complex)
    if val.shape == w.shape:
        return val.reshape(-1, 1, 1)
    if val.ndim != 3 or val.shape[0] != w.size or val.shape[1] != val.shape[2]:
        raise AnalysisError(f"H(s) returned shape {val.shape}; expected ({w.size},) or ({w.size}, n, n)")
    return val


def _sigma_max(a: ComplexArray) -> FloatArray:
    """Largest singular value over the last two axes (batched)."""
    if a.shape[-1] == 1:
        return np.abs(a[..., 0, 0])
    if a.shape[-1] == 2 and a.shape[-2] == 2:
        # closed form: sigma_max^2 = (|A|_F^2 + sqrt(|A|_F^4 - 4 |det A|^2)) / 2
        fro2 = np.sum(np.abs(a) ** 2, axis=(-2, -1))
        det = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
        disc = np.sqrt(np.clip(fro2**2 - 4.0 * np.abs(det) ** 2, 0.0, None))
        return np.sqrt((fro2 + disc) / 2.0)
    return np.linalg.norm(a, ord=2, axis=(-2, -1))


def _is_diag(*mats: NDArray[Any]) -> bool:
    for m in mats:
        off = m - np.eye(m.shape[-1]) * np.diagonal(m, axis1=-2, axis2=-1)[..., None, :]
        if np.any(off != 0):
            return False
    return True


def curve_a(
    m: ArrayLike,
    b: ArrayLike,
    k: ArrayLike,
    k_e: ArrayLike,
    m_e: ArrayLike,
    omega_rad_s: ArrayLike,
    p_task: ArrayLike | None = None,
    b_e: ArrayLike | None = None,
    p_nominal: float = 1.0,
) -> FloatArray:
    """Curve A: ``sigma_min[I + E^-1]``, ``E = P (I + M(jw) F(jw)) - I`` (eq. 3-11 with ``P`` inside the loop).

    Parameters
    ----------
    m, b, k
        Reference-model mass [kg], damping [N s/m] and stiffness [N/m] matrices (eq. 3-9),
        each ``(..., n, n)``; leading axes broadcast (a grid of gains).
    k_e, m_e
        Environment stiffness [N/m] and mass [kg] (eq. 3-10), broadcastable likewise.
    omega_rad_s
        Frequencies, shape ``(n_w,)``.
    p_task
        Work-space gain ``P`` of Fig. 4-2 (diagonal, invertible); identity if None.
    b_e
        Environment damping [N s/m] (``F = K_E + s B_E + s^2 M_E``; the thesis has none), optional.
    p_nominal
        Scalar gain ``p0`` factored into the tracking loop on the left side of the test: the
        curve is for ``E = P (I + M F) / p0 - I`` and the left side must use
        ``H = p0 q / (1 + p0 q)`` (``p0 = 1``: the thesis's ``H``).

    Returns
    -------
    ndarray
        Shape ``broadcast(...) + (n_w,)``; ``inf`` where the environment exerts no force.
    """
    mats = [np.asarray(x, dtype=float) for x in (m, b, k, k_e, m_e)]
    be = np.zeros_like(mats[3]) if b_e is None else np.broadcast_to(np.asarray(b_e, dtype=float), mats[3].shape)
    n = mats[2].shape[-1]
    p = np.eye(n) if p_task is None else np.asarray(p_task, dtype=float)
    w = np.asarray(omega_rad_s, dtype=float)
    if any(x.shape[-2:] != (n, n) for x in [*mats, p]):
        raise AnalysisError("M, B, K, K_E, M_E and P must all be n x n")
    if _is_diag(*mats, p, be):
        # per channel; a channel without dynamics (M = B = M_E = B_E = 0, chapter 4) is frequency independent
        pd = np.diagonal(p)
        sd = 1j * w
        shape = np.broadcast_shapes(*(x.shape[:-2] for x in mats), be.shape[:-2])
        smax = np.zeros((*shape, w.size))
        for i in range(n):
            mi, bi, ki, kei, mei, bei = (np.broadcast_to(x[..., i, i], shape) for x in (*mats, be))
            if not np.any(kei) and not np.any(mei) and not np.any(bei) and pd[i] == p_nominal:
                continue  # no environment and p = p0 on this channel: no constraint
            # |E / (1 + E)| = |1 - p0 Z / ((Z + F) p)|; a rigid axis (K = inf) has Z / (Z + F) = 1
            if not (np.any(mi) or np.any(bi) or np.any(mei) or np.any(bei)):
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.where(np.isinf(ki), 1.0, ki / (ki + kei))
                    ti = np.abs(1.0 - p_nominal * ratio / pd[i])
                smax = np.maximum(smax, ti[..., None])
                continue
            z = mi[..., None] * sd**2 + bi[..., None] * sd + ki[..., None]
            f = kei[..., None] + sd * bei[..., None] + sd**2 * mei[..., None]
            with np.errstate(divide="ignore", invalid="ignore"):
                ti = np.abs(1.0 - p_nominal * z / ((z + f) * pd[i]))
            smax = np.maximum(smax, ti)
    else:
        mm, bb, kk, ke, me, bbe = (x[..., None, :, :] for x in (*mats, be))  # add the frequency axis
        s = (1j * w)[:, None, None]
        z = mm * s**2 + bb * s + kk
        f = ke + s * bbe + s**2 * me
        t = np.asarray(np.eye(n) - p_nominal * np.linalg.solve(z + f + 0j, z @ np.linalg.inv(p)), dtype=complex)
        smax = _sigma_max(t)
    with np.errstate(divide="ignore"):
        return np.where(smax == 0, np.inf, 1.0 / smax)


def curve_b(hw: ComplexArray) -> FloatArray:
    """Curve B: ``sigma_max[H(jw) - I]`` (eq. 3-8, 3-14) for ``hw`` of shape ``(n_w, n, n)``."""
    n = hw.shape[-1]
    return _sigma_max(hw - np.eye(n))


def cond(jac: ArrayLike) -> FloatArray:
    """2-norm condition number ``sigma_max / sigma_min`` (eq. 3-17) of ``(..., n, n)`` matrices.

    ``inf`` at a singular configuration (eq. 2-10).
    """
    sv = np.linalg.svd(np.asarray(jac, dtype=float), compute_uv=False)
    with np.errstate(divide="ignore"):
        return np.where(sv[..., -1] == 0, np.inf, sv[..., 0] / sv[..., -1])


def min_scaled_cond(jac: ArrayLike) -> FloatArray:
    """``min over positive diagonal D`` of ``cond(D J)``, per configuration.

    Rescaling the task coordinates by a diagonal ``D`` leaves a diagonal ``P``, ``M(s)``,
    ``K_E`` unchanged and turns ``J`` into ``D J``, so eq. 3-16 holds with ``cond(D J)``
    for any such ``D``: the best one makes the test less conservative (one answer to §5.2).
    Found by Nelder-Mead over ``log D`` (``D_0 = 1``).
    """
    from scipy.optimize import minimize

    js = np.asarray(jac, dtype=float)
    flat = js.reshape(-1, js.shape[-2], js.shape[-1])
    n = flat.shape[-1]
    out = np.empty(flat.shape[0])
    for i, j in enumerate(flat):
        base = float(cond(j))
        if not np.isfinite(base) or n == 1:
            out[i] = base
            continue

        def obj(logd: FloatArray, j: FloatArray = j) -> float:
            d = np.exp(np.concatenate(([0.0], logd)))
            return float(np.log(cond(d[:, None] * j)))

        res = minimize(obj, np.zeros(n - 1), method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9})
        out[i] = min(base, float(np.exp(res.fun)))
    return out.reshape(js.shape[:-2])


def direct_norm(hw: ComplexArray, jac: ArrayLike) -> FloatArray:
    """``sigma_max[J (H - I) J^-1]`` exactly (eq. 3-12), shape ``(n_theta, n_w)``.

    Parameters
    ----------
    hw
        ``H(jw)``, shape ``(n_w, n, n)``.
    jac
        Jacobians ``(n_theta, n, n)``.
    """
    js = np.asarray(jac, dtype=float)
    n = hw.shape[-1]
    d = hw - np.eye(n)
    jinv = np.linalg.inv(js)
    prod = js[:, None] @ d[None] @ jinv[:, None]
    return _sigma_max(prod)


def _lambda_min_spread(hw: ComplexArray) -> ComplexArray:
    """``lambda(jw)`` minimising ``sigma_max[H - lambda I]`` (eq. 3-25, 3-26).

    For diagonal ``H`` that is the centre of the smallest circle holding the points
    ``h_i(jw)`` in the complex plane (for two channels the mean, eq. 3-26); computed
    exactly for up to three channels.  Otherwise ``trace(H) / n`` (any ``lambda`` gives
    a valid bound in eq. 3-23).
    """
    n = hw.shape[-1]
    if n == 1:
        return hw[:, 0, 0]
    if not _is_diag(hw) or n > 3:
        return np.trace(hw, axis1=-2, axis2=-1) / n
    pts = np.diagonal(hw, axis1=-2, axis2=-1)  # (n_w, n)
    cands = []
    for i in range(n):
        for j in range(i + 1, n):
            cands.append((pts[:, i] + pts[:, j]) / 2)
    if n == 3:
        a, b, c = pts[:, 0], pts[:, 1], pts[:, 2]
        bx, cx = b - a, c - a
        den = 2 * (bx.real * cx.imag - bx.imag * cx.real)
        with np.errstate(divide="ignore", invalid="ignore"):
            ux = (cx.imag * abs(bx) ** 2 - bx.imag * abs(cx) ** 2) / den
            uy = (bx.real * abs(cx) ** 2 - cx.real * abs(bx) ** 2) / den
        circ = np.where(np.abs(den) > 0, a + ux + 1j * uy, (a + b) / 2)
        cands.append(circ)
    cand = np.stack(cands, axis=-1)  # (n_w, n_c)
    radius = np.max(np.abs(pts[:, :, None] - cand[:, None, :]), axis=1)  # (n_w, n_c)
    best = np.argmin(radius, axis=-1)
    return np.take_along_axis(cand, best[:, None], axis=-1)[:, 0]


def refined_bound(hw: ComplexArray, cond_j: ArrayLike) -> FloatArray:
    """Eq. 3-27: ``|lambda - 1| + cond(J) sigma_max[B]`` with ``H = lambda I + B``; ``(n_theta, n_w)``."""
    lam = _lambda_min_spread(hw)
    n = hw.shape[-1]
    bmat = hw - lam[:, None, None] * np.eye(n)
    c = np.atleast_1d(np.asarray(cond_j, dtype=float))
    return np.abs(lam - 1)[None, :] + c[:, None] * _sigma_max(bmat)[None, :]


@dataclass(frozen=True)
class Verdict:
    """Outcome of one form of the test over all configurations.

    Attributes
    ----------
    test
        ``cond`` (eq. 3-16), ``refined`` (eq. 3-27) or ``direct`` (eq. 3-11).
    proven_safe
        True if the left side stays below curve A at every frequency and configuration.
    fail_omega_rad_s
        Lowest frequency where it fails (None if proven safe).
    fail_theta_index
        Configuration where it fails first (None if proven safe).
    margin
        ``min(curve A / left side)`` over frequency and configurations (> 1 means safe).
    """

    test: str
    proven_safe: bool
    fail_omega_rad_s: float | None
    fail_theta_index: int | None
    margin: float

    @property
    def text(self) -> str:
        """``proven safe`` or ``not proven (fails at ... rad/s)``."""
        if self.proven_safe:
            return f"proven safe (margin x{self.margin:.3g})"
        return f"not proven (fails at {self.fail_omega_rad_s:.4g} rad/s, configuration {self.fail_theta_index})"


@dataclass(frozen=True)
class RobustnessResult:
    """All curves of Fig. 3-9 over frequency, and the verdicts.

    Arrays are indexed ``[theta, omega]`` where they depend on the configuration.
    """

    omega_rad_s: FloatArray
    curve_a: FloatArray
    curve_b: FloatArray
    cond_j: FloatArray
    curve_c: FloatArray
    refined: FloatArray
    direct: FloatArray
    nominal_poles: ComplexArray
    verdicts: dict[str, Verdict] = field(default_factory=dict)

    @property
    def nominal_stable(self) -> bool:
        """The loop with ``H = I`` (Fig. 3-6) has all its poles in the open left half plane."""
        return bool(np.all(self.nominal_poles.real < 0))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (verdicts and the worst values; not the whole curves)."""
        return {
            "nominal_stable": self.nominal_stable,
            "cond_j": self.cond_j.tolist(),
            "curve_b_peak": float(np.max(self.curve_b)),
            "curve_a_min": float(np.min(self.curve_a)),
            "verdicts": {
                k: {
                    "proven_safe": v.proven_safe,
                    "fail_omega_rad_s": v.fail_omega_rad_s,
                    "fail_theta_index": v.fail_theta_index,
                    "margin": v.margin,
                    "text": v.text,
                }
                for k, v in self.verdicts.items()
            },
        }


def nominal_poles(
    m: ArrayLike, b: ArrayLike, k: ArrayLike, k_e: ArrayLike, m_e: ArrayLike, p_task: ArrayLike | None = None
) -> ComplexArray:
    """Finite roots of ``det[(M + M_E) s^2 + (B + B_E) s + K + K_E] = 0`` (Fig. 3-6, ``H = I``).

    With ``P`` inside the loop (module docstring) the nominal loop's return difference is
    ``I + E = P Z^-1 (Z + F)``: its zeros do not depend on ``P`` (``p_task`` is accepted and
    only checked to be invertible).  A stiffness-only model (``M = B = M_E = 0``, chapter 4)
    has no dynamics and no poles.
    """
    from scipy.linalg import eigvals

    mm, bb, kk, ke, me = (np.asarray(x, dtype=float) for x in (m, b, k, k_e, m_e))
    n = kk.shape[-1]
    if p_task is not None and np.linalg.matrix_rank(np.asarray(p_task, dtype=float)) < n:
        raise AnalysisError("P must be invertible")
    a2, a1, a0 = mm + me, bb, kk + ke
    # companion linearisation: [[0, I], [-a0, -a1]] v = s [[I, 0], [0, a2]] v
    lhs = np.block([[np.zeros((n, n)), np.eye(n)], [-a0, -a1]])
    rhs = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), a2]])
    ev = eigvals(lhs, rhs)
    return np.asarray(ev[np.isfinite(ev)], dtype=complex)


def _verdict(name: str, a: FloatArray, lhs: FloatArray, w: FloatArray) -> Verdict:
    ok = a[None, :] > lhs
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(lhs > 0, a[None, :] / lhs, np.inf)
    margin = float(np.min(ratio))
    if np.all(ok):
        return Verdict(name, True, None, None, margin)
    bad = ~ok
    first_w = int(np.argmax(np.any(bad, axis=0)))
    theta = int(np.argmax(bad[:, first_w]))
    return Verdict(name, False, float(w[first_w]), theta, margin)


def robustness_test(
    m: ArrayLike,
    b: ArrayLike,
    k: ArrayLike,
    k_e: ArrayLike,
    m_e: ArrayLike,
    h: HLike,
    jacobians: ArrayLike,
    omega_rad_s: ArrayLike | None = None,
    p_task: ArrayLike | None = None,
) -> RobustnessResult:
    """Evaluate curves A, B, C and eq. 3-27 over frequency and give the verdicts.

    Parameters
    ----------
    m, b, k
        Reference model (eq. 3-9): mass [kg], damping [N s/m], stiffness [N/m], ``n x n``.
    k_e, m_e
        Environment (eq. 3-10): stiffness [N/m] and mass [kg], ``n x n``.
    h
        Tracking regulator closed loop ``H(s)`` (joint space), see :func:`response`.
    jacobians
        ``J(theta)`` for each configuration, ``(n_theta, n, n)`` or ``(n, n)``.
    omega_rad_s
        Frequency grid; default :func:`frequency_grid_rad_s` (capped below the Nyquist
        frequency when ``h`` is discrete).
    p_task
        Work-space gain ``P`` (Fig. 4-2).

    Returns
    -------
    RobustnessResult
        Curves and a :class:`Verdict` per test in :data:`TESTS`.

    Raises
    ------
    AnalysisError
        On inconsistent sizes.
    """
    js = np.asarray(jacobians, dtype=float)
    if js.ndim == 2:
        js = js[None]
    n = js.shape[-1]
    if omega_rad_s is None:
        dt = getattr(h, "dt", 0)
        top = 1e3 if not dt or dt is True else min(1e3, 0.999 * np.pi / float(dt))
        w = frequency_grid_rad_s(1e-2, top, 400)
    else:
        w = np.asarray(omega_rad_s, dtype=float)
    hw = response(h, w)
    if hw.shape[-1] == 1 and n > 1:
        hw = hw * np.eye(n)
    if hw.shape[-1] != n:
        raise AnalysisError(f"H is {hw.shape[-1]}x{hw.shape[-1]} but J is {n}x{n}")
    if np.asarray(k).shape[-1] != n:
        raise AnalysisError(f"K is {np.asarray(k).shape[-1]}x{np.asarray(k).shape[-1]} but J is {n}x{n}")
    a = curve_a(m, b, k, k_e, m_e, w, p_task)
    if a.ndim != 1:
        raise AnalysisError("robustness_test takes one set of M, B, K, K_E, M_E; use curve_a for grids")
    cb = curve_b(hw)
    cj = cond(js)
    cc = cj[:, None] * cb[None, :]
    ref = refined_bound(hw, cj)
    dn = direct_norm(hw, js)
    verdicts = {
        "cond": _verdict("cond", a, cc, w),
        "refined": _verdict("refined", a, ref, w),
        "direct": _verdict("direct", a, dn, w),
    }
    poles = nominal_poles(m, b, k, k_e, m_e, p_task)
    return RobustnessResult(w, a, cb, cj, cc, ref, dn, poles, verdicts)
