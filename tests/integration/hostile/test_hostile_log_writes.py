"""A log that cannot be written stops the run and reports it; ``log export`` refuses bad files and
bad destinations with one line (issue 19: ``run --log /dev/full``, a disk filling mid-run, ``log export``).

Before: ``run --log /dev/full`` printed ``Exception ignored in CsvLog.__del__`` and a bare
``OSError``; a disk filling mid-run stopped the robot but lost the summary and the JSON; ``log
export`` raised on NaN rows (mcap), on a missing folder and on ``/dev/full``, created
``/dev/full.npz`` while reporting ``/dev/full``, and exported a CSV cut inside its header as
"0 rows" with exit 0.
"""

from __future__ import annotations

import csv
import glob
import json
import os
import resource
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from protocol.messages import DeviceState
from rhino_hil.cli import main
from rhino_hil.loop.ipc import SnapshotSlot
from rhino_hil.teach import datalog
from rhino_hil.teach.datalog import read_log

PROGRAM = Path(__file__).resolve().parents[3] / "rhino_hil" / "programs" / "letters.toml"
PORT = "spawn:?scene=table&lockstep=1"
SNAPSHOT_FILE_BYTES = SnapshotSlot._HEAD + 2 * (1 << 20)
"""The loop's shared snapshot file (LoopClient's default 1 MiB per buffer): RLIMIT_FSIZE must let it be made."""

LOG_LIMIT_BYTES = SNAPSHOT_FILE_BYTES + 100_000
"""Where the file-size limit stops the log: about 5.6 s of device time into letters.toml."""

BLOCK_S = datalog.DEFAULT_BLOCK_ROWS * 1e-3
"""Device time of one log block at 1 kHz: the failure is met at the end of the block it cuts."""


def _run(log: str, record: Path, preexec: Callable[[], object] | None = None) -> subprocess.CompletedProcess[str]:
    argv = [sys.executable, "-m", "rhino_hil", "run", str(PROGRAM), "--port", f"{PORT}&record={record}",
            "--log", log, "--json", "-q", "--timeout", "60"]  # fmt: skip
    return subprocess.run(argv, capture_output=True, text=True, timeout=180, preexec_fn=preexec)


def _record(path: Path) -> tuple[list[int], list[int], list[int]]:
    """The device's own record: device time (us), state, and the largest |applied mV| of each period."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows, "the device recorded nothing"
    mv_cols = [c for c in rows[0] if c.startswith("applied_mv_")]
    return ([int(r["device_time_us"]) for r in rows], [int(r["state"]) for r in rows],
            [max(abs(int(float(r[c]))) for c in mv_cols) for r in rows])  # fmt: skip


def _clean(proc: subprocess.CompletedProcess[str]) -> None:
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_run_with_its_log_on_dev_full_reports_why_and_never_drives(tmp_path: Path) -> None:
    before = set(glob.glob("/dev/full*"))
    proc = _run("/dev/full", tmp_path / "record.csv")
    _clean(proc)
    assert proc.returncode == 1, proc.stderr
    out = json.loads(proc.stdout)
    assert out["state"] == "tripped" and out["trip"] == "log_write_failed", out
    assert "log write failed: No space left on device (/dev/full)" in out["trip_detail"]
    assert set(glob.glob("/dev/full*")) == before, "side files were created beside /dev/full"
    _, states, mv = _record(tmp_path / "record.csv")
    assert int(DeviceState.ENABLED) not in states and max(mv) == 0, "the device was enabled or driven"


def test_a_disk_filling_mid_run_stops_at_zero_volts_and_still_reports(tmp_path: Path) -> None:
    def file_size_limit() -> None:  # a disk that fills: writes past the limit fail (EFBIG), as ENOSPC would
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (LOG_LIMIT_BYTES, LOG_LIMIT_BYTES))

    log, record = tmp_path / "run.csv", tmp_path / "record.csv"
    proc = _run(str(log), record, file_size_limit)
    _clean(proc)
    assert proc.returncode == 1, proc.stderr
    out = json.loads(proc.stdout)
    assert out["state"] == "tripped" and out["trip"] == "log_write_failed", out
    assert f"log write failed: File too large ({log})" in out["trip_detail"]
    kept = read_log(log)  # what reached the disk reads back (the cut final row is dropped)
    t_last_s = float(kept["t_s"][-1])
    assert len(kept) > 1000 and kept.truncated_rows == 1
    t_us, states, mv = _record(record)
    driven = [t for t, v in zip(t_us, mv, strict=True) if v > 0]
    assert driven and driven[0] * 1e-6 < t_last_s, "the robot should have been moving when the disk filled"
    # zero volts within one block (plus a cycle) of the last row on disk, and disabled at the end
    assert driven[-1] * 1e-6 <= t_last_s + BLOCK_S + 2e-3, (driven[-1], t_last_s)
    assert states[-1] != int(DeviceState.ENABLED) and mv[-1] == 0
    print(f"log cut at t={t_last_s:.3f} s ({len(kept)} rows kept); last drive at {driven[-1] * 1e-6:.3f} s")


# ---------------------------------------------------------------- rhino-hil log export


def _log(path: Path, text: str = "t_s,fz_g\n0,1.5\n0.001,nan\nnan,2.5\n0.003,inf\n") -> Path:
    path.write_text(text, encoding="ascii")
    return path


def _export(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    rc = main(["log", "export", *argv])
    return rc, capsys.readouterr().err


def test_mcap_export_keeps_nan_rows(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    reader = pytest.importorskip("mcap.reader")
    src = _log(tmp_path / "n.csv")
    rc, err = _export([str(src), "-f", "mcap"], capsys)
    assert rc == 0 and "4 rows" in err
    with open(tmp_path / "n.mcap", "rb") as fh:
        msgs = [(m.log_time, json.loads(m.data)) for _, _, m in reader.make_reader(fh).iter_messages()]
    assert [d["fz_g"] for _, d in msgs] == [1.5, None, 2.5, None]
    assert [t for t, _ in msgs] == [0, 1_000_000, 1_000_000, 3_000_000]  # a NaN time keeps the previous stamp
    assert msgs[2][1]["t_s"] is None


@pytest.mark.parametrize("fmt", datalog.EXPORT_FORMATS)
def test_an_unwritable_destination_is_one_line_and_leaves_nothing(
    fmt: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if fmt == "mcap":
        pytest.importorskip("mcap")
    src = _log(tmp_path / "n.csv")
    missing = tmp_path / "no" / f"x.{fmt}"
    rc, err = _export([str(src), "-o", str(missing)], capsys)
    assert rc == 1 and err.strip() == f"rhino-hil: error: {missing}: cannot write the export: No such file or directory"
    if os.path.exists("/dev/full"):
        before = set(glob.glob("/dev/full*"))
        rc, err = _export([str(src), "-o", "/dev/full", "-f", fmt], capsys)
        assert rc == 1 and "/dev/full: cannot write the export: No space left on device" in err
        assert err.count("\n") == 1 and set(glob.glob("/dev/full*")) == before  # no /dev/full.npz


def test_a_failed_export_leaves_the_old_file_and_no_temporary(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    src, dst = _log(tmp_path / "n.csv"), tmp_path / "out.npz"
    dst.write_bytes(b"the previous export")

    def half_then_full(fh: object, **arrays: object) -> None:
        fh.write(b"PK\x03\x04 half an archive")  # type: ignore[attr-defined]
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(datalog.np, "savez_compressed", half_then_full)
    rc, err = _export([str(src), "-o", str(dst)], capsys)
    assert rc == 1 and "No space left on device" in err
    assert dst.read_bytes() == b"the previous export"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n.csv", "out.npz"]


def test_npz_is_written_under_the_name_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src, dst = _log(tmp_path / "n.csv"), tmp_path / "archive.bin"
    rc, err = _export([str(src), "-o", str(dst), "-f", "npz"], capsys)
    assert rc == 0 and err.strip() == f"{dst}: 4 rows (npz)"
    assert not (tmp_path / "archive.bin.npz").exists()
    with np.load(dst) as z:
        np.testing.assert_array_equal(z["fz_g"], [1.5, np.nan, 2.5, np.inf])


def test_a_csv_cut_inside_its_header_is_a_bad_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = _log(tmp_path / "cut.csv", "t_s,q0_r")
    rc, err = _export([str(src), "-f", "jsonl"], capsys)
    assert rc == 1 and err.strip() == f"rhino-hil: error: {src}:1: the header row is cut short (no end of line): " \
                                      "the log is incomplete"
    assert not (tmp_path / "cut.jsonl").exists()


def test_export_refuses_fifos_directories_and_its_own_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = _log(tmp_path / "n.csv")
    rc, err = _export([str(src), "-o", str(src), "-f", "jsonl"], capsys)
    assert rc == 1 and "is the log being exported" in err and src.read_text().startswith("t_s,fz_g\n")
    rc, err = _export([str(src), "-o", str(tmp_path), "-f", "jsonl"], capsys)
    assert rc == 1 and "is a directory" in err
    rc, err = _export([str(src), "-o", str(tmp_path / "x.unknown")], capsys)
    assert rc == 1 and "give -f" in err
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "rhino_hil", "log", "export", str(fifo), "-f", "jsonl"],
                          capture_output=True, text=True, timeout=60)  # fmt: skip (would block forever before)
    assert proc.returncode == 1 and "not a regular file" in proc.stderr and "Traceback" not in proc.stderr
