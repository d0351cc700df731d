"""What the pendant shows, computed from loop snapshots: pure functions, no widgets.

:class:`LinkMonitor` turns the stream of snapshots polled at UI rate into the
connection state, the heartbeat age and the achieved loop rate, measured on the
pendant's own clock from the telemetry sequence numbers (so it needs nothing
from the loop but the snapshot).  :class:`SnapshotView` holds the latest typed snapshot
(the loop's :class:`~rhino_hil.loop.contract.LoopView` and the
:class:`~rhino_hil.teach.snapshot.AppSnapshot` of :class:`rhino_hil.teach.application.ImpedanceApp`)
and says what is shown before the first.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rhino_hil.loop.contract import LinkState, LoopView, Snapshot
from rhino_hil.teach.snapshot import AppSnapshot, JogView, PlaybackView, Pose

__all__ = [
    "FORCE_WARN_FRACTION",
    "LOST_AFTER_S",
    "NO_POSE",
    "STALE_AFTER_S",
    "LinkMonitor",
    "LinkStatus",
    "SnapshotView",
    "fmt_num",
    "limit_flags",
]

FORCE_WARN_FRACTION = 0.8
"""The status bar warns when the tool force reaches this fraction of the supervisor's force limit."""

STALE_AFTER_S = 0.25
"""Heartbeat age after which the link is shown as stale (over 5 UI polls at 20-30 Hz without new telemetry)."""

LOST_AFTER_S = 1.0
"""Heartbeat age after which the link is shown as lost (the device stops streaming after 1 s, SPEC 5.2)."""

RATE_WINDOW_S = 1.0
"""Window over which the loop rate is measured, in seconds of pendant wall time."""


@dataclass(frozen=True, slots=True)
class LinkStatus:
    """Connection state as the pendant sees it.

    Attributes
    ----------
    state
        ``connecting``, ``connected``, ``stale`` or ``lost``.
    heartbeat_age_s
        Wall time since the telemetry sequence last advanced (inf before the first).
    rate_hz
        Telemetry cycles per second over the last :data:`RATE_WINDOW_S` (0 before two samples).
    """

    state: str
    heartbeat_age_s: float
    rate_hz: float


class LinkMonitor:
    """Heartbeat age and loop rate from polled snapshots, on the pendant's clock."""

    def __init__(self) -> None:
        self._samples: deque[tuple[float, int]] = deque()
        self._last_seq: int | None = None
        self._last_change_s: float | None = None
        self._lost = False

    def reset(self) -> None:
        """Forget everything (after reconnecting to another device)."""
        self._samples.clear()
        self._last_seq = None
        self._last_change_s = None
        self._lost = False

    def mark_lost(self) -> None:
        """The loop reported the link lost; shown until telemetry flows again."""
        self._lost = True

    def update_from(self, view: SnapshotView | None, now_s: float) -> LinkStatus:
        """:meth:`update` with the fields of a snapshot (None: no snapshot this poll)."""
        if view is None:
            return self.update(None, now_s)
        loop = view.loop
        if loop is None:
            return self.update(None, now_s)
        return self.update(loop.telemetry_seq, now_s, loop.taken_s, loop.heartbeat_age_s, loop.link)

    def update(
        self,
        seq: int | None,
        now_s: float,
        loop_time_s: float | None = None,
        loop_heartbeat_s: float | None = None,
        loop_link: LinkState | None = None,
    ) -> LinkStatus:
        """Feed the latest snapshot's telemetry sequence (None if there is none) at ``now_s``.

        Parameters
        ----------
        seq
            ``telemetry_seq`` of the snapshot.
        now_s
            The pendant's monotonic clock.
        loop_time_s
            When the loop took the snapshot, on the same system-wide monotonic clock
            (``loop.taken_s``); with it the rate is measured on the loop's clock and the
            heartbeat age includes the age of the snapshot itself.
        loop_heartbeat_s
            Time since the last valid TELEMETRY when the snapshot was taken (``loop.heartbeat_age_s``).
        loop_link
            The loop's own link state (anything but ``UP`` shows as lost).
        """
        stamp = loop_time_s if loop_time_s is not None else now_s
        if seq is not None and seq != self._last_seq:
            self._last_seq = seq
            self._last_change_s = now_s
            self._lost = False
            self._samples.append((stamp, seq))
        while len(self._samples) > 2 and stamp - self._samples[0][0] > RATE_WINDOW_S:
            self._samples.popleft()
        if self._last_change_s is None:
            return LinkStatus("connecting", math.inf, 0.0)
        if loop_time_s is not None and loop_heartbeat_s is not None:
            age = max(0.0, now_s - loop_time_s) + max(0.0, loop_heartbeat_s)
        else:
            age = now_s - self._last_change_s
        rate = 0.0
        if len(self._samples) >= 2 and age < LOST_AFTER_S:
            (t0, s0), (t1, s1) = self._samples[0], self._samples[-1]
            if t1 > t0:
                rate = (s1 - s0) / (t1 - t0)
        if self._lost or age >= LOST_AFTER_S or (loop_link is not None and loop_link is not LinkState.UP):
            state = "lost"
        elif age >= STALE_AFTER_S:
            state = "stale"
        else:
            state = "connected"
        return LinkStatus(state, age, rate)


def fmt_num(value: float | None, digits: int = 1, width: int = 0) -> str:
    """A number for display, or an en dash when it is missing or not finite."""
    if value is None or not math.isfinite(value):
        return "–".rjust(width)
    return f"{value:{width}.{digits}f}"


def limit_flags(bits: int, names: Sequence[str]) -> list[tuple[str, str]]:
    """Active travel limits from the TELEMETRY ``limits`` bits: (joint, ``lower``/``upper``) pairs."""
    out = []
    for i, name in enumerate(names):
        if bits & (1 << (2 * i)):
            out.append((name, "lower"))
        if bits & (1 << (2 * i + 1)):
            out.append((name, "upper"))
    return out


def _padded(values: Sequence[float], n: int) -> list[float]:
    """``values`` as floats, NaN-padded to the device's ``n`` channels."""
    out = [float(v) for v in values[:n]]
    return out + [math.nan] * (n - len(out))


NO_POSE = Pose(math.nan, math.nan, math.nan, math.nan, math.nan)
"""The pose shown before the app has run a cycle (every coordinate as an en dash)."""


class SnapshotView:
    """The latest loop snapshot as the pendant shows it.

    The snapshot is typed (:class:`~rhino_hil.loop.contract.Snapshot` of an
    :class:`~rhino_hil.teach.snapshot.AppSnapshot`); this class only says what is shown
    before there is one (``loop`` or ``app`` None) and formats nothing itself.  The
    measured telemetry comes from the loop's view, what the controller derives from the app's.

    Parameters
    ----------
    snap
        The snapshot (None before the first one arrives).
    """

    def __init__(self, snap: Snapshot[Any] | None) -> None:
        self.snap = snap
        self.loop: LoopView | None = snap.loop if snap is not None else None
        handler = snap.handler if snap is not None else None
        self.app: AppSnapshot | None = handler if isinstance(handler, AppSnapshot) else None
        """The impedance app's record (None before the first snapshot or if its snapshot failed)."""

    # --- device and loop ------------------------------------------------------------
    @property
    def present(self) -> bool:
        """Whether there is a snapshot at all."""
        return self.snap is not None

    @property
    def telemetry_seq(self) -> int | None:
        """Sequence number of the telemetry the snapshot reflects."""
        return self.loop.telemetry_seq if self.loop is not None else None

    @property
    def device_state(self) -> str:
        """``enabled``, ``disabled``, ``stopped``, ``faulted`` or ``power_up`` (lower case), ``unknown`` before any."""
        return self.loop.device_state.name.lower() if self.loop is not None else "unknown"

    @property
    def fault_name(self) -> str:
        """The device's latched fault code as a word (``watchdog``, ``stall`` ...), or an empty string."""
        return self.loop.fault_name if self.loop is not None else ""

    @property
    def supervisor_trip(self) -> str:
        """The supervisor's latched trip reason, or an empty string."""
        return self.app.supervisor.trip if self.app is not None else ""

    # --- control state -----------------------------------------------------------------
    @property
    def frame(self) -> str:
        """Active task frame name."""
        return self.app.frame if self.app is not None else "cylindrical"

    @property
    def impedance_on(self) -> bool:
        """Whether impedance control is on (off means stiff position control)."""
        return self.app is not None and self.app.impedance

    @property
    def jog(self) -> JogView | None:
        """The host's jog state (space, axis, mode, active, caps, step sizes)."""
        return self.app.jog if self.app is not None else None

    # --- readouts ------------------------------------------------------------------------
    def joint_rad(self, n: int) -> list[float]:
        """Joint angles in radians, motor order."""
        return _padded(self.loop.joint_rad if self.loop is not None else (), n)

    def joint_counts(self, n: int) -> list[float]:
        """Encoder counts, motor order."""
        return _padded(self.loop.joint_counts if self.loop is not None else (), n)

    def applied_v(self, n: int) -> list[float]:
        """Voltages the device reports applied, in volts."""
        return _padded(self.loop.applied_v if self.loop is not None else (), n)

    def cell_g(self, n: int) -> list[float]:
        """Per-channel load-cell readings after tare, in grams-force."""
        forces = self.app.forces if self.app is not None else None
        return _padded(forces.cell_g if forces is not None else (), n)

    @property
    def limits_bits(self) -> int:
        """TELEMETRY ``limits`` bits."""
        return self.loop.limits if self.loop is not None else 0

    @property
    def pose(self) -> Pose:
        """Tool pose (:data:`NO_POSE` before the app's first cycle)."""
        pose = self.app.pose if self.app is not None else None
        return pose if pose is not None else NO_POSE

    @property
    def tool_force_n(self) -> list[float]:
        """Tool force in the task frame ``(f_r, f_z, tau_psi)`` in N (N m for the torque)."""
        forces = self.app.forces if self.app is not None else None
        return _padded(forces.tool_task_n if forces is not None else (), 3)

    @property
    def force_magnitude_n(self) -> float:
        """The host's tool-force magnitude (the norm of the tool force), in N."""
        forces = self.app.forces if self.app is not None else None
        return forces.magnitude_n if forces is not None else math.nan

    @property
    def force_magnitude_g(self) -> float:
        """The same in grams-force."""
        forces = self.app.forces if self.app is not None else None
        return forces.magnitude_g if forces is not None else math.nan

    @property
    def force_limit_n(self) -> float:
        """The supervisor's force limit in N (nan before the first snapshot)."""
        return self.app.supervisor.force_limit_n if self.app is not None else math.nan

    def force_warning(self) -> bool:
        """Whether the force is near (at least :data:`FORCE_WARN_FRACTION` of) the limit."""
        return self.app is not None and self.app.force_warning(FORCE_WARN_FRACTION)

    # --- compliance and programs -------------------------------------------------------
    @property
    def gains(self) -> dict[str, dict[str, float]]:
        """Per-axis reference-model and workspace gains: ``{axis: {stiffness, damping, mass, p_gain}}``."""
        if self.app is None:
            return {}
        return {
            g.axis: {"stiffness": g.stiffness, "damping": g.damping, "mass": g.mass, "p_gain": g.p_gain}
            for g in self.app.gains
        }

    @property
    def compliant_axes(self) -> tuple[str, ...]:
        """Axes on which the reference model is compliant."""
        return self.app.compliant_axes if self.app is not None else ()

    @property
    def preset(self) -> str:
        """Name of the preset last applied (empty after a manual change)."""
        return self.app.preset if self.app is not None else ""

    @property
    def playback(self) -> PlaybackView | None:
        """Playback state (``state``, ``index`` ...), None before the first snapshot."""
        return self.app.playback if self.app is not None else None
