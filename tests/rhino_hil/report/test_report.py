"""``rhino-hil report`` and ``run --report``: real PNGs of the expected size with content, a self-contained page."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from rhino_hil.cli import main
from rhino_hil.report.build import HTML_NAME
from rhino_hil.report.figures import FIGURES
from rhino_hil.report.runinfo import read_run_info, run_info_path
from rhino_hil.teach.program import Program, Waypoint, save_program

SIM = "sim:?scene=table&lockstep=1&seed=1"
"""In-process lockstep virtual Rhino on the table scene (true table height 31 mm with seed 1)."""

WRITING_K = (2000.0, 18.5, 180.0)
"""The letters program's writing compliance: soft vertically, stiff along the paper."""


def _dab_program() -> Program:
    """Down onto the table, a 10 mm stroke with the pen on the paper, and up: about 5 s of device time."""
    return Program("dab", "cylindrical", (
        Waypoint("above", (0.26, 0.045, 0.0), speed_mm_s=60.0, impedance=False, preset="stiff"),
        Waypoint("touch", (0.26, 0.012, 0.0), speed_mm_s=25.0, preset="writing", stiffness=WRITING_K,
                 dwell_s=0.3),
        Waypoint("stroke", (0.26, 0.012, 0.04), speed_mm_s=25.0, preset="writing", stiffness=WRITING_K,
                 contact=True),
        Waypoint("lift", (0.26, 0.05, 0.04), speed_mm_s=40.0, preset="writing", stiffness=WRITING_K),
    ))  # fmt: skip


@pytest.fixture(scope="module")
def dab_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, int]:
    """One short lockstep run with ``--log`` and ``--report``: (log, report dir, exit code)."""
    d = tmp_path_factory.mktemp("dab")
    prog = d / "dab.toml"
    save_program(_dab_program(), prog)
    log, out = d / "dab.csv", d / "report"
    rc = main(["run", str(prog), "--port", SIM, "--log", str(log), "--report", str(out), "-q"])
    return log, out, rc


def _decoded(path: Path) -> np.ndarray:
    img = mpimg.imread(path)  # decodes the PNG: a truncated or fake file raises here
    assert img.dtype == np.float32 and img.ndim == 3
    return img


def test_run_report_writes_real_pngs_with_content(dab_run: tuple[Path, Path, int]) -> None:
    _log, out, rc = dab_run
    assert rc == 0
    for spec in FIGURES:
        path = out / f"{spec.name}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = _decoded(path)
        assert img.shape[:2] == (spec.height_px, spec.width_px), spec.name
        rgb = img[:, :, :3].reshape(-1, 3)
        q = (rgb * 255).round().astype(np.int64)
        colours = np.unique((q[:, 0] << 16) | (q[:, 1] << 8) | q[:, 2])
        ink = np.mean(rgb.min(axis=1) < 0.9)  # pixels that are not (near) white
        assert len(colours) > 60, f"{spec.name}: only {len(colours)} colours"
        assert float(rgb.std()) > 0.05, f"{spec.name}: flat image"
        assert 0.02 < ink < 0.8, f"{spec.name}: {ink:.1%} of the pixels drawn"


def test_report_shows_the_run(dab_run: tuple[Path, Path, int]) -> None:
    """The force plot has its contact phase shaded and the path plot the letters, in their colours."""
    _, out, _ = dab_run
    force = (_decoded(out / "force.png")[:, :, :3] * 255).round().astype(int)
    contact_blue = np.all(np.abs(force - (0xCF, 0xE3, 0xF7)) <= 2, axis=2).mean()
    assert contact_blue > 0.01  # the programmed contact (the stroke) is shaded
    path = (_decoded(out / "path.png")[:, :, :3] * 255).round().astype(int)
    letters_red = np.all(np.abs(path - (0xE5, 0x39, 0x35)) <= 30, axis=2).sum()
    ink_blue = np.all(np.abs(path - (0x0D, 0x47, 0xA1)) <= 30, axis=2).sum()
    assert letters_red > 100 and ink_blue > 100  # the programmed stroke and the inked path are drawn


def test_report_html_is_self_contained(dab_run: tuple[Path, Path, int]) -> None:
    _, out, _ = dab_run
    page = (out / HTML_NAME).read_text(encoding="utf-8")
    embedded = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(embedded) == len(FIGURES)
    files = {(out / f"{s.name}.png").read_bytes() for s in FIGURES}
    assert {base64.b64decode(b) for b in embedded} == files
    assert not re.search(r'(src|href)="(?!data:)', page)  # nothing fetched from elsewhere
    for label in ("program", "outcome", "targets met", "Gains per waypoint", "K_z", "stroke"):
        assert label in page
    assert "dab (4 waypoints" in page and "done after" in page


def test_run_writes_the_side_file(dab_run: tuple[Path, Path, int]) -> None:
    log, _, _ = dab_run
    info = read_run_info(log)
    assert info["program"]["name"] == "dab" and info["runs"][0]["state"] == "done"
    assert info["scene"]["name"] == "table" and info["scene"]["seed"] == 1 and "[[plane]]" in info["scene"]["text"]
    assert info["force_limit_g"] == pytest.approx(450.0)
    assert info["gains_by_waypoint"]["stroke"]["gains"]["z"]["stiffness"] == pytest.approx(18.5)


def test_report_command_reads_an_old_log_without_side_files(
    dab_run: tuple[Path, Path, int], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log, _, _ = dab_run
    old = tmp_path / "old.csv"
    shutil.copy(log, old)  # no .meta.json, no .run.json: what an older logger left
    assert not run_info_path(old).exists()
    assert main(["report", str(old), "-o", str(tmp_path / "r")]) == 0
    assert "report.html (5 plots)" in capsys.readouterr().err
    for spec in FIGURES:
        assert _decoded(tmp_path / "r" / f"{spec.name}.png").shape[:2] == (spec.height_px, spec.width_px)
    assert "not recorded" in (tmp_path / "r" / HTML_NAME).read_text(encoding="utf-8")


def _one_line_error(capsys: pytest.CaptureFixture[str], *needles: str) -> None:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rhino-hil: error:"), captured.err
    assert "Traceback" not in captured.err + captured.out
    for needle in needles:
        assert needle in lines[0]


def test_bad_logs_get_one_line_errors(
    dab_run: tuple[Path, Path, int], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "out")
    assert main(["report", str(tmp_path / "nope.csv"), "-o", out]) == 1
    _one_line_error(capsys, "no such log file")
    cut = tmp_path / "cut.csv"
    cut.write_text("t_s,telemetry_seq,sta")  # the logger died inside the header row
    assert main(["report", str(cut), "-o", out]) == 1
    _one_line_error(capsys, "header row is cut short")
    empty = tmp_path / "header_only.csv"
    empty.write_text("t_s,telemetry_seq\n")
    assert main(["report", str(empty), "-o", out]) == 1
    _one_line_error(capsys, "no complete rows")
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    assert main(["report", str(other), "-o", out]) == 1
    _one_line_error(capsys, "no t_s column")
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)  # opening it for reading would block for ever
    assert main(["report", str(fifo), "-o", out]) == 1
    _one_line_error(capsys, "not a regular file")
    assert main(["report", str(tmp_path), "-o", out]) == 1
    _one_line_error(capsys, "is a directory")
    assert not Path(out).exists()  # nothing was written for a log that cannot be read


def test_unwritable_output_gets_a_one_line_error(
    dab_run: tuple[Path, Path, int], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log, _, _ = dab_run
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert main(["report", str(log), "-o", str(blocker)]) == 1
    _one_line_error(capsys, "not a directory")
    assert main(["report", str(log), "-o", str(blocker / "sub")]) == 1
    _one_line_error(capsys, "cannot write the report")


def test_run_and_scenario_refuse_an_unwritable_report_dir_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--report`` is checked first: a run of minutes does not end in a lost report."""
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    prog = tmp_path / "dab.toml"
    save_program(_dab_program(), prog)
    assert main(["run", str(prog), "--port", "spawn:?scene=nope", "--report", str(blocker / "r")]) == 1
    _one_line_error(capsys, "cannot write the report")
    assert main(["scenario", "run", "writing-frame", "--report", str(blocker / "r"), "-q"]) == 1
    _one_line_error(capsys, "cannot write the report")


def test_side_file_is_json_without_nan(dab_run: tuple[Path, Path, int]) -> None:
    log, _, _ = dab_run
    text = run_info_path(log).read_text(encoding="utf-8")
    json.loads(text)  # strict JSON
    assert "NaN" not in text and "Infinity" not in text


def _synthetic_log(path: Path, n: int = 2000, trip_at: int = 1500) -> None:
    """A log in the application's columns: 2 s, a press from 0.5 s, the supervisor trips at 1.5 s."""
    from rhino_hil.teach.application import LOG_COLUMNS
    from rhino_hil.teach.datalog import CsvLog

    col = {c: i for i, c in enumerate(LOG_COLUMNS)}
    with CsvLog(path, LOG_COLUMNS, meta={"device": {"voltage_limit_mv": 12000}}) as log:
        for k in range(n):
            row = [0.0] * len(LOG_COLUMNS)
            t = k * 1e-3
            row[col["t_s"]], row[col["state"]] = t, 2.0 if k < trip_at else 3.0
            row[col["x0"]], row[col["x1"]] = 0.26 + 0.01 * t, 0.05 - 0.01 * min(t, 0.5)
            row[col["r0"]], row[col["r1"]], row[col["xd0"]], row[col["xd1"]] = 0.26 + 0.01 * t, 0.04, 0.26, 0.045
            row[col["tool_z_g"]] = 0.0 if t < 0.5 else 300.0 * (t - 0.5)
            row[col["contact_expected"]] = float(t >= 0.5)
            row[col["cmd1_v"]] = 3.0 * np.sin(6.0 * t)
            row[col["tripped"]] = float(k >= trip_at - 2)
            row[col["mode_task"]] = 1.0
            log.append(row)


def test_trips_come_from_the_log_and_the_run_events(tmp_path: Path) -> None:
    from rhino_hil.report.build import build_report
    from rhino_hil.report.data import load_run

    log = tmp_path / "trip.csv"
    _synthetic_log(log)
    run_info_path(log).write_text(json.dumps({"runs": [{
        "state": "tripped", "trip": "tool_force", "trip_detail": "tool force z_g 450 g", "events": [
            {"t_s": 1.498, "level": "fault", "text": "safety trip: tool_force"},
            {"t_s": 1.9, "level": "fault", "text": "link lost: no valid TELEMETRY for 30 ms"},
        ]}]}))  # fmt: skip
    run = load_run(log)
    assert [(round(tr.t_s, 3), tr.kind) for tr in run.trips] == [
        (1.498, "supervisor"), (1.5, "stopped"), (1.9, "fault")]  # the trip's own event is not listed twice
    assert "tool_force (tool force z_g 450 g)" in run.trips[0].text
    assert [(round(s.t0_s, 3), round(s.t1_s, 3)) for s in run.contact_spans] == [(0.5, 1.999)]
    report = build_report(log, tmp_path / "r")
    page = report.html.read_text(encoding="utf-8")
    assert "1.498 s trip: tool_force" in page and "link lost" in page and "device STOPPED" in page
    force = (_decoded(tmp_path / "r" / "force.png")[:, :, :3] * 255).round().astype(int)
    assert np.all(np.abs(force - (0xC6, 0x28, 0x28)) <= 12, axis=2).sum() > 200  # the trip lines and their text


def test_a_log_with_few_columns_still_gives_every_picture(tmp_path: Path) -> None:
    from rhino_hil.report.build import build_report

    log = tmp_path / "few.csv"
    t = np.arange(500) * 1e-3
    log.write_text("t_s,tool_z_g\n" + "".join(f"{a:.3f},{50 * np.sin(9 * a):.3f}\n" for a in t))
    report = build_report(log, tmp_path / "r")
    assert len(report.pngs) == len(FIGURES)
    for spec in FIGURES:
        assert _decoded(tmp_path / "r" / f"{spec.name}.png").shape[:2] == (spec.height_px, spec.width_px)
