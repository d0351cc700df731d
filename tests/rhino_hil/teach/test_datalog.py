"""CSV cycle logs: block flushing, crash-truncated files, and export."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from protocol.errors import FileFormatError
from rhino_hil.cli import main
from rhino_hil.teach.datalog import DEFAULT_FORMAT, CsvLog, GroupText, ValueTexts, export_log, read_log

COLS = ("t_s", "seq", "fz_g")


def _write(path: Path, rows: int, block: int = 10) -> CsvLog:
    log = CsvLog(path, COLS, formats=("%.6f", "%d", "%.3f"), block_rows=block, meta={"scene": "table"})
    for i in range(rows):
        log.append((i * 1e-3, i + 1, 0.5 * i))
    return log


def test_rows_round_trip_and_close_is_idempotent(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    with _write(path, 25) as log:
        pass
    log.close()
    data = read_log(path)
    assert data.columns == COLS and len(data) == 25 and data.truncated_rows == 0
    np.testing.assert_allclose(data["fz_g"], 0.5 * np.arange(25))
    assert data.meta == {"scene": "table"}


def test_blocks_are_on_disk_before_close(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    log = _write(path, 25, block=10)
    assert len(read_log(path)) == 20  # two full blocks flushed, five rows still buffered
    log.close()
    assert len(read_log(path)) == 25


def test_a_killed_writer_leaves_a_readable_log(tmp_path: Path) -> None:
    path = tmp_path / "crash.csv"
    code = (
        "import os\nfrom rhino_hil.teach.datalog import CsvLog\n"
        f"log = CsvLog({str(path)!r}, ('t_s', 'x'), block_rows=100)\n"
        "for i in range(1050): log.append((i * 1e-3, i))\n"
        "os._exit(9)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=False)
    data = read_log(path)
    assert len(data) == 1000 and data["x"][-1] == 999


def test_cut_last_line_is_dropped_and_bad_middle_row_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "cut.csv"
    path.write_text("t_s,seq,fz_g\n0.0,1,2.0\n0.001,2,3.0\n0.002,3,4")
    data = read_log(path)
    assert len(data) == 2 and data.truncated_rows == 1
    path.write_text("t_s,seq,fz_g\n0.0,1,2.0\n0.001,x\n0.002,3,4\n")
    with pytest.raises(FileFormatError) as info:
        read_log(path)
    assert info.value.line == 3
    path.write_text("")
    with pytest.raises(FileFormatError, match="empty"):
        read_log(path)


@pytest.mark.parametrize("fmt", ["npz", "mat", "jsonl", "mcap"])
def test_export_formats(tmp_path: Path, fmt: str) -> None:
    src = tmp_path / "run.csv"
    _write(src, 30).close()
    dst = tmp_path / f"run.{fmt}"
    if fmt == "mcap":
        pytest.importorskip("mcap")
    assert export_log(src, dst, fmt) == 30
    if fmt == "npz":
        np.testing.assert_allclose(np.load(dst)["seq"], np.arange(1, 31))
    elif fmt == "mat":
        from scipy.io import loadmat

        np.testing.assert_allclose(loadmat(dst)["fz_g"].ravel(), 0.5 * np.arange(30))
    elif fmt == "jsonl":
        rows = [json.loads(line) for line in dst.read_text().splitlines()]
        assert rows[3] == {"t_s": 0.003, "seq": 4.0, "fz_g": 1.5}
    else:
        from mcap.reader import make_reader

        with open(dst, "rb") as fh:
            msgs = list(make_reader(fh).iter_messages())
        assert len(msgs) == 30 and msgs[2][2].log_time == 2_000_000
        assert json.loads(msgs[2][2].data)["seq"] == 3.0


def test_log_export_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "run.csv"
    _write(src, 5).close()
    assert main(["log", "export", str(src), "-f", "npz"]) == 0
    assert (tmp_path / "run.npz").exists()
    assert main(["log", "export", str(tmp_path / "missing.csv")]) == 1
    assert "no such log file" in capsys.readouterr().err


def test_group_text_is_the_plain_format_of_its_values() -> None:
    rng = random.Random(3)
    group = GroupText(3)
    plain = ",".join([DEFAULT_FORMAT] * 3)
    values = (0.0, 1.0, 2.0)
    for _ in range(500):
        if rng.random() < 0.5:  # repeat, or change one value
            values = tuple(rng.choice((v, rng.uniform(-1e6, 1e6), float(rng.randint(-5, 5)), 2**32 - 1.0))
                           for v in values)
        assert group.text(values) == plain % values


def test_value_texts_are_the_format_of_each_value_with_zeros_signed_and_bounded() -> None:
    rng = random.Random(5)
    texts = ValueTexts(max_entries=64)
    pool = [rng.uniform(-1e4, 1e4) for _ in range(100)] + [0.0, -0.0, math.nan, math.inf, -math.inf, 1e-300, 7]
    for _ in range(3000):
        v = rng.choice(pool)
        assert texts[v] == DEFAULT_FORMAT % v
        assert len(texts) <= 64
    assert texts[-0.0] == "-0" and texts[0.0] == "0" and texts[-0.0] == "-0"  # never one sign for both
    assert 0.0 not in texts and not any(k != k for k in texts)  # zeros and NaN are not remembered
    values = (1.5, -0.0, 2.25)
    assert ",".join(map(texts.__getitem__, values)) == ",".join([DEFAULT_FORMAT] * 3) % values


def test_append_text_counts_and_flushes_like_append(tmp_path: Path) -> None:
    log = CsvLog(tmp_path / "t.csv", ("a_s", "b"), block_rows=2)
    log.append((1.5, 2))
    log.append_text("2.5,3\n")
    log.append_text("3.5,4\n")
    assert log.rows == 3
    log.close()
    np.testing.assert_array_equal(read_log(tmp_path / "t.csv").data, [[1.5, 2], [2.5, 3], [3.5, 4]])
