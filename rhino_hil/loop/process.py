"""The body of the loop process started by :class:`rhino_hil.loop.client.LoopClient`.

One thread, no blocking call on the cycle path.  Per TELEMETRY:
``state_from_telemetry -> handler.step -> Session.send_voltages``; after the
answer is written: ACK/NAK bookkeeping, device EVENTs, client commands, and at
UI rate the snapshot and the handler's events.  Link loss (SPEC 6.4) and
reconnection are handled here too (see :mod:`rhino_hil.loop.client`).
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import pickle
import select
import signal
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from protocol import Ack, Clear, Configure, DeviceState, Disable, Enable, Fault, Message, Nak, NakCode, Ping, Stop
from protocol import EventCode as _EC
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import (
    HandshakeError,
    LinkError,
    LinkLostError,
    NakError,
    RhinoHilError,
    SafetyTrip,
    VersionMismatchError,
)
from rhino_hil.link.keepalive import KEEPALIVE_TOKEN, answers_telemetry, keepalive_due
from rhino_hil.link.session import REPLY_TIMEOUT_S, SampleRing, Session, TelemetrySample, link_timeout_s
from rhino_hil.link.transport import Reopened, open_transport
from rhino_hil.loop.contract import (
    EventKind,
    LinkState,
    LoopEvent,
    LoopView,
    RobotState,
    Snapshot,
    state_from_telemetry,
)
from rhino_hil.loop.ipc import (
    DESIGN_RATE_HZ,
    LoopConfig,
    SnapshotSlot,
    choose_rate,
    error_tuple,
    load_handler,
    request_realtime,
)
from rhino_hil.vocabulary import DeviceCommand

__all__ = ["SNAPSHOT_HZ", "run_loop"]

SNAPSHOT_HZ = 30.0
"""UI rate of snapshots and handler-event collection."""
_DEVICE_MESSAGES: dict[str, type[Enable | Disable | Stop | Clear]] = {
    DeviceCommand.ENABLE: Enable,
    DeviceCommand.DISABLE: Disable,
    DeviceCommand.STOP: Stop,
    DeviceCommand.CLEAR: Clear,
}
_ENABLED = int(DeviceState.ENABLED)
_SEVERITY = {0: "info", 1: "warning", 2: "fault"}
FULL_GC_EVERY = 300
"""Housekeeping rounds (at SNAPSHOT_HZ) between full collections; the others collect generation 0."""
FIRST_CONNECT_ATTEMPTS = 3
"""How many times the first handshake and CONFIGURE are tried before the loop gives up."""

HELD_POLL_S = 0.01
"""While holding device time (LoopConfig.hold_at_s), how often the loop looks for commands."""
LOCKSTEP_LINK_TIMEOUT_S = 0.25
"""Link-loss timeout for a lockstep device (SPEC 5.5).  Its device time stands still until the host
answers, so the SPEC 6.4 wall-clock 20 ms would only measure how long the OS left either process
unscheduled; just above the device's 200 ms re-send of TELEMETRY is the meaningful bound."""


def _state_name(state: int) -> str:
    return DeviceState(state).name if state in DeviceState._value2member_map_ else f"state {state}"


class _LoopProcess:
    """The body of the loop process (one thread, no blocking calls on the cycle path)."""

    def __init__(self, cfg: LoopConfig, conn: Any, events: Any, slot: SnapshotSlot) -> None:
        self.cfg = cfg
        self.conn = conn
        self.evt = events
        self.slot = slot
        self.evt_poll = select.poll()
        self.evt_poll.register(events.fileno(), select.POLLOUT)
        self.outbox: deque[LoopEvent] = deque(maxlen=1000)
        self.handler = load_handler(cfg.handler, cfg.handler_args)
        self.after_send: Callable[[], None] | None = getattr(self.handler, "after_send", None)
        """The handler's optional after-send work (CycleHandler), run once the cycle's command is out."""
        self.session: Session | None = None
        self.device: DeviceDescription | None = None
        self.link = LinkState.CONNECTING
        self.quit = False
        self.pending: dict[int, tuple[int | None, str, float]] = {}
        self.tripped = ""
        self.pending_stop = False
        self.needs_configure = False
        self.cycles = self.host_late = self.handler_errors = self.link_losses = self.reconnects = 0
        self.device_t_s = 0.0
        """Unwrapped device time of the latest telemetry: the clock every event is stamped with."""
        self.step_us = SampleRing(1 << 15)
        """Per cycle: the host's work, TELEMETRY in hand to the handler's after-send work done, us."""
        self.command_us = SampleRing(1 << 15)
        """Per cycle: TELEMETRY in hand to its SET_VOLTAGES written (state, handler step, send), us."""
        self.last_state: RobotState | None = None
        """The latest cycle's state: its physical units are what snapshots carry (converted once)."""
        self.zeros = np.zeros(0)
        self.rate_hz = cfg.rate_hz or DESIGN_RATE_HZ
        """The configured telemetry rate: the client's, or the device's best offer (set at the handshake)."""
        self.period_s = 1.0 / self.rate_hz
        self.timeout_s = link_timeout_s(self.rate_hz)
        self.realtime = (False, "not requested")
        self.next_attempt = 0.0
        self.attempts = 0
        self.house_count = 0
        self.hold_at_s = math.inf if cfg.hold_at_s is None else cfg.hold_at_s
        """Device time from which a lockstep loop stops answering (LoopConfig.hold_at_s, run_until)."""
        self.held: TelemetrySample | None = None
        """The TELEMETRY the loop holds unanswered: device time stands still while it does."""
        self.hold_req: int | None = None
        """The run_until request to answer when the loop next holds."""

    # ------------------------------------------------------------------ events and replies
    def emit(self, level: str, source: str, text: str, kind: EventKind, **data: Any) -> None:
        """Queue an event stamped, like the handler's, with device time (host time in ``data["host_s"]``).

        ``kind`` is the event's typed field and, for scripts that read the plain data, ``data["kind"]``.
        """
        data.setdefault("host_s", time.monotonic())
        data["kind"] = kind.value
        self.outbox.append(LoopEvent(self.device_t_s, level, source, text, data, kind))
        self.flush_events()

    def flush_events(self) -> None:
        outbox = self.outbox
        while outbox and self.evt_poll.poll(0):
            try:
                self.evt.send(outbox.popleft())
            except (OSError, EOFError):
                outbox.clear()
                self.quit = True
                return

    def reply(self, req_id: int | None, ok: bool, value: Any) -> None:
        if req_id is None:
            return
        with contextlib.suppress(OSError, EOFError):
            self.conn.send(("reply", req_id, ok, value if ok else error_tuple(value)))

    # ------------------------------------------------------------------ connection
    def connect(self) -> None:
        cfg = self.cfg
        self.session = Session(open_transport(cfg.url))
        # The start-up heap is frozen (never scanned again) and automatic collection is
        # off: a collection triggered by an allocation would land in the middle of a cycle.
        # housekeeping() collects instead, right after an answer has been written.
        gc.collect()
        gc.freeze()
        gc.disable()
        sample = self._first_handshake()
        if self.device_or_raise().lockstep:
            # A lockstep device waits for us: there is no deadline to meet, and a real-time
            # process ping-ponging with it would only take CPU from everyone else.
            self.realtime = (False, "not requested: lockstep device (no deadlines)")
        else:  # requested after the device process started: its scheduling is not ours to change
            self.realtime = request_realtime(cfg.realtime)
        self.handler.start(self.device_or_raise(), self.period_s)
        self.link = LinkState.UP
        self.run_cycle(sample)

    def _first_handshake(self, attempts: int = FIRST_CONNECT_ATTEMPTS) -> TelemetrySample:
        """The first handshake and CONFIGURE, retried: on a lossy link one lost frame must not end the run.

        HELLO and CONFIGURE are idempotent, so resending them is safe; reconnections retry the
        same way through :meth:`reconnect`.
        """
        for attempt in range(1, attempts + 1):
            try:
                return self.handshake(first=True)
            except (LinkLostError, HandshakeError, NakError) as exc:
                if attempt == attempts or isinstance(exc, VersionMismatchError):
                    raise
                self.emit("warning", "link", f"connect attempt {attempt} failed ({exc}); retrying", EventKind.RETRY)
        raise AssertionError("unreachable")

    def device_or_raise(self) -> DeviceDescription:
        if self.device is None:
            raise LinkError("no device")
        return self.device

    def handshake(self, first: bool, timeout_s: float = 0.5, attempts: int = 3) -> TelemetrySample:
        """HELLO, INFO, first TELEMETRY; disable an enabled device; CONFIGURE when allowed."""
        s = self.session
        assert s is not None
        device = s.handshake(timeout_s, attempts)
        self.rate_hz = choose_rate(self.cfg.rate_hz, device.rates_hz)
        self.period_s = 1.0 / self.rate_hz
        if self.device is not None and device.to_dict() != self.device.to_dict() and not first:
            self.emit("warning", "link", f"a different device answered: {device.serial}", EventKind.DEVICE_CHANGED)
            self.handler.start(device, self.period_s)
        self.device = device
        self.zeros = np.zeros(device.n_motors)
        sample = s.read_telemetry(max(timeout_s, 0.25), latest=True)
        if sample is None:
            raise LinkLostError(f"{self.cfg.url}: INFO but no TELEMETRY")
        state = sample.telemetry.state
        if state == _ENABLED:
            s.disable()  # never continue commanding a device found enabled after a (re)connection
        if state in (_ENABLED, int(DeviceState.DISABLED)):
            self.configure_now()
        else:
            self.needs_configure = True
            self.timeout_s = self.link_timeout(min(device.rates_hz))
            fault = Fault(sample.telemetry.fault).name if sample.telemetry.fault in Fault._value2member_map_ else ""
            self.emit(
                "warning", "device", f"device is {_state_name(state)} {fault}: clear it to continue",
                EventKind.DEVICE_LATCHED, state=_state_name(state), fault=fault,
            )
        newer = s.read_telemetry(0.0, latest=True)
        return newer if newer is not None else sample

    def configure_now(self) -> None:
        s = self.session
        assert s is not None
        s.configure(self.rate_hz, self.cfg.watchdog_ms)
        self.needs_configure = False
        self.timeout_s = self.link_timeout(s.rate_hz)

    def link_timeout(self, rate_hz: int) -> float:
        """SPEC 6.4 timeout, or the configured override; a lockstep device gets LOCKSTEP_LINK_TIMEOUT_S."""
        if self.cfg.link_timeout_s:
            return self.cfg.link_timeout_s
        if self.device is not None and self.device.lockstep:
            return max(LOCKSTEP_LINK_TIMEOUT_S, link_timeout_s(rate_hz))
        return link_timeout_s(rate_hz)

    def link_lost(self, reason: str) -> None:
        s = self.session
        assert s is not None
        now = time.monotonic()
        self.link = LinkState.LOST
        self.link_losses += 1
        self.emit(
            "fault", "link", f"link lost: {reason}; commanding stopped",
            EventKind.LINK_LOST, gap_s=now - s.last_rx_s, t_detect_s=now, last_telemetry_s=s.last_rx_s,
        )
        for seq, (req_id, name, _) in list(self.pending.items()):
            self.reply(req_id, False, LinkLostError(f"link lost before the device answered {name}"))
            del self.pending[seq]
        # Stop commanding, and say so: if the device is only stalled (not gone), this DISABLE reaches
        # it as soon as it runs again, well inside its watchdog, so it ends up DISABLED rather than
        # latched FAULTED by a watchdog that a reconnection handshake (HELLO, INFO, a retry on a
        # corrupted frame) would outlast. Idempotent and safe in every state (SPEC 4.5).
        with contextlib.suppress(RhinoHilError, OSError):
            s.send(Disable())
        self.forward("disable", {"reason": "link_lost"})
        self.next_attempt = now
        self.attempts = 0
        self.housekeeping(now)  # clients see the new link state at once, not up to a frame later

    def try_reconnect(self) -> None:
        s = self.session
        assert s is not None
        note: Reopened | None = None
        try:
            if not s.transport.is_open:
                note = s.transport.reopen()
            sample = self.handshake(first=False, timeout_s=0.1, attempts=1)
        except RhinoHilError as exc:
            self.attempts += 1
            if self.attempts % 5 == 0 and s.transport.is_open:
                with contextlib.suppress(RhinoHilError):  # maybe stale: start afresh next time
                    s.transport.reopen()
            self.next_attempt = time.monotonic() + min(0.5, 0.025 * 2 ** min(self.attempts, 5))
            if self.attempts == 1:
                self.emit("info", "link", f"reconnecting: {exc}", EventKind.RECONNECTING)
            return
        if note is not None and note.restarted:
            self.emit("warning", "link", f"virtual device {note}", EventKind.DEVICE_RESTARTED)
        self.link = LinkState.UP
        self.reconnects += 1
        tlm = sample.telemetry
        self.emit(
            "info", "link", f"link restored ({_state_name(tlm.state)}); enable again to move",
            EventKind.RECONNECTED, state=int(tlm.state), fault=int(tlm.fault), note=str(note or ""),
        )
        if self.pending_stop:
            self.pending_stop = False
            self.send_device(None, "stop")
        self.run_cycle(sample)
        self.housekeeping(time.monotonic())

    # ------------------------------------------------------------------ the cycle
    def run_cycle(self, sample: TelemetrySample) -> None:
        tlm = sample.telemetry
        t0 = time.monotonic()
        self.device_t_s = sample.t_s
        state = state_from_telemetry(tlm, self.device, sample.t_s)  # type: ignore[arg-type]
        trip: tuple[str, str] | None = None
        try:
            volts = self.handler.step(state)
        except SafetyTrip as exc:
            volts, trip = self.zeros, (exc.reason, exc.detail)
        except Exception as exc:  # a handler bug must stop the robot, not the loop
            self.handler_errors += 1
            volts, trip = self.zeros, ("handler_error", f"{type(exc).__name__}: {exc}")
        if self.tripped:
            volts = self.zeros
        s = self.session
        assert s is not None
        if answers_telemetry(tlm.state, tlm.status):  # SPEC 5.2: in ENABLED, and always in lockstep
            try:
                s.send_voltages(tlm.telemetry_seq, volts)
            except (ValueError, TypeError) as exc:  # wrong length or type from the handler: a handler bug
                self.handler_errors += 1
                s.send_voltages(tlm.telemetry_seq, self.zeros)
                trip = trip or ("handler_error", f"bad voltages from the handler: {exc}")
        elif keepalive_due(t0, s.last_tx_s):  # SPEC 5.2: no SET_VOLTAGES here, so keep the stream alive
            s.send(Ping(KEEPALIVE_TOKEN))
        t1 = time.monotonic()
        self.command_us.add((t1 - t0) * 1e6)
        if self.after_send is not None:  # the command is out: now the bookkeeping (the app's log row)
            try:
                self.after_send()
            except SafetyTrip as exc:
                trip = trip or (exc.reason, exc.detail)
            except Exception as exc:
                self.handler_errors += 1
                trip = trip or ("handler_error", f"after_send: {type(exc).__name__}: {exc}")
        self.step_us.add((time.monotonic() - t0) * 1e6)
        if t1 - sample.received_s > self.period_s:
            self.host_late += 1
        self.cycles += 1
        self.last_state = state
        if trip is not None:
            self.trip(*trip)

    def trip(self, reason: str, detail: str) -> None:
        if self.tripped:
            return
        self.tripped = reason
        self.send_device(None, "stop")
        self.emit("fault", "loop", f"safety trip ({reason}): {detail}; STOP sent", EventKind.SAFETY_TRIP, reason=reason)

    def run_up(self) -> None:
        s = self.session
        assert s is not None
        read = s.read_telemetry
        poll_cmd = self.conn.poll
        next_house = time.monotonic() + 1.0 / SNAPSHOT_HZ
        while not self.quit:
            now = time.monotonic()
            wait = min(next_house, s.last_rx_s + self.timeout_s) - now
            if self.held is not None:  # held: nothing is due but commands, housekeeping and the keep-alive
                poll_cmd(max(0.0, min(next_house - now, HELD_POLL_S)))
                wait = 0.0
            try:
                sample = read(wait if wait > 0.0 else 0.0, latest=True)
                if sample is not None:
                    if sample.t_s >= self.hold_at_s and self.device_or_raise().lockstep:
                        self.hold(sample)
                    else:
                        self.run_cycle(sample)
                elif self.held is not None and keepalive_due(time.monotonic(), s.last_tx_s):
                    s.send(Ping(KEEPALIVE_TOKEN))  # SPEC 5.2: the held device keeps streaming
                if self.pending:
                    self.check_replies()
                if s.events:
                    self.device_events()
            except LinkError as exc:
                self.link_lost(f"line failed ({exc})")
                return
            if poll_cmd():
                self.commands()
            now = time.monotonic()
            if self.held is None and now - s.last_rx_s > self.timeout_s:
                # TELEMETRY that arrived while the loop itself was busy (a command, housekeeping) waits in
                # the port's buffer: read it before calling the link lost. A device that really went
                # silent left nothing there; one that kept sending did not lose the link (SPEC 6.4).
                try:
                    sample = read(0.0, latest=True)
                except LinkError as exc:
                    self.link_lost(f"line failed ({exc})")
                    return
                if sample is not None:
                    self.run_cycle(sample)
                now = time.monotonic()
                if self.held is None and now - s.last_rx_s > self.timeout_s:
                    self.link_lost(f"no valid TELEMETRY for {(now - s.last_rx_s) * 1e3:.1f} ms")
                    return
            if now >= next_house:
                self.housekeeping(now)
                next_house = now + 1.0 / SNAPSHOT_HZ

    def hold(self, sample: TelemetrySample) -> None:
        """Keep ``sample`` unanswered (lockstep: the device waits for us), and tell a waiting run_until."""
        first = self.held is None
        self.held = sample
        self.device_t_s = sample.t_s
        if first and self.hold_req is not None:
            self.reply(self.hold_req, True, self.snapshot_now())
            self.hold_req = None

    def snapshot_now(self) -> Snapshot[Any] | None:
        """The snapshot of the latest answered cycle (None before the first), the handler's events delivered first."""
        self.outbox.extend(self.handler.drain_events())
        self.flush_events()
        view = self.loop_view(time.monotonic())
        return None if view is None else Snapshot(view, self.handler.snapshot())

    def run_until(self, req_id: int | None, t_s: float | None) -> None:
        """Answer the held TELEMETRY and go on to device time ``t_s`` (None: for good).

        The reply, when the loop holds at ``t_s``, is the snapshot of the last cycle answered before it.
        """
        lockstep = self.device is not None and self.device.lockstep
        self.hold_at_s = math.inf if t_s is None or not lockstep else float(t_s)
        if self.hold_req is not None:
            self.reply(self.hold_req, False, RhinoHilError("run_until superseded by a later run_until"))
            self.hold_req = None
        held, self.held = self.held, None
        if held is not None:
            if held.t_s >= self.hold_at_s:  # already there
                self.held = held
                self.reply(req_id, True, self.snapshot_now())
                return
            s = self.session
            assert s is not None
            s.last_rx_s = time.monotonic()  # the silence was ours: the link-loss clock starts now
            self.run_cycle(held)
        if math.isinf(self.hold_at_s):
            self.reply(req_id, True, None)
        else:
            self.hold_req = req_id

    def run_lost(self) -> None:
        next_house = time.monotonic()
        while not self.quit and self.link is not LinkState.UP:
            now = time.monotonic()
            if now >= self.next_attempt:
                self.try_reconnect()
                if self.link is LinkState.UP:
                    return
            if now >= next_house:
                self.housekeeping(now)
                next_house = now + 1.0 / SNAPSHOT_HZ
            wait = min(self.next_attempt, next_house) - time.monotonic()
            if self.conn.poll(max(0.0, wait)):
                self.commands()

    # ------------------------------------------------------------------ commands
    def send_device(self, req_id: int | None, name: str) -> None:
        s = self.session
        assert s is not None
        message: Message
        message = Configure(self.rate_hz, s.watchdog_ms) if name == "configure" else _DEVICE_MESSAGES[name]()
        self.pending[s.send(message)] = (req_id, name, time.monotonic())

    def check_replies(self) -> None:
        s = self.session
        assert s is not None
        now = time.monotonic()
        for seq, (req_id, name, t_sent) in list(self.pending.items()):
            reply = s.replies.pop(seq, None)
            if reply is None:
                if now - t_sent > REPLY_TIMEOUT_S:
                    del self.pending[seq]
                    self.reply(req_id, False, LinkLostError(f"no answer to {name} within {REPLY_TIMEOUT_S} s"))
                continue
            del self.pending[seq]
            if isinstance(reply, Nak):
                code = NakCode(reply.code).name if reply.code in NakCode._value2member_map_ else str(reply.code)
                self.reply(req_id, False, NakError(f"device refused {name.upper()}: NAK {code}", reply.code))
                continue
            assert isinstance(reply, Ack)
            if name == "configure":
                s.rate_hz = self.rate_hz
                self.needs_configure = False
                self.timeout_s = self.link_timeout(s.rate_hz)
                continue
            if name == "clear":
                self.tripped = ""
                if self.needs_configure:
                    self.send_device(None, "configure")
            if req_id is not None:
                self.reply(req_id, True, self.forward(name, {}))

    def forward(self, name: str, args: dict[str, Any]) -> Any:
        try:
            return self.handler.command(name, args)
        except Exception as exc:  # the handler may not know the command; the device already obeyed
            self.emit("warning", "handler", f"handler.command({name!r}) failed: {exc}", EventKind.HANDLER_ERROR)
            return None

    def commands(self) -> None:
        conn = self.conn
        while not self.quit and conn.poll():
            try:
                req_id, kind, name, args = conn.recv()
            except (EOFError, OSError):
                self.quit = True  # the client went away
                return
            try:
                if kind == "device":
                    if name not in _DEVICE_MESSAGES:
                        raise ValueError(f"unknown device command {name!r}")
                    if self.link is LinkState.UP:
                        self.send_device(req_id, name)
                    elif name == "stop":
                        self.pending_stop = True  # latched as soon as the device is back
                        self.reply(req_id, True, self.forward("stop", {}))
                    else:
                        raise LinkLostError(f"link {self.link}: cannot {name} until the device is back")
                elif kind == "handler":
                    self.reply(req_id, True, self.handler.command(name, args))
                elif name == "run_until":
                    t_s = args.get("t_s")
                    self.run_until(req_id, None if t_s is None else float(t_s))
                elif name == "stats":
                    self.reply(req_id, True, self.stats(bool(args.get("reset"))))
                elif name == "close":
                    self.quit = True
                    self.reply(req_id, True, None)
                else:
                    raise ValueError(f"unknown loop request {kind}/{name}")
            except Exception as exc:
                self.reply(req_id, False, exc if isinstance(exc, RhinoHilError) else RhinoHilError(repr(exc)))

    def device_events(self) -> None:
        s = self.session
        assert s is not None
        while s.events:
            ev = s.events.popleft()
            name = _EC(ev.code).name if ev.code in _EC._value2member_map_ else f"EVENT {ev.code}"
            self.emit(
                _SEVERITY.get(ev.severity, "info"), "device", f"device {name} (arg {ev.arg}, value {ev.value})",
                EventKind.DEVICE_EVENT, code=name, state=ev.state, arg=ev.arg, value=ev.value,
            )

    # ------------------------------------------------------------------ UI rate
    def housekeeping(self, now: float) -> None:
        self.house_count += 1
        gc.collect(2 if self.house_count % FULL_GC_EVERY == 0 else 0)
        try:
            events = self.handler.drain_events()
            handler_snap = self.handler.snapshot()
        except Exception as exc:
            events, handler_snap = [], None
            self.emit("warning", "handler", f"snapshot failed: {exc}", EventKind.HANDLER_ERROR)
        self.outbox.extend(events)
        view = self.loop_view(now)
        if view is not None:
            data = pickle.dumps(Snapshot(view, handler_snap), protocol=pickle.HIGHEST_PROTOCOL)
            if not self.slot.write(data):
                self.emit(
                    "warning", "loop", f"snapshot of {len(data)} bytes exceeds the slot", EventKind.SNAPSHOT_DROPPED
                )
        self.flush_events()

    def loop_view(self, now: float) -> LoopView | None:
        """The loop's part of the snapshot (None before the first cycle: nothing is published then)."""
        s = self.session
        state = self.last_state
        if s is None or state is None:
            return None
        st = s.stats
        return LoopView.from_state(
            state, taken_s=now, link=self.link,
            heartbeat_age_s=now - s.last_rx_s if s.last_rx_s else math.inf,
            cycles=self.cycles, tripped=self.tripped, realtime=self.realtime[1], late=st.late, missed=st.missed,
        )  # fmt: skip

    def stats(self, reset: bool) -> dict[str, Any]:
        s = self.session
        assert s is not None
        out = s.statistics()
        out.update(
            link=self.link, cycles=self.cycles, host_late=self.host_late, step_us=self.step_us.summary(),
            command_us=self.command_us.summary(),
            handler_errors=self.handler_errors, link_losses=self.link_losses, reconnects=self.reconnects,
            realtime_granted=self.realtime[0], realtime=self.realtime[1], tripped=self.tripped,
            link_timeout_s=self.timeout_s, period_s=self.period_s, pid=os.getpid(),
            transport=s.transport.describe(),
        )
        if reset:
            s.reset_statistics()
            self.step_us.clear()
            self.command_us.clear()
            self.cycles = self.host_late = 0
        return out

    # ------------------------------------------------------------------ lifetime
    def main(self) -> None:
        while not self.quit:
            if self.link is LinkState.UP:
                self.run_up()
            else:
                self.run_lost()

    def shutdown(self) -> None:
        """Disable the device, close the link, then let the handler close what it owns (its log)."""
        s = self.session
        if s is not None:
            if self.link is LinkState.UP:
                with contextlib.suppress(RhinoHilError):
                    s.request(Disable(), 0.2)
            s.close()
        close = getattr(self.handler, "close", None)
        if callable(close):
            close()


def run_loop(cfg: LoopConfig, conn: Any, events: Any, raw_slot: Any) -> None:
    """Entry point of the loop process (called by :func:`rhino_hil.loop.launch.main`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C belongs to the client, which closes us in order
    runner: _LoopProcess | None = None
    try:
        runner = _LoopProcess(cfg, conn, events, SnapshotSlot(raw_slot))
        runner.connect()
        runner.housekeeping(time.monotonic())  # a snapshot exists before the client returns
        device = runner.device
        conn.send(("ready", device, runner.realtime))
        info = runner.session.transport.describe() if runner.session is not None else {}
        low_latency = f"; low-latency mode: {info['low_latency']}" if "low_latency" in info else ""
        runner.emit("info", "link", f"connected to {cfg.url}; scheduling: {runner.realtime[1]}{low_latency}",
                    EventKind.CONNECTED, transport=info, realtime_granted=runner.realtime[0])
    except BaseException as exc:
        with contextlib.suppress(OSError):
            conn.send(("failed", error_tuple(exc)))
        if runner is not None:
            runner.shutdown()
        return
    loop = runner

    def on_term(signum: int, frame: Any) -> None:  # the client terminates us, or died (PDEATHSIG): stop in order
        loop.quit = True

    signal.signal(signal.SIGTERM, on_term)
    try:
        runner.main()
    finally:
        runner.shutdown()


