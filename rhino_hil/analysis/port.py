"""The interaction port: the impedance the pen actually presents, against the one commanded.

The controller of Fig. 4-2 is *position-based* impedance control, i.e. **admittance control**:
the measured force drives the reference model ``x_d = (M s^2 + B s + K)^-1 f + r`` (eq. 2-29) and
a position loop (the joint PI through ``J^-1 P``) makes the pen follow ``x_d``.  Along one task
axis of the Rhino (identical joints, so the Jacobian drops out, :mod:`.sampled`) and with the
thesis's joints (velocity sources, §4.4) the pen's motion is ``x = h_p x_d`` with the tracking loop
``h_p = p q / (1 + p q)``, ``q = g k``, so with ``r = 0`` the port the environment feels is

    Z_port(s) = f / x = Z_cmd(s) / h_p(s),      Z_cmd(s) = M s^2 + B s + K

(a "dynamic stiffness", N/m).  It equals the command where ``h_p ~ 1`` and departs from it above
the position loop's bandwidth (about 4 rad/s for ``40 (s + 1)/s``).  Sampled, the force is read
and the command applied once per period with the ZOH and the latency: ``x_k = h_d(z) x_d,k`` with
the discrete tracking loop of :meth:`SampledLoop.tracking_response` and the exact ZOH reference
model, so the sampled port (the response at the fundamental, aliasing aside) is
``Z_cmd,d(e^{jwT}) / h_d(e^{jwT})``.

Passivity (Z-width).  As a force/velocity impedance ``Z_v = Z_port / (jw)`` the port is passive at
``w`` iff ``Re Z_v(jw) >= 0``.  A port whose ``Re Z_v`` dips to ``-b`` is made passive by any
environment with at least ``b`` of damping, which is then stable against it for any stiffness
(the passivity theorem): ``required_env_damping_n_s_m``.  Below that, the exact sampled analysis
gives the stable region itself, the Z-width: the largest ``K_E`` for each ``B_E``.  Beside it,
the singular value test's answer for the same axis (eq. 3-11 with ``P`` inside the loop).

In the thesis's model the joints are velocity sources: above the position loop's bandwidth the
port's magnitude grows as ``K / |h_p|`` (like ``w^3``), so any phase lag there (the sample-and-hold,
the latency) is a very large negative real part of ``Z_v`` near the Nyquist frequency.  Passivity
is a sufficient condition against *every* passive environment and is therefore far more
conservative than the Z-width for springs; the two are shown side by side, not as one number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rhino_hil.analysis.robustness import AnalysisError, frequency_grid_rad_s
from rhino_hil.analysis.sampled import SampledLoop

__all__ = ["PortSpec", "port_report", "port_response", "z_width"]

ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class PortSpec:
    """One task axis's commanded impedance and the loop behind it.

    Attributes
    ----------
    k_n_m, b_n_s_m, m_kg
        Commanded stiffness, damping, mass of the reference model (eq. 2-29).
    p_gain
        Workspace gain of the axis (Fig. 4-2).
    latency_ms
        Sample-to-command latency of the sampled port.
    """

    k_n_m: float = 20.0
    b_n_s_m: float = 0.0
    m_kg: float = 0.0
    p_gain: float = 1.0
    latency_ms: float = 0.0

    def __post_init__(self) -> None:
        vals = (self.k_n_m, self.b_n_s_m, self.m_kg, self.latency_ms)
        if any(not math.isfinite(v) or v < 0 for v in vals) or not self.p_gain > 0:
            raise AnalysisError(f"port: gains must be finite and >= 0 (p > 0), got {self}")
        if self.k_n_m == self.b_n_s_m == self.m_kg == 0:
            raise AnalysisError("port: M = B = K = 0 commands nothing")

    def loop(self) -> SampledLoop:
        """The sampled loop (thesis timing) with this latency."""
        return SampledLoop(latency_s=self.latency_ms * 1e-3)


def _continuous_h(loop: SampledLoop, s: ComplexArray, p: float) -> ComplexArray:
    g = loop.plant_gain_rad_per_vs / (s * (loop.motor_tau_s * s + 1))
    q = p * g * (loop.kp_v_per_rad + loop.ki_v_per_rad_s / s)
    return np.asarray(q / (1 + q), dtype=complex)


def _zoh_reference(spec: PortSpec, w: NDArray[np.float64], period_s: float) -> ComplexArray:
    """The discretised reference model's ``f -> x_d`` response at ``e^{jwT}``, inverted (N/m)."""
    from rhino_hil.control.defaults import AxisImpedance
    from rhino_hil.control.reference_model import axis_model

    m = axis_model(AxisImpedance(spec.k_n_m, damping=spec.b_n_s_m, mass=spec.m_kg), period_s, True)
    z = np.exp(1j * w * period_s)
    if m.algebraic:
        g = np.full(w.shape, m.bd[1], dtype=complex)  # x_d = bd0 r + bd1 f
    else:
        a = np.array([[m.ad[0], m.ad[1]], [m.ad[2], m.ad[3]]])
        b = np.array([m.bd[1], m.bd[3]])
        eye = np.eye(2)
        g = np.array([np.linalg.solve(zi * eye - a, b)[0] for zi in z], dtype=complex)
    return np.asarray(1.0 / g, dtype=complex)


def port_response(spec: PortSpec, omega_rad_s: NDArray[np.float64]) -> dict[str, ComplexArray]:
    """``Z_cmd``, ``Z_port`` continuous and sampled (with latency) at ``omega_rad_s`` (N/m, complex)."""
    w = np.asarray(omega_rad_s, dtype=float)
    lp = spec.loop()
    s = 1j * w
    z_cmd = spec.m_kg * s**2 + spec.b_n_s_m * s + spec.k_n_m
    z_cont = z_cmd / _continuous_h(lp, s, spec.p_gain)
    nyq = w < math.pi / lp.period_s
    z_samp = np.full(w.shape, np.nan + 0j)
    hd = lp.tracking_response(w[nyq], spec.p_gain)
    z_samp[nyq] = _zoh_reference(spec, w[nyq], lp.period_s) / hd
    return {"commanded": z_cmd, "continuous": z_cont, "sampled": z_samp}


def z_width(spec: PortSpec, b_env_n_s_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Largest environment stiffness [N/m] the sampled loop tolerates for each ``B_E`` (inf: any).

    Stiffness-only model only (the exact analysis of :mod:`.sampled`): ``mu = p (1 + K_E / K)``,
    ``nu = p B_E / K``.
    """
    if spec.b_n_s_m or spec.m_kg:
        raise AnalysisError("z_width: the exact sampled analysis covers the stiffness-only model (eq. 4-2)")
    lp = spec.loop()  # a true delay
    out = []
    for be in np.asarray(b_env_n_s_m, dtype=float):
        mu_c = lp.critical_gain_at_damping(spec.p_gain * float(be) / spec.k_n_m)
        out.append(math.inf if not math.isfinite(mu_c) else spec.k_n_m * (mu_c / spec.p_gain - 1.0))
    return np.array(out)


def _band_edge(w: NDArray[np.float64], ratio: ComplexArray, tol: float) -> float | None:
    """Lowest frequency where ``|ratio - 1| > tol`` (None if never on the grid)."""
    dev = np.abs(ratio - 1.0)
    idx = np.flatnonzero(np.isfinite(dev) & (dev > tol))
    return float(w[idx[0]]) if idx.size else None


def port_report(spec: PortSpec, omega_rad_s: NDArray[np.float64] | None = None) -> dict[str, Any]:
    """JSON-ready summary: the port against the command, its passivity, its Z-width, the singular value test."""
    from rhino_hil.analysis.robustness import curve_b

    w = frequency_grid_rad_s(1e-2, 3e3, 500) if omega_rad_s is None else np.asarray(omega_rad_s, dtype=float)
    resp = port_response(spec, w)
    out: dict[str, Any] = {"spec": {"k_n_m": spec.k_n_m, "b_n_s_m": spec.b_n_s_m, "m_kg": spec.m_kg,
                                    "p_gain": spec.p_gain, "latency_ms": spec.latency_ms},
                           "controller": "position-based impedance control (admittance control)"}
    for name in ("continuous", "sampled"):
        z = resp[name]
        ratio = z / resp["commanded"]
        zv = z / (1j * w)
        ok = np.isfinite(zv)
        re = zv.real[ok]
        i_min = int(np.argmin(re))
        samples = {}
        for wq in (0.1, 1.0, 10.0, 100.0, 1000.0):
            j = int(np.argmin(np.abs(w - wq)))
            if np.isfinite(z[j]):
                samples[f"{wq:g}"] = {"abs_ratio": float(abs(ratio[j])),
                                      "phase_deg": float(np.degrees(np.angle(ratio[j])))}
        neg = np.flatnonzero(re < 0.0)
        out[name] = {
            "band_10pct_rad_s": _band_edge(w, ratio, 0.1),
            "ratio_to_commanded": samples,
            "min_re_zv_n_s_m": float(re[i_min]),
            "min_re_zv_at_rad_s": float(w[ok][i_min]),
            "passive": bool(neg.size == 0),
            "non_passive_from_rad_s": float(w[ok][neg[0]]) if neg.size else None,
            "required_env_damping_n_s_m": float(max(0.0, -re[i_min])),
        }
    if spec.b_n_s_m == 0 and spec.m_kg == 0:
        b_grid = np.array([0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0])
        kw = z_width(spec, b_grid)
        out["z_width"] = [{"b_env_n_s_m": float(b), "max_k_env_n_m": (None if not math.isfinite(k) else float(k))}
                          for b, k in zip(b_grid, kw, strict=True)]
        # the singular value test on the same axis (P inside, eq. 3-11 direct form; identical joints: exact norm)
        lp = spec.loop()
        hd = lp.tracking_response(w[w < math.pi / lp.period_s], spec.p_gain)
        peak = float(np.max(curve_b(hd[:, None, None])))
        out["singular_value_test"] = {
            "peak_abs_h_minus_1_sampled": peak,
            "max_k_env_n_m": None if peak <= 1.0 else float(spec.k_n_m / (peak - 1.0)),
            "note": "curve A = 1 + K / K_E must exceed the peak: K_E < K / (peak - 1) for any B_E >= 0 it ignores",
        }
    return out
