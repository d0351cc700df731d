"""The sweep's grid: ``NAME=LO:HI:log:N``, ``NAME=LO:HI:lin:N`` or ``NAME=a,b,c``, times seeds."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass

import numpy as np

from rhino_hil.errors import RhinoHilError

__all__ = ["Axis", "Cell", "GridError", "cells", "parse_axis"]

Value = float | str
"""A grid value: a number, or a word (``impedance=on,off``)."""


class GridError(RhinoHilError, ValueError):
    """A ``--grid`` that cannot be parsed, or names no option of the scenario."""


@dataclass(frozen=True)
class Axis:
    """One ``--grid``: a name and its values in order; ``spacing`` is ``log``, ``lin`` or ``list``."""

    name: str
    values: tuple[Value, ...]
    spacing: str = "list"


def _number(text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise GridError(f"--grid {spec!r}: {text!r} is not a number") from exc
    if not math.isfinite(value):
        raise GridError(f"--grid {spec!r}: {text!r} is not finite")
    return value


def _value(text: str) -> Value:
    try:
        value = float(text)
    except ValueError:
        return text
    return value if math.isfinite(value) else text


def parse_axis(spec: str) -> Axis:
    """Parse one ``--grid`` argument.

    ``k=10:1000:log:20`` is 20 values spaced evenly in log from 10 to 1000 (both included),
    ``k=0:1:lin:5`` 5 values spaced evenly, ``k=0,0.5,1`` (or ``impedance=on,off``) the values given.
    """
    name, sep, rest = spec.partition("=")
    name = name.strip()
    if not sep or not name.isidentifier() or not rest.strip():
        raise GridError(f"--grid {spec!r}: expected NAME=LO:HI:log:N, NAME=LO:HI:lin:N or NAME=a,b,c")
    parts = rest.split(":")
    if len(parts) == 1:
        items = [p.strip() for p in rest.split(",")]
        if any(not p for p in items):
            raise GridError(f"--grid {spec!r}: an empty value in the list")
        values = tuple(_value(p) for p in items)
        if len(set(values)) != len(values):
            raise GridError(f"--grid {spec!r}: a value is listed twice")
        return Axis(name, values, "list")
    if len(parts) != 4 or parts[2] not in ("log", "lin"):
        raise GridError(f"--grid {spec!r}: a range is LO:HI:log:N or LO:HI:lin:N")
    lo, hi = _number(parts[0], spec), _number(parts[1], spec)
    try:
        n = int(parts[3])
    except ValueError as exc:
        raise GridError(f"--grid {spec!r}: N={parts[3]!r} is not a whole number") from exc
    if n < 1 or (n == 1 and lo != hi):
        raise GridError(f"--grid {spec!r}: N must be >= 2 for a range (1 when LO == HI)")
    if parts[2] == "log":
        if lo <= 0 or hi <= 0:
            raise GridError(f"--grid {spec!r}: a log range needs LO, HI > 0")
        grid = np.geomspace(lo, hi, n)
    else:
        grid = np.linspace(lo, hi, n)
    return Axis(name, tuple(float(v) for v in grid), parts[2])


@dataclass(frozen=True)
class Cell:
    """One run of the sweep: a value per axis (in axis order) and a device seed."""

    params: tuple[tuple[str, Value], ...]
    seed: int

    @property
    def key(self) -> str:
        """What identifies the run across re-runs (resume): parameters and seed, as canonical JSON."""
        return json.dumps([[k, v] for k, v in self.params] + [["seed", self.seed]], separators=(",", ":"))


def cells(axes: list[Axis], seeds: list[int]) -> list[Cell]:
    """Every combination of the axes' values, times every seed (seeds vary fastest)."""
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise GridError(f"a --grid name is given twice: {names}")
    out = []
    for combo in itertools.product(*(a.values for a in axes)):
        for seed in seeds:
            out.append(Cell(tuple(zip(names, combo, strict=True)), int(seed)))
    return out
