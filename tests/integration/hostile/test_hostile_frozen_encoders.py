"""A board whose encoders never change is stopped within half a second of hard driving (issue 19, item 1).

Before the following-error and stall watch, ``rhino-hil run letters.toml`` against such a board
drove elbow and shoulder at 11-12 V for 12.6 s and reported every waypoint reached.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from rhino_hil.cli import main

HERE = Path(__file__).resolve().parent
PROGRAM = Path(__file__).resolve().parents[3] / "rhino_hil" / "programs" / "letters.toml"


def _start(record: Path) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "hostile_device.py"), "--frozen-encoders", "--lockstep", "--record", str(record)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith("PTY "), line
    return proc, line.split()[1]


def test_frozen_encoders_trip_following_error_or_stall(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    record = tmp_path / "record.csv"
    proc, port = _start(record)
    try:
        rc = main(["run", str(PROGRAM), "--port", port, "--json", "--timeout", "60"])
    finally:
        proc.terminate()
        proc.wait(10)
    out = json.loads(capsys.readouterr().out)
    assert rc != 0
    assert out["trip"] in ("following_error", "stall"), out
    assert "joint" in out["trip_detail"]
    with open(record, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows, "the device recorded nothing"
    period_s = 1e-3
    mv_cols = [c for c in rows[0] if c.startswith("applied_mv_")]
    above = sum(1 for r in rows if max(abs(int(float(r[c]))) for c in mv_cols) > 11_000)
    hard = sum(1 for r in rows if max(abs(int(float(r[c]))) for c in mv_cols) > 6_000)
    assert above * period_s < 0.5, f"{above} ms above 11 V"
    assert hard > 0, "the watch should have seen hard driving before it tripped"
    print(f"trip {out['trip']}: {out['trip_detail']}; {hard} ms above 6 V, {above} ms above 11 V")
    final = rows[-1]
    assert all(int(float(final[c])) == 0 for c in mv_cols), "outputs not zero at the end"
