"""Per-cycle logs as CSV, and ``rhino-hil log export`` to other formats.

Every control cycle the application appends one row: device time, the
telemetry as received, the references (taught pose, the reference-model pose
``x_d``), the commanded voltages and the controller's state.

Why CSV and not MCAP
--------------------
* A per-cycle control log is one flat row of numbers per millisecond: exactly
  what CSV holds, and what every tool of the field opens without a plugin or a
  schema: numpy/pandas, MATLAB and Octave, Excel/LibreOffice, PlotJuggler,
  gnuplot.  MCAP (Foxglove) shines for many topics of typed messages; here it
  would add a dependency to the 1 kHz process for one topic of floats.
* Crash safety comes free: rows are formatted as text and written in blocks,
  each flushed to the operating system, so a host that dies leaves a file that
  reads to its last flushed row (a truncated final line is detected and
  dropped by :func:`read_log`).  A binary container with an index at its end
  would need recovery.
* The cost is size (0.38 kB per row measured: 1.4 GB per hour at 1 kHz) and parse speed, which matter after
  the run, not during it; ``rhino-hil log export`` converts a log to MATLAB
  ``.mat``, numpy ``.npz``, JSON lines, or MCAP (JSON-encoded messages that
  Foxglove plots) when the ``mcap`` package is installed.

A side file ``<log>.meta.json`` holds what is constant for the run (device
description, settings, program name).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from protocol.errors import FileFormatError

__all__ = ["EXPORT_FORMATS", "CsvLog", "GroupText", "LogData", "ValueTexts", "export_log", "read_log"]

EXPORT_FORMATS = ("mat", "npz", "jsonl", "mcap")
"""Targets of ``rhino-hil log export``."""

DEFAULT_FORMAT = "%.10g"
"""The default per-column format: exact for 32-bit integers, 10 significant digits for floats."""

DEFAULT_BLOCK_ROWS = 250
"""Rows per write + flush: 0.25 s of a 1 kHz run is the most a crash can lose."""


class CsvLog:
    """Append-only CSV log, one row per cycle, flushed every ``block_rows`` rows.

    Parameters
    ----------
    path
        File to create (truncated if it exists).
    columns
        Column names, with units in the names (``t_s``, ``q0_rad``, ``fz_g``).
    formats
        Per-column ``%`` formats; default ``%.10g`` (exact for 32-bit integers).
    block_rows
        Rows buffered before each write and flush.
    meta
        JSON-ready facts about the run, written to ``<path>.meta.json``.

    Notes
    -----
    :meth:`append` costs one ``%`` format of the row (about 14 us for 60
    columns on the development machine), so it can run inside the 1 kHz cycle;
    a block write is one ``write`` and ``flush`` of about 100 kB.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        columns: Sequence[str],
        *,
        formats: Sequence[str] | None = None,
        block_rows: int = DEFAULT_BLOCK_ROWS,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        if not columns:
            raise ValueError("a log needs at least one column")
        if formats is not None and len(formats) != len(columns):
            raise ValueError("formats and columns differ in length")
        self.path = Path(path)
        self.columns = tuple(columns)
        self._fmt = ",".join(formats or [DEFAULT_FORMAT] * len(columns)) + "\n"
        self._block_rows = max(1, block_rows)
        self._pending: list[str] = []
        self.rows = 0
        self._fh: IO[str] | None = open(self.path, "w", encoding="ascii", newline="")  # noqa: SIM115 (owned)
        self._fh.write(",".join(self.columns) + "\n")
        self._fh.flush()
        if meta is not None:
            meta_path = self.path.with_name(self.path.name + ".meta.json")
            meta_path.write_text(json.dumps(dict(meta), indent=2, default=_json_default) + "\n", encoding="utf-8")

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._fh is None

    def append(self, values: Sequence[float]) -> None:
        """Add one row (as many values as columns); written with the next block."""
        self._pending.append(self._fmt % tuple(values))
        self.rows += 1
        if len(self._pending) >= self._block_rows:
            self.flush()

    def append_text(self, line: str) -> None:
        """Add one row already formatted with this log's formats (ending in a newline), e.g. with :class:`GroupText`."""
        self._pending.append(line)
        self.rows += 1
        if len(self._pending) >= self._block_rows:
            self.flush()

    def flush(self) -> None:
        """Write and flush the buffered rows now."""
        if self._fh is None or not self._pending:
            return
        self._fh.write("".join(self._pending))
        self._pending.clear()
        self._fh.flush()

    def close(self) -> None:
        """Flush, ``fsync`` and close; safe to call more than once."""
        if self._fh is None:
            return
        fh, self._fh = self._fh, None
        try:
            if self._pending:
                fh.write("".join(self._pending))
                self._pending.clear()
            fh.flush()
            os.fsync(fh.fileno())
        finally:
            fh.close()

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_fh", None) is not None:
            self.close()


class GroupText:
    """The CSV text of a group of ``n`` values, formatted again only when the values change.

    A 1 kHz log row has many values that repeat from one cycle to the next (flags, a held
    reference, joints at rest); formatting a float costs far more than comparing a tuple, so a
    row can be assembled from the cached text of such groups (``"%s"`` in the row's format).
    The text equals ``",".join([DEFAULT_FORMAT] * n) % values`` except that a zero keeps the sign
    it had when the group was last formatted (``0.0 == -0.0``).
    """

    __slots__ = ("_fmt", "_key", "_text")

    def __init__(self, n: int, fmt: str = DEFAULT_FORMAT) -> None:
        self._fmt = ",".join([fmt] * n)
        self._key: tuple[float, ...] | None = None
        self._text = ""

    def text(self, values: tuple[float, ...]) -> str:
        """The text of ``values`` (a tuple of ``n`` numbers)."""
        if values != self._key:
            self._key = values
            self._text = self._fmt % values
        return self._text


class ValueTexts(dict[float, str]):
    """The text of single values in one format, remembered: ``texts[v] == fmt % v``.

    Noisy channels repeat values (a load cell's counts over a few grams): a dictionary hit costs
    a fraction of formatting a float, and ``",".join(map(texts.__getitem__, values))`` is the
    group's text at C speed.  Zeros are never remembered (``0.0 == -0.0`` would give one sign
    for both) and neither is NaN; the memory is cleared when it holds ``max_entries`` values.
    """

    __slots__ = ("_fmt", "_max")

    def __init__(self, fmt: str = DEFAULT_FORMAT, max_entries: int = 1 << 14) -> None:
        super().__init__()
        self._fmt = fmt
        self._max = max_entries

    def __missing__(self, value: float) -> str:
        text: str = self._fmt % value
        if value != 0.0 and value == value:
            if len(self) >= self._max:
                self.clear()
            self[value] = text
        return text


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


@dataclass
class LogData:
    """A log read back: column names, an (n_rows, n_columns) float array, and the meta file."""

    columns: tuple[str, ...]
    data: np.ndarray
    truncated_rows: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        """The column called ``name``."""
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def __len__(self) -> int:
        return int(self.data.shape[0])


def read_log(path: str | os.PathLike[str]) -> LogData:
    """Read a CSV log, dropping a final row cut short by a crash.

    Raises
    ------
    FileFormatError
        The file is missing, empty, or a row other than the last is malformed.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise FileFormatError(str(p), 0, "", f"cannot read log: {exc}") from exc
    lines = text.split("\n")
    complete = text.endswith("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise FileFormatError(str(p), 1, "", "empty log: no header row")
    columns = tuple(next(csv.reader([lines[0]])))
    rows: list[list[float]] = []
    truncated = 0
    for lineno, line in enumerate(lines[1:], start=2):
        parts = line.split(",")
        last = lineno == len(lines)
        try:
            if len(parts) != len(columns):
                raise ValueError(f"{len(parts)} values for {len(columns)} columns")
            rows.append([float(x) for x in parts])
        except ValueError as exc:
            if last and not complete:
                truncated = 1
                break
            raise FileFormatError(str(p), lineno, "", f"malformed row: {exc}") from exc
        if last and not complete:
            # A final row without its newline may have lost digits: do not trust it.
            rows.pop()
            truncated = 1
    data = np.array(rows, dtype=float).reshape(len(rows), len(columns))
    meta: dict[str, Any] = {}
    meta_path = p.with_name(p.name + ".meta.json")
    if meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            meta = {}
    return LogData(columns=columns, data=data, truncated_rows=truncated, meta=meta)


def _mat_name(col: str) -> str:
    name = "".join(c if c.isalnum() or c == "_" else "_" for c in col)
    return name if name[:1].isalpha() else f"c_{name}"


def export_log(src: str | os.PathLike[str], dst: str | os.PathLike[str], fmt: str) -> int:
    """Convert a CSV log to ``fmt`` (one of :data:`EXPORT_FORMATS`); return the rows written.

    Raises
    ------
    FileFormatError
        The log cannot be read, or ``fmt`` needs a package that is not installed.
    """
    log = read_log(src)
    out = Path(dst)
    arrays: dict[str, Any] = {_mat_name(c): log.data[:, i] for i, c in enumerate(log.columns)}
    if fmt == "npz":
        np.savez_compressed(out, **arrays)
    elif fmt == "mat":
        from scipy.io import savemat

        savemat(out, arrays, do_compression=True)
    elif fmt == "jsonl":
        with open(out, "w", encoding="utf-8") as fh:
            for row in log.data:
                fh.write(json.dumps(_row_dict(log.columns, row)) + "\n")
    elif fmt == "mcap":
        _export_mcap(log, out)
    else:
        raise FileFormatError(str(dst), 0, "", f"unknown export format {fmt!r} (one of {', '.join(EXPORT_FORMATS)})")
    return len(log)


def _row_dict(columns: Sequence[str], row: np.ndarray) -> dict[str, float | None]:
    return {c: (float(v) if math.isfinite(v) else None) for c, v in zip(columns, row.tolist(), strict=True)}


def _export_mcap(log: LogData, out: Path) -> None:
    try:
        from mcap.writer import CompressionType, Writer
    except ImportError as exc:
        raise FileFormatError(str(out), 0, "", "MCAP export needs the 'mcap' package (pip install mcap)") from exc
    time_col = log.columns.index("t_s") if "t_s" in log.columns else None
    schema = {
        "type": "object",
        "title": "rhino_hil.Cycle",
        "properties": {c: {"type": "number"} for c in log.columns},
    }
    with open(out, "wb") as fh:
        writer = Writer(fh, compression=CompressionType.NONE)
        writer.start(profile="", library="rhino-hil")
        schema_id = writer.register_schema("rhino_hil.Cycle", "jsonschema", json.dumps(schema).encode())
        channel = writer.register_channel("/rhino/cycle", "json", schema_id)
        for i, row in enumerate(log.data):
            t_ns = round(float(row[time_col]) * 1e9) if time_col is not None else i * 1_000_000
            data = json.dumps(_row_dict(log.columns, row)).encode()
            writer.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns, sequence=i)
        writer.finish()
