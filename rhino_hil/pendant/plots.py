"""Live plots with axes and units for the Monitor tab, on the braille rasteriser.

Four plots of the last :data:`WINDOW_S` seconds of device time: the tool force ``f_z`` and
``|F|`` in grams-force with the supervisor's force-limit line, the tool height ``z`` and the
radius ``r`` against their references (mm), and the voltages the device applied (V).  Samples
are taken at every poll (:meth:`LivePlots.push`); the plots are drawn only when the pendant asks
(:meth:`LivePlots.redraw`, a few Hz, while the tab is visible).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from rich.text import Text

from rhino_hil.pendant.arm_view import task_to_cylindrical
from rhino_hil.pendant.braille import BrailleCanvas
from rhino_hil.pendant.view import SnapshotView
from rhino_hil.pendant.widgets import LiveStatic
from rhino_hil.vocabulary import JOINT_NAMES

__all__ = ["WINDOW_S", "LivePlots", "PlotSample", "Series", "render_plot"]

WINDOW_S = 10.0
"""Time shown by each plot, seconds of device time (the brief: the last 10 s)."""

SAMPLE_S = 0.08
"""Least device time between two samples kept, seconds: 125 samples per 10 s, about one per
pixel column of a half-width plot on a 160-column terminal (more would cost CPU and show nothing)."""

MAX_SAMPLES = 200
"""Samples kept (10 s at :data:`SAMPLE_S` is 125, and a margin)."""

Y_LABEL_WIDTH = 7
"""Cells of the y-axis labels (``-1234.5``)."""

JOINT_STYLES = ("red", "green", "yellow", "blue", "magenta", "cyan")
"""Colour per motor, motor order (elbow, shoulder, waist, wrist, wristrot, gripper)."""


@dataclass(frozen=True, slots=True)
class PlotSample:
    """What the plots take from one snapshot: device time and the plotted values in display units."""

    t_s: float
    f_z_g: float
    f_mag_g: float
    force_limit_g: float
    z_mm: float
    z_ref_mm: float
    r_mm: float
    r_ref_mm: float
    volts: tuple[float, ...]

    @classmethod
    def of(cls, view: SnapshotView) -> PlotSample | None:
        """The sample of a snapshot, or None without telemetry."""
        loop, app = view.loop, view.app
        if loop is None:
            return None
        nan = math.nan
        f_z = f_mag = limit = z_ref = r_ref = nan
        if app is not None:
            limit = app.supervisor.force_limit_g
            if app.forces is not None:
                f_z = app.forces.tool_g[2] if len(app.forces.tool_g) > 2 else nan
                f_mag = app.forces.magnitude_g
            if len(app.reference.x_d) >= 3:
                r_d, z_d, _ = task_to_cylindrical(app.reference.x_d, app.frame)
                r_ref, z_ref = r_d * 1e3, z_d * 1e3
        pose = view.pose
        return cls(loop.t_s, f_z, f_mag, limit, pose.z_m * 1e3, z_ref, pose.r_m * 1e3, r_ref, tuple(view.applied_v(6)))


@dataclass(frozen=True, slots=True)
class Series:
    """One line of a plot: ``(t_s, value)`` points, a name for the legend and a style."""

    name: str
    points: tuple[tuple[float, float], ...]
    style: str


def _nice_range(lo: float, hi: float) -> tuple[float, float]:
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return -1.0, 1.0
    if hi - lo < 1e-9:
        pad = max(1.0, abs(hi) * 0.05)
        return lo - pad, hi + pad
    pad = 0.08 * (hi - lo)
    return lo - pad, hi + pad


def render_plot(
    width: int,
    height: int,
    title: str,
    series: Sequence[Series],
    t_now_s: float,
    *,
    hlines: Sequence[tuple[str, float, str]] = (),
    window_s: float = WINDOW_S,
) -> Text:
    """A plot as ``height`` lines of ``width`` cells: title and legend, y labels, canvas, time axis.

    Parameters
    ----------
    title
        Quantity and unit, e.g. ``"force [g]"``.
    series
        The lines; points older than ``window_s`` before ``t_now_s`` are not drawn.
    hlines
        Horizontal lines ``(name, value, style)``, e.g. the force limit; they set the y range too.
    """
    rows = max(2, height - 2)
    cols = max(4, width - Y_LABEL_WIDTH - 1)
    canvas = BrailleCanvas(cols, rows)
    t0 = t_now_s - window_s
    values = [v for s in series for t, v in s.points if t >= t0 and math.isfinite(v)]
    values += [v for _, v, _ in hlines if math.isfinite(v)]
    lo, hi = _nice_range(min(values, default=math.nan), max(values, default=math.nan))

    def py(v: float) -> int:
        return round((hi - v) / (hi - lo) * (canvas.px_height - 1))

    if lo < 0.0 < hi:
        for x in range(0, canvas.px_width, 4):
            canvas.dot(x, py(0.0), "grey42")
    for _, v, style in hlines:
        if math.isfinite(v):
            for x in range(0, canvas.px_width, 2):
                canvas.dot(x, py(v), style)
    x_scale = (canvas.px_width - 1) / window_s
    y_scale = (canvas.px_height - 1) / (hi - lo)
    for s in series:
        # one span per pixel column (min and max of the samples there): the cost is bounded by
        # the canvas width, not by the number of samples
        cols_lo: dict[int, int] = {}
        cols_hi: dict[int, int] = {}
        for t, v in s.points:
            if t < t0 or not math.isfinite(v):
                continue
            x = round((t - t0) * x_scale)
            y = round((hi - v) * y_scale)
            if x in cols_lo:
                cols_lo[x] = min(cols_lo[x], y)
                cols_hi[x] = max(cols_hi[x], y)
            else:
                cols_lo[x] = cols_hi[x] = y
        prev_x: int | None = None
        for x in sorted(cols_lo):
            y_lo, y_hi = cols_lo[x], cols_hi[x]
            if prev_x is not None and x - prev_x <= 3:  # join to the previous column (no gap in the data)
                y_lo = min(y_lo, cols_hi[prev_x]) if cols_hi[prev_x] < y_lo else y_lo
                y_hi = max(y_hi, cols_lo[prev_x]) if cols_lo[prev_x] > y_hi else y_hi
            for y in range(y_lo, y_hi + 1):
                canvas.dot(x, y, s.style)
            prev_x = x
    out = Text(no_wrap=True, overflow="crop")
    head = Text(title, style="bold")
    for s in series:
        last = next((v for _, v in reversed(s.points) if math.isfinite(v)), math.nan)
        head.append(f"  ━ {s.name} {last:.1f}", style=s.style)
    for name, v, style in hlines:
        head.append(f"  ┄ {name} {v:.0f}", style=style)
    head.truncate(width)
    out.append_text(head)
    out.append("\n")
    labels = {0: hi, rows - 1: lo, (rows - 1) // 2: 0.5 * (hi + lo)}
    for r, line in enumerate(canvas.rows()):
        label = f"{labels[r]:{Y_LABEL_WIDTH}.1f}" if r in labels else " " * Y_LABEL_WIDTH
        out.append(label[-Y_LABEL_WIDTH:], style="dim")
        out.append("┤" if r in labels else "│", style="dim")
        out.append_text(line)
        out.append("\n")
    axis = f"{-window_s:.0f} s".ljust(cols // 2) + f"{-window_s / 2:.0f} s"
    axis = axis.ljust(cols - 3) + "0 s"
    out.append(" " * (Y_LABEL_WIDTH + 1) + axis[:cols], style="dim")
    return out


class LivePlots(LiveStatic):
    """The Monitor tab's plots, in a 2 x 2 grid: force, voltages / height, radius."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__("", fixed_size=True, id=id)
        self.samples: deque[PlotSample] = deque(maxlen=MAX_SAMPLES)
        self.renders = 0
        """Frames drawn (for tests and the bench)."""

    def push(self, view: SnapshotView) -> None:
        """Take the sample of the latest snapshot (at the poll rate, whatever tab is shown)."""
        sample = PlotSample.of(view)
        if sample is None:
            return
        if self.samples and sample.t_s < self.samples[-1].t_s:
            self.samples.clear()  # a restarted device starts its clock again
        if self.samples and sample.t_s - self.samples[-1].t_s < SAMPLE_S:
            return
        self.samples.append(sample)

    def redraw(self) -> None:
        """Draw the four plots from the samples (only called while visible)."""
        w, h = self.content_size.width, self.content_size.height
        if w <= 0 or h <= 0:
            return
        last = self.samples[-1] if self.samples else None
        key = (w, h, last)
        if key == self._key:
            return
        self.set(self.render_text(w, h), key)
        self.renders += 1

    def render_text(self, width: int, height: int) -> Text:
        """The grid as Text of ``height`` lines, ``width`` cells."""
        s = list(self.samples)
        now = s[-1].t_s if s else 0.0
        half_w = (width - 2) // 2
        half_h = height // 2

        def pts(attr: str) -> tuple[tuple[float, float], ...]:
            return tuple((x.t_s, float(getattr(x, attr))) for x in s)

        limit = s[-1].force_limit_g if s else math.nan
        force = render_plot(
            half_w,
            half_h,
            "force [g]",
            [Series("f_z", pts("f_z_g"), "cyan"), Series("|F|", pts("f_mag_g"), "bold white")],
            now,
            hlines=[("limit", limit, "red")] if math.isfinite(limit) else [],
        )
        volts = render_plot(
            half_w,
            half_h,
            "applied [V]",
            [
                Series(JOINT_NAMES[i][:5], tuple((x.t_s, x.volts[i]) for x in s if len(x.volts) > i), JOINT_STYLES[i])
                for i in range(len(JOINT_STYLES))
            ],
            now,
        )
        height_plot = render_plot(
            half_w,
            height - half_h,
            "z [mm]",
            [Series("z", pts("z_mm"), "bold white"), Series("ref", pts("z_ref_mm"), "yellow")],
            now,
        )
        radius = render_plot(
            half_w,
            height - half_h,
            "r [mm]",
            [Series("r", pts("r_mm"), "bold white"), Series("ref", pts("r_ref_mm"), "yellow")],
            now,
        )
        out = Text(no_wrap=True, overflow="crop")
        for left, right in ((force, volts), (height_plot, radius)):
            for a, b in zip(left.split("\n"), right.split("\n"), strict=False):
                a.pad_right(half_w - a.cell_len)
                out.append_text(a)
                out.append("  ")
                out.append_text(b)
                out.append("\n")
        out.rstrip()
        return out
