"""The pendant's side of the loop: a client protocol, a command thread, and URL helpers.

The pendant never waits on the loop process.  It reads :meth:`PendantClient.snapshot`
(which never blocks) from a Textual timer, and sends every command through a
:class:`CommandRunner`: one daemon thread that calls the client and hands the
result back with a callback.  The pendant's callback is ``App.post_message``, which
is thread-safe and does not block (``call_from_thread`` would make the runner wait
for the UI).  A stop jumps the queue: queued commands are dropped and the stop
goes out next.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol
from urllib.parse import urlencode

from textual.message import Message

from rhino_hil.device import DeviceDescription
from rhino_hil.link.url import DeviceURL
from rhino_hil.loop.contract import LoopEvent, Snapshot
from rhino_hil.vocabulary import DEVICE_COMMANDS as VOCABULARY_DEVICE_COMMANDS

__all__ = [
    "DEVICE_COMMANDS",
    "ClientFactory",
    "ClientReady",
    "CommandDone",
    "CommandResult",
    "CommandRunner",
    "Launcher",
    "PendantClient",
    "is_spawn_url",
    "set_thread_nice",
    "spawn_params",
    "spawn_url",
    "with_params",
]

DEVICE_COMMANDS = VOCABULARY_DEVICE_COMMANDS
"""Commands the loop itself handles (it sends the SPEC message), called as client methods."""


class PendantClient(Protocol):
    """What the pendant needs from :class:`rhino_hil.loop.client.LoopClient` (DESIGN.md 3)."""

    @property
    def device(self) -> DeviceDescription:
        """The device's description from its INFO."""

    def snapshot(self) -> Snapshot[Any] | None:
        """The latest snapshot, or None before the first; never blocks."""

    def events(self) -> list[LoopEvent]:
        """Drain the events raised since the last call."""

    def enable(self) -> Any:
        """ENABLE the device."""

    def disable(self) -> Any:
        """DISABLE the device."""

    def stop(self) -> Any:
        """Latching STOP."""

    def clear(self) -> Any:
        """CLEAR a latched stop or fault."""

    def command(self, name: str, /, **args: Any) -> Any:
        """Forward a command to the handler and return its result."""

    def stats(self) -> Any:
        """Loop statistics."""

    def close(self) -> None:
        """Stop the loop process (idempotent)."""


ClientFactory = Callable[[str], PendantClient]
"""Opens a client on a device URL (``rhino_hil.loop.client.LoopClient`` in production)."""


@dataclass(frozen=True, slots=True)
class CommandResult:
    """The outcome of one command sent through a :class:`CommandRunner`.

    Attributes
    ----------
    name, args
        What was sent.
    ok
        False if the client raised.
    value
        The command's return value (None when it failed).
    error
        The exception's text when it failed.
    latency_s
        Wall time from submission to completion, in seconds.
    tag
        The caller's label, echoed back (e.g. which screen asked).
    """

    name: str
    args: Mapping[str, Any]
    ok: bool
    value: Any = None
    error: str = ""
    latency_s: float = 0.0
    tag: str = ""


@dataclass(slots=True)
class _Job:
    name: str
    args: dict[str, Any]
    tag: str
    submitted_s: float = field(default_factory=time.monotonic)


_CLOSE = _Job("__close__", {}, "")


class CommandRunner:
    """One daemon thread that sends the pendant's commands to the loop, in order.

    Parameters
    ----------
    client
        The loop client; only this thread calls its command methods.
    on_result
        Called from the worker thread with each :class:`CommandResult`; must not block
        (``App.post_message`` is the intended callback).
    """

    def __init__(self, client: PendantClient, on_result: Callable[[CommandResult], None]) -> None:
        self._client = client
        self._on_result = on_result
        self._queue: queue.Queue[_Job] = queue.Queue()
        self._lock = threading.Lock()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="pendant-commands", daemon=True)
        self._thread.start()

    def submit(self, name: str, args: Mapping[str, Any] | None = None, tag: str = "") -> None:
        """Queue command ``name`` with keyword ``args``; returns at once.  Ignored after :meth:`close`."""
        with self._lock:
            if not self._closed:
                self._queue.put(_Job(name, dict(args or {}), tag))

    def stop_now(self, tag: str = "stop") -> None:
        """Drop every queued command and send STOP next."""
        with self._lock:
            if self._closed:
                return
            dropped: list[_Job] = []
            while True:
                try:
                    dropped.append(self._queue.get_nowait())
                except queue.Empty:
                    break
            self._queue.put(_Job("stop", {}, tag))
        for job in dropped:
            self._on_result(CommandResult(job.name, job.args, False, error="dropped by stop", tag=job.tag))

    def pending(self) -> int:
        """Commands queued and not yet sent."""
        return self._queue.qsize()

    def _call(self, job: _Job) -> Any:
        if job.name in DEVICE_COMMANDS:
            return getattr(self._client, job.name)()
        return self._client.command(job.name, **job.args)

    def _run(self) -> None:
        while True:
            job = self._queue.get()
            if job is _CLOSE:
                return
            try:
                value = self._call(job)
            except Exception as exc:  # the UI reports any failure; the thread must survive it
                result = CommandResult(
                    job.name, job.args, False, error=f"{type(exc).__name__}: {exc}",
                    latency_s=time.monotonic() - job.submitted_s, tag=job.tag,
                )
            else:
                result = CommandResult(
                    job.name, job.args, True, value=value, latency_s=time.monotonic() - job.submitted_s, tag=job.tag
                )
            self._on_result(result)

    def close(self, timeout_s: float = 2.0) -> None:
        """Send what is queued, then end the thread (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._queue.put(_CLOSE)
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    def __enter__(self) -> CommandRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CommandDone(Message):
    """Posted from the command thread when a command has completed."""

    def __init__(self, result: CommandResult) -> None:
        super().__init__()
        self.result = result


class ClientReady(Message):
    """Posted from the launcher thread: a new client, or the error that prevented it."""

    def __init__(self, client: PendantClient | None, url: str, error: str = "") -> None:
        super().__init__()
        self.client = client
        self.url = url
        self.error = error


# --- device URLs -------------------------------------------------------------------


def is_spawn_url(url: str) -> bool:
    """Whether ``url`` makes the transport start its own virtual Rhino (``spawn:?...``)."""
    return DeviceURL.parse(url).scheme == "spawn"


def spawn_params(url: str) -> dict[str, str]:
    """The query parameters of a ``spawn:`` URL (``scene``, ``seed``, ``lockstep`` ...)."""
    return dict(DeviceURL.parse(url).params)


def with_params(url: str, **params: str) -> str:
    """``url`` with some query parameters replaced or added (for restarting a spawned device)."""
    return str(DeviceURL.parse(url).with_params(**params))


def spawn_url(
    scene: str = "table", seed: int = 1, lockstep: bool = False, extra: Mapping[str, str] | None = None
) -> str:
    """The ``spawn:`` URL of a fresh virtual Rhino with ``scene``, ``seed`` and optional lockstep."""
    params: dict[str, str] = {"scene": scene, "seed": str(seed)}
    if lockstep:
        params["lockstep"] = "1"
    params.update(extra or {})
    return f"spawn:?{urlencode(params)}"



# --- priorities --------------------------------------------------------------------------


def set_thread_nice(nice: int) -> int | None:
    """Set the calling thread's nice value (Linux: nice is per thread); return the old one, or None.

    The pendant lowers its UI thread so that, on a machine with few cores, the virtual
    device process and the loop win every contention with rendering.  Threads and
    processes started later from this thread inherit the value, which is why the pendant
    opens loop clients from a :class:`Launcher` thread started before the change.
    """
    import os

    try:
        tid = threading.get_native_id()
        old = os.getpriority(os.PRIO_PROCESS, tid)
        os.setpriority(os.PRIO_PROCESS, tid, nice)
    except (OSError, AttributeError):  # not Linux, or not allowed (raising priority back needs privilege)
        return None
    return old


class Launcher:
    """A long-lived thread that runs jobs (opening and closing loop clients) at its creation priority.

    Parameters
    ----------
    name
        Thread name.
    """

    def __init__(self, name: str = "pendant-launcher") -> None:
        self._jobs: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        """Run ``job`` on the launcher thread (ignored after :meth:`close`)."""
        if not self._closed:
            self._jobs.put(job)

    def _run(self) -> None:
        while (job := self._jobs.get()) is not None:
            job()

    def close(self, timeout_s: float = 5.0) -> None:
        """Finish the queued jobs and end the thread (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._jobs.put(None)
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)
