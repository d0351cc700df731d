"""``rhino-hil report LOG.csv -o DIR`` and the ``--report DIR`` hook of ``run`` and ``scenario run``."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from typing import Any

__all__ = ["add_report_option", "finish_run", "log_for_report", "register"]


def _cmd_report(args: argparse.Namespace) -> int:
    from rhino_hil.report.build import build_report

    report = build_report(args.log, args.output)
    print(f"{report.html} ({len(report.pngs)} plots)", file=sys.stderr)
    return 0


def register(subparsers: Any) -> None:
    """Add ``rhino-hil report``."""
    p = subparsers.add_parser(
        "report", help="plots and a self-contained report.html of a run's CSV log",
        description="Write force, height, pen-path, tracking and voltage plots (PNG) and report.html "
        "(plots embedded, summary table) for a CSV log written by `rhino-hil run --log` or "
        "`rhino-hil scenario run --log`.",
    )
    p.add_argument("log", help="the CSV log of the run")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="directory to write the report into")
    p.set_defaults(func=_cmd_report)


def add_report_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--report DIR`` to a command that runs a program."""
    parser.add_argument("--report", metavar="DIR",
                        help="at the end, write plots and report.html of the run into DIR (see `rhino-hil report`)")


@contextlib.contextmanager
def log_for_report(log: str | None, report: str | None) -> Iterator[str | None]:
    """The log path to use: ``log`` if given, else a temporary file when a report is wanted, else None.

    The report directory is created (or found unwritable) first, before a run that may take minutes.

    Raises
    ------
    ReportError
        ``report`` cannot be created or written.
    """
    if report:
        from rhino_hil.report.build import prepare_dir

        prepare_dir(report)
    if log or not report:
        yield log
        return
    with tempfile.TemporaryDirectory(prefix="rhino-report-") as tmp:
        yield os.path.join(tmp, "run.csv")


def finish_run(log: str | None, report: str | None, info: dict[str, Any]) -> None:
    """Write the run's side file beside ``log`` and, when asked, the report into ``report``.

    Called by ``rhino-hil run`` and ``rhino-hil scenario run`` after the run; ``info`` is
    :meth:`~rhino_hil.report.runinfo.RunRecorder.to_dict`.
    """
    if not log:
        return
    from rhino_hil.report.runinfo import write_run_info

    write_run_info(log, info)
    if report:
        from rhino_hil.report.build import build_report

        out = build_report(log, report)
        print(f"report: {out.html}", file=sys.stderr)
