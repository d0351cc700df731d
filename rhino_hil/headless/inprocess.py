"""In-process lockstep runner for batch runs (sweeps, benchmarks): no pty, no second process.

The same pieces as a ``spawn:?...&lockstep=1`` run through :class:`~rhino_hil.loop.client.LoopClient`:
the ``sim:`` transport's :class:`virtual_rhino.model.DeviceModel` (the same bytes on the same
codec), the host :class:`~rhino_hil.link.session.Session` and the handler
(:class:`~rhino_hil.teach.application.ImpedanceApp`), driven cycle by cycle in this process the
way :mod:`rhino_hil.loop.process` drives them: handshake and CONFIGURE, then per TELEMETRY
``state_from_telemetry -> handler.step -> send_voltages`` (always answered: lockstep), a
safety trip answered with zeros and a STOP.

Commands land where they land on the pty path against a holding loop (``LoopClient(hold_at_s=0)``,
which :func:`~rhino_hil.headless.scenarios.run_scenario` and ``rhino-hil run`` use): device time
stands still while the client's commands go in, so both paths send the device the same bytes in
the same order and write the same log, byte for byte (``tests/rhino_hil/headless/test_inprocess.py``
compares a scenario run both ways).  Against a loop that does not hold, commands land wherever the
wall clock has the loop; :class:`RecordingApp` records those cycles by telemetry sequence number
and :func:`replay` plays that timeline in process.

The pty stays the path for everything a user drives; this module is for batch runs only.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocol import Enable, Stop
from rhino_hil.errors import LinkError, RhinoHilError, SafetyTrip
from rhino_hil.headless.playback import HOLD_CHUNK_S, TARE_WAIT_S, RunSummary, program_with_impedance
from rhino_hil.link.session import Session, TelemetrySample
from rhino_hil.link.transport import open_transport
from rhino_hil.loop.contract import LoopEvent, RobotState, state_from_telemetry
from rhino_hil.loop.ipc import DEFAULT_HANDLER, choose_rate, load_handler
from rhino_hil.teach.application import ImpedanceApp, RunProgress
from rhino_hil.teach.datalog import read_log

__all__ = [
    "InProcessLoop",
    "RecordingApp",
    "TimedCommand",
    "replay",
    "run_program_inprocess",
    "run_scenario_inprocess",
    "scenario_metrics",
]

READ_TIMEOUT_S = 2.0
"""Wall time to wait for the in-process device's TELEMETRY (it answers at once; this only bounds a bug)."""


@dataclass(frozen=True)
class TimedCommand:
    """A client command placed right after the cycle that answered TELEMETRY ``after_seq``.

    ``kind`` is ``"device"`` (a frame to the device: ``enable``, sent like the loop sends it) or
    ``"handler"`` (``handler.command(name, args)``, as the loop forwards it).
    """

    after_seq: int
    kind: str
    name: str
    args: dict[str, Any] = field(default_factory=dict)


class InProcessLoop:
    """A lockstep ``sim:`` device, a Session and a handler, cycled in this process.

    Parameters
    ----------
    scene, seed
        The device's scene (built-in name or file) and seed, as in ``spawn:?scene=..&seed=..``.
    handler, handler_args
        ``"module:Class"`` and its keyword arguments, as :class:`~rhino_hil.loop.client.LoopClient` takes them.
    rate_hz
        Telemetry rate; default the best the device offers (:func:`~rhino_hil.loop.ipc.choose_rate`).
    """

    def __init__(
        self, scene: str, seed: int, handler: str = DEFAULT_HANDLER, handler_args: dict[str, Any] | None = None,
        scene_set: str = "",
        rate_hz: int | None = None,
    ) -> None:
        self.handler = load_handler(handler, dict(handler_args or {}))
        self._after_send: Callable[[], None] | None = getattr(self.handler, "after_send", None)
        extra = f"&scene-set={scene_set}" if scene_set else ""
        self.transport = open_transport(f"sim:?scene={scene}&seed={int(seed)}&lockstep=1{extra}")
        self.session = Session(self.transport)
        self._closed = False
        self.tripped = ""
        self.events: list[LoopEvent] = []
        try:
            # as _LoopProcess.handshake: HELLO/INFO, first TELEMETRY, CONFIGURE, then the newest TELEMETRY
            self.device = self.session.handshake(0.5, 3)
            rate = choose_rate(rate_hz, self.device.rates_hz)
            first = self.session.read_telemetry(0.5, latest=True)
            if first is None:
                raise LinkError("sim: INFO but no TELEMETRY")
            self.session.configure(rate, None)
            newer = self.session.read_telemetry(0.0, latest=True)
            self._sample: TelemetrySample | None = newer if newer is not None else first
            self.period_s = 1.0 / rate
            self.zeros = np.zeros(self.device.n_motors)
            self.handler.start(self.device, self.period_s)
        except BaseException:
            self.close()
            raise
        self.state: RobotState | None = None
        self.cycles = 0

    @property
    def seq(self) -> int:
        """Telemetry sequence number of the last cycle answered (0 before the first)."""
        return self.state.telemetry_seq if self.state is not None else 0

    def cycle(self) -> RobotState:
        """One cycle: the next TELEMETRY -> handler.step -> SET_VOLTAGES (zeros after a trip) -> after_send."""
        sample = self._sample
        self._sample = None
        if sample is None:
            sample = self.session.read_telemetry(READ_TIMEOUT_S, latest=True)
            if sample is None:
                raise LinkError("the in-process device sent no TELEMETRY")
        state = state_from_telemetry(sample.telemetry, self.device, sample.t_s)
        trip: tuple[str, str] | None = None
        try:
            volts = self.handler.step(state)
        except SafetyTrip as exc:
            volts, trip = self.zeros, (exc.reason, exc.detail)
        if self.tripped:
            volts = self.zeros
        self.session.send_voltages(state.telemetry_seq, volts)
        if self._after_send is not None:  # as the loop: the handler's bookkeeping once the command is out
            try:
                self._after_send()
            except SafetyTrip as exc:
                trip = trip or (exc.reason, exc.detail)
        self.session.replies.clear()  # ACKs are not waited for: commands land at fixed cycles
        self.session.events.clear()
        if trip is not None and not self.tripped:
            self.tripped = trip[0]
            self.session.send(Stop())
            self.events.append(LoopEvent(state.t_s, "fault", "loop", f"safety trip ({trip[0]}): {trip[1]}; STOP sent",
                                         {"kind": "safety_trip", "reason": trip[0]}))
        self.state = state
        self.cycles += 1
        return state

    def next_t_s(self) -> float:
        """Device time of the next TELEMETRY (read now if need be, answered by the next :meth:`cycle`)."""
        if self._sample is None:
            self._sample = self.session.read_telemetry(READ_TIMEOUT_S, latest=True)
            if self._sample is None:
                raise LinkError("the in-process device sent no TELEMETRY")
        return self._sample.t_s

    def run_until(self, t_s: float) -> None:
        """Cycle until the next TELEMETRY is at or after device time ``t_s``, and leave it unanswered.

        What a holding loop process does (``LoopClient.run_until``): commands applied now land
        exactly where they land there.
        """
        while self.next_t_s() < t_s:
            self.cycle()

    def apply(self, cmd: TimedCommand) -> Any:
        """Carry out ``cmd`` now (between two cycles, as the loop process does)."""
        if cmd.kind == "device":
            if cmd.name != "enable":
                raise RhinoHilError(f"in-process runner: device command {cmd.name!r} is not scheduled")
            self.session.send(Enable())
            return None
        return self.handler.command(cmd.name, dict(cmd.args))

    def drain(self) -> list[LoopEvent]:
        """The loop's and the handler's events since the last call."""
        out = self.events + list(self.handler.drain_events())
        self.events = []
        return out

    def close(self) -> None:
        """DISABLE-free shutdown (the device is in this process), then let the handler close its log; idempotent."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(RhinoHilError, OSError):
            self.session.close()
        close = getattr(self.handler, "close", None)
        if callable(close):
            close()

    def __enter__(self) -> InProcessLoop:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RecordingApp(ImpedanceApp):
    """:class:`ImpedanceApp` that records when commands reach it, by telemetry sequence number.

    Load it in the loop process with ``handler="rhino_hil.headless.inprocess:RecordingApp"``;
    ``command("timeline")`` returns the recorded :class:`TimedCommand` list as dicts.  The device's
    ENABLE is recorded too: the first ENABLED TELEMETRY is ``n + 2`` when the loop sent ENABLE
    after answering ``n`` (the lockstep device sends ``n + 1`` while it handles SET_VOLTAGES(n)).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._last_seq = 0
        self._seen_enabled = False
        self._timeline: list[TimedCommand] = []

    def step(self, state: RobotState) -> np.ndarray:
        """Record the first ENABLED TELEMETRY, then :meth:`ImpedanceApp.step`."""
        if state.enabled and not self._seen_enabled:
            self._seen_enabled = True
            self._timeline.append(TimedCommand(state.telemetry_seq - 2, "device", "enable"))
        self._last_seq = state.telemetry_seq
        return super().step(state)

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """``timeline`` returns the record; any other command is recorded, then carried out."""
        if name == "timeline":
            return [vars(c).copy() for c in sorted(self._timeline, key=lambda c: c.after_seq)]
        self._timeline.append(TimedCommand(self._last_seq, "handler", name, dict(args)))
        return super().command(name, args)


def replay(scene: str, seed: int, timeline: list[TimedCommand], handler_args: dict[str, Any],
           until_seq: int) -> InProcessLoop:
    """Run a recorded ``timeline`` in process up to TELEMETRY ``until_seq``; returns the (closed) loop."""
    pending = sorted(timeline, key=lambda c: c.after_seq)
    loop = InProcessLoop(scene, seed, handler_args=handler_args)
    with loop:
        while loop.seq < until_seq:
            loop.cycle()
            while pending and pending[0].after_seq <= loop.seq:
                loop.apply(pending.pop(0))
    return loop


def _handler_command(loop: InProcessLoop, name: str, **args: Any) -> Any:
    return loop.apply(TimedCommand(loop.seq, "handler", name, args))


def _progress_poll(app: Any) -> Callable[[], RunProgress]:
    """The handler's :meth:`ImpedanceApp.progress`, or the same values read from its snapshot (any other handler)."""
    progress = getattr(app, "progress", None)
    if callable(progress):
        return progress

    def from_snapshot() -> RunProgress:
        snap: Any = app.snapshot()  # an AppSnapshot-like record
        f = getattr(snap, "forces", None)
        return RunProgress(
            magnitude_g=None if f is None else float(f.magnitude_g), tare_pending=None if f is None else f.tare_pending,
            playback_state=snap.playback.state, trip=snap.supervisor.trip, trip_detail=snap.supervisor.trip_detail,
        )

    return from_snapshot


def execute_inprocess(
    loop: InProcessLoop, program: dict[str, Any], *, max_device_s: float = 600.0, enable: bool = True,
) -> RunSummary:
    """What :func:`rhino_hil.headless.playback.execute_program` does against a holding loop, cycle for cycle.

    As there (``LoopClient(hold_at_s=0)``): run to the first TELEMETRY at or after TARE_WAIT_S (on by
    :data:`~rhino_hil.headless.playback.HOLD_CHUNK_S` while the tare is pending) and leave it unanswered;
    ENABLE, the handler's ``enable``, ``program_set`` and ``run``; then run in chunks of HOLD_CHUNK_S of
    device time, looking at the app after each, until the playback is done, aborted, tripped or out of time.
    The same device bytes in the same order, so the same log, byte for byte (tests/rhino_hil/headless).
    """
    app = loop.handler
    poll = _progress_poll(app)
    summary = RunSummary(program=str(program.get("name", "program")))

    def t_last() -> float:
        return loop.state.t_s if loop.state is not None else 0.0

    def tare_pending() -> bool:
        return bool(poll().tare_pending)

    loop.run_until(TARE_WAIT_S if enable else 0.0)
    while enable and tare_pending():
        loop.run_until(t_last() + HOLD_CHUNK_S)
    if enable:
        loop.apply(TimedCommand(loop.seq, "device", "enable"))
        _handler_command(loop, "enable")
    _handler_command(loop, "program_set", program=program)
    _handler_command(loop, "run")
    summary.t_start_s = t_last()
    while True:
        loop.run_until(t_last() + HOLD_CHUNK_S)
        for ev in loop.drain():
            summary.take_event(ev)
        prog = poll()
        t = t_last()
        force_g = prog.magnitude_g if prog.magnitude_g is not None else 0.0
        summary.peak_force_g = max(summary.peak_force_g, float(force_g))
        state = prog.playback_state
        trip = str(prog.trip or loop.tripped or "")
        if summary.settle(trip, prog.trip_detail, state, t, max_device_s):
            if summary.state == "timeout":
                _handler_command(loop, "abort")
            break
    summary.events.extend((ev.t_s, ev.level, ev.text) for ev in loop.drain())
    summary.t_end_s = t_last()
    return summary


def run_program_inprocess(
    program: dict[str, Any], *, scene: str = "table", seed: int = 1, log_path: str | None = None,
    max_device_s: float = 600.0, frame: str | None = None,
) -> tuple[RunSummary, float]:
    """Play ``program`` on an in-process lockstep device; returns the summary and the device time (s) at the end."""
    args: dict[str, Any] = {"frame": frame or program.get("frame", "cylindrical")}
    if log_path:
        args["log_path"] = log_path
    with InProcessLoop(scene, seed, handler_args=args) as loop:
        summary = execute_inprocess(loop, program, max_device_s=max_device_s)
        if log_path:
            _handler_command(loop, "log", path=None)
        t_end = loop.state.t_s if loop.state is not None else 0.0
    return summary, t_end


def scenario_metrics(sc: Any, data: Any, program: dict[str, Any],
                     t_range: tuple[float, float] | None = None) -> dict[str, Any]:
    """The scenario's metrics of a log (:func:`rhino_hil.headless.metrics.compute_metrics` with its axes)."""
    from rhino_hil.headless.metrics import compute_metrics

    kw: dict[str, Any] = {} if t_range is None else {"t_range": t_range}
    return compute_metrics(data, program, normal_axis=sc.normal_axis, normal_sign=sc.normal_sign,
                           lateral_dims=sc.lateral_dims, **kw)


def run_scenario_inprocess(
    name: str, *, impedance: bool = True, seed: int = 1, options: dict[str, Any] | None = None,
    log_path: str | None = None, max_device_s: float | None = None,
) -> dict[str, Any]:
    """:func:`rhino_hil.headless.scenarios.run_scenario` on the in-process runner; the same result keys.

    ``max_device_s`` caps each repetition's device time (default: the scenario's own limit): a
    capped run ends in ``timeout`` and its metrics cover what was logged.
    """
    from rhino_hil.headless import scenarios as scn

    sc = scn.SCENARIOS.get(name)
    if sc is None:
        raise LinkError(f"unknown scenario {name!r}; try: {', '.join(scn.SCENARIOS)}")
    opts = dict(options or {})
    limit_s = sc.max_device_s if max_device_s is None else float(max_device_s)
    runs: list[RunSummary] = []
    with tempfile.TemporaryDirectory(prefix="rhino-inprocess-") as tmp:
        scene_arg, scene_set = sc.scene, ""
        if sc.scene_text is not None:  # the scenario writes its own scene (the stiff-surface plate), as run_scenario
            scene_arg = os.path.join(tmp, f"{sc.scene}.toml")
            Path(scene_arg).write_text(sc.scene_text(opts), encoding="utf-8")
            from rhino_hil.analysis.contact import device_scene_set

            scene_set = device_scene_set(scn._surface_experiment(opts))  # as analysis.contact.device_url
        nominal, scene_text = scn._load_nominal(scene_arg)
        program = program_with_impedance(sc.build(nominal, opts), impedance)
        hargs: dict[str, Any] = {"frame": "cylindrical"}
        if sc.handler_args is not None:
            hargs.update(sc.handler_args(opts))
        handler = sc.handler or DEFAULT_HANDLER
        pad_at = math.nan
        if sc.repetitions > 1 and "pad_at_s" in nominal:
            pad_at = TARE_WAIT_S + scn._estimate_duration_s(program) + 0.5
            scene_arg = scn._pad_scene(scene_text, pad_at, tmp)
        log = log_path or os.path.join(tmp, f"{name}.csv")
        with InProcessLoop(scene_arg, seed, handler, {**hargs, "log_path": log}, scene_set=scene_set) as loop:
            for rep in range(sc.repetitions):
                if rep > 0 and math.isfinite(pad_at):
                    loop.run_until(pad_at + 0.5)
                summary = execute_inprocess(loop, program, max_device_s=limit_s, enable=rep == 0)
                runs.append(summary)
                if summary.trip or not summary.finished:
                    break
            _handler_command(loop, "log", path=None)
        data = read_log(log)
    return scn.scenario_result(sc, name, seed, impedance, program, opts, data, runs, pad_at)


def timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    """``fn()``, its wall time and its CPU time of this process (s)."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0
