"""``rhino-hil sweep SCENARIO --grid ... [--seeds N] [--workers N | --scheduler tcp://HOST:8786] -o DIR``.

Each cell of the grid (every combination of the ``--grid`` values, times ``--seeds`` seeds) is
one run of the scenario on the in-process lockstep runner
(:mod:`rhino_hil.headless.inprocess`).  Locally the runs go to a process pool on every core;
with ``--scheduler`` to an existing Dask distributed cluster (``pip install 'rhino-hil[cluster]'``,
the same environment on every worker).  Results in DIR: ``runs.jsonl`` (one line per run, as it
finishes: what a re-run resumes from), ``results.csv`` (``results.parquet`` with pyarrow) and,
for a 2-D grid, ``heatmap_METRIC.png`` per metric.  The exit code is 0 when every cell ran, 1
when a cell failed (its error is in the table), 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rhino_hil.errors import RhinoHilError

__all__ = ["register"]


def _cmd(args: argparse.Namespace) -> int:
    from rhino_hil.sweep.grid import GridError, cells, parse_axis
    from rhino_hil.sweep.heatmap import heatmaps
    from rhino_hil.sweep.run import check_options, run_sweep

    try:
        axes = [parse_axis(g) for g in args.grid]
        check_options(args.scenario, [a.name for a in axes])
        if args.seeds < 1:
            raise GridError("--seeds must be >= 1")
        grid = cells(axes, list(range(args.first_seed, args.first_seed + args.seeds)))
    except GridError as exc:
        print(f"rhino-hil sweep: {exc}", file=sys.stderr)
        return 2
    out = Path(args.output)
    try:
        outcome = run_sweep(args.scenario, grid, out, workers=args.workers, scheduler=args.scheduler,
                            max_device_s=args.max_device_s, progress=None if args.quiet else sys.stderr)
    except RhinoHilError as exc:
        print(f"rhino-hil sweep: {exc}", file=sys.stderr)
        return 2
    pngs = [] if args.no_heatmaps else heatmaps(outcome.rows, axes, out, args.scenario)
    print(f"{outcome.total} cells: {outcome.ran} run now, {outcome.skipped} finished before, "
          f"{outcome.failed} failed")
    for path in [*outcome.files, *pngs]:
        print(f"  {path}")
    return 1 if outcome.failed else 0


def register(subparsers: Any) -> None:
    """Add ``rhino-hil sweep``."""
    p = subparsers.add_parser("sweep", help="a scenario over a parameter grid times seeds (all cores or Dask)")
    p.add_argument("scenario", help="a scenario name (rhino-hil scenario list)")
    p.add_argument("--grid", action="append", required=True, metavar="NAME=SPEC",
                   help="NAME=LO:HI:log:N, NAME=LO:HI:lin:N or NAME=a,b,c; repeat for more axes "
                        "(NAME: an option of the scenario, or impedance=on,off)")
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="device seeds per cell (default: %(default)s)")
    p.add_argument("--first-seed", type=int, default=1, metavar="S", help="seeds are S .. S+N-1 (default: 1)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="local processes (default: every core)")
    where.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask distributed scheduler")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="results directory (re-run to resume)")
    p.add_argument("--max-device-s", type=float, metavar="S", help="cap each run's device time (s)")
    p.add_argument("--no-heatmaps", action="store_true", help="write the table only")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd)
