"""Heatmap PNGs of a 2-D sweep: one per numeric metric, the mean over seeds in each cell (matplotlib, Agg)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rhino_hil.sweep.grid import Axis

__all__ = ["heatmaps", "metric_grid"]

_NOT_METRICS = ("seed", "wall_s", "error")


def _numeric(value: Any) -> float:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, int | float):
        return float(value)
    return math.nan


def metric_grid(rows: list[dict[str, Any]], x: Axis, y: Axis, metric: str) -> np.ndarray:
    """``metric`` averaged over seeds on the ``(len(y.values), len(x.values))`` grid; NaN where nothing ran."""
    total = np.zeros((len(y.values), len(x.values)))
    count = np.zeros_like(total)
    xi = {v: i for i, v in enumerate(x.values)}
    yi = {v: i for i, v in enumerate(y.values)}
    for row in rows:
        value = _numeric(row.get(metric))
        i, j = yi.get(row.get(y.name, math.nan)), xi.get(row.get(x.name, math.nan))
        if i is None or j is None or not math.isfinite(value) or row.get("error"):
            continue
        total[i, j] += value
        count[i, j] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _edges(axis: Axis) -> tuple[np.ndarray, list[str] | None]:
    """Cell edges for pcolormesh (geometric midpoints on a log axis), or indices and labels for a list."""
    v = axis.values
    if axis.spacing == "list" or not all(isinstance(a, float) for a in v) or len(v) < 2:
        return np.arange(len(v) + 1) - 0.5, [str(a) for a in v]
    arr = np.asarray(v, dtype=float)
    if axis.spacing == "log":
        mid = np.sqrt(arr[1:] * arr[:-1])
        return np.concatenate([[arr[0] ** 2 / mid[0]], mid, [arr[-1] ** 2 / mid[-1]]]), None
    mid = (arr[1:] + arr[:-1]) / 2
    return np.concatenate([[2 * arr[0] - mid[0]], mid, [2 * arr[-1] - mid[-1]]]), None


def heatmaps(rows: list[dict[str, Any]], axes: list[Axis], out_dir: Path, scenario: str) -> list[Path]:
    """One PNG per numeric metric when exactly two axes vary (others fixed at one value); else none."""
    varying = [a for a in axes if len(a.values) > 1]
    if len(varying) != 2:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, y = varying
    metrics = []
    for row in rows:
        for k, v in row.items():
            if k not in metrics and k not in _NOT_METRICS and k not in (a.name for a in axes) \
                    and isinstance(v, bool | int | float):
                metrics.append(k)
    xe, xl = _edges(x)
    ye, yl = _edges(y)
    out = []
    for metric in metrics:
        z = metric_grid(rows, x, y, metric)
        if not np.isfinite(z).any():
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=100)
        mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(z), shading="flat", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=metric)
        for axis, labels, set_scale, set_ticks in ((x, xl, ax.set_xscale, ax.set_xticks),
                                                   (y, yl, ax.set_yscale, ax.set_yticks)):
            if labels is not None:
                set_ticks(range(len(labels)), labels)
            elif axis.spacing == "log":
                set_scale("log")
        ax.set_xlabel(x.name)
        ax.set_ylabel(y.name)
        ax.set_title(f"{scenario}: {metric} (mean over seeds)")
        path = out_dir / f"heatmap_{metric}.png"
        fig.savefig(path)
        plt.close(fig)
        out.append(path)
    return out
