"""``rhino-hil bench analysis``: a 100 x 100 stability map, singular value test and exact analysis, timed.

Two timings per round, both over the same ``n x n`` grid of (k_z, k_Ez) (issue 6, part 5;
target < 2 s each on this machine):

``test_s``
    Every form of the singular value test (eq. 3-16, its diagonal-scaled form, eq. 3-27,
    eq. 3-11 with the continuous and with the sampled tracking loop), vectorised over the
    grid and 400 frequencies.
``exact_s``
    Spectral radius of the full 3-joint linearised sampled-data loop (1 ms period) for every
    grid point: one batched ``numpy.linalg.eigvals`` of the closed-loop matrices.

Baselines from the same run: the per-cell route (a python loop calling
:func:`rhino_hil.analysis.robustness.robustness_test`, and python-control's ``c2d`` +
``feedback`` + ``poles`` per cell) on a sample of cells, extrapolated to the grid.  Each
figure is the median of ``--repeats`` rounds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

import numpy as np

__all__ = ["register", "run_analysis_benchmark"]

TARGET_S = 2.0
"""Issue 6, part 5: each map under 2 s."""


def _per_cell_test_s(spec: Any, cells: int) -> float:
    from rhino_hil.analysis.robustness import robustness_test
    from rhino_hil.analysis.stability import _tracking_h

    w = np.logspace(-2, np.log10(3e3), 400)
    h = _tracking_h(spec.loop, w)
    jac = spec.jacobian
    rng = np.random.default_rng(0)

    def h_of_s(s: Any) -> Any:
        return h

    t0 = time.perf_counter()
    for _ in range(cells):
        kz = float(rng.choice(spec.k_task_n_m))
        ke = float(rng.choice(spec.k_env_n_m))
        k = np.diag([spec.other_k[0], kz, spec.other_k[2]])
        k_e = np.diag([0.0, ke, 0.0])
        z = np.zeros((3, 3))
        robustness_test(z, z, k, k_e, z, h_of_s, jac, w, np.diag(spec.p_task))
    return (time.perf_counter() - t0) / cells


def _per_cell_exact_s(spec: Any, cells: int) -> float:
    import control

    loop = spec.loop
    g = control.tf([loop.plant_gain_rad_per_vs], [loop.motor_tau_s, 1.0, 0.0])
    gd = control.c2d(g, loop.period_s, "zoh")
    z = control.tf([1.0, 0.0], [1.0], loop.period_s)
    c = loop.kp_v_per_rad + loop.ki_v_per_rad_s * loop.period_s * z / (z - 1)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(cells):
        mu = spec.p_task[spec.axis] * (1 + float(rng.choice(spec.k_env_n_m)) / float(rng.choice(spec.k_task_n_m)))
        for m in (mu, spec.p_task[0], spec.p_task[2]):  # three task channels
            cl = control.feedback(m * gd * c, 1)
            np.max(np.abs(control.poles(cl)))
    return (time.perf_counter() - t0) / cells


def run_analysis_benchmark(n: int = 100, repeats: int = 5, baseline_cells: int = 30) -> dict[str, Any]:
    """Time the two maps ``repeats`` times and the per-cell baselines once per round.

    Returns
    -------
    dict
        Medians in seconds, extrapolated baselines, speed-ups and the target verdicts.
    """
    from rhino_hil.analysis.stability import MapSpec, stability_map

    spec = MapSpec(np.logspace(0, 3, n), np.logspace(1, 6, n))
    test_s, exact_s, base_test, base_exact = [], [], [], []
    stable = 0
    for _ in range(repeats):
        smap = stability_map(spec)
        test_s.append(smap.timings_s["singular_value_tests_s"])
        exact_s.append(smap.timings_s["exact_sampled_s"])
        stable = int(smap.regions["exact_sampled"].sum())
        base_test.append(_per_cell_test_s(spec, baseline_cells) * n * n)
        base_exact.append(_per_cell_exact_s(spec, baseline_cells) * n * n)
    med = statistics.median
    return {
        "grid": [n, n],
        "repeats": repeats,
        "test_s": med(test_s),
        "exact_s": med(exact_s),
        "baseline_per_cell_test_s": med(base_test),
        "baseline_per_cell_python_control_exact_s": med(base_exact),
        "speedup_test": med(b / t for b, t in zip(base_test, test_s, strict=True)),
        "speedup_exact": med(b / t for b, t in zip(base_exact, exact_s, strict=True)),
        "target_s": TARGET_S,
        "test_meets_target": med(test_s) < TARGET_S,
        "exact_meets_target": med(exact_s) < TARGET_S,
        "stable_cells": stable,
    }


def _cmd(args: argparse.Namespace) -> int:
    res = run_analysis_benchmark(args.n, args.repeats, args.baseline_cells)
    if args.json:
        json.dump(res, sys.stdout, indent=1)
        print()
        return 0
    print(f"stability map {res['grid'][0]} x {res['grid'][1]}, median of {res['repeats']} rounds")
    print(
        f"  singular value tests  {res['test_s']:.3f} s  (per-cell loop {res['baseline_per_cell_test_s']:.2f} s, "
        f"x{res['speedup_test']:.0f})  target < {TARGET_S:g} s: {'met' if res['test_meets_target'] else 'MISSED'}"
    )
    print(
        f"  exact sampled loop    {res['exact_s']:.3f} s  (python-control per cell "
        f"{res['baseline_per_cell_python_control_exact_s']:.2f} s, x{res['speedup_exact']:.0f})"
        f"  target < {TARGET_S:g} s: "
        f"{'met' if res['exact_meets_target'] else 'MISSED'}"
    )
    return 0


def register(subparsers: Any) -> None:
    """Add ``analysis`` under ``bench``."""
    p = subparsers.add_parser("analysis", help="time a 100 x 100 stability map (test and exact analysis)")
    p.add_argument("--n", type=int, default=100, help="grid points per axis")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--baseline-cells", type=int, default=30, help="cells timed for the per-cell baselines")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd)
