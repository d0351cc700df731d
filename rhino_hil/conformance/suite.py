"""Running the conformance checks against one device, and the ``rhino-hil conformance`` command."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable
from typing import Any

from protocol import Clear, Disable
from protocol.errors import RhinoHilError
from rhino_hil.conformance.checks import CHECKS, CheckFailed, Context
from rhino_hil.conformance.link import RawLink
from rhino_hil.conformance.report import CheckResult, Report
from rhino_hil.device import DeviceDescription

__all__ = ["register", "run_conformance"]


def run_conformance(url: str, only: Iterable[str] | None = None, progress: Any = None) -> Report:
    """Run the checks against the device at ``url``.

    Parameters
    ----------
    url
        Port path or transport URL.
    only
        Check identifiers (or prefixes such as ``watchdog``) to run; all when None.
    progress
        A text stream to print each result to as it completes, or None.

    Returns
    -------
    Report
        One result per check run. If the device does not answer HELLO at all the
        report holds the failed handshake check only.
    """
    wanted = list(only) if only else None
    report = Report(port=url)
    with RawLink(url) as link:
        info = link.hello(2.0)
        if info is None:
            report.checks.append(
                CheckResult("handshake.info", "4.2", "HELLO is answered by INFO", False, "no INFO within 2 s of HELLO")
            )
            return report
        report.device = DeviceDescription.from_info(info).to_dict()
        ctx = Context(link=link, info=info)
        for chk in CHECKS:
            if wanted is not None and not any(chk.id == w or chk.id.startswith(w + ".") for w in wanted):
                continue
            t0 = time.monotonic()
            try:
                detail = chk.func(ctx)
                passed = True
            except CheckFailed as exc:
                detail, passed = str(exc), False
            except (RhinoHilError, OSError) as exc:
                detail, passed = f"error: {type(exc).__name__}: {exc}", False
            result = CheckResult(chk.id, chk.section, chk.title, passed, detail, time.monotonic() - t0)
            report.checks.append(result)
            if progress is not None:
                print(f"{'PASS' if passed else 'FAIL'}  §{chk.section:<5} {chk.id:<28} {detail}", file=progress)
        try:
            link.request(Clear())
            link.request(Disable())
        except (RhinoHilError, OSError):
            pass
    return report


def _cmd(args: argparse.Namespace) -> int:
    report = run_conformance(args.port, args.only or None, progress=None if args.json else sys.stderr)
    if args.junit:
        with open(args.junit, "w", encoding="utf-8") as fh:
            fh.write(report.to_junit())
    print(report.to_json() if args.json else report.to_text())
    return 0 if report.failed == 0 else 1


def register(subparsers: Any) -> None:
    """Add ``rhino-hil conformance``."""
    p = subparsers.add_parser(
        "conformance",
        help="check a device against protocol/SPEC.md",
        description="Run every externally testable SPEC.md statement against a device. "
        "The arm moves slightly (small voltages, milliseconds): keep clear of a real robot.",
    )
    p.add_argument("--port", required=True, help="serial port path or URL (spawn:, serial://, spy:...)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--junit", metavar="FILE", help="also write a JUnit XML report")
    p.add_argument("--only", action="append", metavar="ID", help="run only this check or group (repeatable)")
    p.set_defaults(func=_cmd)
