"""CsvLog when the disk says no: one LogWriteError, then a closed log that drops (and counts) rows.

The end-to-end cases (``rhino-hil run --log /dev/full``, a disk filling mid-run) are in
``tests/integration/hostile/test_hostile_log_writes.py``.
"""

from __future__ import annotations

import gc
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rhino_hil.errors import LogWriteError, SafetyTrip
from rhino_hil.loop.ipc import error_tuple, rebuild_error
from rhino_hil.teach.datalog import CsvLog, read_log

needs_dev_full = pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")


@needs_dev_full
def test_a_log_on_a_full_disk_raises_once_then_drops_rows() -> None:
    log = CsvLog("/dev/full", ("t_s", "x"), block_rows=3, meta={"m": 1})  # the header could not be written
    assert log.error == "log write failed: No space left on device (/dev/full)" and log.closed
    with pytest.raises(LogWriteError) as exc:
        log.append((0.0, 1.0))  # reported by the first row, so a run stops on its first cycle
    assert isinstance(exc.value, SafetyTrip) and exc.value.reason == "log_write_failed"
    assert str(exc.value) == log.error
    for i in range(10):
        log.append((i, i))  # no second raise, and nothing hoarded in memory
    log.close()
    log.close()
    assert log.rows == 11 and log.rows_dropped == 11
    assert not os.path.exists("/dev/full.meta.json")


@needs_dev_full
def test_no_del_traceback_for_a_log_nobody_closed() -> None:
    code = "from rhino_hil.teach.datalog import CsvLog\nlog = CsvLog('/dev/full', ('a',))\ndel log\n"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    log = CsvLog("/dev/full", ("a",))
    del log
    gc.collect()  # the finaliser must not raise either (pytest would report it as unraisable)


def test_a_close_that_fails_is_reported_once_and_closes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "run.csv"
    log = CsvLog(path, ("t_s", "x"), block_rows=2)
    for i in range(5):
        log.append((i * 1e-3, i))  # two blocks on disk, one row pending
    monkeypatch.setattr(os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(5, "Input/output error")))
    with pytest.raises(LogWriteError, match=rf"log write failed: Input/output error \({path}\)"):
        log.close()
    log.close()  # idempotent: reported once
    assert log.closed and log.rows_dropped == 1
    assert len(read_log(path)) == 5  # the rows themselves were written before fsync failed


def test_a_log_that_cannot_be_created_says_so(tmp_path: Path) -> None:
    with pytest.raises(LogWriteError, match="cannot create the log: No such file or directory"):
        CsvLog(tmp_path / "missing" / "run.csv", ("a",))
    os.mkfifo(tmp_path / "pipe.csv")
    with pytest.raises(LogWriteError, match="a FIFO is not a log file"):  # not a wait for a reader
        CsvLog(tmp_path / "pipe.csv", ("a",))


def test_a_log_on_dev_null_closes_without_fsync_error() -> None:
    with CsvLog(os.devnull, ("a",)) as log:
        log.append((1.0,))
    assert log.closed and not log.error


def test_the_error_crosses_the_loop_pipe_unchanged() -> None:
    err = LogWriteError("log write failed: No space left on device (/dev/full)")
    back = rebuild_error(*error_tuple(err))
    assert isinstance(back, LogWriteError) and str(back) == str(err) and back.reason == "log_write_failed"


@needs_dev_full
def test_an_app_whose_log_fails_trips_and_no_longer_names_the_log() -> None:
    from rhino_hil.headless.inprocess import InProcessLoop

    with InProcessLoop("table", 1, handler_args={"log_path": "/dev/full"}) as loop:
        assert loop.handler.snapshot().log_path is None  # the header already failed: nothing is being written
        loop.cycle()
        assert loop.tripped == "log_write_failed"
