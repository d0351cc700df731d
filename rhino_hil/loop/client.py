"""The control loop in its own process, and :class:`LoopClient`, its typed handle (DESIGN section 3).

The loop runs in a process of its own (``multiprocessing`` spawn context): a
thread beside the Textual pendant would share its GIL and be starved by
rendering.  The process asks for real-time scheduling (``SCHED_FIFO``, else a
negative nice value) and reports what it got.  Per TELEMETRY it runs
``state_from_telemetry -> handler.step -> SET_VOLTAGES(telemetry_seq)`` and
nothing else: commands, snapshots and events are handled after the answer is
written.  Clients talk to it through

- a command pipe: ``(req_id, kind, name, args)`` in, ``("reply", req_id, ok, value)`` out;
- a snapshot slot in shared memory (a seqlock over two buffers: latest wins and
  the loop never waits for a reader), written at UI rate (~30 Hz);
- an event pipe of :class:`~rhino_hil.loop.contract.LoopEvent`, written only when it has
  room (held back otherwise, never blocking the loop).

Link loss (SPEC 6.4): no valid TELEMETRY for ``max(20 ms, 5 periods)``, or a
failed line, stops commanding at once and raises a ``link_lost`` event; the loop
then re-opens the transport (``spawn:`` restarts a dead device process and says
so) and repeats HELLO until the device answers.  After a reconnection the device
is never enabled automatically: a device found ENABLED is disabled.
"""

from __future__ import annotations

import contextlib
import importlib
import itertools
import multiprocessing
import os
import pickle
import struct
import threading
import time
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from rhino_hil import errors as _errors
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import LinkError, LinkLostError, NakError, RhinoHilError, SafetyTrip
from rhino_hil.loop.contract import CycleHandler, LoopEvent

__all__ = [
    "DEFAULT_HANDLER",
    "RT_PRIORITY",
    "LoopClient",
    "LoopConfig",
    "SnapshotSlot",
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
    rate_hz: int = 1000
    watchdog_ms: int | None = None
    realtime: bool = True
    link_timeout_s: float | None = None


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


class LoopClient:
    """Starts the loop process on a device URL and talks to it (DESIGN section 3).

    Parameters
    ----------
    url
        Transport URL (``spawn:``, a port path, ...), opened inside the loop process.
    handler
        ``"module:Class"`` of the :class:`~rhino_hil.loop.contract.CycleHandler`, built there
        with ``handler_args`` as keyword arguments.
    rate_hz
        Telemetry rate to CONFIGURE (one of the device's rates).
    watchdog_ms
        Device watchdog; default the device's own, raised to the SPEC minimum.
    realtime
        Ask for SCHED_FIFO in the loop process (see :attr:`realtime`).
    link_timeout_s
        Override of the SPEC 6.4 link-loss timeout ``max(20 ms, 5 periods)``.
    start_timeout_s
        How long to wait for the handshake in the new process.
    snapshot_bytes
        Capacity of the shared snapshot buffer (pickled size).
    """

    def __init__(
        self,
        url: str = "spawn:",
        handler: str = DEFAULT_HANDLER,
        rate_hz: int = 1000,
        handler_args: dict[str, Any] | None = None,
        *,
        watchdog_ms: int | None = None,
        realtime: bool = True,
        link_timeout_s: float | None = None,
        start_timeout_s: float = 30.0,
        snapshot_bytes: int = 1 << 20,
        reply_timeout_s: float = 10.0,
    ) -> None:
        self._closed = False
        self._lock = threading.Lock()
        self._evt_lock = threading.Lock()
        self._ids = itertools.count(1)
        self._snap_count = 0
        self._snap: dict[str, Any] | None = None
        self._reply_timeout_s = reply_timeout_s
        cfg = LoopConfig(url, handler, dict(handler_args or {}), rate_hz, watchdog_ms, realtime, link_timeout_s)
        from rhino_hil.loop.process import run_loop  # the process body; imported late (it imports this module)

        ctx = multiprocessing.get_context("spawn")
        self._conn, child_conn = ctx.Pipe(duplex=True)
        self._evt, child_evt = ctx.Pipe(duplex=False)
        self._slot = SnapshotSlot.create(ctx, snapshot_bytes)
        self._proc = ctx.Process(
            target=run_loop, args=(cfg, child_conn, child_evt, self._slot.raw), name="rhino-hil-loop", daemon=True
        )
        self._proc.start()
        child_conn.close()  # only the child holds these ends now: its death is our EOF
        child_evt.close()
        try:
            if not self._conn.poll(start_timeout_s):
                raise LinkError(f"loop process did not finish the handshake with {url} in {start_timeout_s:.0f} s")
            msg = self._conn.recv()
        except (EOFError, OSError) as exc:
            self.close()
            raise LinkError(f"loop process died while connecting to {url} (exit {self._proc.exitcode})") from exc
        except LinkError:
            self.close()
            raise
        if msg[0] != "ready":
            self.close()
            raise rebuild_error(*msg[1])
        self.device: DeviceDescription = msg[1]
        """The device's description from its INFO."""
        self.realtime_granted: bool = msg[2][0]
        self.realtime: str = msg[2][1]
        """What scheduling the loop process got, in words."""

    @property
    def pid(self) -> int | None:
        """Process id of the loop process."""
        return self._proc.pid

    @property
    def alive(self) -> bool:
        """Whether the loop process is running."""
        return self._proc.is_alive()

    def _call(self, kind: str, name: str, args: dict[str, Any], timeout_s: float | None = None) -> Any:
        if self._closed:
            raise LinkError("loop client is closed")
        timeout = self._reply_timeout_s if timeout_s is None else timeout_s
        with self._lock:
            req_id = next(self._ids)
            try:
                self._conn.send((req_id, kind, name, args))
                deadline = time.monotonic() + timeout
                while True:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0 or not self._conn.poll(remaining):
                        raise LinkLostError(f"loop process did not answer {name!r} within {timeout:.1f} s")
                    msg = self._conn.recv()
                    if msg[0] == "reply" and msg[1] == req_id:
                        break
            except (EOFError, OSError, BrokenPipeError) as exc:
                raise LinkError(f"loop process is gone (exit code {self._proc.exitcode})") from exc
        if msg[2]:
            return msg[3]
        raise rebuild_error(*msg[3])

    def enable(self) -> Any:
        """ENABLE the device (NakError if it refuses); returns the handler's answer to ``enable``."""
        return self._call("device", "enable", {})

    def disable(self) -> Any:
        """DISABLE the device."""
        return self._call("device", "disable", {})

    def stop(self) -> Any:
        """Latching STOP (deferred until reconnection when the link is lost)."""
        return self._call("device", "stop", {})

    def clear(self) -> Any:
        """CLEAR a latched stop or fault (ENABLE is needed afterwards)."""
        return self._call("device", "clear", {})

    def command(self, name: str, /, **args: Any) -> Any:
        """Forward ``name`` with ``args`` to ``handler.command`` and return its result."""
        return self._call("handler", name, args)

    def stats(self, reset: bool = False) -> dict[str, Any]:
        """Link and loop statistics (see :class:`rhino_hil.link.session.LinkStats`); ``reset`` zeroes them after."""
        result: dict[str, Any] = self._call("loop", "stats", {"reset": reset})
        return result

    def snapshot(self) -> dict[str, Any] | None:
        """The latest snapshot, or None before the first; never blocks.

        It is the handler's ``snapshot()`` dict plus a ``loop`` entry: ``taken_s``
        (loop's monotonic clock), ``link`` (``up``/``lost``), ``heartbeat_age_s``,
        ``cycles``, ``tripped``, ``realtime``, ``late``, ``missed`` and, from the
        latest TELEMETRY, ``t_s telemetry_seq device_state fault status limits
        joint_rad cell_g applied_v``.
        """
        got = self._slot.read()
        if got is None:
            return self._snap
        count, data = got
        if count != self._snap_count:
            self._snap_count = count
            self._snap = pickle.loads(data)
        return self._snap

    def events(self) -> list[LoopEvent]:
        """Drain the events raised since the last call."""
        out: list[LoopEvent] = []
        with self._evt_lock:  # one reader at a time: concurrent recv() would interleave frames
            if self._closed:
                return out
            try:
                while self._evt.poll():
                    out.append(self._evt.recv())
            except (EOFError, OSError):
                pass
        return out

    def close(self) -> None:
        """Stop the loop (it disables the device and closes the transport); idempotent."""
        if self._closed:
            return
        self._closed = True
        proc = self._proc
        if proc.is_alive():
            with contextlib.suppress(OSError, EOFError, BrokenPipeError):
                self._conn.send((0, "loop", "close", {}))
            proc.join(5.0)
            if proc.is_alive():
                proc.terminate()
                proc.join(2.0)
            if proc.is_alive():
                proc.kill()
                proc.join(2.0)
        self._conn.close()
        with self._evt_lock:
            self._evt.close()

    def __enter__(self) -> LoopClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
