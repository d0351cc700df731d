"""Small, real :class:`~rhino_hil.loop.contract.CycleHandler` implementations.

They exercise the loop without the impedance controller: the loop benchmark,
the conformance runner and the link tests use them.  Each is cheap per cycle
(no allocation beyond its output array where it can be avoided).

- :class:`ZeroHandler`: commands 0 V; reports the state it saw.
- :class:`ConstantHandler`: commands fixed volts (``set_volts`` changes them);
  optionally raises :class:`~rhino_hil.errors.SafetyTrip` after N cycles.
- :class:`EchoHandler`: encodes each cycle's ``telemetry_seq`` in its voltages,
  so a test can check from TELEMETRY alone that every command answered its own
  cycle (``applied_mv == echo_mv(applied_seq)``).
- :class:`HoldHandler`: a proportional hold of the pose at enable, in V/rad.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from rhino_hil.device import DeviceDescription
from rhino_hil.errors import SafetyTrip
from rhino_hil.loop.contract import LoopEvent, RobotState
from rhino_hil.loop.records import Record
from rhino_hil.vocabulary import DEVICE_COMMANDS

__all__ = [
    "ConstantHandler",
    "EchoHandler",
    "EchoSnapshot",
    "HandlerSnapshot",
    "HoldHandler",
    "ZeroHandler",
    "echo_mv",
]

ECHO_MODULUS = 1000
"""EchoHandler voltages repeat every this many cycles."""
ECHO_STEP_MV = 5
"""EchoHandler millivolts per unit of ``telemetry_seq % ECHO_MODULUS``, per motor index + 1."""


def echo_mv(telemetry_seq: int, n_motors: int) -> tuple[int, ...]:
    """The millivolts :class:`EchoHandler` commands when answering ``telemetry_seq``."""
    base = (telemetry_seq % ECHO_MODULUS) * ECHO_STEP_MV
    return tuple(((base * (i + 1)) % 10_000) - 5_000 for i in range(n_motors))


@dataclass(frozen=True, slots=True)
class HandlerSnapshot(Record):
    """What the handlers here report: their class, the cycles run and the commands received.

    The state they saw is the loop's :class:`~rhino_hil.loop.contract.LoopView`, beside this
    record in the :class:`~rhino_hil.loop.contract.Snapshot`.
    """

    handler: str
    cycles: int
    commands: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class EchoSnapshot(HandlerSnapshot):
    """:class:`EchoHandler`'s snapshot: the base fields plus its echo check counts."""

    matched: int
    mismatched: int


class _BaseHandler:
    """Bookkeeping shared by the handlers here: counts, last state, events, device commands."""

    def __init__(self) -> None:
        self.device: DeviceDescription | None = None
        self.period_s = 0.0
        self.cycles = 0
        self.last: RobotState | None = None
        self.commands: deque[str] = deque(maxlen=100)
        """Names of the commands received, in order (the loop forwards enable/disable/stop/clear)."""
        self._events: list[LoopEvent] = []
        self._out = np.zeros(0)

    def start(self, device: DeviceDescription, period_s: float) -> None:
        """Remember the device and the period; size the output."""
        self.device = device
        self.period_s = period_s
        self._out = np.zeros(device.n_motors)

    def step(self, state: RobotState) -> np.ndarray:
        """Count the cycle and return this handler's voltages."""
        self.cycles += 1
        self.last = state
        return self._volts(state)

    def _volts(self, state: RobotState) -> np.ndarray:
        return self._out

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """Record device commands; ``info`` returns the snapshot; others raise ValueError."""
        self.commands.append(name)
        if name in DEVICE_COMMANDS:
            self._on_device_command(name)
            return {"handler": type(self).__name__, "command": name}
        if name == "info":
            return self.snapshot()
        raise ValueError(f"{type(self).__name__} has no command {name!r}")

    def _on_device_command(self, name: str) -> None:
        """Hook for bumpless starts."""

    def snapshot(self) -> HandlerSnapshot:
        """Class name, cycle count and the commands seen."""
        return HandlerSnapshot(type(self).__name__, self.cycles, tuple(self.commands))

    def drain_events(self) -> list[LoopEvent]:
        """Events since the last call."""
        out, self._events = self._events, []
        return out


class ZeroHandler(_BaseHandler):
    """Commands zero volts every cycle."""


class ConstantHandler(_BaseHandler):
    """Commands fixed voltages.

    Parameters
    ----------
    volts
        Voltage per motor in volts (a scalar applies to every motor).
    trip_after_cycles
        Raise :class:`SafetyTrip` on this cycle (counted from start), for testing
        the loop's trip path; None never trips.
    """

    def __init__(self, volts: float | list[float] = 0.0, trip_after_cycles: int | None = None) -> None:
        super().__init__()
        self._volts_v: float | list[float] = volts
        self.trip_after_cycles = trip_after_cycles

    def start(self, device: DeviceDescription, period_s: float) -> None:
        super().start(device, period_s)
        self._set(self._volts_v)

    def _set(self, volts: float | list[float]) -> None:
        n = len(self._out)
        arr = np.full(n, float(volts)) if isinstance(volts, int | float) else np.asarray(volts, dtype=float)
        if arr.shape != (n,):
            raise ValueError(f"need {n} voltages, got {arr.shape}")
        self._out = arr

    def _volts(self, state: RobotState) -> np.ndarray:
        if self.trip_after_cycles is not None and self.cycles == self.trip_after_cycles:
            raise SafetyTrip("test_trip", f"ConstantHandler tripped on cycle {self.cycles} as configured")
        return self._out

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """``set_volts: volts`` (scalar or one per motor) besides the base commands."""
        if name == "set_volts":
            self.commands.append(name)
            self._set(args["volts"])
            return self._out.tolist()
        return super().command(name, args)


class EchoHandler(_BaseHandler):
    """Commands :func:`echo_mv` of each cycle's ``telemetry_seq`` (in volts) and checks the echo.

    Every cycle it compares the applied millivolts the device reports with
    ``echo_mv(applied_seq)``: ``matched`` counts agreements, ``mismatched`` the
    cycles where the device applied something this handler never sent for that seq
    (cycles with a travel limit active are not checked: the device zeroes that motor).
    """

    def __init__(self) -> None:
        super().__init__()
        self.matched = 0
        self.mismatched = 0

    def _volts(self, state: RobotState) -> np.ndarray:
        out = self._out
        n = len(out)
        if state.enabled and state.applied_seq and not state.limits:  # at a travel limit the device zeroes
            expected = echo_mv(state.applied_seq, n)
            got = tuple(round(v * 1000.0) for v in state.applied_v.tolist())
            if got == expected:
                self.matched += 1
            else:
                self.mismatched += 1
        for i, mv in enumerate(echo_mv(state.telemetry_seq, n)):
            out[i] = mv * 1e-3
        return out

    def snapshot(self) -> EchoSnapshot:
        """The base snapshot plus ``matched`` and ``mismatched``."""
        return EchoSnapshot(type(self).__name__, self.cycles, tuple(self.commands), self.matched, self.mismatched)


class HoldHandler(_BaseHandler):
    """Holds the joint angles seen at ENABLE with ``v = gain_v_per_rad * (target - angle)``.

    Parameters
    ----------
    gain_v_per_rad
        Proportional gain in volts per radian of error (the thesis's P-only loop).
    """

    def __init__(self, gain_v_per_rad: float = 20.0) -> None:
        super().__init__()
        self.gain_v_per_rad = gain_v_per_rad
        self._target_rad: np.ndarray | None = None

    def _on_device_command(self, name: str) -> None:
        if name == "enable":
            self._target_rad = None  # re-capture: bumpless start from where the arm is

    def _volts(self, state: RobotState) -> np.ndarray:
        if not state.enabled:
            self._target_rad = None
            self._out[:] = 0.0
            return self._out
        if self._target_rad is None:
            self._target_rad = state.joint_rad.copy()
        np.multiply(self._target_rad - state.joint_rad, self.gain_v_per_rad, out=self._out)
        return self._out
