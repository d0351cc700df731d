"""The report's figures, drawn with matplotlib's Agg canvas (no display, no pyplot state).

Each figure function takes a :class:`~rhino_hil.report.data.RunData` and returns a
:class:`matplotlib.figure.Figure` of the size in :data:`FIGURES`; a series the log lacks is
replaced by a line saying what is missing, so an old or partial log still gives every picture.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from protocol import DeviceState
from rhino_hil.report.data import CONTACT_THRESHOLD_G, RunData

__all__ = ["DPI", "FIGURES", "MAX_POINTS", "FigureSpec", "render_png"]

DPI = 100
"""Pixels per inch of the PNGs: the sizes in :data:`FIGURES` are in pixels at this density."""

MAX_POINTS = 6000
"""Longest line drawn: longer series are reduced to per-bucket minima and maxima (peaks survive)."""

TRACKING_SMOOTH_S = 0.02
"""Averaging window of the tracking errors: 20 cycles at 1 kHz, shorter than any motion of the arm
(motor time constant 0.1 s) and long enough to average the encoder's count steps."""

CONTACT_COLOUR = "#cfe3f7"
TRIP_COLOUR = "#c62828"
AXIS_NAMES = ("x", "y", "z")
PATH_PLANES = {2: (1, 0), 0: (1, 2), 1: (0, 2)}
"""Surface normal axis -> (horizontal, vertical) axes of the path plot.  On a table the radial x is
up the page and y to the right: the orientation the scenarios' letters are written in (x radial,
y tangential), so a Z reads as a Z."""
JOINT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#7f7f7f")
STATE_COLOURS = {
    DeviceState.POWER_UP: "#bdbdbd", DeviceState.DISABLED: "#9e9e9e", DeviceState.ENABLED: "#66bb6a",
    DeviceState.STOPPED: "#ef5350", DeviceState.FAULTED: "#8e24aa",
}  # fmt: skip


@dataclass(frozen=True)
class FigureSpec:
    """One PNG of the report: file stem, caption, size in pixels, and the function drawing it."""

    name: str
    caption: str
    width_px: int
    height_px: int
    draw: Callable[[RunData, Figure], None]


def _decimate(t: np.ndarray, y: np.ndarray, n_max: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most ``n_max`` points of ``y(t)``: each bucket keeps its minimum and maximum, in time order."""
    n = len(t)
    if n <= n_max:
        return t, y
    buckets = n_max // 2
    size = -(-n // buckets)
    yy = np.concatenate([y, np.full(buckets * size - n, np.nan)]).reshape(buckets, size)
    finite = np.isfinite(yy)
    i_min = np.argmin(np.where(finite, yy, np.inf), axis=1)
    i_max = np.argmax(np.where(finite, yy, -np.inf), axis=1)
    base = np.arange(buckets) * size
    keep = finite.any(axis=1)
    idx = np.column_stack([np.minimum(i_min, i_max), np.maximum(i_min, i_max)])[keep] + base[keep, None]
    idx = np.unique(idx.ravel())
    return t[idx], y[idx]


def _shade_contact(ax: Axes, run: RunData, label: bool = True) -> None:
    for k, span in enumerate(run.contact_spans):
        ax.axvspan(span.t0_s, span.t1_s, color=CONTACT_COLOUR, zorder=0,
                   label="programmed contact" if label and k == 0 else None)


def _mark_trips(ax: Axes, run: RunData, text: bool = True) -> None:
    t0, t1 = float(run.t_s[0]), float(run.t_s[-1])
    for k, trip in enumerate(run.trips):
        ax.axvline(trip.t_s, color=TRIP_COLOUR, lw=1.4, ls="--", zorder=5, label="stop / trip" if k == 0 else None)
        if text and k < 6:
            right = trip.t_s > (t0 + t1) / 2  # write towards the middle, never off the axes
            label = trip.text if len(trip.text) <= 80 else trip.text[:77] + "..."
            ax.annotate(f"{trip.t_s:.3f} s {label}", (trip.t_s, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(-4 if right else 4, -4 - 13 * k), textcoords="offset points", va="top",
                        ha="right" if right else "left", fontsize=8, color=TRIP_COLOUR, zorder=6,
                        bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 1})


def _missing(ax: Axes, what: str) -> None:
    ax.text(0.5, 0.5, what, transform=ax.transAxes, ha="center", va="center", fontsize=11, color="#555555",
            wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _time_axis(ax: Axes, run: RunData) -> None:
    ax.set_xlim(float(run.t_s[0]), float(run.t_s[-1]) if run.t_s[-1] > run.t_s[0] else float(run.t_s[0]) + 1.0)
    ax.set_xlabel("device time (s)")
    ax.grid(True, color="#e0e0e0", lw=0.6)


def draw_force(run: RunData, fig: Figure) -> None:
    """Pen force along the surface normal and |F| against time, contact phases shaded, limits drawn."""
    ax = fig.add_subplot()
    fig.suptitle("Tool force", x=0.01, ha="left", fontsize=13, fontweight="bold")
    if run.normal_g is None:
        _missing(ax, f"no force column {run.normal_axis!r} in this log")
        return
    _shade_contact(ax, run)
    t = run.t_s
    if run.force_mag_g is not None:
        ax.plot(*_decimate(t, run.force_mag_g), color="#9e9e9e", lw=0.8, label="|F| (all three axes)")
    normal_label = f"pen force along the normal ({run.normal_axis.removesuffix('_g')})"
    ax.plot(*_decimate(t, run.normal_g), color="#d84315", lw=1.2, label=normal_label)
    scenario = run.info.get("scenario") or {}
    if str(scenario.get("scenario", "")).startswith("writing") and scenario.get("impedance") == "on":
        from rhino_hil.headless.metrics import TARGET_FORCE_G

        ax.axhspan(*TARGET_FORCE_G, color="#c8e6c9", alpha=0.35, zorder=0,
                   label=f"target {TARGET_FORCE_G[0]:g}-{TARGET_FORCE_G[1]:g} g while writing")
    limit = run.force_limit_g
    top = float(np.nanmax(run.force_mag_g if run.force_mag_g is not None else run.normal_g))
    if math.isfinite(limit):
        if limit <= 1.5 * top:  # near the data: draw it; far above: say so, do not squash the force
            ax.axhline(limit, color=TRIP_COLOUR, lw=1.0, label=f"supervisor limit {limit:g} g")
            top = max(top, limit)
        else:
            ax.plot([], [], color=TRIP_COLOUR, lw=1.0, label=f"supervisor limit {limit:g} g (above the plot)")
    ax.axhline(CONTACT_THRESHOLD_G, color="#546e7a", lw=0.6, ls=":", label=f"touch threshold {CONTACT_THRESHOLD_G:g} g")
    _mark_trips(ax, run)
    bottom = min(0.0, float(np.nanmin(run.normal_g)))
    ax.set_ylim(bottom - 0.03 * (top - bottom), top * 1.08 + 1.0)
    ax.set_ylabel("force (g)")
    _time_axis(ax, run)
    ax.legend(loc="upper left", fontsize=8, ncol=3, framealpha=0.9)
    fig.subplots_adjust(left=0.07, right=0.985, top=0.88, bottom=0.13)


def draw_height(run: RunData, fig: Figure) -> None:
    """The pen's coordinate along the surface normal, its references and the true surface against time."""
    ax = fig.add_subplot()
    axis = run.normal_index
    name = AXIS_NAMES[axis]
    fig.suptitle(f"Pen {name} and the surface", x=0.01, ha="left", fontsize=13, fontweight="bold")
    if run.pen_m is None:
        _missing(ax, "no pose columns (x0 x1 x2) in this log")
        return
    _shade_contact(ax, run)
    t = run.t_s
    mm = 1e3
    if run.ref_m is not None:
        ax.plot(*_decimate(t, run.ref_m[:, axis] * mm), color="#78909c", lw=1.0, ls="--", label=f"reference r ({name})")
    if run.xd_m is not None:
        ax.plot(*_decimate(t, run.xd_m[:, axis] * mm), color="#7e57c2", lw=1.0, label=f"reference model x_d ({name})")
    ax.plot(*_decimate(t, run.pen_m[:, axis] * mm), color="#0d47a1", lw=1.3, zorder=4, label=f"pen {name} (measured)")
    for k, surf in enumerate(run.surfaces):
        if surf.axis != axis:
            continue
        ax.plot(surf.t_s, surf.position_m * mm, color="#2e7d32", lw=3.5, alpha=0.6, zorder=2,
                label=f"surface '{surf.name}' (true, virtual)" if k < 4 else None)
    fig.text(0.99, 0.955, run.surface_note, ha="right", va="center", fontsize=8, color="#555555")
    _mark_trips(ax, run, text=False)
    # the range of the pen, its reference and the surfaces; x_d may swing far out when the contact bounces
    shown = [run.pen_m[:, axis]] + ([run.ref_m[:, axis]] if run.ref_m is not None else [])
    shown += [surf.position_m for surf in run.surfaces if surf.axis == axis]
    lo, hi = (float(f(np.concatenate(shown))) * mm for f in (np.nanmin, np.nanmax))
    pad = max(0.08 * (hi - lo), 2.0)
    ax.set_ylim(lo - pad, hi + 2.5 * pad)  # room for the legend above the data
    ax.set_ylabel(f"{name} (mm)")
    _time_axis(ax, run)
    ax.legend(loc="upper right", fontsize=8, ncol=3, framealpha=0.9)
    fig.subplots_adjust(left=0.07, right=0.985, top=0.88, bottom=0.13)


def draw_path(run: RunData, fig: Figure) -> None:
    """The pen's path seen from above, pen down (touching) dark, pen up light, over the programmed letters."""
    ax = fig.add_subplot()
    fig.suptitle("Pen path on the surface", x=0.01, ha="left", fontsize=13, fontweight="bold")
    if run.pen_m is None:
        _missing(ax, "no pose columns (x0 x1 x2) in this log")
        return
    plane = list(PATH_PLANES[run.normal_index])
    mm = 1e3
    pen = run.pen_m[:, plane] * mm
    touching = (run.normal_g > CONTACT_THRESHOLD_G) if run.normal_g is not None else np.zeros(len(pen), dtype=bool)
    up = np.where(touching[:, None], np.nan, pen)
    down = np.where(touching[:, None], pen, np.nan)
    step = max(1, len(pen) // (2 * MAX_POINTS))
    ax.plot(up[::step, 0], up[::step, 1], color="#90a4ae", lw=0.9, label="pen up")
    ax.plot(down[::step, 0], down[::step, 1], color="#0d47a1", lw=2.0, label="pen down (ink)")
    for k, stroke in enumerate(run.strokes_m):
        s = stroke[:, plane] * mm
        ax.plot(s[:, 0], s[:, 1], color="#e53935", lw=1.0, ls="--", label="programmed letters" if k == 0 else None)
        ax.annotate("", xy=s[-1], xytext=s[-2], arrowprops={"arrowstyle": "->", "color": "#e53935", "lw": 1.0})
    if touching.any():
        first, last = np.flatnonzero(touching)[[0, -1]]
        ax.plot(*pen[first], "o", color="#2e7d32", ms=6, label="first touch", zorder=5)
        ax.plot(*pen[last], "s", color="#6a1b9a", ms=6, label="last touch", zorder=5)
    # zoom on the writing: the letters, or the inked path, with a margin
    focus = [s[:, plane] * mm for s in run.strokes_m] or ([pen[touching]] if touching.any() else [pen])
    pts = np.vstack(focus)
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 + 8.0, 10.0)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXIS_NAMES[plane[0]]} (mm)")
    ax.set_ylabel(f"{AXIS_NAMES[plane[1]]} (mm)" + (", away from the robot" if plane[1] == 0 else ""))
    ax.grid(True, color="#e0e0e0", lw=0.6)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    if not run.strokes_m:
        fig.text(0.99, 0.955, "no program in the side files: letters not drawn", ha="right", va="center",
                 fontsize=8, color="#555555")
    fig.subplots_adjust(left=0.12, right=0.97, top=0.91, bottom=0.09)


def _smooth(y: np.ndarray, n: int) -> np.ndarray:
    """Moving average over ``n`` samples (nan stays nan where the window holds one)."""
    if n <= 1 or len(y) < n:
        return y
    return np.convolve(y, np.ones(n) / n, mode="same")


def draw_tracking(run: RunData, fig: Figure) -> None:
    """Distance from the pen to the reference model x_d (what the joint loops track) and to the reference r.

    Only cycles in task-space control count (the joint-space approach tracks joint targets, not ``r``);
    the errors are averaged over :data:`TRACKING_SMOOTH_S` so that the encoder steps do not hide them.
    """
    ax = fig.add_subplot()
    fig.suptitle("Tracking error", x=0.01, ha="left", fontsize=13, fontweight="bold")
    if run.pen_m is None or run.xd_m is None or run.ref_m is None:
        _missing(ax, "no pose and reference columns (x*, xd*, r*) in this log")
        return
    _shade_contact(ax, run)
    t = run.t_s
    mm = 1e3
    task = run.log["mode_task"] > 0.5 if run.has("mode_task") else np.ones(len(t), dtype=bool)
    period = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
    n = max(1, round(TRACKING_SMOOTH_S / max(period, 1e-6)))
    plane = [d for d in range(3) if d != run.normal_index]
    normal = run.normal_index
    series = (
        (np.linalg.norm(run.pen_m[:, plane] - run.ref_m[:, plane], axis=1), "#78909c", 1.0,
         "pen - r along the surface (what the ink misses)"),
        (np.linalg.norm(run.pen_m[:, plane] - run.xd_m[:, plane], axis=1), "#0d47a1", 1.4,
         "pen - x_d along the surface (joint loops' lag)"),
        (np.abs(run.pen_m[:, normal] - run.xd_m[:, normal]), "#d84315", 1.0,
         f"pen - x_d along the normal ({AXIS_NAMES[normal]})"),
    )
    top = 0.0
    for err, colour, lw, label in series:
        e = np.where(task, _smooth(err, n) * mm, np.nan)
        if np.isfinite(e).any():
            top = max(top, float(np.nanpercentile(e, 99.5)))
        ax.plot(*_decimate(t, e), color=colour, lw=lw, label=label)
    _mark_trips(ax, run, text=False)
    ax.set_ylim(0.0, max(top * 1.25, 1.0))
    ax.set_ylabel(f"error (mm, {TRACKING_SMOOTH_S * 1e3:.0f} ms average)")
    _time_axis(ax, run)
    if not task.any():
        fig.text(0.99, 0.955, "no cycle in task-space control", ha="right", va="center", fontsize=8, color="#555555")
    else:
        fig.text(0.99, 0.955, "task-space cycles only (blank: joint-space approach or hold)", ha="right",
                 va="center", fontsize=8, color="#555555")
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    fig.subplots_adjust(left=0.07, right=0.985, top=0.88, bottom=0.13)


def draw_voltages(run: RunData, fig: Figure) -> None:
    """Commanded and applied joint voltages against time, the device state as a strip, stops and trips marked."""
    gs = fig.add_gridspec(2, 1, height_ratios=(1, 9), hspace=0.08)
    strip, ax = fig.add_subplot(gs[0]), fig.add_subplot(gs[1])
    fig.suptitle("Joint voltages, device state and trips", x=0.01, ha="left", fontsize=13, fontweight="bold")
    t = run.t_s
    cmd = [f"cmd{i}_v" for i in range(6)]
    applied = [f"applied{i}_v" for i in range(6)]
    names = [j.get("name", f"j{i}") for i, j in enumerate((run.meta.get("device") or {}).get("joints") or [])]
    names += [f"joint {i}" for i in range(len(names), 6)]
    if "state" in run.log.columns:
        state = run.log["state"].astype(int)
        change = np.flatnonzero(np.diff(state)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(t) - 1]])
        seen: set[int] = set()
        for a, b in zip(starts, ends, strict=True):
            st = int(state[a])
            colour = STATE_COLOURS.get(DeviceState(st), "#ffffff") if st in DeviceState._value2member_map_ else "#fff"
            strip.axvspan(t[a], t[b], color=colour)
            if st not in seen and (t[b] - t[a]) > 0.03 * (t[-1] - t[0] + 1e-9):
                label = DeviceState(st).name if st in DeviceState._value2member_map_ else str(st)
                strip.text((t[a] + t[b]) / 2, 0.5, label, ha="center", va="center", fontsize=8, color="white",
                           fontweight="bold")
                seen.add(st)
    strip.set_yticks([])
    strip.set_xticks([])
    strip.set_ylabel("state", rotation=0, ha="right", va="center", fontsize=8)
    strip.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    if not run.has(*cmd):
        _missing(ax, "no commanded-voltage columns (cmd0_v ...) in this log")
        return
    for i in range(6):
        colour = JOINT_COLOURS[i]
        if run.has(applied[i]):
            ax.plot(*_decimate(t, run.log[applied[i]]), color=colour, lw=2.4, alpha=0.25)
        ax.plot(*_decimate(t, run.log[cmd[i]]), color=colour, lw=0.9, label=names[i])
    limit = run.voltage_limit_v
    if math.isfinite(limit):
        for sgn in (1, -1):
            ax.axhline(sgn * limit, color=TRIP_COLOUR, lw=0.9, label=f"device limit ±{limit:g} V" if sgn > 0 else None)
    _mark_trips(ax, run)
    ax.set_ylabel("volts (thin: commanded, wide: applied)")
    _time_axis(ax, run)
    ax.legend(loc="lower left", fontsize=8, ncol=7, framealpha=0.9)
    fig.subplots_adjust(left=0.07, right=0.985, top=0.9, bottom=0.12)


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("force", "Pen force along the surface normal and |F|; programmed contact shaded blue.",
               1200, 480, draw_force),
    FigureSpec("height", "The pen along the surface normal, its references, and the true surface (virtual scenes).",
               1200, 480, draw_height),
    FigureSpec("path", "The pen's path from above over the programmed letters: dark where it touched.",
               760, 720, draw_path),
    FigureSpec("tracking", "Distance from the pen to its references.", 1200, 420, draw_tracking),
    FigureSpec("voltages", "Commanded (thin) and applied (wide) joint voltages; device state strip; stops and trips.",
               1200, 480, draw_voltages),
)
"""The report's PNGs, in page order."""


def render_png(run: RunData, spec: FigureSpec) -> bytes:
    """Draw ``spec`` for ``run`` and return the PNG bytes (exactly ``width_px`` x ``height_px``)."""
    import io

    fig = Figure(figsize=(spec.width_px / DPI, spec.height_px / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    spec.draw(run, fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()
