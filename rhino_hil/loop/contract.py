"""The contract between the 1 kHz loop and what runs inside it.

The loop (:mod:`rhino_hil.loop.client`) turns each TELEMETRY into a :class:`RobotState`
and hands it to a :class:`CycleHandler`, which returns the motor voltages for
that cycle.  The handler also answers commands from clients (the pendant, the
headless runner) and produces picklable snapshots for them at UI rate.  The
loop never asks what kind of device is on the other end.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from protocol import DeviceState, Status, Telemetry
from rhino_hil.device import DeviceDescription
from rhino_hil.vocabulary import G_TO_N

__all__ = ["CycleHandler", "LoopEvent", "RobotState", "state_from_telemetry"]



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
    return RobotState(
        t_s=t_s,
        telemetry_seq=tlm.telemetry_seq,
        joint_counts=tlm.encoder_counts,
        joint_rad=np.asarray(tlm.encoder_counts, dtype=float) / device.counts_per_rad,
        cell_raw=tlm.cell_raw,
        cell_g=np.asarray(tlm.cell_raw, dtype=float) / device.counts_per_gram,
        applied_v=np.asarray(tlm.applied_mv, dtype=float) * 1e-3,
        status=_status(tlm.status),
        state=_STATES[tlm.state] if tlm.state < len(_STATES) else DeviceState.FAULTED,
        fault=tlm.fault,
        limits=tlm.limits,
        turnaround_us=tlm.turnaround_us,
        applied_seq=tlm.applied_seq,
        rx_errors=tlm.rx_errors,
    )


@dataclass(slots=True)
class LoopEvent:
    """Something a client should be told: ``level`` is info, warning or fault."""

    t_s: float
    level: str
    source: str
    text: str
    data: dict[str, Any] = field(default_factory=dict)


class CycleHandler(Protocol):
    """What the loop process runs every cycle.

    All methods are called from the loop's own thread of control; none may block.
    The loop itself handles the device-level commands ``enable``, ``disable``,
    ``stop`` and ``clear`` (it sends the SPEC message) and then forwards them to
    :meth:`command` too, so the handler can reset integrators for a bumpless
    start.  A handler that must stop the robot raises
    :class:`rhino_hil.errors.SafetyTrip` from :meth:`step`: the loop sends a
    latching STOP, commands zero volts and reports the trip as an event.
    """

    def start(self, device: DeviceDescription, period_s: float) -> None:
        """Called once after the handshake, before the first cycle."""

    def step(self, state: RobotState) -> np.ndarray:
        """Return the motor voltages in volts for this cycle (one per motor)."""

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """Apply a client command (``enable``, ``stop``, ``jog``, ``set_gains`` ...); return a picklable result."""

    def snapshot(self) -> dict[str, Any]:
        """A picklable view of the handler's state for clients, taken at UI rate."""

    def drain_events(self) -> list[LoopEvent]:
        """Events raised since the last call."""
