"""``rhino-hil sweep``: the local pool's table, the same table from a Dask LocalCluster, resume, a failing cell.

A 2 x 2 grid of stiff-surface runs (P x K_desired) capped at 1 s of device time each (in-process lockstep).
"""

from __future__ import annotations

import csv
import importlib.util
import io
from pathlib import Path
from typing import Any

import pytest

from rhino_hil.cli import main
from rhino_hil.sweep.grid import GridError, cells, parse_axis
from rhino_hil.sweep.run import SweepOutcome, check_options, run_sweep

SCENARIO = "stiff-surface"
AXES = [parse_axis("p_gain=1,8"), parse_axis("k_desired_n_m=10:40:log:2")]
GRID = cells(AXES, [1])
MAX_S = 1.0
Local = tuple[Path, SweepOutcome, list[dict[str, Any]]]


def _table(path: Path) -> list[dict[str, Any]]:
    """The CSV rows without the wall time (the one column that measures the machine)."""
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SweepOutcome, list[dict[str, Any]]]:
    """The 2 x 2 sweep on a local pool of 2: its directory, outcome and table (as first written)."""
    out = tmp_path_factory.mktemp("local")
    outcome = run_sweep(SCENARIO, GRID, out, workers=2, max_device_s=MAX_S, progress=None)
    return out, outcome, _table(out / "results.csv")


def test_grid_parsing() -> None:
    assert parse_axis("k=10:1000:log:3").values == pytest.approx((10.0, 100.0, 1000.0))
    assert parse_axis("k=0:1:lin:3").values == (0.0, 0.5, 1.0)
    assert parse_axis("impedance=on,off").values == ("on", "off")
    for bad in ("k=1:2:log", "k=0:1:log:3", "k", "k=1,1", "k=1:2:cubic:3", "k=1:2:lin:x"):
        with pytest.raises(GridError):
            parse_axis(bad)
    assert len(cells([parse_axis("a=1,2,3"), parse_axis("b=x,y")], [1, 2])) == 12
    with pytest.raises(GridError, match="no option"):
        check_options(SCENARIO, ["p_gian"])
    check_options(SCENARIO, ["p_gain", "k_desired_n_m", "force_g", "impedance"])


def test_local_pool_writes_one_row_per_run_with_every_metric(local: Local) -> None:
    out, outcome, _ = local
    assert (outcome.total, outcome.ran, outcome.skipped, outcome.failed) == (4, 4, 0, 0)
    rows = _table(out / "results.csv")
    assert [(r["p_gain"], r["k_desired_n_m"], r["seed"]) for r in rows] == [
        ("1.0", "10.0", "1"), ("1.0", "40.0", "1"), ("8.0", "10.0", "1"), ("8.0", "40.0", "1")]
    for row in rows:
        assert row["error"] == ""
        assert float(row["device_time_s"]) > MAX_S
        for key in ("peak_force_g", "contact_cycles", "oscillating", "supervisor_tripped", "finished"):
            assert key in row
    with open(out / "results.csv", newline="", encoding="utf-8") as f:
        assert all(float(r["wall_s"]) > 0 for r in csv.DictReader(f))


def test_resume_skips_finished_cells(local: Local) -> None:
    out, _, _ = local
    before = _table(out / "results.csv")
    again = run_sweep(SCENARIO, GRID, out, workers=2, max_device_s=MAX_S, progress=None)
    assert (again.ran, again.skipped) == (0, 4)
    assert _table(out / "results.csv") == before
    # a larger grid runs only the new cells
    bigger = cells([AXES[0], parse_axis("k_desired_n_m=10,40,20")], [1])
    grown = run_sweep(SCENARIO, bigger, out, workers=1, max_device_s=MAX_S, progress=None)
    assert (grown.total, grown.ran, grown.skipped) == (6, 2, 4)


def test_failing_cell_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    grid = cells([parse_axis("k_desired_n_m=0,20"), parse_axis("p_gain=1")], [1])  # K = 0 is refused by the experiment
    bar = io.StringIO()
    outcome = run_sweep(SCENARIO, grid, tmp_path, workers=1, max_device_s=0.2, progress=bar)
    assert (outcome.ran, outcome.failed) == (2, 1)
    assert "2/2 cells, 1 failed" in bar.getvalue() and "ETA" in bar.getvalue()
    rows = _table(tmp_path / "results.csv")
    assert "desired stiffness must be > 0" in rows[0]["error"] and rows[1]["error"] == ""
    assert float(rows[1]["device_time_s"]) > 0.2
    # the failed cell is tried again on a re-run, the finished one is not
    again = run_sweep(SCENARIO, grid, tmp_path, workers=1, max_device_s=0.2, progress=None)
    assert (again.ran, again.skipped, again.failed) == (1, 1, 1)


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                    reason="dask.distributed is not installed (pip install 'rhino-hil[cluster]')")
def test_dask_local_cluster_gives_the_local_pool_table(local: Local, tmp_path: Path) -> None:
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        outcome = run_sweep(SCENARIO, GRID, tmp_path, scheduler=cluster.scheduler_address, max_device_s=MAX_S,
                            progress=None)
    assert (outcome.ran, outcome.failed) == (4, 0)
    assert _table(tmp_path / "results.csv") == local[2]


def test_cli_resumes_and_draws_a_heatmap_per_metric(local: Local, capsys: pytest.CaptureFixture[str]) -> None:
    out, _, table = local
    argv = ["sweep", SCENARIO, "--grid", "p_gain=1,8", "--grid", "k_desired_n_m=10:40:log:2", "--max-device-s", "1",
            "-o", str(out), "-q"]
    assert main(argv) == 0
    assert "4 cells: 0 run now, 4 finished before, 0 failed" in capsys.readouterr().out
    assert _table(out / "results.csv") == table
    for metric in ("peak_force_g", "device_time_s", "supervisor_tripped"):
        png = out / f"heatmap_{metric}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["sweep", SCENARIO, "--grid", "p_gian=1", "-o", str(out)]) == 2
    assert "no option p_gian" in capsys.readouterr().err
