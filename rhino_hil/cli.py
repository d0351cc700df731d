"""``rhino-hil``: the host's command line.

Each command lives in the module that owns its subject and exposes
``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed namespace and returning the exit code).  Heavy imports stay
inside those functions, so ``rhino-hil --help`` is quick.  With no command,
``rhino-hil`` opens the teach pendant on a freshly spawned virtual Rhino.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from protocol.errors import RhinoHilError

__all__ = ["COMMAND_MODULES", "DEFAULT_COMMAND", "build_parser", "main"]

COMMAND_MODULES: tuple[str, ...] = (
    # module providing register(subparsers); listed in --help order
    "rhino_hil.benchmarks",
    "rhino_hil.conformance.runner",
    "rhino_hil.datalog",
    "rhino_hil.runner",
    "rhino_hil.scenarios",
    "rhino_hil.pendant.cli",
    "rhino_hil.pendant.serve",
    "rhino_hil.linkcli",
    "rhino_hil.analysis.cli",
    "rhino_hil.report.cli",
)
"""Modules that contribute commands. Each helper adds its own line."""

DEFAULT_COMMAND: tuple[str, ...] = ("tui",)
"""What ``rhino-hil`` with no arguments runs."""


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every registered command."""
    parser = argparse.ArgumentParser(
        prog="rhino-hil",
        description="Hardware-in-the-loop bridge and impedance controller for the Rhino XR-1.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``rhino-hil``; returns the process exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not args_list:
        args_list = list(DEFAULT_COMMAND)
    args = parser.parse_args(args_list)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    try:
        return int(func(args) or 0)
    except RhinoHilError as exc:
        print(f"rhino-hil: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
