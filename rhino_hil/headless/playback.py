"""``rhino-hil run PROGRAM``: play a taught program headless, with progress on stderr and a summary.

The run goes through the same path as the pendant: a :class:`~rhino_hil.loop.client.LoopClient`
starts the loop process on ``--port`` with :class:`~rhino_hil.teach.application.ImpedanceApp` as its
handler, the program is loaded with ``program_set``, the device enabled, and ``run``
started.  Progress (device time, waypoint, pen force) goes to stderr, once per waypoint
when stderr is not a terminal; the summary goes to stdout (``--json`` for machines).
The exit code is 0 when the program finished, 1 on a safety trip, a device fault or a
lost link, 2 when it timed out.

``--impedance off`` plays every segment with impedance off (stiff position control),
whatever the program says: thesis §4.5, "played back, with the impedance control on
or off, as desired".  ``on`` plays the program as written.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import IO, Any

from rhino_hil.errors import LinkError
from rhino_hil.loop.contract import EventKind, Snapshot
from rhino_hil.teach.snapshot import AppSnapshot

__all__ = ["RunSummary", "execute_program", "program_with_impedance"]

TARE_WAIT_S = 0.3
"""Device time to wait after start-up for the initial tare to finish (it averages 0.1 s)."""

POLL_S = 0.02
"""Wall-clock interval between snapshot polls."""
HOLD_CHUNK_S = 0.05
"""Against a loop that holds device time: the device time run between two looks at the run (its
snapshot at each hold is cycle-exact, so the run ends, and its log closes, on a known cycle)."""


@dataclass
class RunSummary:
    """What a headless run reports.

    Attributes
    ----------
    program
        Program name.
    finished
        The playback reached its last waypoint.
    state
        Final playback state (``done``, ``aborted``, ``timeout`` ...).
    trip
        Supervisor or loop trip reason ("" if none).
    t_start_s, t_end_s
        Device time at the ``run`` command and at the end.
    waypoints_reached
        Indices reached, in order: the measured tool within the reach tolerance of the target
        (:data:`rhino_hil.teach.motion.REACH_TOLERANCE_M`), never merely "the segment ended".
    waypoints_missed
        Indices whose segment ended with the tool outside that tolerance.
    peak_force_g
        Largest tool-force magnitude seen in the snapshots (sampled at UI rate).
    events
        The run's events as ``(t_s, level, text)``.
    log_error
        Why the per-cycle log (``--log``) is incomplete, or "" (a log that failed mid-run also
        trips the run: ``trip`` ``log_write_failed``).
    """

    program: str
    finished: bool = False
    state: str = "idle"
    trip: str = ""
    trip_detail: str = ""
    t_start_s: float = math.nan
    t_end_s: float = math.nan
    waypoints_reached: list[int] = field(default_factory=list)
    waypoints_missed: list[int] = field(default_factory=list)
    peak_force_g: float = 0.0
    events: list[tuple[float, str, str]] = field(default_factory=list)
    log_error: str = ""

    def settle(self, trip: str, trip_detail: str, state: str, t_s: float, max_device_s: float) -> bool:
        """Record how the run ended, if it has at device time ``t_s``: tripped, done/aborted, or timed out.

        The one verdict of the pty and the in-process runners; True when the run is over (on ``timeout``
        the caller aborts the playback).
        """
        if trip:
            self.trip = self.trip or trip
            self.trip_detail = self.trip_detail or trip_detail
            self.state = "tripped"
            return True
        if state in ("done", "aborted") and t_s > self.t_start_s:
            self.state = state
            self.finished = state == "done"
            return True
        if t_s - self.t_start_s > max_device_s:
            self.state = "timeout"
            return True
        return False

    def take_event(self, ev: Any) -> None:
        """Record one loop event: waypoints reached or missed, the first fault (both runners use this)."""
        self.events.append((ev.t_s, ev.level, ev.text))
        if ev.kind is EventKind.WAYPOINT_REACHED:
            self.waypoints_reached.append(int(ev.data.get("index", -1)))
        if ev.kind is EventKind.WAYPOINT_MISSED:
            self.waypoints_missed.append(int(ev.data.get("index", -1)))
        if ev.level == "fault" and not self.trip:
            self.trip = str(ev.data.get("reason", "fault"))
            self.trip_detail = ev.text

    @property
    def duration_s(self) -> float:
        """Device time from ``run`` to the end."""
        return self.t_end_s - self.t_start_s

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        out = asdict(self)
        out["duration_s"] = self.duration_s
        out["events"] = [{"t_s": t, "level": lv, "text": tx} for t, lv, tx in self.events]
        return out


def program_with_impedance(program: dict[str, Any], impedance: bool) -> dict[str, Any]:
    """The program dict with every segment's impedance forced off (``impedance=False``), or unchanged."""
    if impedance:
        return program
    out = dict(program)
    out["waypoints"] = [dict(wp, impedance=False) for wp in program["waypoints"]]
    if "defaults" in out:
        out["defaults"] = dict(out["defaults"], impedance=False)
    return out


class Progress:
    """Writes one-line progress reports to a stream (rewritten in place on a terminal)."""

    def __init__(self, stream: IO[str] | None) -> None:
        self.stream = stream
        self.tty = bool(stream is not None and stream.isatty())
        self._last = ""

    def show(self, text: str, *, key: str = "", final: bool = False) -> None:
        """Show ``text``; on a non-terminal a line is written only when ``key`` changes (or at the end)."""
        if self.stream is None:
            return
        if self.tty:
            self.stream.write("\r\x1b[2K" + text + ("\n" if final else ""))
            self.stream.flush()
        elif key != self._last or final:
            self.stream.write(text + "\n")
            self.stream.flush()
        self._last = key


def _app(snap: Snapshot[Any] | None) -> AppSnapshot | None:
    """The impedance app's part of a snapshot (None before the first, or when the handler's failed)."""
    app = snap.handler if snap is not None else None
    return app if isinstance(app, AppSnapshot) else None


def _t(snap: Snapshot[Any] | None) -> float:
    return snap.loop.t_s if snap is not None else 0.0


def _tare_pending(snap: Snapshot[Any] | None) -> bool:
    app = _app(snap)
    return app is not None and app.forces is not None and app.forces.tare_pending


def _trip_of(snap: Snapshot[Any] | None) -> str:
    """The supervisor's or the loop's trip reason in ``snap`` ("" if none)."""
    app = _app(snap)
    return (app.supervisor.trip if app is not None else "") or (snap.loop.tripped if snap is not None else "")


def _wait_device_time(client: Any, t_s: float, timeout_wall_s: float) -> Snapshot[Any]:
    deadline = time.monotonic() + timeout_wall_s
    while True:
        snap = client.snapshot()
        app = _app(snap)
        tare_pending = app is not None and app.forces is not None and app.forces.tare_pending
        if snap is not None and snap.loop.t_s >= t_s and not tare_pending:
            return snap
        if time.monotonic() > deadline:
            raise LinkError(f"device time did not reach {t_s:.2f} s within {timeout_wall_s:.0f} s of wall time")
        time.sleep(POLL_S)


def execute_program(
    client: Any,
    program: dict[str, Any],
    *,
    max_device_s: float = 600.0,
    progress: Progress | None = None,
    on_snapshot: Callable[[Snapshot[Any]], None] | None = None,
    enable: bool = True,
) -> RunSummary:
    """Load ``program`` into the app behind ``client``, run it to its end, and summarise.

    Parameters
    ----------
    client
        A :class:`~rhino_hil.loop.client.LoopClient` running
        :class:`~rhino_hil.teach.application.ImpedanceApp`.
    program
        Program dict (:meth:`rhino_hil.teach.program.Program.to_dict` form).
    max_device_s
        Give up after this much device time from the start of the run.
    progress
        Where to report progress, or None.
    on_snapshot
        Called with every new snapshot polled (for live metrics).
    enable
        ENABLE the device first (and wait for the start-up tare).

    Notes
    -----
    Against a loop that holds device time (``LoopClient(hold_at_s=...)`` on a lockstep device) the
    ENABLE, the program and its start all land while device time stands at the tare's end (or where
    the caller's last :meth:`~rhino_hil.loop.client.LoopClient.run_until` left it), so the run is the
    same cycle for cycle whatever the machine's load.
    """
    try:
        return _execute(client, program, max_device_s, progress, on_snapshot, enable)
    except LinkError as exc:
        deadline = time.monotonic() + 1.0  # a pipe that broke a moment ago: the process may not be reaped yet
        while client.alive and time.monotonic() < deadline:
            time.sleep(0.02)
        if client.alive:
            raise
        # noticed at once, not after the 30 s stall timeout, and not blamed on the device
        raise LinkError(f"the loop process died (exit code {client.exitcode}) during the run") from exc


def _execute(
    client: Any, program: dict[str, Any], max_device_s: float, progress: Progress | None,
    on_snapshot: Callable[[Snapshot[Any]], None] | None, enable: bool,
) -> RunSummary:
    summary = RunSummary(program=str(program.get("name", "program")))
    holds = bool(getattr(client, "holds", False))
    held: Snapshot[Any] | None = None
    if holds:  # a lockstep loop holding device time: every command below lands on a known cycle
        held = client.run_until(TARE_WAIT_S if enable else 0.0)
        while enable and _tare_pending(held) and not _trip_of(held):
            held = client.run_until(_t(held) + HOLD_CHUNK_S)
        tripped = bool(_trip_of(held))
    else:
        tripped = bool(enable and _trip_of(_wait_device_time(client, TARE_WAIT_S, 60.0)))
    if enable and not tripped:  # stopped before it started (its log cannot be written): never enable
        client.enable()
    if not tripped:
        client.command("program_set", program=program)
        client.command("run")
    snap = held if holds else client.snapshot()
    summary.t_start_s = _t(snap)
    last_t = summary.t_start_s
    stall_deadline = time.monotonic() + 30.0
    n_wp = len(program.get("waypoints", []))
    while True:
        if holds:  # on to the next chunk's end and hold there: the run ends on a known cycle too
            snap = client.run_until(last_t + HOLD_CHUNK_S)
        for ev in client.events():
            summary.take_event(ev)
        if not holds:
            snap = client.snapshot()
        if snap is not None and on_snapshot is not None:
            on_snapshot(snap)
        app = _app(snap)
        t = snap.loop.t_s if snap is not None else last_t
        if t > last_t:
            last_t = t
            stall_deadline = time.monotonic() + 30.0
        force_g = app.forces.magnitude_g if app is not None and app.forces is not None else 0.0
        summary.peak_force_g = max(summary.peak_force_g, force_g)
        pb = app.playback if app is not None else None
        state = pb.state if pb is not None else "idle"
        trip = _trip_of(snap)
        if progress is not None:
            where = (pb.waypoint if pb is not None else None) or "-"
            index = pb.index if pb is not None else None
            progress.show(
                f"t={t:7.2f} s  {state:8s} waypoint {'-' if index is None else index}/{n_wp} {where}  "
                f"force {force_g:6.1f} g",
                key=f"{state} {index}",
            )
        if trip:
            for ev in client.events():  # the trip's own event names its cause (the snapshot may come first)
                summary.take_event(ev)
        detail = app.supervisor.trip_detail if app is not None else ""
        if summary.settle(trip, detail, state, t, max_device_s):
            if summary.state == "timeout":
                client.command("abort")
            break
        if not client.alive:  # noticed at once, not after the 30 s stall timeout, and not blamed on the device
            raise LinkError(f"the loop process died (exit code {client.exitcode}) during the run")
        if time.monotonic() > stall_deadline:
            raise LinkError("device time stood still for 30 s of wall time: the loop or the device hangs")
        if not holds:
            time.sleep(POLL_S)
    for ev in client.events():
        summary.events.append((ev.t_s, ev.level, ev.text))
    summary.t_end_s = last_t
    if progress is not None:
        progress.show(f"t={last_t:7.2f} s  {summary.state}", final=True)
    return summary
