"""What the loop process and its clients share: the configuration, the shared-memory snapshot
slot, handler loading, scheduling and errors that cross the pipe (DESIGN section 3).

Both :mod:`rhino_hil.loop.client` and :mod:`rhino_hil.loop.process` import this module; neither
imports the other's internals, so the two ends of the pipe have no import cycle.
"""

from __future__ import annotations

import importlib
import os
import struct
from dataclasses import dataclass, field
from typing import Any

from rhino_hil import errors as _errors
from rhino_hil.errors import HandshakeError, NakError, RhinoHilError, SafetyTrip
from rhino_hil.loop.contract import CycleHandler

__all__ = [
    "DEFAULT_HANDLER",
    "DESIGN_RATE_HZ",
    "NICE_FALLBACK",
    "RT_PRIORITY",
    "LoopConfig",
    "SnapshotSlot",
    "choose_rate",
    "error_tuple",
    "load_handler",
    "rebuild_error",
    "request_realtime",
]

DEFAULT_HANDLER = "rhino_hil.app:ImpedanceApp"
RT_PRIORITY = 20
"""SCHED_FIFO priority of the loop (above every SCHED_OTHER task, below kernel IRQ threads at 50)."""
NICE_FALLBACK = -10

@dataclass(frozen=True)
class LoopConfig:
    """Everything the loop process needs, picklable (see :class:`LoopClient` for the meaning)."""

    url: str
    handler: str = DEFAULT_HANDLER
    handler_args: dict[str, Any] = field(default_factory=dict)
    rate_hz: int | None = None
    watchdog_ms: int | None = None
    realtime: bool = True
    link_timeout_s: float | None = None
    hold_at_s: float | None = None
    """Lockstep only: stop answering TELEMETRY once device time reaches this, until ``run_until`` (None: never)."""


DESIGN_RATE_HZ = 1000
"""The loop's design rate: "a background procedure ran every 1.0 millisecond" (thesis §4.5)."""


def choose_rate(wanted_hz: int | None, offered_hz: tuple[int, ...]) -> int:
    """The telemetry rate to configure: ``wanted_hz`` if the device offers it, else the best offered.

    Best is the highest offered rate not above :data:`DESIGN_RATE_HZ` (a board that offers only up to
    500 Hz, as SPEC 4.2 allows, is run at 500 Hz), or the lowest offered if all are above it.

    Raises
    ------
    HandshakeError
        ``wanted_hz`` is given and the device does not offer it, or it offers no rate.
    """
    if not offered_hz:
        raise HandshakeError("the device offers no telemetry rate")
    if wanted_hz is not None:
        if wanted_hz not in offered_hz:
            offered = ", ".join(map(str, offered_hz))
            raise HandshakeError(f"{wanted_hz} Hz is not a rate this device offers ({offered} Hz)")
        return wanted_hz
    slow = [r for r in offered_hz if r <= DESIGN_RATE_HZ]
    return max(slow) if slow else min(offered_hz)


def load_handler(path: str, args: dict[str, Any]) -> CycleHandler:
    """Build a :class:`~rhino_hil.loop.contract.CycleHandler` from ``"package.module:Class"`` and keyword args."""
    module, _, name = path.partition(":")
    if not name:
        module, _, name = path.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise RhinoHilError(f"cannot load handler {path!r}: {exc}") from exc
    handler: CycleHandler = cls(**args)
    return handler


def request_realtime(enabled: bool = True) -> tuple[bool, str]:
    """Ask for SCHED_FIFO (children reset to normal), else a negative nice value.

    Returns
    -------
    tuple
        ``(granted, description)``: granted is True only for a real-time policy.
    """
    if not enabled:
        return False, "not requested"
    try:
        flags = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
        os.sched_setscheduler(0, flags, os.sched_param(RT_PRIORITY))
        return True, f"SCHED_FIFO priority {RT_PRIORITY}"
    except (OSError, AttributeError) as exc:
        fifo_error = str(exc)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, NICE_FALLBACK)
        return False, f"SCHED_FIFO refused ({fifo_error}); nice {NICE_FALLBACK}"
    except (OSError, AttributeError) as exc:
        return False, f"SCHED_FIFO refused ({fifo_error}); nice refused ({exc})"


class SnapshotSlot:
    """Latest-wins bytes in shared memory: one writer that never waits, readers that retry.

    Layout: ``count u64, len0 u32, len1 u32, slot0, slot1``.  The writer fills the
    slot the readers are not using and then publishes ``count + 1`` (the slot is
    ``count & 1``); a reader that sees the count move by two or more while
    copying retries.  Correct on x86's ordered stores (TSO); a weakly ordered CPU
    would need barriers between the payload and the count.
    """

    _HEAD = 16

    def __init__(self, raw: Any) -> None:
        self.raw = raw
        self._mv = memoryview(raw).cast("B")
        self.capacity = (len(self._mv) - self._HEAD) // 2

    @classmethod
    def create(cls, ctx: Any, capacity: int) -> SnapshotSlot:
        """Allocate a slot of ``capacity`` bytes per buffer in ``ctx``'s shared memory."""
        return cls(ctx.RawArray("B", cls._HEAD + 2 * capacity))

    def write(self, data: bytes) -> bool:
        """Publish ``data``; False (nothing changed) if it does not fit."""
        n = len(data)
        if n > self.capacity:
            return False
        mv = self._mv
        count = struct.unpack_from("<Q", mv, 0)[0] + 1
        slot = count & 1
        off = self._HEAD + slot * self.capacity
        mv[off : off + n] = data
        struct.pack_into("<I", mv, 8 + 4 * slot, n)
        struct.pack_into("<Q", mv, 0, count)
        return True

    def read(self) -> tuple[int, bytes] | None:
        """``(count, data)`` of the latest publication, or None before the first."""
        mv = self._mv
        for _ in range(8):
            c1 = struct.unpack_from("<Q", mv, 0)[0]
            if c1 == 0:
                return None
            slot = c1 & 1
            n = struct.unpack_from("<I", mv, 8 + 4 * slot)[0]
            off = self._HEAD + slot * self.capacity
            data = bytes(mv[off : off + n])
            if struct.unpack_from("<Q", mv, 0)[0] <= c1 + 1:
                return c1, data
        return None



def error_tuple(exc: BaseException) -> tuple[str, str, int | None]:
    """An exception as ``(class name, text, code)``: picklable whatever its constructor."""
    return (type(exc).__name__, str(exc), getattr(exc, "code", None))


def rebuild_error(kind: str, text: str, code: int | None) -> RhinoHilError:
    """The client-side exception for an :func:`error_tuple`."""
    if kind == "NakError":
        return NakError(text, code or 0)
    cls = getattr(_errors, kind, None)
    if isinstance(cls, type) and issubclass(cls, RhinoHilError) and cls not in (NakError, SafetyTrip):
        try:
            return cls(text)
        except TypeError:
            pass
    return RhinoHilError(f"{kind}: {text}")
