"""``rhino-hil run PROGRAM``: headless playback, summary, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rhino_hil.cli import main
from rhino_hil.control.kinematics import reachable
from rhino_hil.headless.playback import program_with_impedance
from rhino_hil.teach.datalog import read_log
from rhino_hil.teach.program import Program, Waypoint, load_program, save_program

SIM = "sim:?scene=table&lockstep=1&seed=1"


def test_shipped_program_loads_and_is_reachable() -> None:
    prog = load_program(Path(__file__).parents[3] / "rhino_hil" / "programs" / "letters.toml")
    assert all(reachable(wp.pose, prog.frame, margin_m=0.01) for wp in prog.waypoints)
    assert [wp.name for wp in prog.waypoints if wp.contact] == ["top", "diagonal", "bottom"]


def test_impedance_off_forces_every_segment_stiff() -> None:
    prog = load_program(Path(__file__).parents[3] / "rhino_hil" / "programs" / "letters.toml").to_dict()
    assert not any(wp["impedance"] for wp in program_with_impedance(prog, False)["waypoints"])
    assert program_with_impedance(prog, True) is prog


def test_run_prints_a_summary_and_logs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    prog = Program("hop", "cylindrical", (
        Waypoint("a", (0.23, 0.15, 0.0), speed_mm_s=40.0, impedance=False),
        Waypoint("b", (0.24, 0.14, 0.03), speed_mm_s=40.0, impedance=False, dwell_s=0.1),
    ))  # fmt: skip
    path = tmp_path / "hop.toml"
    save_program(prog, path)
    log = tmp_path / "hop.csv"
    assert main(["run", str(path), "--port", SIM, "--json", "--log", str(log)]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["finished"] and summary["state"] == "done" and summary["trip"] == ""
    assert summary["waypoints_reached"] == [0, 1]
    assert "done" in captured.err  # the progress display
    data = read_log(log)
    assert len(data) > 1000 and data["motion"].max() == 3


def test_run_exits_non_zero_on_a_safety_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A waypoint 4 cm below the table with impedance off: the tool force trips the supervisor."""
    prog = Program("crush", "cylindrical", (Waypoint("down", (0.26, 0.01, 0.0), speed_mm_s=40.0),))
    path = tmp_path / "crush.toml"
    save_program(prog, path)
    assert main(["run", str(path), "--port", SIM, "--impedance", "off", "-q"]) == 1
    out = capsys.readouterr().out
    assert "SAFETY TRIP" in out and "force" in out


def test_run_reports_a_bad_program_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("version = 1\n[[waypoints]]\nr_m = 0.2\nz_m = 'high'\npsi_rad = 0\n")
    assert main(["run", str(bad), "--port", SIM]) == 1
    err = capsys.readouterr().err
    assert "bad.toml:4: waypoints[0].z_m: expected a number" in err
