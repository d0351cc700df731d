"""Running a sweep: one in-process lockstep run per cell, on a process pool or a Dask cluster.

Every finished run is appended at once to ``runs.jsonl`` in the output directory (one JSON
object per line: the parameters, the seed, every scalar metric of the scenario, ``wall_s`` and
``error``), so a sweep that is stopped loses only the runs in flight; a re-run reads that file and
skips every cell already finished without error (cells that failed are tried again).  At the end
the table is written in grid order to ``results.csv`` (and ``results.parquet`` when pyarrow is
installed).  A cell that raises is recorded with its error; it never aborts the sweep.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Callable, Generator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from rhino_hil.errors import RhinoHilError
from rhino_hil.sweep.grid import Cell, GridError

__all__ = [
    "CellSpec",
    "SweepOutcome",
    "check_options",
    "read_runs",
    "run_cell",
    "run_sweep",
    "write_table",
]

RUN_OPTIONS = ("impedance",)
"""Grid names that are arguments of the run, not options of the scenario's program (``impedance=on,off``)."""

_DROP = ("scenario", "scene", "description", "seed", "runs")
"""Result keys not copied into a row: constant over the sweep, the seed (a column already), or not scalar."""


@dataclass(frozen=True)
class CellSpec:
    """What a worker needs for one cell (picklable: it crosses to pool and cluster workers)."""

    scenario: str
    cell: Cell
    max_device_s: float | None = None


def check_options(scenario: str, names: list[str]) -> None:
    """Refuse a grid name that the scenario's program builder never reads (a typo would sweep nothing).

    The builder is run once on the scene's nominal facts with an options mapping that records
    every key it looks up; those keys, and :data:`RUN_OPTIONS`, are the names a grid may use.
    """
    from rhino_hil.headless import scenarios as scn

    sc = scn.SCENARIOS.get(scenario)
    if sc is None:
        raise GridError(f"unknown scenario {scenario!r}; try: {', '.join(scn.SCENARIOS)}")
    class Recording(dict[str, Any]):
        seen: set[str] = set()

        def get(self, key: str, default: Any = None) -> Any:
            self.seen.add(key)
            return super().get(key, default)

        def __getitem__(self, key: str) -> Any:
            self.seen.add(key)
            return super().__getitem__(key)

        def __contains__(self, key: object) -> bool:
            self.seen.add(str(key))
            return super().__contains__(key)

    probe = Recording()
    if sc.scene_text is not None:  # a scenario that writes its own scene (the plate) reads options there too
        import tempfile

        with tempfile.TemporaryDirectory(prefix="rhino-sweep-") as tmp:
            path = Path(tmp) / f"{sc.scene}.toml"
            path.write_text(sc.scene_text(probe), encoding="utf-8")
            nominal, _ = scn._load_nominal(str(path))
    else:
        nominal, _ = scn._load_nominal(sc.scene)
    if sc.handler_args is not None:
        sc.handler_args(probe)
    sc.build(nominal, probe)
    known = sorted(probe.seen | set(RUN_OPTIONS))
    unknown = [n for n in names if n not in known]
    if unknown:
        raise GridError(f"scenario {scenario!r} has no option {', '.join(unknown)}; its options: {', '.join(known)}")


def _scalar(value: Any) -> Any:
    if value is None:
        return math.nan
    if isinstance(value, bool | int | float | str):
        return value
    return json.dumps(value)


def run_cell(spec: CellSpec) -> dict[str, Any]:
    """Run one cell in process and return its row; an exception becomes the row's ``error``, never raised."""
    from rhino_hil.headless.inprocess import run_scenario_inprocess

    params = dict(spec.cell.params)
    row: dict[str, Any] = {**params, "seed": spec.cell.seed}
    impedance = str(params.pop("impedance", "on")).lower() not in ("off", "0", "0.0", "false")
    t0 = time.perf_counter()
    try:
        result = run_scenario_inprocess(spec.scenario, impedance=impedance, seed=spec.cell.seed, options=params,
                                        max_device_s=spec.max_device_s)
    except Exception as exc:  # a failing cell is data: recorded, the sweep goes on
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row.update(wall_s=time.perf_counter() - t0,
                   error=f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})")
        return row
    row.update({k: _scalar(v) for k, v in result.items() if k not in _DROP and k not in row})  # the grid's own
    row.update(wall_s=time.perf_counter() - t0, error="")
    return row


def _lost_row(spec: CellSpec, exc: BaseException) -> dict[str, Any]:
    """The row of a cell whose worker died (no row came back from it): recorded, tried again on a re-run."""
    return {**dict(spec.cell.params), "seed": spec.cell.seed, "wall_s": math.nan,
            "error": f"worker lost: {type(exc).__name__}: {exc}"}


def read_runs(directory: Path) -> dict[str, dict[str, Any]]:
    """The rows of ``runs.jsonl`` by cell key (a later line for the same cell wins)."""
    path = directory / "runs.jsonl"
    out: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return out
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
            out[str(entry["key"])] = dict(entry["row"])
        except (ValueError, KeyError, TypeError) as exc:
            if n == len(path.read_text(encoding="utf-8").splitlines()):
                continue  # a line cut short by a stopped sweep: that cell runs again
            raise RhinoHilError(f"{path}:{n}: not a sweep record ({exc})") from exc
    return out


def write_table(directory: Path, rows: list[dict[str, Any]], params: list[str]) -> list[Path]:
    """Write ``results.csv`` (and ``results.parquet`` with pyarrow); columns: params, seed, metrics, wall_s, error."""
    metric_cols: list[str] = []
    for row in rows:
        for k in row:
            if k not in params and k not in ("seed", "wall_s", "error") and k not in metric_cols:
                metric_cols.append(k)
    columns = [*params, "seed", *metric_cols, "wall_s", "error"]
    csv_path = directory / "results.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="", extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    written = [csv_path]
    try:
        import pyarrow as pa  # type: ignore[import-not-found,unused-ignore]  # optional: Parquet when present
        import pyarrow.parquet as pq  # type: ignore[import-not-found,unused-ignore]
    except ImportError:
        return written
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    pq.write_table(table, directory / "results.parquet")
    written.append(directory / "results.parquet")
    return written


class _Progress:
    """``sweep: 12/40 cells, 1 failed, 30%, 0:41 elapsed, ETA 1:36`` on stderr (rewritten on a terminal)."""

    def __init__(self, total: int, stream: IO[str] | None) -> None:
        self.total, self.stream, self.t0 = total, stream, time.monotonic()
        self.tty = bool(stream is not None and stream.isatty())

    @staticmethod
    def _clock(s: float) -> str:
        n = round(s)
        return f"{n // 3600}:{n // 60 % 60:02d}:{n % 60:02d}" if n >= 3600 else f"{n // 60}:{n % 60:02d}"

    def show(self, done: int, failed: int) -> None:
        if self.stream is None:
            return
        elapsed = time.monotonic() - self.t0
        eta = elapsed / done * (self.total - done) if done else math.nan
        width = 24
        fill = int(width * done / self.total) if self.total else width
        text = (f"sweep [{'#' * fill}{'.' * (width - fill)}] {done}/{self.total} cells"
                f"{f', {failed} failed' if failed else ''}, {self._clock(elapsed)} elapsed, "
                f"ETA {self._clock(eta) if math.isfinite(eta) else '?'}")
        if self.tty:
            self.stream.write("\r\x1b[2K" + text + ("\n" if done == self.total else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did: cells in the grid, run now, skipped (finished before), failed; the table's files."""

    total: int
    ran: int
    skipped: int
    failed: int
    rows: list[dict[str, Any]]
    files: list[Path]


def _local(specs: list[CellSpec], workers: int) -> Generator[dict[str, Any], None, None]:
    if workers <= 1:
        for spec in specs:
            yield run_cell(spec)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_cell, s): s for s in specs}
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as exc:  # the worker process died (BrokenProcessPool): record, go on
                    yield _lost_row(futures[fut], exc)
        finally:
            for fut in futures:
                fut.cancel()


def _dask(specs: list[CellSpec], scheduler: str) -> Generator[dict[str, Any], None, None]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise RhinoHilError("--scheduler needs Dask: pip install 'rhino-hil[cluster]'") from exc
    with Client(scheduler, timeout="30s") as client:
        futures = client.map(run_cell, specs, pure=False)
        spec_of = {f.key: s for f, s in zip(futures, specs, strict=True)}
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as exc:  # e.g. KilledWorker: record, go on
                    yield _lost_row(spec_of[fut.key], exc)
        finally:
            client.cancel(futures)


def run_sweep(
    scenario: str, grid: list[Cell], out_dir: Path, *, workers: int | None = None, scheduler: str | None = None,
    max_device_s: float | None = None, progress: IO[str] | None = sys.stderr,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run every cell of ``grid`` not finished in ``out_dir`` yet; write the table; return what happened.

    Parameters
    ----------
    workers
        Local process pool size (default: every core); 1 runs the cells in this process.
    scheduler
        A Dask scheduler address (``tcp://HOST:8786``): run on that cluster instead.
    max_device_s
        Cap of each run's device time (the scenario's own limit by default).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    params = [name for name, _ in grid[0].params] if grid else []
    done = {k: r for k, r in read_runs(out_dir).items() if not r.get("error")}
    todo = [CellSpec(scenario, c, max_device_s) for c in grid if c.key not in done]
    bar = _Progress(len(todo), progress)
    failed = n = 0
    if todo:
        bar.show(0, 0)
        source = (_dask(todo, scheduler) if scheduler else
                  _local(todo, workers if workers is not None else (os.cpu_count() or 1)))
        with open(out_dir / "runs.jsonl", "a", encoding="utf-8") as log, contextlib.closing(source) as rows:
            for row in rows:
                key = Cell(tuple((p, row[p]) for p in params), int(row["seed"])).key
                log.write(json.dumps({"key": key, "row": row}, allow_nan=True) + "\n")
                log.flush()
                done[key] = row
                n += 1
                failed += bool(row.get("error"))
                bar.show(n, failed)
                if on_row is not None:
                    on_row(row)
    # rows that failed before and were not retried successfully are still in the file: keep them in the table
    every = read_runs(out_dir)
    table = [every[c.key] for c in grid if c.key in every]
    files = write_table(out_dir, table, params)
    n_failed = sum(bool(r.get("error")) for r in table)
    return SweepOutcome(len(grid), n, len(grid) - len(todo), n_failed, table, files)
