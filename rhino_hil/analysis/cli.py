"""``rhino-hil analyze thesis|robustness|stability``: chapter 3 and 4 as commands.

- ``thesis [--json] [--plots DIR]``: every claim, printed beside its recomputation.
- ``robustness``: the singular value test for given M, B, K, K_E, M_E, H and configurations.
- ``stability``: the Fig. 4-9 map (test, exact sampled-data loop, optional lockstep simulation).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

__all__ = ["register"]


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc


def _diag(values: list[float], n: int, name: str) -> Any:
    import numpy as np

    from rhino_hil.analysis.robustness import AnalysisError

    if len(values) == 1:
        values = values * n
    if len(values) != n:
        raise AnalysisError(f"--{name}: expected 1 or {n} values, got {len(values)}")
    return np.diag(values)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def _finite(obj: Any) -> Any:
    """Replace inf/nan by strings so the output is strict JSON."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def _cmd_thesis(args: argparse.Namespace) -> int:
    from rhino_hil.analysis.thesis import format_report, thesis_report

    rep = thesis_report()
    if args.plots:
        import numpy as np

        from rhino_hil.analysis.plots import write_all
        from rhino_hil.analysis.stability import MapSpec, stability_map

        smap = stability_map(MapSpec(np.logspace(0, 3, 60), np.logspace(1, 6, 60)))
        rep["plots"] = [str(p) for p in write_all(args.plots, smap, rep["near_origin"]["cond_computed"])]
    if args.json:
        json.dump(_finite(rep), sys.stdout, indent=1, default=_json_default)
        print()
    else:
        print(format_report(rep))
        for p in rep.get("plots", []):
            print(f"wrote {p}")
    return 0


def _h_system(spec: str, n: int, latency_s: float) -> Any:
    """``H``: ``pi`` (the Rhino's continuous PI loop), ``sampled`` (its discrete loop) or ``tau:T1,..`` (one-pole)."""
    import control
    import numpy as np

    from rhino_hil.analysis.robustness import AnalysisError
    from rhino_hil.analysis.sampled import SampledLoop
    from rhino_hil.control import defaults as td

    if spec == "pi":
        g = control.tf([td.PLANT_GAIN_RAD_PER_VS], [td.MOTOR_TIME_CONSTANT_S, 1.0, 0.0])
        k = control.tf([td.PI_KP_V_PER_RAD, td.PI_KI_V_PER_RAD_S], [1.0, 0.0])
        h = control.feedback(g * k, 1)
        return lambda s: np.squeeze(h(s))
    if spec == "sampled":
        loop = SampledLoop(latency_s=latency_s)

        def hs(s: Any) -> Any:
            return loop.tracking_response(np.imag(s))

        return hs
    if spec.startswith("tau:"):
        taus = _floats(spec[4:])
        if len(taus) == 1:
            taus = taus * n
        if len(taus) != n:
            raise AnalysisError(f"--h tau: expected 1 or {n} time constants")

        def hd(s: Any) -> Any:
            out = np.zeros((s.size, n, n), complex)
            for i, t in enumerate(taus):
                out[:, i, i] = 1.0 / (t * s + 1.0)
            return out

        return hd
    raise AnalysisError(f"--h: expected pi, sampled or tau:T1,T2,..., got {spec!r}")


def _cmd_robustness(args: argparse.Namespace) -> int:
    import numpy as np

    from rhino_hil.analysis.robustness import frequency_grid_rad_s, robustness_test
    from rhino_hil.control import kinematics as kin

    n = 2 if args.planar else 3
    if args.planar:
        thetas = [kin.planar_jacobian(math.radians(a), math.radians(a) - math.radians(al)) for a, al in args.alpha]
        jac = np.stack(thetas) if thetas else np.eye(2)[None]
    else:
        poses = args.theta_deg or [list(np.degrees(kin.inverse([0.30, 0.05, 0.0])))]
        jac = np.stack([kin.jacobian([math.radians(v) for v in (*p, 0, 0, 0)][:6]) for p in poses])
    mats = [_diag(v, n, name) for v, name in ((args.m, "m"), (args.b, "b"), (args.k, "k"), (args.k_env, "k-env"))]
    m_e = _diag(args.m_env, n, "m-env")
    p = _diag(args.p, n, "p")
    w = frequency_grid_rad_s(args.omega_min, args.omega_max, args.n_omega)
    if args.h == "sampled":
        w = w[w < math.pi / 1e-3]
    m, b, k, k_e = mats
    res = robustness_test(m, b, k, k_e, m_e, _h_system(args.h, n, args.latency_ms * 1e-3), jac, w, p)
    out = res.as_dict()
    if args.json:
        json.dump(_finite(out), sys.stdout, indent=1, default=_json_default)
        print()
    else:
        print(
            f"nominal loop (H = I) stable: {res.nominal_stable}; cond(J) per configuration: "
            + ", ".join(f"{c:.4g}" for c in res.cond_j)
        )
        print(f"curve A min {np.min(res.curve_a):.4g}, curve B peak {np.max(res.curve_b):.4g}")
        for name, v in res.verdicts.items():
            print(f"  {name:8s} {v.text}")
    return 0 if all(v.proven_safe for v in res.verdicts.values()) or not args.strict else 3


def _pose(theta_rad: Any) -> dict[str, float]:
    """Tool pose (cylindrical r, z, psi) at the map's configuration."""
    import numpy as np

    from rhino_hil.control import kinematics as kin

    th = np.zeros(6)
    th[:3] = np.asarray(theta_rad, dtype=float)
    r, z, psi = (float(v) for v in kin.forward(th, "cylindrical"))
    return {"r_m": r, "z_m": z, "psi_rad": psi}


def _cmd_stability(args: argparse.Namespace) -> int:
    import numpy as np

    from rhino_hil.analysis.sampled import SampledLoop
    from rhino_hil.analysis.stability import MapSpec, boundary_slopes, stability_map

    if args.simulate == -1 or (args.simulate and args.grid):
        args.simulate = args.grid or 5
    axis = {"r": 0, "z": 1}[args.axis]
    latency_s = args.latency_ms * 1e-3
    measured = None
    if args.measure_latency:
        from rhino_hil.analysis.lockstep import measure_latency

        measured = measure_latency(args.measure_latency)
        latency_s = measured["turnaround_median_s"]
    extra: dict[str, Any] = {}
    if args.simulate and axis == 0:
        from rhino_hil.analysis.lockstep import contact_theta

        extra["theta_rad"] = contact_theta()  # the wall experiment's pose, radial axis
    elif args.simulate:
        from rhino_hil.analysis.contact import SURFACE_HEIGHT_M, SURFACE_RADIUS_M
        from rhino_hil.control import kinematics as kin

        extra["theta_rad"] = kin.inverse([SURFACE_RADIUS_M, SURFACE_HEIGHT_M, 0.0], "cylindrical")[:3]  # the press
    spec = MapSpec(
        np.logspace(math.log10(args.k_range[0]), math.log10(args.k_range[1]), args.n),
        np.logspace(math.log10(args.k_env_range[0]), math.log10(args.k_env_range[1]), args.n),
        axis=axis,
        env_damping_n_s_m=args.env_damping,
        loop=SampledLoop(latency_s=latency_s),
        **extra,
    )
    smap = stability_map(spec)
    slopes = boundary_slopes(spec)
    if args.simulate and spec.axis == 1:
        from rhino_hil.analysis.contact import simulate_map

        ks = np.geomspace(args.sim_k_range[0], args.sim_k_range[1], args.simulate)
        kes = np.geomspace(args.sim_k_env_range[0], args.sim_k_env_range[1], args.simulate)
        sim = simulate_map(ks, kes, latency_ms=latency_s * 1e3, b_env_n_s_m=spec.env_damping_n_s_m,
                           hold_s=args.sim_duration, seed=args.seed, cache_dir=args.cache, workers=args.workers,
                           scheduler=args.scheduler, progress=sys.stderr)
        for c in sim["cells"]:
            c["k_task_n_m"] = c["k_desired_n_m"]
        sim.update(scene="stiff-surface plate (scenario per cell)", agreement_with_exact=sim["agreement"])
        smap.simulated = sim
    elif args.simulate:
        from rhino_hil.analysis.lockstep import simulate_grid

        smap.simulated = simulate_grid(
            spec,
            args.simulate,
            cache_dir=args.cache,
            duration_s=args.sim_duration,
            seed=args.seed,
            k_range_n_m=tuple(args.sim_k_range),
            k_env_range_n_m=tuple(args.sim_k_env_range),
        )
    model_plant = None
    if args.model_plant:
        from rhino_hil.analysis.lockstep import model_plant_grid

        model_plant = model_plant_grid(
            args.model_plant, k_range_n_m=tuple(args.sim_k_range), k_env_range_n_m=tuple(args.sim_k_env_range)
        )
    out: dict[str, Any] = {
        "axis": "rz"[spec.axis] if spec.axis < 2 else "psi",
        "theta_rad": spec.theta_rad.tolist(),
        "pose": _pose(spec.theta_rad),
        "cond_j": smap.cond_j,
        "cond_j_basis": "r-z arm block of the cylindrical Jacobian (psi apart; unit-consistent)",
        "cond_j_full_3x3_mixed_units": float(np.linalg.cond(spec.jacobian)),
        "scaled_cond_j": smap.scaled_cond_j,
        "period_s": spec.loop.period_s,
        "latency_s": latency_s,
        "latency_measurement": measured,
        "env_damping_n_s_m": spec.env_damping_n_s_m,
        "max_k_env_over_k": slopes,
        "conservativeness": smap.conservativeness(),
        "timings_s": smap.timings_s,
        "simulated": smap.simulated,
        "model_plant": model_plant,
    }
    if args.plots:
        from rhino_hil.analysis.plots import fig_4_9, fig_4_10

        out["plots"] = [str(fig_4_9(_path(args.plots), smap)), str(fig_4_10(_path(args.plots), smap))]
    if args.json:
        json.dump(_finite(out), sys.stdout, indent=1, default=_json_default)
        print()
        return 0
    print(
        f"axis {out['axis']}, configuration theta = {np.round(spec.theta_rad, 4).tolist()} rad, "
        f"cond(J) = {smap.cond_j:.4g} (best diagonal scaling {smap.scaled_cond_j:.4g})"
    )
    print(
        f"loop period {spec.loop.period_s * 1e3:g} ms, latency {latency_s * 1e3:.4g} ms, "
        f"environment damping {spec.env_damping_n_s_m:g} N s/m"
    )
    print("largest k_E/k each region allows (slope of its wedge):")
    for k, v in slopes.items():
        if k != "peak_sensitivity":
            print(f"  {k:15s} {v:10.4g}")
    print(f"peak |1 - h| (continuous tracking loop) = {slopes['peak_sensitivity']:.4g}")
    base = slopes["cond"]
    if base > 0 and math.isfinite(base):
        gains = ", ".join(
            f"{k} x{slopes[k] / base:.3g}" for k in ("scaled", "refined", "direct_sampled", "exact_sampled")
        )
        print(f"§5.2, less conservative? allowed k_E/k relative to eq. 3-16: {gains}")
    cons = out["conservativeness"]
    print(f"stable cells (exact sampled) {cons['stable_cells']} of {cons['cells']}; share each test proves:")
    for k in ("cond", "scaled", "refined", "direct", "direct_sampled"):
        c = cons[k]
        share, bad = c["fraction_of_stable_proven"], c["proven_but_unstable_cells"]
        print(f"  {k:15s} {share:.3f}  (proven but unstable: {bad})")
    if smap.simulated:
        sim = smap.simulated
        agree = sim.get("agreement_with_exact")
        print(f"lockstep simulation: {len(sim['cells'])} cells, agreement with the exact analysis {agree}")
    if model_plant:
        print(
            f"controller on the thesis plant: {len(model_plant['cells'])} cells, agreement with the exact analysis "
            f"{model_plant['agreement_with_exact']:.3g}"
        )
    for p in out.get("plots", []):
        print(f"wrote {p}")
    return 0


def _cmd_port(args: argparse.Namespace) -> int:
    from rhino_hil.analysis.port import PortSpec, port_report

    spec = PortSpec(args.k, args.b, args.m, args.p, args.latency_ms)
    rep = port_report(spec)
    if args.plots:
        from rhino_hil.analysis.plots import fig_port

        rep["plots"] = [str(fig_port(_path(args.plots), spec))]
    if args.json:
        json.dump(_finite(rep), sys.stdout, indent=1, default=_json_default)
        print()
        return 0
    print(f"{rep['controller']}: commanded K = {spec.k_n_m:g} N/m, B = {spec.b_n_s_m:g} N s/m, M = {spec.m_kg:g} kg,"
          f" P = {spec.p_gain:g}, latency {spec.latency_ms:g} ms")
    for name in ("continuous", "sampled"):
        r = rep[name]
        print(f"  {name:10s} Z_port within 10 % of the command up to {r['band_10pct_rad_s']} rad/s; "
              f"min Re Z_v {r['min_re_zv_n_s_m']:.4g} N s/m at {r['min_re_zv_at_rad_s']:.4g} rad/s "
              f"({'passive' if r['passive'] else 'not passive from {:.4g} rad/s'.format(r['non_passive_from_rad_s'])})")
    for row in rep.get("z_width", []):
        print(f"  Z-width: B_E = {row['b_env_n_s_m']:5g} N s/m -> K_E < {row['max_k_env_n_m']} N/m")
    if "singular_value_test" in rep:
        print(f"  singular value test (sampled, P inside): K_E < {rep['singular_value_test']['max_k_env_n_m']} N/m")
    for p in rep.get("plots", []):
        print(f"wrote {p}")
    return 0


def _path(text: str) -> Any:
    from pathlib import Path

    return Path(text)


def register(subparsers: Any) -> None:
    """Add ``analyze`` with ``thesis``, ``robustness``, ``stability`` and ``port``."""
    parser = subparsers.add_parser(
        "analyze", help="chapter 3/4 analysis: thesis claims, robustness test, stability map"
    )
    sub = parser.add_subparsers(dest="analysis", metavar="ANALYSIS", required=True)

    p = sub.add_parser("thesis", help="recompute every quantitative claim of the thesis")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures in the manner of the thesis's")
    p.set_defaults(func=_cmd_thesis)

    p = sub.add_parser("robustness", help="singular value test (eqs. 3-11, 3-16, 3-27) for given gains")
    p.add_argument("--m", type=_floats, default=[0.0], help="reference mass per axis [kg] (eq. 3-9)")
    p.add_argument("--b", type=_floats, default=[0.0], help="reference damping per axis [N s/m]")
    p.add_argument("--k", type=_floats, default=[20.0], help="reference stiffness per axis [N/m]")
    p.add_argument("--k-env", type=_floats, default=[50.0], help="environment stiffness per axis [N/m] (eq. 3-10)")
    p.add_argument("--m-env", type=_floats, default=[0.0], help="environment mass per axis [kg]")
    p.add_argument("--p", type=_floats, default=[1.0], help="work-space gain P per axis (Fig. 4-2)")
    p.add_argument("--h", default="pi", help="H(s): pi (Rhino PI loop), sampled (discrete, latency) or tau:T1,T2,...")
    p.add_argument("--latency-ms", type=float, default=0.0, help="link latency for --h sampled")
    p.add_argument("--theta-deg", type=_floats, action="append", help="configuration elbow,shoulder,waist in degrees")
    p.add_argument("--planar", action="store_true", help="the thesis's planar 2-link arm (d = 1) instead")
    p.add_argument("--alpha", type=_floats, action="append", default=[], help="planar: phi1,alpha in degrees")
    p.add_argument("--omega-min", type=float, default=1e-2)
    p.add_argument("--omega-max", type=float, default=3e3)
    p.add_argument("--n-omega", type=int, default=600)
    p.add_argument("--strict", action="store_true", help="exit 3 unless every form proves safety")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_robustness)

    p = sub.add_parser("stability", help="Fig. 4-9 map: test vs exact sampled-data loop vs lockstep simulation")
    p.add_argument("--axis", choices=("z", "r"), default="z", help="task axis of the map (the wall scene acts on r)")
    p.add_argument("--n", type=int, default=60, help="grid points per axis")
    p.add_argument("--k-range", type=_floats, default=[1.0, 1000.0], help="desired stiffness range [N/m]")
    p.add_argument("--k-env-range", type=_floats, default=[10.0, 1e6], help="environment stiffness range [N/m]")
    p.add_argument("--latency-ms", type=float, default=0.0, help="link latency (0 = lockstep)")
    p.add_argument("--measure-latency", metavar="URL", help="measure the turnaround on this device URL first")
    p.add_argument("--env-damping", type=float, default=0.0, help="environment damping [N s/m]")
    p.add_argument("--simulate", type=int, nargs="?", const=-1, default=0, metavar="N",
                   help="N x N lockstep simulations (z: the stiff-surface scenario per cell, as a sweep on every "
                        "core; r: the wall scene); N from --grid when not given here")
    p.add_argument("--grid", type=int, default=None, metavar="N",
                   help="with --simulate: N x N cells (rhino-hil analyze stability --simulate --grid 50)")
    p.add_argument("--workers", type=int, default=None, help="with --simulate (z): local worker processes")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="with --simulate (z): run the cells on this Dask cluster (the cluster extra)")
    p.add_argument("--sim-duration", type=float, default=1.5, help="seconds of device time per simulation")
    p.add_argument("--sim-k-range", type=_floats, default=[10.0, 300.0], help="desired stiffness range simulated [N/m]")
    p.add_argument("--sim-k-env-range", type=_floats, default=[1e3, 1e6], help="wall stiffness range simulated [N/m]")
    p.add_argument("--cache", default=None, help="directory caching simulation results")
    p.add_argument(
        "--model-plant", type=int, default=0, metavar="N", help="N x N runs of the controller on the thesis plant"
    )
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--plots", metavar="DIR")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_stability)

    p = sub.add_parser("port", help="the impedance the pen presents (admittance control) vs the commanded K, B, M")
    p.add_argument("--k", type=float, default=20.0, help="commanded stiffness [N/m]")
    p.add_argument("--b", type=float, default=0.0, help="commanded damping [N s/m]")
    p.add_argument("--m", type=float, default=0.0, help="commanded mass [kg]")
    p.add_argument("--p", type=float, default=1.0, help="workspace gain P of the axis")
    p.add_argument("--latency-ms", type=float, default=0.0, help="sample-to-command latency of the sampled port")
    p.add_argument("--plots", metavar="DIR", help="write port.png")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_port)
