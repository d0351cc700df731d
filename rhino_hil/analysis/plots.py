"""PNG figures in the manner of the thesis's (headless matplotlib, Agg backend).

Each ``fig_*`` function writes one file into a directory and returns its path.  Figures 3-8,
3-9 and 3-10 are "representative" in the thesis (no numbers given); the parameters used
here are stated in each figure's title and in :data:`ILLUSTRATIVE`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import control
import matplotlib.pyplot as plt
import numpy as np

from rhino_hil.analysis.robustness import curve_a, curve_b, frequency_grid_rad_s, refined_bound
from rhino_hil.analysis.stability import StabilityMap
from rhino_hil.analysis.thesis import (
    NEAR_ORIGIN_COND_PRINTED,
    closed_loop_poles,
    motor_tf,
    pi_tf,
    sigma_closed_form_printed,
)
from rhino_hil.control import defaults as td

__all__ = [
    "ILLUSTRATIVE", "fig_3_8", "fig_3_9", "fig_3_11", "fig_4_9", "fig_bode", "fig_port", "fig_root_locus", "write_all",
]

ILLUSTRATIVE: dict[str, float] = {
    "m_kg": 1.0,
    "b_n_s_m": 20.0,
    "k_n_m": 100.0,
    "k_e_n_m": 100.0,
    "m_e_kg": 0.1,
    "tau_s": 0.01,
    "k_e_stiff_n_m": 3.0e4,
}
"""Parameters of the representative Figs. 3-8 to 3-10 (ours: the thesis gives none)."""


def _save(fig: Any, out: Path, name: str) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / name
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def fig_root_locus(out: Path, pi: bool) -> Path:
    """Fig. 4-5 (k(s) = k, poles at k = 2) or Fig. 4-6 (PI, zero at -1, poles at k = 4)."""
    g = motor_tf()
    sys = (pi_tf(1.0) * g) if pi else g
    k_mark = td.NORMALISED_PI_K if pi else td.NORMALISED_P_ONLY_K
    rl = control.root_locus_map(sys, gains=np.concatenate([np.linspace(0, 10, 2001), np.linspace(10, 200, 400)]))
    fig, ax = plt.subplots(figsize=(6, 5))
    for i in range(rl.loci.shape[1]):
        ax.plot(rl.loci[:, i].real, rl.loci[:, i].imag, "b-", lw=1.2)
    ax.plot(np.real(control.poles(sys)), np.imag(control.poles(sys)), "kx", ms=9, label="open-loop poles")
    if pi:
        ax.plot([-td.NORMALISED_PI_ZERO_RAD_S], [0], "ko", mfc="none", ms=9, label="zero")
    cl = closed_loop_poles(k_mark * sys)
    ax.plot(cl.real, cl.imag, "rs", ms=7, label=f"k = {k_mark:g}: " + ", ".join(f"{p:.2f}" for p in cl))
    ax.axvline(0, color="0.6", lw=0.8)
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlim(-12, 1)
    ax.set_ylim(-8, 8)
    ax.set_xlabel("Re s [rad/s]")
    ax.set_ylabel("Im s [rad/s]")
    ax.set_title("Fig. 4-6: root locus with integral action" if pi else "Fig. 4-5: root locus for motor, k(s) = k")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    return _save(fig, out, "fig_4_6_root_locus_pi.png" if pi else "fig_4_5_root_locus.png")


def fig_bode(out: Path) -> Path:
    """Fig. 4-7: Bode plot of g(s) k(s) with the phase margin."""
    loop = pi_tf() * motor_tf()
    w = np.logspace(-2, 3, 600)
    resp = np.squeeze(loop(1j * w))
    _gm, pm, _sm, _wpc, wgc, _ = control.stability_margins(loop)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True)
    a1.semilogx(w, 20 * np.log10(np.abs(resp)))
    a1.axhline(0, color="0.5", lw=0.8)
    a1.axvline(wgc, color="r", lw=0.8, ls="--")
    a1.set_ylabel("|g k| [dB]")
    a1.grid(alpha=0.3, which="both")
    a1.set_title(f"Fig. 4-7: Bode plot of g(s) k(s), phase margin {pm:.1f} deg at {wgc:.2f} rad/s")
    phase = np.degrees(np.unwrap(np.angle(resp)))
    a2.semilogx(w, phase)
    a2.axhline(-180, color="0.5", lw=0.8)
    a2.axvline(wgc, color="r", lw=0.8, ls="--")
    a2.annotate(f"PM = {pm:.1f} deg", (wgc, -180 + pm), xytext=(wgc * 3, -150), arrowprops={"arrowstyle": "->"})
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [rad/s]")
    a2.grid(alpha=0.3, which="both")
    return _save(fig, out, "fig_4_7_bode.png")


def _one_pole(tau: float, w: np.ndarray) -> np.ndarray:
    return 1.0 / (tau * 1j * w + 1.0)


def fig_3_8(out: Path) -> Path:
    """Fig. 3-8: the scalar case of eqs. 3-6 to 3-8."""
    p = ILLUSTRATIVE
    w = frequency_grid_rad_s(1e-1, 1e4, 600)
    one = np.eye(1)
    a = curve_a(p["m_kg"] * one, p["b_n_s_m"] * one, p["k_n_m"] * one, p["k_e_n_m"] * one, p["m_e_kg"] * one, w)
    b = curve_b(_one_pole(p["tau_s"], w).reshape(-1, 1, 1))
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.loglog(w, a, label="A: sigma_min[1 + P^-1]  (eq. 3-7)")
    ax.loglog(w, b, label="B: sigma_max[H - 1]  (eq. 3-8)")
    ax.set_title(
        f"Fig. 3-8: scalar case  m={p['m_kg']:g}, b={p['b_n_s_m']:g}, k={p['k_n_m']:g}, "
        f"k_e={p['k_e_n_m']:g}, m_e={p['m_e_kg']:g}, tau={p['tau_s']:g}",
        fontsize=9,
    )
    ax.set_xlabel("frequency [rad/s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _save(fig, out, "fig_3_8_scalar.png")


def fig_3_9(out: Path, k_e_n_m: float, cond_values: dict[str, float], name: str, title: str) -> Path:
    """Figs. 3-9 / 3-10: curves A, B, C (= cond x B) and the refined bound of eq. 3-27."""
    p = ILLUSTRATIVE
    w = frequency_grid_rad_s(1e-1, 1e4, 600)
    eye = np.eye(2)
    a = curve_a(p["m_kg"] * eye, p["b_n_s_m"] * eye, p["k_n_m"] * eye, k_e_n_m * eye, p["m_e_kg"] * eye, w)
    hw = np.zeros((w.size, 2, 2), complex)
    hw[:, 0, 0] = _one_pole(2 * p["tau_s"], w)  # eq. 3-33: channels within a factor of two
    hw[:, 1, 1] = _one_pole(p["tau_s"], w)
    b = curve_b(hw)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.loglog(w, a, "k", label="A: sigma_min[I + (MF)^-1]")
    ax.loglog(w, b, "b", label="B: sigma_max[H - I]")
    for (lab, c), ls in zip(cond_values.items(), ("--", ":"), strict=False):
        ax.loglog(w, c * b, "r" + ls, label=f"C: cond(J) B, cond = {c:.3g} ({lab})")
        ax.loglog(w, refined_bound(hw, c)[0], "g" + ls, label=f"eq. 3-27, cond = {c:.3g}")
    ax.set_title(f"{title}  (k_e = {k_e_n_m:g} N/m, tau = {p['tau_s']:g}, 2 tau)", fontsize=9)
    ax.set_xlabel("frequency [rad/s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return _save(fig, out, name)


def fig_3_11(out: Path) -> Path:
    """Fig. 3-11: circles of equal condition number in the arm's plane (d = 1), correct and as printed."""
    levels = [1.5, 2, 3, 5, 10, 23]
    x = np.linspace(-2.05, 2.05, 201)
    xx, yy = np.meshgrid(x, x)
    r = np.hypot(xx, yy)
    alpha = 2.0 * np.arccos(np.clip(r / 2.0, 0, 1))  # r = 2 cos(alpha/2)
    c = np.abs(np.cos(alpha))
    with np.errstate(divide="ignore"):
        cond_true = np.sqrt((1 + c) / np.clip(1 - c, 1e-300, None))
        smax, smin = sigma_closed_form_printed(alpha)
        cond_printed = smax / np.clip(smin, 1e-300, None)
    mask = r > 2.0
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    panels = ((axes[0], cond_true, "from eq. 2-9 (correct)"), (axes[1], cond_printed, "eqs. 3-20/3-21 as printed"))
    for ax, data, lab in panels:
        cs = ax.contour(xx, yy, np.ma.masked_where(mask, data), levels=levels, colors="b")
        ax.clabel(cs, fmt="%g", fontsize=8)
        ax.add_patch(plt.Circle((0, 0), 2.0, fill=False, color="k"))
        ax.set_aspect("equal")
        ax.set_title(f"Fig. 3-11: cond(J) {lab}", fontsize=9)
        ax.set_xlabel("x / d")
        ax.set_ylabel("y / d")
    return _save(fig, out, "fig_3_11_condition.png")


def fig_4_9(out: Path, smap: StabilityMap) -> Path:
    """Fig. 4-9: regions over (k_z, k_Ez), side by side: test, exact sampled, lockstep simulation."""
    spec = smap.spec
    kz, ke = spec.k_task_n_m, spec.k_env_n_m
    name_ax = ("r", "z", "psi")[spec.axis]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), sharey=True)
    ax = axes[0]
    for name, col in (("cond", "C3"), ("scaled", "C1"), ("direct", "C2"), ("direct_sampled", "C0")):
        reg = smap.regions[name].T.astype(float)
        if reg.any() and not reg.all():
            ax.contour(kz, ke, reg, levels=[0.5], colors=col)
        ax.plot([], [], color=col, label=f"proven safe below: {name}")
    ax.set_title(f"singular value test (cond J = {smap.cond_j:.3g}, scaled {smap.scaled_cond_j:.3g})", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    exact = smap.regions["exact_sampled"].T.astype(float)
    axes[1].contourf(kz, ke, exact, levels=[-0.5, 0.5, 1.5], colors=["#f4c7c3", "#c8e6c9"])
    axes[1].set_title(
        f"exact sampled-data loop (T = {spec.loop.period_s * 1e3:g} ms, latency {spec.loop.latency_s * 1e3:.3g} ms)",
        fontsize=9,
    )
    sim = smap.simulated
    ax = axes[2]
    if sim:
        pts = np.array([[c["k_task_n_m"], c["k_env_n_m"], 1.0 if c["stable"] else 0.0] for c in sim["cells"]])
        ax.scatter(pts[pts[:, 2] == 1, 0], pts[pts[:, 2] == 1, 1], marker="o", c="g", label="stable")
        ax.scatter(pts[pts[:, 2] == 0, 0], pts[pts[:, 2] == 0, 1], marker="x", c="r", label="unstable")
        ax.legend(fontsize=8)
        ax.set_title(f"lockstep simulation, virtual Rhino ({sim.get('scene', '')})", fontsize=9)
    else:
        ax.text(0.5, 0.5, "no simulation run", ha="center", transform=ax.transAxes)
        ax.set_title("lockstep simulation", fontsize=9)
    if smap.regions["exact_sampled"].any():
        for a_ in axes[1:]:
            a_.contour(kz, ke, smap.regions["exact_sampled"].T.astype(float), levels=[0.5], colors="k", linewidths=0.8)
    for a_ in axes:
        a_.set_xscale("log")
        a_.set_yscale("log")
        a_.set_xlabel(f"k_{name_ax} desired stiffness [N/m]")
        a_.grid(alpha=0.3, which="both")
    axes[0].set_ylabel(f"k_E{name_ax} environment stiffness [N/m]")
    fig.suptitle("Fig. 4-9: regions of stability", fontsize=11)
    return _save(fig, out, "fig_4_9_regions.png")


def fig_4_10(out: Path, smap: StabilityMap) -> Path:
    """Fig. 4-10: the chapter-4 test, curve A for several k_Ez/k_z against curves B and C."""
    from rhino_hil.analysis.stability import _tracking_h

    spec = smap.spec
    w = frequency_grid_rad_s(1e-2, 3e3, 500)
    b = np.abs(_tracking_h(spec.loop, w) - 1)
    wd = w[w < math.pi / spec.loop.period_s]
    bd = np.abs(spec.loop.tracking_response(wd) - 1)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.loglog(w, b, "b", label="B: |h - 1| (continuous h)")
    ax.loglog(wd, bd, "b:", label="B: |h - 1| (sampled h, latency incl.)")
    ax.loglog(w, smap.cond_j * b, "r--", label=f"C: cond(J) B, cond = {smap.cond_j:.3g}")
    p = spec.p_task[spec.axis]
    for i, ratio in enumerate((0.3, 1, 3, 10)):
        ax.axhline(1 + 1 / (p * ratio), color="k", lw=0.8, ls="-.")
        ax.text(w[0] * 1.2 * 8.0**i, (1 + 1 / (p * ratio)) * 1.04, f"A: k_E/k = {ratio:g}", fontsize=7)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_title("Fig. 4-10: singular value robustness test (M(s) = K^-1, F = K_E)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower right")
    return _save(fig, out, "fig_4_10_test.png")


def write_all(out_dir: str | Path, smap: StabilityMap, near_origin_cond: float) -> list[Path]:
    """Write every figure; returns the paths."""
    out = Path(out_dir)
    stiff = ILLUSTRATIVE["k_e_stiff_n_m"]
    conds = {"thesis": NEAR_ORIGIN_COND_PRINTED, "correct at r = 0.17": near_origin_cond}
    return [
        fig_root_locus(out, pi=False),
        fig_root_locus(out, pi=True),
        fig_bode(out),
        fig_3_8(out),
        fig_3_9(out, ILLUSTRATIVE["k_e_n_m"], conds, "fig_3_9_multivariable.png", "Fig. 3-9: multivariable test"),
        fig_3_9(out, stiff, conds, "fig_3_10_fails.png", "Fig. 3-10: multivariable test that fails"),
        fig_3_11(out),
        fig_4_9(out, smap),
        fig_4_10(out, smap),
    ]


def fig_port(out: Path, spec: Any) -> Path:
    """The interaction port (:mod:`.port`): |Z_port| and phase against the command, Re Z_v, the Z-width."""
    from rhino_hil.analysis.port import port_response, z_width

    w = frequency_grid_rad_s(1e-2, 3e3, 500)
    resp = port_response(spec, w)
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax = axes[0, 0]
    for name, style in (("commanded", "k--"), ("continuous", "b-"), ("sampled", "r-")):
        ax.loglog(w, np.abs(resp[name]), style, label=name)
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("|Z| = |f / x| (N/m)")
    ax.set_title(f"port vs command: K = {spec.k_n_m:g} N/m, P = {spec.p_gain:g}, latency {spec.latency_ms:g} ms",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for name, style in (("continuous", "b-"), ("sampled", "r-")):
        ax.semilogx(w, np.degrees(np.angle(resp[name] / resp["commanded"])), style, label=name)
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("phase of Z_port / Z_cmd (deg)")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    for name, style in (("continuous", "b-"), ("sampled", "r-")):
        zv = resp[name] / (1j * w)
        ax.semilogx(w, np.sign(zv.real) * np.log10(1.0 + np.abs(zv.real)), style, label=name)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("sign(Re Z_v) log10(1 + |Re Z_v| / (N s/m))")
    ax.set_title("passivity: Re Z_v >= 0 is passive", fontsize=9)
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    if spec.b_n_s_m == 0 and spec.m_kg == 0:
        b = np.concatenate([[0.0], np.logspace(-1, 2, 40)])
        kmax = z_width(spec, b)
        ax.plot(b, kmax, "r-", label="exact sampled loop: largest stable K_E")
        ax.set_xlabel("B_E (N s/m)")
        ax.set_ylabel("K_E (N/m)")
        ax.set_yscale("log")
        ax.set_title("Z-width of the sampled port (stable below the line)", fontsize=9)
        ax.legend(fontsize=8)
    else:
        ax.axis("off")
    return _save(fig, out, "port.png")
