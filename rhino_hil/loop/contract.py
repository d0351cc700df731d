"""The contract between the 1 kHz loop and what runs inside it.

The loop (:mod:`rhino_hil.loop.client`) turns each TELEMETRY into a :class:`RobotState`
and hands it to a :class:`CycleHandler`, which returns the motor voltages for
that cycle.  The handler also answers commands from clients (the pendant, the
headless runner) and produces picklable snapshots for them at UI rate.  The
loop never asks what kind of device is on the other end.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, Self, TypeVar

import numpy as np

from protocol import DeviceState, Fault, Status, Telemetry
from rhino_hil.device import DeviceDescription
from rhino_hil.loop.records import Record, from_plain
from rhino_hil.vocabulary import G_TO_N

__all__ = [
    "CycleHandler",
    "EventKind",
    "LinkState",
    "LoopEvent",
    "LoopView",
    "RobotState",
    "Snapshot",
    "fault_name",
    "state_from_telemetry",
]


class LinkState(enum.StrEnum):
    """The loop's link to the device (DESIGN section 3)."""

    CONNECTING = "connecting"
    """Before the first handshake has finished."""
    UP = "up"
    """TELEMETRY flows and is answered."""
    LOST = "lost"
    """No valid TELEMETRY within the SPEC 6.4 timeout, or the line failed; reconnecting."""


class EventKind(enum.StrEnum):
    """What a :class:`LoopEvent` reports: the machine-readable word (also in ``data["kind"]``)."""

    CONNECTED = "connected"
    RETRY = "retry"
    """A first-connection attempt failed and is tried again."""
    DEVICE_CHANGED = "device_changed"
    """A different device answered the reconnection."""
    DEVICE_LATCHED = "device_latched"
    """The device was found STOPPED or FAULTED: CLEAR is needed."""
    LINK_LOST = "link_lost"
    RECONNECTING = "reconnecting"
    DEVICE_RESTARTED = "device_restarted"
    """The transport had to start a new device process (``spawn:``)."""
    RECONNECTED = "reconnected"
    SAFETY_TRIP = "safety_trip"
    """The handler raised SafetyTrip (or failed): STOP sent."""
    HANDLER_ERROR = "handler_error"
    DEVICE_EVENT = "device_event"
    """A SPEC EVENT message from the device."""
    SNAPSHOT_DROPPED = "snapshot_dropped"
    """A snapshot did not fit the shared slot."""
    WAYPOINT_REACHED = "waypoint_reached"
    """The impedance app's playback reached a waypoint (``data["index"]``)."""
    WAYPOINT_MISSED = "waypoint_missed"
    """A segment ended and the tool did not come within the reach tolerance of its waypoint (``data["index"]``)."""
    HANDLER = "handler"
    """Any other report of the handler's own (progress, settings, its supervisor)."""



@dataclass(slots=True)
class RobotState:
    """One cycle's measured state, in physical units.

    Attributes
    ----------
    t_s
        Device time in seconds, unwrapped (monotonic across the u32 wrap).
    telemetry_seq
        Sequence number of the TELEMETRY this state came from; the command
        returned for it must carry this number.
    joint_counts
        Raw encoder counts per motor.
    joint_rad
        Joint angles in radians (counts / counts_per_rad).
    cell_raw
        Raw load-cell ADC counts per channel.
    cell_g
        Load-cell readings in grams-force (raw / counts_per_gram), not tared.
    applied_v
        Voltages the device reports applied, in volts.
    status, state, fault, limits
        Device flags as sent (see SPEC 4.10).
    turnaround_us
        Device-measured turnaround of the last applied command.
    """

    t_s: float
    telemetry_seq: int
    joint_counts: tuple[int, ...]
    joint_rad: np.ndarray
    cell_raw: tuple[int, ...]
    cell_g: np.ndarray
    applied_v: np.ndarray
    status: Status
    state: DeviceState
    fault: int
    limits: int
    turnaround_us: int
    applied_seq: int = 0
    rx_errors: int = 0

    @property
    def cell_n(self) -> np.ndarray:
        """Load-cell readings in newtons."""
        return self.cell_g * G_TO_N

    @property
    def enabled(self) -> bool:
        """Whether the device reports ENABLED."""
        return self.state == DeviceState.ENABLED


_STATES = tuple(DeviceState)
_N_STATES = len(_STATES)
_STATUS: dict[int, Status] = {}


def _status(bits: int) -> Status:
    """``Status(bits)``, cached: building an IntFlag costs microseconds, and the loop does it every cycle."""
    flag = _STATUS.get(bits)
    if flag is None:
        flag = Status(bits)
        if len(_STATUS) < 4096:  # 16 bits of flags; only a handful of combinations ever occur
            _STATUS[bits] = flag
    return flag


def state_from_telemetry(tlm: Telemetry, device: DeviceDescription, t_s: float) -> RobotState:
    """Convert one TELEMETRY into physical units with the device's INFO scales.

    Parameters
    ----------
    tlm
        The decoded, checked telemetry.
    device
        Scales from INFO.
    t_s
        Unwrapped device time in seconds (the caller unwraps ``device_time_us``).
    """
    v = tlm.flat  # fields 0-8, n_motors, n_cells, counts, applied_mv, cells (one tuple: no property per field)
    nm = v[9]
    m = 11 + nm
    c = m + nm
    counts, cells = v[11:m], v[c:]
    status = _STATUS.get(v[4])
    state = v[7]
    return RobotState(  # positional, in field order (t_s, telemetry_seq, joint_counts, ... rx_errors)
        t_s, v[1], counts, np.array(counts, dtype=float) / device.counts_per_rad,
        cells, np.array(cells, dtype=float) / device.counts_per_gram, np.array(v[m:c], dtype=float) * 1e-3,
        status if status is not None else _status(v[4]),
        _STATES[state] if state < _N_STATES else DeviceState.FAULTED,
        v[8], v[6], v[3], v[2], v[5],
    )


@dataclass(frozen=True, slots=True)
class LoopEvent:
    """Something a client should be told: ``level`` is info, warning or fault.

    ``kind`` says what happened (clients test it, never ``text``, which is for people); the
    loop's own events carry it in ``data["kind"]`` too, with details (``gap_s``, ``state`` ...).
    ``t_s`` is device time; the loop adds host time as ``data["host_s"]``.
    """

    t_s: float
    level: str
    source: str
    text: str
    data: dict[str, Any] = field(default_factory=dict)
    kind: EventKind = EventKind.HANDLER


def fault_name(code: int) -> str:
    """A TELEMETRY fault code as a lower-case word (``watchdog`` ...), ``code N`` if unknown, "" for none."""
    if code == 0:
        return ""
    return Fault(code).name.lower() if code in Fault._value2member_map_ else f"code {code}"


@dataclass(frozen=True, slots=True)
class LoopView(Record):
    """The loop's own part of a snapshot: link, counters and the latest TELEMETRY in physical units.

    Attributes
    ----------
    taken_s
        When the loop took the snapshot, on the system-wide monotonic clock (``time.monotonic``).
    link
        The loop's link state.
    heartbeat_age_s
        Time since the last valid TELEMETRY when the snapshot was taken (inf before the first).
    cycles
        Cycles run since start (or the last ``stats(reset=True)``).
    tripped
        Reason of the loop's latched safety trip, or "".
    realtime
        The scheduling the loop process got, in words.
    late, missed
        Telemetry the link statistics counted late and missed.
    t_s
        Device time of the latest TELEMETRY, seconds (unwrapped).
    telemetry_seq
        Its sequence number.
    device_state
        The device state it reported.
    fault, status, limits
        Its fault code, status bits and travel-limit bits (SPEC 4.10).
    joint_rad
        Joint angles, radians, motor order (:func:`state_from_telemetry`'s, converted once).
    joint_counts
        Raw encoder counts.
    cell_g
        Load cells in grams-force, not tared.
    applied_v
        Voltages the device reports applied, volts.
    """

    taken_s: float
    link: LinkState
    heartbeat_age_s: float
    cycles: int
    tripped: str
    realtime: str
    late: int
    missed: int
    t_s: float
    telemetry_seq: int
    device_state: DeviceState
    fault: int
    status: int
    limits: int
    joint_rad: tuple[float, ...]
    joint_counts: tuple[int, ...]
    cell_g: tuple[float, ...]
    applied_v: tuple[float, ...]

    @classmethod
    def from_state(
        cls, state: RobotState, *, taken_s: float, link: LinkState, heartbeat_age_s: float, cycles: int,
        tripped: str = "", realtime: str = "", late: int = 0, missed: int = 0,
    ) -> Self:
        """The view of ``state`` (the cycle's own conversion, not a second one) and the loop's counters."""
        return cls(
            taken_s=taken_s, link=link, heartbeat_age_s=heartbeat_age_s, cycles=cycles, tripped=tripped,
            realtime=realtime, late=late, missed=missed, t_s=state.t_s, telemetry_seq=state.telemetry_seq,
            device_state=state.state, fault=state.fault, status=int(state.status), limits=state.limits,
            joint_rad=tuple(state.joint_rad.tolist()), joint_counts=tuple(state.joint_counts),
            cell_g=tuple(state.cell_g.tolist()), applied_v=tuple(state.applied_v.tolist()),
        )  # fmt: skip

    @property
    def fault_name(self) -> str:
        """:func:`fault_name` of :attr:`fault`."""
        return fault_name(self.fault)


H = TypeVar("H", bound=Record)


@dataclass(frozen=True, slots=True)
class Snapshot(Record, Generic[H]):
    """What :meth:`rhino_hil.loop.client.LoopClient.snapshot` returns: the loop's view and the handler's.

    Attributes
    ----------
    loop
        The loop's link, counters and latest telemetry.
    handler
        The handler's ``snapshot()`` record (an :class:`~rhino_hil.teach.snapshot.AppSnapshot`
        for the impedance app), or None when it failed (a ``handler_error`` event says why).
    """

    loop: LoopView
    handler: H | None

    @classmethod
    def from_dict(cls, data: Any, handler_type: type[Record] | None = None) -> Self:
        """Rebuild from :meth:`to_dict`'s form; ``handler_type`` rebuilds the handler part (else a dict)."""
        if not isinstance(data, dict) or set(data) != {"loop", "handler"}:
            raise TypeError("Snapshot: expected a mapping with exactly 'loop' and 'handler'")
        raw = data["handler"]
        handler: Any = raw
        if raw is not None and handler_type is not None:
            handler = from_plain(handler_type, raw)
        return cls(loop=LoopView.from_dict(data["loop"]), handler=handler)


class CycleHandler(Protocol):
    """What the loop process runs every cycle.

    All methods are called from the loop's own thread of control; none may block.
    The loop itself handles the device-level commands ``enable``, ``disable``,
    ``stop`` and ``clear`` (it sends the SPEC message) and then forwards them to
    :meth:`command` too, so the handler can reset integrators for a bumpless
    start.  A handler that must stop the robot raises
    :class:`rhino_hil.errors.SafetyTrip` from :meth:`step`: the loop sends a
    latching STOP, commands zero volts and reports the trip as an event.

    Optionally a handler defines ``after_send() -> None``: the loop calls
    it every cycle right after writing the cycle's SET_VOLTAGES (or its keepalive), before
    anything else happens, for the bookkeeping the command need not wait for (the app's log
    row).  It may raise :class:`~rhino_hil.errors.SafetyTrip` as :meth:`step` may.
    """

    def start(self, device: DeviceDescription, period_s: float) -> None:
        """Called once after the handshake, before the first cycle."""

    def step(self, state: RobotState) -> np.ndarray:
        """Return the motor voltages in volts for this cycle (one per motor)."""

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """Apply a client command (``enable``, ``stop``, ``jog``, ``set_gains`` ...); return a picklable result."""

    def snapshot(self) -> Record:
        """A frozen, picklable record of the handler's state for clients, taken at UI rate."""

    def drain_events(self) -> list[LoopEvent]:
        """Events raised since the last call."""
