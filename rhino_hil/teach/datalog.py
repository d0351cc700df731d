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

import contextlib
import csv
import errno
import json
import math
import os
import stat
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from protocol.errors import FileFormatError
from rhino_hil.errors import LogWriteError

__all__ = ["EXPORT_FORMATS", "CsvLog", "GroupText", "LogData", "ValueTexts", "export_log", "read_log"]

EXPORT_FORMATS = ("mat", "npz", "jsonl", "mcap")
"""Targets of ``rhino-hil log export``."""

DEFAULT_FORMAT = "%.10g"
"""The default per-column format: exact for 32-bit integers, 10 significant digits for floats."""

MCAP_MAX_TIME_NS = 2.0**64 - 2.0**12
"""Largest MCAP time stamp written (uint64 nanoseconds, less a margin for rounding the float)."""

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

    Raises
    ------
    LogWriteError
        The file cannot be created.  A write that fails later (a full disk) is raised once, by the
        :meth:`append`, :meth:`flush` or :meth:`close` that meets it; the log is closed then.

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
        self.rows_dropped = 0
        """Rows appended that may not have reached the file (the failed block, and every row after it)."""
        self.error = ""
        """Why writing stopped ("" while the log is healthy), as :class:`LogWriteError` reports it."""
        self._reported = False
        with contextlib.suppress(OSError):
            if stat.S_ISFIFO(self.path.stat().st_mode):  # opening it would wait for a reader, inside the loop
                raise LogWriteError(f"cannot create the log: a FIFO is not a log file ({self.path})")
        try:
            self._fh: IO[str] | None = open(self.path, "w", encoding="ascii", newline="")  # noqa: SIM115 (owned)
        except OSError as exc:
            raise LogWriteError(f"cannot create the log: {exc.strerror or exc} ({self.path})") from exc
        try:
            self._fh.write(",".join(self.columns) + "\n")
            self._fh.flush()
            if meta is not None:
                meta_path = self.path.with_name(self.path.name + ".meta.json")
                meta_path.write_text(json.dumps(dict(meta), indent=2, default=_json_default) + "\n", encoding="utf-8")
        except OSError as exc:
            # Opened but not writable (a full disk, /dev/full): reported by the first append, flush or
            # close, so that a run stops on its first cycle and still reports, rather than never starting.
            self._fail(exc)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run, or writing failed (:attr:`error`)."""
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
        """Write and flush the buffered rows now.

        Raises
        ------
        LogWriteError
            Once, for the first write that failed (here or while opening): the log is closed then,
            :attr:`error` says why, and later rows are counted in :attr:`rows_dropped`, not kept.
        """
        fh = self._fh
        if fh is None:  # closed, or failed: rows are dropped (counted), never hoarded in memory
            self.rows_dropped += len(self._pending)
            self._pending.clear()
            self._report()
            return
        if not self._pending:
            return
        n = len(self._pending)
        text = "".join(self._pending)
        self._pending.clear()
        try:
            fh.write(text)
            fh.flush()
        except OSError as exc:
            self.rows_dropped += n
            self._fail(exc)
            self._report()

    def close(self) -> None:
        """Flush, ``fsync`` and close; safe to call more than once.

        Raises
        ------
        LogWriteError
            The last block could not be written, or an earlier failure was not reported yet;
            the file is closed either way.
        """
        self._block_rows = 1  # rows appended after close are dropped at once (see flush)
        fh = self._fh
        if fh is not None:
            n = len(self._pending)
            try:
                if self._pending:
                    fh.write("".join(self._pending))
                    self._pending.clear()
                fh.flush()
                try:
                    os.fsync(fh.fileno())
                except OSError as exc:
                    if exc.errno != errno.EINVAL:  # EINVAL: not a file that syncs (/dev/null, a pipe)
                        raise
                self._fh = None
                fh.close()
            except OSError as exc:
                self.rows_dropped += n
                self._fail(exc)
        self.flush()  # counts rows appended after a failure, and reports the failure once

    def _fail(self, exc: OSError) -> None:
        """Remember the first write failure and close the file quietly (its own close would fail again)."""
        if not self.error:
            self.error = f"log write failed: {exc.strerror or exc} ({self.path})"
        self._block_rows = 1
        fh, self._fh = self._fh, None
        if fh is not None:
            with contextlib.suppress(OSError):
                fh.close()

    def _report(self) -> None:
        if self.error and not self._reported:
            self._reported = True
            raise LogWriteError(self.error)

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:
        # A last resort for a log nobody closed; it must never raise (Python could only print
        # "Exception ignored in __del__"): a failure stays in ``error`` for whoever still holds it.
        if getattr(self, "_fh", None) is not None:
            with contextlib.suppress(Exception):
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
        The file is missing, not a regular file (a FIFO would block, a device never end), empty,
        cut inside its header row, or a row other than the last is malformed.
    """
    p = Path(path)
    try:
        try:
            st = p.stat()
        except FileNotFoundError:
            raise FileFormatError(str(p), 0, "", "no such log file") from None
        if stat.S_ISDIR(st.st_mode):
            raise FileFormatError(str(p), 0, "", "is a directory, not a CSV log")
        if not stat.S_ISREG(st.st_mode):
            raise FileFormatError(str(p), 0, "", "not a regular file (a FIFO, socket or device): give a run's CSV log")
        text = p.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise FileFormatError(str(p), 0, "", f"cannot read log: {why}") from exc
    lines = text.split("\n")
    complete = text.endswith("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise FileFormatError(str(p), 1, "", "empty log: no header row")
    if len(lines) == 1 and not complete:  # CsvLog writes the header with its newline in one flush
        raise FileFormatError(str(p), 1, "", "the header row is cut short (no end of line): the log is incomplete")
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

    ``dst`` is written exactly as named (numpy alone would add ``.npz``), through a temporary
    file beside it that is renamed only once complete, so a failure (a missing folder, a full
    disk) leaves no file that looks like a finished export.  An existing ``dst`` that is a
    symlink, device or FIFO (``/dev/stdout``, ``/dev/full``) is written in place, never replaced.

    Raises
    ------
    FileFormatError
        The log cannot be read, ``fmt`` is unknown or needs a package that is not installed,
        ``dst`` is the log itself, or ``dst`` cannot be written.
    """
    if fmt not in EXPORT_FORMATS:
        raise FileFormatError(str(dst), 0, "", f"unknown export format {fmt!r} (one of {', '.join(EXPORT_FORMATS)})")
    log = read_log(src)
    out = Path(dst)
    with contextlib.suppress(OSError):
        if os.path.samefile(src, out):
            raise FileFormatError(str(out), 0, "", "is the log being exported: give another output file")
    arrays: dict[str, Any] = {_mat_name(c): log.data[:, i] for i, c in enumerate(log.columns)}
    write: Callable[[IO[bytes]], None]
    if fmt == "npz":
        def write(fh: IO[bytes]) -> None:
            np.savez_compressed(fh, **arrays)
    elif fmt == "mat":
        from scipy.io import savemat

        def write(fh: IO[bytes]) -> None:
            savemat(fh, arrays, do_compression=True)
    elif fmt == "jsonl":
        def write(fh: IO[bytes]) -> None:
            for row in log.data:
                fh.write((json.dumps(_row_dict(log.columns, row)) + "\n").encode())
    else:
        write = _mcap_writer(log, out)
    _write_output(out, write)
    return len(log)


def _write_output(out: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Run ``write`` on a temporary file beside ``out`` and rename it to ``out`` once complete.

    Only a missing ``out`` or a plain regular file is replaced that way: a symlink (``/dev/stdout``
    is one), a device or a FIFO is written in place, as a shell's ``>`` would, so that the link or
    node itself is never swapped for a file; a regular file written in place that fails midway is
    emptied rather than left looking finished.
    """
    try:
        lst: os.stat_result | None = out.lstat()
    except FileNotFoundError:
        lst = None
    except OSError as exc:
        raise FileFormatError(str(out), 0, "", f"cannot write the export: {exc.strerror or exc}") from exc
    if out.is_dir():
        raise FileFormatError(str(out), 0, "", "is a directory: give the output file's name")
    try:
        if lst is not None and not stat.S_ISREG(lst.st_mode):
            with open(out, "wb") as fh:
                try:
                    write(fh)
                    fh.flush()
                except BaseException:
                    if stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                        with contextlib.suppress(OSError):
                            fh.truncate(0)
                    raise
            return
        mode = lst.st_mode & 0o777 if lst is not None else 0o666  # os.open applies the umask
        tmp = out.with_name(f".{out.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
        try:
            with os.fdopen(fd, "wb") as fh:
                write(fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, out)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    except OSError as exc:
        raise FileFormatError(str(out), 0, "", f"cannot write the export: {exc.strerror or exc}") from exc


def _row_dict(columns: Sequence[str], row: np.ndarray) -> dict[str, float | None]:
    return {c: (float(v) if math.isfinite(v) else None) for c, v in zip(columns, row.tolist(), strict=True)}


def _mcap_writer(log: LogData, out: Path) -> Callable[[IO[bytes]], None]:
    """The MCAP export of ``log`` as a writer; the ``mcap`` package is checked before any file is made."""
    try:
        from mcap.writer import CompressionType, Writer
    except ImportError as exc:
        raise FileFormatError(str(out), 0, "", "MCAP export needs the 'mcap' package (pip install mcap)") from exc
    time_col = log.columns.index("t_s") if "t_s" in log.columns else None
    schema = {
        "type": "object",
        "title": "rhino_hil.Cycle",
        "properties": {c: {"type": ["number", "null"]} for c in log.columns},
    }

    def write(fh: IO[bytes]) -> None:
        writer = Writer(fh, compression=CompressionType.NONE)
        writer.start(profile="", library="rhino-hil")
        schema_id = writer.register_schema("rhino_hil.Cycle", "jsonschema", json.dumps(schema).encode())
        channel = writer.register_channel("/rhino/cycle", "json", schema_id)
        t_ns = 0
        for i, row in enumerate(log.data):
            t = float(row[time_col]) * 1e9 if time_col is not None else i * 1e6
            # a row whose time is not a usable stamp (NaN, negative, beyond uint64) keeps the
            # previous row's; its t_s is null in the message, so the row is exported, not lost
            if math.isfinite(t) and 0.0 <= t < MCAP_MAX_TIME_NS:
                t_ns = round(t)
            data = json.dumps(_row_dict(log.columns, row)).encode()
            writer.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns, sequence=i)
        writer.finish()

    return write
