"""What the pendant shows, computed from loop snapshots: pure functions, no widgets.

:class:`LinkMonitor` turns the stream of snapshots polled at UI rate into the
connection state, the heartbeat age and the achieved loop rate, measured on the
pendant's own clock from the telemetry sequence numbers (so it needs nothing
from the loop but the snapshot).  :class:`SnapshotView` reads one snapshot of
:class:`rhino_hil.teach.application.ImpedanceApp` with defaults for anything missing, so a
snapshot from an older handler still renders.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rhino_hil.vocabulary import G_TO_N

__all__ = [
    "FORCE_WARN_FRACTION",
    "LOST_AFTER_S",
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

        def num(key: str) -> float | None:
            value = loop.get(key)
            return float(value) if isinstance(value, int | float) else None

        link = str(loop.get("link", "up")) if loop else None
        return self.update(view.telemetry_seq, now_s, num("taken_s"), num("heartbeat_age_s"), link)

    def update(
        self,
        seq: int | None,
        now_s: float,
        loop_time_s: float | None = None,
        loop_heartbeat_s: float | None = None,
        loop_link: str | None = None,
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
            The loop's own link state (``up`` or another word, e.g. ``lost``).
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
        if self._lost or age >= LOST_AFTER_S or (loop_link not in (None, "up")):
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


def _floats(value: Any, n: int | None = None) -> list[float]:
    if value is None:
        return [math.nan] * (n or 0)
    if isinstance(value, Mapping):
        value = list(value.values())
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError):
        return [math.nan] * (n or 0)
    if n is not None and len(out) < n:
        out += [math.nan] * (n - len(out))
    return out


class SnapshotView:
    """Typed, defaulted access to one snapshot dict of the impedance app.

    Parameters
    ----------
    snap
        The snapshot (None before the first one arrives).
    """

    def __init__(self, snap: Mapping[str, Any] | None) -> None:
        self.raw: Mapping[str, Any] = snap or {}

    def get(self, *path: str, default: Any = None) -> Any:
        """The value at a key path (``view.get("playback", "state")``), or ``default``."""
        node: Any = self.raw
        for key in path:
            if not isinstance(node, Mapping) or key not in node:
                return default
            node = node[key]
        return node

    # --- device and loop ------------------------------------------------------------
    @property
    def present(self) -> bool:
        """Whether there is a snapshot at all."""
        return bool(self.raw)

    @property
    def loop(self) -> Mapping[str, Any]:
        """The loop's own entry (``link``, ``heartbeat_age_s``, ``taken_s``, ``device_state`` ...)."""
        value = self.get("loop", default={})
        return value if isinstance(value, Mapping) else {}

    @property
    def device_state_telemetry(self) -> str:
        """The device state as the latest TELEMETRY reported it (lower case), or the handler's view."""
        state = self.loop.get("device_state")
        return str(state).lower() if state is not None else self.device_state

    @property
    def telemetry_seq(self) -> int | None:
        """Sequence number of the telemetry the snapshot reflects."""
        seq = self.get("telemetry_seq")
        return None if seq is None else int(seq)

    @property
    def t_s(self) -> float:
        """Device time in seconds."""
        return float(self.get("t_s", default=math.nan))

    @property
    def device_state(self) -> str:
        """``enabled``, ``disabled``, ``stopped``, ``faulted`` or ``power_up`` (lower case)."""
        state = self.get("state", default="unknown")
        if isinstance(state, int):
            from protocol import DeviceState

            try:
                return DeviceState(state).name.lower()
            except ValueError:
                return "unknown"
        return str(getattr(state, "name", state)).lower()

    @property
    def fault_name(self) -> str:
        """The device's latched fault code as a word (``watchdog``, ``stall`` ...), or an empty string."""
        code = self.get("fault", default=0) or 0
        if not isinstance(code, int) or code == 0:
            return ""
        from protocol import Fault

        try:
            return Fault(code).name.lower()
        except ValueError:
            return f"code {code}"

    @property
    def supervisor_trip(self) -> str:
        """The supervisor's latched trip reason, or an empty string."""
        trip = self.get("trip", default="") or ""
        return str(trip)

    # --- control state -----------------------------------------------------------------
    @property
    def frame(self) -> str:
        """Active task frame name."""
        return str(self.get("frame", default="cylindrical"))

    @property
    def impedance_on(self) -> bool:
        """Whether impedance control is on (off means stiff position control)."""
        return bool(self.get("impedance", default=False))

    @property
    def speed_override_percent(self) -> float:
        """Jog speed override in percent."""
        return float(self.get("speed_override", default=100.0))

    @property
    def jog_state(self) -> Mapping[str, Any]:
        """The host's jog state (space, axis, mode, active, caps) as it reports it."""
        value = self.get("jog", default={})
        return value if isinstance(value, Mapping) else {}

    # --- readouts ------------------------------------------------------------------------
    def joint_rad(self, n: int) -> list[float]:
        """Joint angles in radians, motor order."""
        return _floats(self.get("joint_rad"), n)

    def joint_counts(self, n: int) -> list[float]:
        """Encoder counts, motor order."""
        return _floats(self.get("joint_counts"), n)

    def applied_v(self, n: int) -> list[float]:
        """Voltages the device reports applied, in volts."""
        return _floats(self.get("applied_v"), n)

    def cell_g(self, n: int) -> list[float]:
        """Per-channel load-cell readings after tare, in grams-force."""
        return _floats(self.get("cell_g"), n)

    @property
    def limits_bits(self) -> int:
        """TELEMETRY ``limits`` bits."""
        return int(self.get("limits", default=0) or 0)

    @property
    def pose(self) -> dict[str, float]:
        """Tool pose: cylindrical ``r z psi`` and Cartesian ``x y`` (m, rad) where the snapshot has them."""
        pose = self.get("pose")
        if isinstance(pose, Mapping):
            out = {str(k): float(v) for k, v in pose.items() if isinstance(v, int | float)}
        elif pose is not None:
            r, z, psi = _floats(pose, 3)[:3]
            out = {"r": r, "z": z, "psi": psi}
        else:
            theta = self.joint_rad(3)
            if not all(math.isfinite(t) for t in theta):
                return {}
            from rhino_hil.control.kinematics import forward

            r, z, psi = (float(v) for v in forward(theta, "cylindrical"))
            out = {"r": r, "z": z, "psi": psi}
        if "r" in out and "psi" in out:
            out.setdefault("x", out["r"] * math.cos(out["psi"]))
            out.setdefault("y", out["r"] * math.sin(out["psi"]))
        return out

    @property
    def tool_force_n(self) -> list[float]:
        """Tool force in the task frame ``(f_r, f_z, tau_psi)`` in N (N m for the torque)."""
        return _floats(self.get("tool_force_n"), 3)

    @property
    def force_magnitude_n(self) -> float:
        """Magnitude of the linear part of the tool force ``(f_r, f_z)`` plus the tangential force, in N."""
        mag = self.get("force_magnitude_n")
        if mag is not None:
            return float(mag)
        f = self.tool_force_n
        return math.sqrt(sum(v * v for v in f[:2] if math.isfinite(v))) if f else math.nan

    @property
    def force_magnitude_g(self) -> float:
        """The same in grams-force."""
        return self.force_magnitude_n / G_TO_N

    @property
    def force_limit_n(self) -> float:
        """The supervisor's force limit in N (nan if the snapshot does not say)."""
        return float(self.get("force_limit_n", default=math.nan))

    def force_warning(self) -> bool:
        """Whether the force is near (at least :data:`FORCE_WARN_FRACTION` of) the limit."""
        limit = self.force_limit_n
        mag = self.force_magnitude_n
        return math.isfinite(limit) and limit > 0 and math.isfinite(mag) and mag >= FORCE_WARN_FRACTION * limit

    # --- compliance and programs -------------------------------------------------------
    @property
    def gains(self) -> dict[str, dict[str, float]]:
        """Per-axis reference-model and workspace gains: ``{axis: {stiffness, damping, mass, p_gain}}``."""
        raw = self.get("gains", default={})
        out: dict[str, dict[str, float]] = {}
        if isinstance(raw, Mapping):
            for axis, vals in raw.items():
                if isinstance(vals, Mapping):
                    # the host reports a rigid axis (K = inf) as stiffness None
                    entry: dict[str, float] = {}
                    for k, v in vals.items():
                        if isinstance(v, int | float):
                            entry[str(k)] = float(v)
                        elif v is None and k == "stiffness":
                            entry["stiffness"] = math.inf
                    out[str(axis)] = entry
        return out

    @property
    def compliant_axes(self) -> tuple[str, ...]:
        """Axes on which the reference model is compliant."""
        return tuple(str(a) for a in (self.get("compliant_axes", default=()) or ()))

    @property
    def preset(self) -> str:
        """Name of the preset last applied (empty after a manual change)."""
        return str(self.get("preset", default="") or "")

    @property
    def playback(self) -> Mapping[str, Any]:
        """Playback state: ``state`` (idle, running, paused, done), ``index``, ``segment``."""
        value = self.get("playback", default={})
        return value if isinstance(value, Mapping) else {}
