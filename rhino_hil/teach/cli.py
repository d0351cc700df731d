"""The command line of the teach room: ``rhino-hil log export`` (CSV logs to .mat, .npz, .jsonl, .mcap).

Argument parsing lives here; :mod:`rhino_hil.teach.datalog` writes, reads and exports logs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from protocol.errors import FileFormatError
from rhino_hil.teach.datalog import EXPORT_FORMATS, export_log

__all__ = ["register"]


def _cmd_export(args: argparse.Namespace) -> int:
    src = Path(args.log)
    fmt = args.format or (Path(args.output).suffix.lstrip(".") if args.output else "mat")
    if fmt not in EXPORT_FORMATS:
        raise FileFormatError(args.output, 0, "", f"cannot tell the format from the name: give -f "
                              f"({', '.join(EXPORT_FORMATS)})")
    dst = Path(args.output) if args.output else src.with_suffix(f".{fmt}")
    n = export_log(src, dst, fmt)  # writes dst exactly as named, or raises (nothing half-written is left)
    print(f"{dst}: {n} rows ({fmt})", file=sys.stderr)
    return 0


def register(subparsers: Any) -> None:
    """Add ``rhino-hil log export``."""
    parser = subparsers.add_parser("log", help="work with per-cycle CSV logs")
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION")
    exp = sub.add_parser("export", help="convert a CSV log to .mat, .npz, .jsonl or .mcap")
    exp.add_argument("log", help="the CSV log written by a run")
    exp.add_argument("-o", "--output", help="output file (default: the log's name with the format's suffix)")
    exp.add_argument("-f", "--format", choices=EXPORT_FORMATS, help="target format (default: from --output, else mat)")
    exp.set_defaults(func=_cmd_export)
