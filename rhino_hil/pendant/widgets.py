"""The pendant's display widgets: status bar, readout tables, force traces, event log.

Every widget here is passive: the app polls the loop and calls ``show(...)`` with
a :class:`~rhino_hil.pendant.view.SnapshotView`.  Widgets render Rich tables into
a :class:`~textual.widgets.Static`, which is cheaper at 20-30 Hz than updating a
``DataTable`` cell by cell.
"""

from __future__ import annotations

import math

from rich.console import RenderableType
from rich.text import Text
from textual.widgets import RichLog, Static

from rhino_hil.device import DeviceDescription
from rhino_hil.loop.contract import LoopEvent
from rhino_hil.pendant.view import LinkStatus, SnapshotView, fmt_num, limit_flags
from rhino_hil.vocabulary import G_TO_N, JOINT_NAMES

__all__ = [
    "EventLog",
    "ForceReadout",
    "JointReadout",
    "LiveStatic",
    "PoseReadout",
    "SidePose",
    "StatusBar",
    "state_style",
]

_STATE_STYLES = {
    "enabled": "bold black on green",
    "disabled": "bold black on grey70",
    "stopped": "bold white on red",
    "faulted": "bold white on dark_red",
    "power_up": "bold black on yellow",
}
_LINK_STYLES = {"connected": "green", "stale": "yellow", "lost": "bold red", "connecting": "yellow"}


def state_style(state: str) -> str:
    """Rich style of a device state badge."""
    return _STATE_STYLES.get(state, "bold black on yellow")


class LiveStatic(Static):
    """A Static redrawn only when its content key changes (most polls change nothing visible).

    Parameters
    ----------
    fixed_size
        The widget's size does not depend on its content (a fixed CSS height), so an
        update needs no layout pass; layout passes dominate the pendant's CPU time.
    """

    def __init__(self, content: str = "", *, fixed_size: bool = False, id: str | None = None) -> None:
        super().__init__(content, id=id, markup=False)  # data, not markup: "[2]" must show as typed
        self._key: object = None
        self._fixed_size = fixed_size
        self.plain = content
        """The text shown, without styles (what a reader of the screen sees)."""

    def set(self, content: RenderableType, key: object) -> bool:
        """Show ``content`` unless ``key`` equals the key of what is shown; True if redrawn."""
        if key == self._key:
            return False
        self._key = key
        self.plain = content.plain if isinstance(content, Text) else str(content)
        self.update(content, layout=not self._fixed_size)
        return True


class StatusBar(LiveStatic):
    """The always-visible line: link, heartbeat, loop rate, state, frame, impedance, force.

    A change of state (link, device state, trip, frame, impedance, force warning) is drawn at
    once; the numbers alone (heartbeat age, rate, force) are redrawn at most every
    :attr:`NUMBERS_PERIOD_S`, which is what a reader can follow and halves the pendant's CPU.
    """

    NUMBERS_PERIOD_S = 0.2

    def __init__(self, id: str | None = None) -> None:
        super().__init__(fixed_size=True, id=id)
        self._discrete: object = None
        self._numbers_at_s = -1e9
        self.joint_names: tuple[str, ...] = JOINT_NAMES
        """Motor names for the limit flags (the app sets the device's own after the handshake)."""

    def show(
        self, link: LinkStatus, view: SnapshotView, device_label: str, reconnecting: bool = False, now_s: float = 0.0
    ) -> None:
        """Render the bar from the link monitor and the latest snapshot (``now_s``: the pendant's clock)."""
        discrete = (
            link.state, reconnecting, view.device_state, view.fault_name, view.supervisor_trip, view.limits_bits,
            view.frame, view.impedance_on, view.force_warning(), device_label,
        )
        if discrete == self._discrete and now_s - self._numbers_at_s < self.NUMBERS_PERIOD_S:
            return
        self._discrete = discrete
        self._numbers_at_s = now_s
        text = Text(no_wrap=True, overflow="ellipsis")
        link_state = "reconnecting" if reconnecting else link.state
        text.append(f" ● {link_state.upper()} ", style=_LINK_STYLES.get(link.state, "yellow"))
        hb = "–" if not math.isfinite(link.heartbeat_age_s) else f"{link.heartbeat_age_s * 1e3:4.0f} ms"
        text.append(f"hb {hb} ")
        text.append(f"loop {link.rate_hz:6.0f} Hz ", style="bold" if link.rate_hz > 0 else "dim")
        state = view.device_state if view.present else "unknown"
        text.append(f" {state.upper()} ", style=state_style(state))
        fault = view.fault_name
        if fault:
            text.append(f" FAULT {fault} ", style="bold white on dark_red")
        trip = view.supervisor_trip
        if trip:
            text.append(f" TRIP {trip} ", style="bold white on red")
        limits = limit_flags(view.limits_bits, self.joint_names)
        if limits:
            text.append(" LIMIT " + ",".join(f"{j}{'-' if side == 'lower' else '+'}" for j, side in limits) + " ",
                        style="bold black on yellow")
        text.append(f"  frame {view.frame} ")
        imp = view.impedance_on
        text.append(" IMPEDANCE ON " if imp else " IMPEDANCE OFF ", style="bold black on cyan" if imp else "reverse")
        mag_g = view.force_magnitude_g
        warn = view.force_warning()
        force = f"  |F| {fmt_num(mag_g, 0, 4)} g ({fmt_num(view.force_magnitude_n, 2)} N)"
        limit = view.force_limit_n
        if math.isfinite(limit):
            force += f" / {limit / G_TO_N:.0f} g"
        text.append(force, style="bold white on red" if warn else "")
        if warn:
            text.append(" NEAR FORCE LIMIT ", style="bold white on red")
        text.append(f"  {device_label}", style="dim")
        self.set(text, (text.plain, warn, link.state))


class SidePose(LiveStatic):
    """The compact pose and force block under the safety buttons (mm, degrees, grams)."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(fixed_size=True, id=id)

    def show(self, view: SnapshotView) -> None:
        """Render the block."""
        pose = view.pose
        text = "\n".join(
            [
                f"r   {fmt_num(pose.r_m * 1e3, 1, 7)} mm",
                f"z   {fmt_num(pose.z_m * 1e3, 1, 7)} mm",
                f"psi {fmt_num(math.degrees(pose.psi_rad), 2, 7)} deg",
                f"|F| {fmt_num(view.force_magnitude_g, 0, 7)} g",
            ]
        )
        self.set(text, text)


class JointReadout(LiveStatic):
    """Joint angles (deg and rad), encoder counts, applied voltages and limit switches."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(fixed_size=True, id=id)

    def show(self, view: SnapshotView, device: DeviceDescription | None) -> None:
        """Render the joint table."""
        names = device.joint_names if device else JOINT_NAMES
        n = len(names)
        rad = view.joint_rad(n)
        counts = view.joint_counts(n)
        volts = view.applied_v(n)
        active = dict.fromkeys(names, "")
        for name, side in limit_flags(view.limits_bits, names):
            active[name] = side
        rows = []
        for i, name in enumerate(names):
            deg = math.degrees(rad[i]) if math.isfinite(rad[i]) else math.nan
            rows.append(
                (name, fmt_num(deg, 2), fmt_num(rad[i], 4), fmt_num(counts[i], 0), fmt_num(volts[i], 2), active[name])
            )
        key = tuple(rows)
        if key == self._key:
            return
        text = Text(f"{'joint':<9}{'deg':>9}{'rad':>9}{'counts':>8}{'V':>7}  limit\n", style="bold")
        for *cells, lim in rows:
            name, deg_s, rad_s, cnt_s, volt_s = cells
            text.append(f"{name:<9}{deg_s:>9}{rad_s:>9}{cnt_s:>8}{volt_s:>7}  ")
            text.append((lim.upper() if lim else "·") + "\n", style="bold red" if lim else "dim")
        text.rstrip()
        self.set(text, key)


class ForceReadout(LiveStatic):
    """Per-cell forces (g and N) and the tool force in the task frame."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(fixed_size=True, id=id)

    def show(self, view: SnapshotView, device: DeviceDescription | None) -> None:
        """Render the load-cell table."""
        names = device.cell_names if device else ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry")
        ranges = list(device.cell_range_g) if device else [math.nan] * len(names)
        cells = view.cell_g(len(names))
        f = view.tool_force_n
        key = (tuple(fmt_num(g, 1) for g in cells), tuple(fmt_num(v, 3) for v in f))
        if key == self._key:
            return
        text = Text(f"{'cell':<20}{'g':>8}{'N':>9}{'% range':>9}\n", style="bold")
        for name, g, rng in zip(names, cells, ranges, strict=False):
            pct = 100.0 * abs(g) / rng if math.isfinite(g) and rng else math.nan
            text.append(f"{name:<20}{fmt_num(g, 1):>8}{fmt_num(g * G_TO_N, 3):>9}")
            near = math.isfinite(pct) and pct >= 80
            text.append(f"{fmt_num(pct, 0):>9}\n", style="bold red" if near else "")
        text.append("\n")
        for label, val in zip(("f_r [N]", "f_z [N]", "tau_psi [N m]"), f, strict=False):
            grams = val / G_TO_N if "N m" not in label else math.nan
            text.append(f"{'tool ' + label:<20}", style="bold")
            text.append(f"{fmt_num(grams, 1):>8}{fmt_num(val, 3):>9}\n")
        text.rstrip()
        self.set(text, key)


class PoseReadout(LiveStatic):
    """Tool pose in both task frames."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(fixed_size=True, id=id)

    def show(self, view: SnapshotView) -> None:
        """Render the pose block."""
        pose = view.pose
        mm = 1e3
        text = Text()
        text.append("cylindrical  ", style="bold")
        text.append(
            f"r {fmt_num(pose.r_m * mm, 1)} mm   z {fmt_num(pose.z_m * mm, 1)} mm   "
            f"psi {fmt_num(math.degrees(pose.psi_rad), 2)} deg\n"
        )
        text.append("cartesian    ", style="bold")
        text.append(
            f"x {fmt_num(pose.x_m * mm, 1)} mm   y {fmt_num(pose.y_m * mm, 1)} mm   "
            f"z {fmt_num(pose.z_m * mm, 1)} mm"
        )
        self.set(text, text.plain)


class EventLog(RichLog):
    """The loop's events and the pendant's own actions, newest last."""

    _last_note: str | None = None
    _repeats: int = 0

    def add_event(self, event: LoopEvent) -> None:
        """Append one loop event."""
        self._last_note = None
        style = {"fault": "bold red", "warning": "yellow"}.get(event.level, "")
        line = Text(f"{event.t_s:9.3f}s ", style="dim")
        line.append(f"{event.level:<7} {event.source:<10} ", style=style or "bold")
        line.append(event.text, style=style)
        self.write(line)

    def add_note(self, text: str, level: str = "info") -> None:
        """Append a line from the pendant itself; a repeat of the previous line is counted, not repeated."""
        if text == self._last_note:
            self._repeats += 1
            if self._repeats in (2, 10, 100, 1000):
                self.write(Text(f"  pendant  (last line x{self._repeats})", style="dim"))
            return
        self._last_note = text
        self._repeats = 1
        style = {"fault": "bold red", "warning": "yellow"}.get(level, "cyan")
        line = Text("  pendant  ", style="dim")
        line.append(text, style=style)
        self.write(line)
