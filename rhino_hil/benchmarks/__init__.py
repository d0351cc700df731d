"""``rhino-hil bench ...``: benchmarks that print numbers (never run by the default tests).

Each benchmark module exposes ``register(subparsers)`` like the top-level
commands and is listed in :data:`BENCH_MODULES`.  Every benchmark measures a
baseline in the same run and reports ratios and medians, because the machines
it runs on are shared and noisy.
"""

from __future__ import annotations

import argparse
import importlib
from typing import Any

__all__ = ["BENCH_MODULES", "register"]

BENCH_MODULES: tuple[str, ...] = (
    # one line per benchmark module, each exposing register(subparsers)
    "rhino_hil.benchmarks.codec",
    "rhino_hil.benchmarks.analysis",
    "rhino_hil.benchmarks.loop",
    "rhino_hil.benchmarks.pendant",
    "rhino_hil.benchmarks.soak",
    "rhino_hil.benchmarks.idle",
    "rhino_hil.benchmarks.lockstep",
)


def register(subparsers: Any) -> None:
    """Add ``bench`` and its sub-benchmarks to the top-level parser."""
    parser: argparse.ArgumentParser = subparsers.add_parser("bench", help="run a benchmark and print its numbers")
    sub = parser.add_subparsers(dest="bench", metavar="BENCHMARK", required=True)
    for name in BENCH_MODULES:
        importlib.import_module(name).register(sub)
