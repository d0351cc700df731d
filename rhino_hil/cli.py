"""``rhino-hil``: the host's command line.

Each room that has commands has a ``cli`` module (argument parsing stays out of the domain
modules) exposing ``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed namespace and returning the exit code).  Heavy imports stay
inside those functions, so ``rhino-hil --help`` is quick.  With no command,
``rhino-hil`` opens the teach pendant on a freshly spawned virtual Rhino.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

from protocol.errors import RhinoHilError

__all__ = ["COMMAND_MODULES", "DEFAULT_COMMAND", "build_parser", "main"]

COMMAND_MODULES: tuple[str, ...] = (
    # module providing register(subparsers); listed in --help order
    "rhino_hil.benchmarks",
    "rhino_hil.conformance.suite",
    "rhino_hil.teach.cli",
    "rhino_hil.headless.cli",
    "rhino_hil.pendant.cli",
    "rhino_hil.pendant.serve",
    "rhino_hil.link.cli",
    "rhino_hil.analysis.cli",
    "rhino_hil.report.cli",
    "rhino_hil.sweep.cli",
)
"""Modules that contribute commands. Each helper adds its own line."""

DEFAULT_COMMAND: tuple[str, ...] = ("tui",)
"""What ``rhino-hil`` with no arguments runs."""


NUMERIC_RANGES: dict[str, tuple[float, float, bool]] = {
    # option dest: (low, high, low is exclusive); every number must also be finite
    "speed": (1.0, 100.0, False),  # percent of the capped speed: 0 would silently mean "crawl"
    "timeout": (0.0, 1e7, True),
    "seconds": (0.0, 86_400.0, True),
    "minutes": (0.0, 10_080.0, True),
    "baseline_minutes": (0.0, 10_080.0, True),
    "warmup": (0.0, 3600.0, False),
    "rounds": (1, 10_000, False),
    "repeats": (1, 10_000, False),
    "frames": (1, 10_000_000, False),
    "rate": (1, 20_000, False),
    "seed": (0, 2**32 - 1, False),
    "load": (0.0, 1.0, False),
    "poll_hz": (0.0, 1000.0, True),
    "jog_release_ms": (0.0, 10_000.0, True),
    "n": (1, 10_000, False),
    "n_omega": (2, 1_000_000, False),
    "latency_ms": (0.0, 1000.0, False),
    "friction_scale": (0.0, 5.0, False),
    "kick_v": (0.0, 12.0, False),
    "simulate": (0, 10_000, False),
    "sim_duration": (0.0, 3600.0, True),
    "omega_min": (0.0, 1e9, True),
    "omega_max": (0.0, 1e9, True),
}
"""The one table of numeric option ranges, by option name; :func:`build_parser` applies it to every
command (and rejects NaN and infinities everywhere), so ``--speed 0``, ``--timeout nan`` or
``--minutes nan`` get a one-line error instead of a silent 1 %, no timeout, or a soak that never ends."""


def _checked(convert: Callable[[str], Any], dest: str) -> Callable[[str], Any]:
    bounds = NUMERIC_RANGES.get(dest)

    def check(text: str) -> Any:
        value = convert(text)
        for v in value if isinstance(value, (list, tuple)) else (value,):
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                if not math.isfinite(v):
                    raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
                if bounds is not None:
                    lo, hi, open_low = bounds
                    if v > hi or v < lo or (open_low and v == lo):
                        side = "(" if open_low else "["
                        raise argparse.ArgumentTypeError(f"{v:g} is outside {side}{lo:g}, {hi:g}]")
        return value

    check.__name__ = getattr(convert, "__name__", "number")  # argparse names the type in its message
    return check


def _guard_numbers(parser: argparse.ArgumentParser) -> None:
    """Wrap every typed option of ``parser`` and its sub-commands with :func:`_checked`."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _guard_numbers(sub)
        elif action.type is not None and action.type is not str and callable(action.type):
            action.type = _checked(action.type, action.dest)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every registered command."""
    parser = argparse.ArgumentParser(
        prog="rhino-hil",
        description="Hardware-in-the-loop bridge and impedance controller for the Rhino XR-1.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    _guard_numbers(parser)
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
