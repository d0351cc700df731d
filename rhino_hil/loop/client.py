"""The control loop in its own process, and :class:`LoopClient`, its typed handle (DESIGN section 3).

The loop runs in a process of its own (``python -m rhino_hil.loop``, see
:mod:`rhino_hil.loop.launch`; it imports nothing of the caller's script): a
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
import itertools
import pickle
import threading
import time
from types import TracebackType
from typing import Any

from rhino_hil.device import DeviceDescription
from rhino_hil.errors import LinkError, LinkLostError
from rhino_hil.loop.contract import LoopEvent, Snapshot
from rhino_hil.loop.ipc import DEFAULT_HANDLER, LoopConfig, rebuild_error
from rhino_hil.loop.launch import LoopProcess
from rhino_hil.vocabulary import DeviceCommand

__all__ = ["LoopClient"]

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
        Telemetry rate to CONFIGURE (one of the device's rates); by default the best it offers
        (:func:`rhino_hil.loop.ipc.choose_rate`: the highest up to 1 kHz).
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
    hold_at_s
        Against a lockstep device: the loop stops answering TELEMETRY when device time reaches
        this (0: at the first one), so device time stands still until :meth:`run_until` lets it
        go on.  Commands sent meanwhile land on a known cycle whatever the two processes'
        scheduling: a scripted run is byte-reproducible (SPEC 5.5).  Ignored for a real-time device.
    """

    def __init__(
        self,
        url: str = "spawn:",
        handler: str = DEFAULT_HANDLER,
        rate_hz: int | None = None,
        handler_args: dict[str, Any] | None = None,
        *,
        watchdog_ms: int | None = None,
        realtime: bool = True,
        link_timeout_s: float | None = None,
        start_timeout_s: float = 30.0,
        snapshot_bytes: int = 1 << 20,
        reply_timeout_s: float = 10.0,
        hold_at_s: float | None = None,
    ) -> None:
        self._closed = False
        self._lock = threading.Lock()
        self._evt_lock = threading.Lock()
        self._ids = itertools.count(1)
        self._snap_count = 0
        self._snap: Snapshot[Any] | None = None
        self._reply_timeout_s = reply_timeout_s
        cfg = LoopConfig(url, handler, dict(handler_args or {}), rate_hz, watchdog_ms, realtime, link_timeout_s,
                         hold_at_s)
        self._proc = LoopProcess(cfg, snapshot_bytes)  # python -m rhino_hil.loop (works from any script)
        self._conn, self._evt, self._slot = self._proc.conn, self._proc.events, self._proc.slot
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
        self.holds: bool = hold_at_s is not None and self.device.lockstep
        """Whether the loop holds device time (``hold_at_s`` given and the device is lockstep)."""

    @property
    def pid(self) -> int | None:
        """Process id of the loop process."""
        return self._proc.pid

    @property
    def alive(self) -> bool:
        """Whether the loop process is running."""
        return self._proc.is_alive()

    @property
    def exitcode(self) -> int | None:
        """The loop process's exit code once it has ended (negative: killed by that signal), else None."""
        return self._proc.exitcode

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
        return self._call("device", DeviceCommand.ENABLE, {})

    def disable(self) -> Any:
        """DISABLE the device."""
        return self._call("device", DeviceCommand.DISABLE, {})

    def stop(self) -> Any:
        """Latching STOP (deferred until reconnection when the link is lost)."""
        return self._call("device", DeviceCommand.STOP, {})

    def clear(self) -> Any:
        """CLEAR a latched stop or fault (ENABLE is needed afterwards)."""
        return self._call("device", DeviceCommand.CLEAR, {})

    def run_until(self, t_s: float | None, timeout_s: float = 120.0) -> Snapshot[Any] | None:
        """Let a holding loop answer TELEMETRY until device time ``t_s``, then hold again (None: run on).

        Returns when the loop holds at ``t_s``, with the snapshot of the last cycle it answered (taken
        then, not at the UI rate: cycle-exact), or at once with None when ``t_s`` is None or the loop
        does not hold (:attr:`holds`).  The handler's events up to that cycle are in :meth:`events`.
        """
        return self._call("loop", "run_until", {"t_s": t_s}, timeout_s)

    def command(self, name: str, /, **args: Any) -> Any:
        """Forward ``name`` with ``args`` to ``handler.command`` and return its result."""
        return self._call("handler", name, args)

    def stats(self, reset: bool = False) -> dict[str, Any]:
        """Link and loop statistics (see :class:`rhino_hil.link.session.LinkStats`); ``reset`` zeroes them after."""
        result: dict[str, Any] = self._call("loop", "stats", {"reset": reset})
        return result

    def snapshot(self) -> Snapshot[Any] | None:
        """The latest :class:`~rhino_hil.loop.contract.Snapshot`; never blocks.

        The loop publishes the first before the constructor returns, so this is None only if that
        one did not fit the slot (a ``snapshot_dropped`` event says so).

        ``snapshot().loop`` is the loop's :class:`~rhino_hil.loop.contract.LoopView` (link state,
        heartbeat age, counters and the latest TELEMETRY in physical units: ``joint_rad``,
        ``cell_g``, ``applied_v`` ...); ``snapshot().handler`` is the handler's own record
        (:class:`~rhino_hil.teach.snapshot.AppSnapshot` for the impedance app).  Both are
        frozen; ``to_dict()`` gives the plain form for JSON.
        """
        got = self._slot.read()
        if got is None:
            return self._snap
        count, data = got
        if count != self._snap_count:
            self._snap_count = count
            snap = pickle.loads(data)
            assert isinstance(snap, Snapshot)
            self._snap = snap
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
        with self._evt_lock:
            self._proc.close()

    def __enter__(self) -> LoopClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
