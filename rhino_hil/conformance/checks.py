"""The conformance checks: every normative statement of SPEC.md testable from outside a device.

Each check is a function registered with :func:`check`, naming its SPEC section.
It returns a string describing what it observed, or raises :class:`CheckFailed`
with the observation.  Checks run in registration order (which follows the
spec's section order) and each starts from a known state
(:meth:`Context.to_disabled`), so one failure does not cascade into others.

A check moves the arm only with small voltages for a few milliseconds, except
the clamp check, which commands just over the limit on the last motor (the
gripper on an XR-1) for three cycles. Keep clear of a real arm while it runs.
"""

from __future__ import annotations

import itertools
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from cobs import cobs

from protocol import (
    Ack,
    Clear,
    Configure,
    DeviceState,
    Disable,
    Enable,
    EventCode,
    Fault,
    Hello,
    Info,
    Message,
    MsgType,
    Nak,
    NakCode,
    Ping,
    Pong,
    SetVoltages,
    Status,
    Stop,
    Telemetry,
    crc16,
)
from protocol.messages import PROTOCOL_MAJOR
from rhino_hil.conformance.link import RawLink, Received
from rhino_hil.errors import CheckFailed

__all__ = ["CHECKS", "EXPECTED_FAILURES", "Check", "CheckFailed", "Context", "check"]


@dataclass(frozen=True, slots=True)
class Check:
    """A registered check."""

    id: str
    section: str
    title: str
    func: Callable[[Context], str]


CHECKS: list[Check] = []

EXPECTED_FAILURES: dict[str, frozenset[str]] = {
    "watchdog": frozenset({"watchdog.trips", "watchdog.latches"}),
    "clamp": frozenset({"set_voltages.clamp"}),
    "crc": frozenset({"frame.bad_crc"}),
    "rate": frozenset({"telemetry.rate"}),
    "stop-latch": frozenset({"stop.latches"}),
    "stale": frozenset({"set_voltages.stale"}),
    "stale-enable": frozenset({"set_voltages.stale_after_enable"}),
    "valid-frame": frozenset({"stream.nakd_frames_keep_it"}),
    "version": frozenset({"handshake.version_refused"}),
}
"""For each ``virtual-rhino --violate`` rule, the checks that must fail (and no others)."""


def check(id_: str, section: str, title: str) -> Callable[[Callable[[Context], str]], Callable[[Context], str]]:
    """Register a check function under ``id_`` for SPEC ``section``."""

    def deco(func: Callable[[Context], str]) -> Callable[[Context], str]:
        CHECKS.append(Check(id_, section, title, func))
        return func

    return deco


def _expect(cond: bool, detail: str) -> None:
    if not cond:
        raise CheckFailed(detail)


@dataclass
class Context:
    """What the checks share: the link, the device's INFO and a few derived numbers."""

    link: RawLink
    info: Info
    settle_s: float = 0.05
    notes: list[str] = field(default_factory=list)

    @property
    def n_motors(self) -> int:
        """Motor count from INFO."""
        return len(self.info.motors)

    @property
    def limit_mv(self) -> int:
        """Voltage limit from INFO."""
        return self.info.voltage_limit_mv

    @property
    def top_rate(self) -> int:
        """The highest supported telemetry rate."""
        return max(self.info.rates_hz)

    def zeros(self) -> tuple[int, ...]:
        """A zero command for every motor."""
        return (0,) * self.n_motors

    def zero_answer(self, tlm: Telemetry) -> SetVoltages:
        """Answer a telemetry with zero volts."""
        return SetVoltages(tlm.telemetry_seq, self.zeros())

    def to_disabled(self, rate_hz: int | None = None, watchdog_ms: int | None = None) -> Telemetry:
        """Bring the device to DISABLED at a known rate and watchdog; return a fresh telemetry."""
        link = self.link
        link.request(Clear())
        link.request(Disable())
        reply, _ = link.request(Configure(rate_hz or self.top_rate, watchdog_ms or self.info.watchdog_default_ms))
        _expect(isinstance(reply, Ack), f"setup: CONFIGURE in DISABLED answered {reply!r}")
        link.collect(self.settle_s)
        tlm = link.telemetry(0.5)
        _expect(tlm is not None, "setup: no TELEMETRY after CONFIGURE")
        assert tlm is not None
        _expect(tlm.state == DeviceState.DISABLED, f"setup: state {tlm.state} after CLEAR+DISABLE, expected DISABLED")
        return tlm

    def enabled(self) -> Telemetry:
        """From DISABLED, ENABLE and return the first ENABLED telemetry (answered with zeros)."""
        reply, _ = self.link.request(Enable(), answer=self.zero_answer)
        _expect(isinstance(reply, Ack), f"setup: ENABLE answered {reply!r}")
        match, _ = self.link.wait_for(
            lambda m: isinstance(m, Telemetry) and m.state == DeviceState.ENABLED, 0.5, self.zero_answer
        )
        _expect(match is not None, "setup: no ENABLED telemetry after ENABLE")
        assert match is not None and isinstance(match.msg, Telemetry)
        return match.msg

    def driving(self, mv: int, duration_s: float = 0.01) -> tuple[int, ...]:
        """From a known state: DISABLED, then ENABLED, then ``mv`` on the first motor for ``duration_s``.

        Returns the command being applied (the device keeps applying it until told otherwise).
        """
        self.to_disabled()
        self.enabled()
        cmd = (mv,) + (0,) * (self.n_motors - 1)

        def answer(t: Telemetry) -> SetVoltages:
            return SetVoltages(t.telemetry_seq, cmd)

        self.link.collect(duration_s, answer)
        last = self.link.last_telemetry
        if last is None or last.applied_mv != cmd:
            # A host or device slowed down by a loaded machine may not have seen a report of the command
            # within duration_s yet: keep answering until one arrives (the checks then test the device).
            self.link.wait_for(lambda m: isinstance(m, Telemetry) and m.applied_mv == cmd, 0.5, answer)
        return cmd


def _nak_code(reply: Ack | Nak | None) -> str:
    if reply is None:
        return "no reply"
    if isinstance(reply, Ack):
        return "ACK"
    try:
        return f"NAK {NakCode(reply.code).name}"
    except ValueError:
        return f"NAK code {reply.code}"


def _expect_nak(reply: Ack | Nak | None, code: NakCode, what: str) -> str:
    _expect(isinstance(reply, Nak) and reply.code == code, f"{what}: expected NAK {code.name}, got {_nak_code(reply)}")
    return f"{what}: NAK {code.name}"


def _is_pong(token: int) -> Callable[[Message], bool]:
    return lambda m: isinstance(m, Pong) and m.token == token


def _is_nak_for(seq: int) -> Callable[[Message], bool]:
    return lambda m: isinstance(m, Nak) and m.rejected_seq == seq


# --- 2 Framing -------------------------------------------------------------------
def _silent_after(ctx: Context, make: Callable[[], bytes], what: str) -> str:
    """Send bytes that must be dropped unanswered; the PONG check proves the device still listens.

    ``make`` builds the bytes after the setup frames went out, so a frame in it that carries a
    sequence number carries the current one (and cannot be dropped as stale instead).
    """
    link = ctx.link
    before = ctx.to_disabled().rx_errors
    link.write(make())
    seen = link.collect(0.05)
    replies = [r.msg for r in seen if isinstance(r.msg, (Ack, Nak, Pong, Info))]
    _expect(not replies, f"{what}: device answered {replies[:3]!r}; it must drop the frame silently")
    tlm = link.telemetry(0.5)
    _expect(tlm is not None, f"{what}: telemetry stopped")
    assert tlm is not None
    counted = (tlm.rx_errors - before) & 0xFFFF
    _expect(counted >= 1, f"{what}: rx_errors went {before} -> {tlm.rx_errors}; the reject was not counted")
    token = int.from_bytes(os.urandom(4), "little")
    link.send(Ping(token))
    match, _ = link.wait_for(lambda m: isinstance(m, Pong) and m.token == token, 0.5)
    _expect(match is not None, f"{what}: no PONG afterwards; the device did not resynchronise")
    return f"{what}: dropped without reply, rx_errors +{counted}, PING answered afterwards"


@check("frame.bad_crc", "2.4", "A frame with a bad CRC is dropped unanswered and counted")
def _bad_crc(ctx: Context) -> str:
    def corrupted_ping() -> bytes:
        _, body = ctx.link.raw_body(MsgType.PING, Ping(0xBAD).pack())
        bad_crc = (crc16(body) ^ 0x5A5A).to_bytes(2, "little")
        return bytes(cobs.encode(body + bad_crc)) + b"\x00"

    return _silent_after(ctx, corrupted_ping, "PING with a corrupted CRC")


@check("frame.oversize", "2.2", "A body longer than 255 bytes is dropped and counted; the next frame is read")
def _oversize(ctx: Context) -> str:
    return _silent_after(ctx, lambda: bytes([0x11]) * 400 + b"\x00", "400-byte body")


@check("frame.bad_cobs", "2.4", "A body that is not valid COBS is dropped and counted")
def _bad_cobs(ctx: Context) -> str:
    return _silent_after(ctx, lambda: b"\x09\x01\x02\x00", "truncated COBS block")


@check("frame.short", "2.4", "A frame shorter than header + CRC is dropped and counted")
def _short(ctx: Context) -> str:
    return _silent_after(ctx, lambda: b"\x04\x01\x08\x01\x00", "3-byte frame")


@check("frame.resync", "2.1", "After garbage, the first complete frame after a 0x00 is read")
def _resync(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    garbage = bytes(b or 1 for b in os.urandom(180))
    link.write(garbage + b"\x00")
    token = 0x5EC0_0001
    t0 = time.monotonic()
    link.send(Ping(token))
    match, _ = link.wait_for(lambda m: isinstance(m, Pong) and m.token == token, 0.5)
    _expect(match is not None, "no PONG for the PING that followed 180 garbage bytes")
    assert match is not None
    return f"PONG {1e3 * (match.t_s - t0):.1f} ms after 180 garbage bytes"


# --- 3 Header --------------------------------------------------------------------
@check("header.version_refused", "3.1", "A frame whose header version is not 1 is answered NAK BAD_VERSION")
def _header_version(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    link.send_raw(MsgType.PING, Ping(7).pack(), version=2)
    match, _ = link.wait_for(lambda m: isinstance(m, (Nak, Pong)), 0.5)
    reply = match.msg if match is not None else None
    _expect(not isinstance(reply, Pong), "a PING with header version 2 was answered with PONG")
    return _expect_nak(reply if isinstance(reply, Nak) else None, NakCode.BAD_VERSION, "PING with header version 2")


@check("header.device_seq", "3.2", "The device numbers its frames +1 each; a gap is only ever a lost frame")
def _device_seq(ctx: Context) -> str:
    ctx.to_disabled()
    seen = ctx.link.collect(0.2)
    tl = [r for r in seen if isinstance(r.msg, Telemetry)]
    _expect(len(tl) >= 10, f"only {len(tl)} telemetries in 200 ms")
    # In an idle DISABLED window the device sends telemetry only (and perhaps an EVENT), so between two
    # telemetries the header sequence must advance exactly as far as telemetry_seq does, plus any other
    # frame seen in between. A host that fell behind loses whole frames: both numbers jump together.
    bad = []
    lost = 0
    for (i, a), (j, b) in itertools.pairwise((k, r) for k, r in enumerate(seen) if isinstance(r.msg, Telemetry)):
        assert isinstance(a.msg, Telemetry) and isinstance(b.msg, Telemetry)
        header_step = (b.seq - a.seq) & 0xFFFF
        tlm_step = b.msg.telemetry_seq - a.msg.telemetry_seq
        others = j - i - 1
        if header_step != tlm_step + others:
            bad.append((a.seq, b.seq, tlm_step))
        lost += tlm_step - 1
    _expect(not bad, f"header seq and telemetry_seq disagree at {bad[:3]} (header from, to, telemetry step)")
    return f"{len(seen)} frames, header seq +1 per frame (mod 2^16); {lost} frames lost to the host's reading"


@check("header.duplicate_dropped", "3.2", "A frame repeating the previous sequence number is dropped")
def _duplicate(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    seq = link.send(Ping(0xD0D0))
    link.send(Ping(0xD0D1), seq=seq)
    link.encoder.seq = (seq + 1) & 0xFFFF
    seen = link.collect(0.1)
    pongs = [r.msg.token for r in seen if isinstance(r.msg, Pong)]
    _expect(pongs == [0xD0D0], f"PONG tokens {[hex(t) for t in pongs]}; expected only 0xd0d0")
    return "the repeated sequence number was not answered"


# --- 4.1 / 4.2 Handshake -----------------------------------------------------------
@check("handshake.info", "4.2", "HELLO is answered by a well-formed INFO of protocol 1")
def _info(ctx: Context) -> str:
    link = ctx.link
    t0 = time.monotonic()
    info = link.hello(1.0)
    _expect(info is not None, "no INFO within 1 s of HELLO")
    assert info is not None
    dt_ms = 1e3 * (time.monotonic() - t0)
    _expect(info.proto_major == PROTOCOL_MAJOR, f"INFO proto_major {info.proto_major}")
    _expect(len(info.motors) >= 1 and len(info.rates_hz) >= 1, "INFO lists no motors or no rates")
    _expect(info.voltage_limit_mv > 0, "voltage limit 0")
    _expect(all(c.counts_per_gram_milli > 0 for c in info.cells), "a load cell with scale 0")
    _expect(all(m.counts_per_rad_milli > 0 for m in info.motors), "a motor with encoder scale 0")
    tlm = link.telemetry(0.5)
    _expect(tlm is not None, "no TELEMETRY after INFO")
    assert tlm is not None
    _expect(
        len(tlm.encoder_counts) == len(info.motors) and len(tlm.cell_raw) == len(info.cells),
        f"TELEMETRY has {len(tlm.encoder_counts)} motors/{len(tlm.cell_raw)} cells, "
        f"INFO {len(info.motors)}/{len(info.cells)}",
    )
    return (
        f"INFO in {dt_ms:.1f} ms: {len(info.motors)} motors, {len(info.cells)} cells, rates {list(info.rates_hz)}, "
        f"limit {info.voltage_limit_mv} mV"
    )


@check("handshake.version_refused", "4.1", "HELLO with another major version is answered NAK BAD_VERSION")
def _hello_version(ctx: Context) -> str:
    link = ctx.link
    seq = link.send(Hello(2, 0))
    match, _ = link.wait_for(lambda m: isinstance(m, Info) or (isinstance(m, Nak) and m.rejected_seq == seq), 0.5)
    reply = match.msg if match is not None else None
    _expect(not isinstance(reply, Info), "HELLO 2.0 was answered with INFO")
    result = _expect_nak(reply if isinstance(reply, Nak) else None, NakCode.BAD_VERSION, "HELLO 2.0")
    _expect(link.hello(1.0) is not None, "HELLO 1.0 afterwards got no INFO")
    return result


# --- 4.3 CONFIGURE and telemetry rates ------------------------------------------
@check("configure.bad_values", "4.3", "CONFIGURE with an unsupported rate or watchdog is NAK BAD_VALUE")
def _configure_bad(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    bad_rate = next(r for r in range(999, 1, -1) if r not in ctx.info.rates_hz)
    out = [_expect_nak(link.request(Configure(bad_rate, 50))[0], NakCode.BAD_VALUE, f"rate {bad_rate} Hz")]
    out.append(_expect_nak(link.request(Configure(ctx.top_rate, 1))[0], NakCode.BAD_VALUE, "watchdog 1 ms"))
    out.append(_expect_nak(link.request(Configure(ctx.top_rate, 5000))[0], NakCode.BAD_VALUE, "watchdog 5000 ms"))
    return "; ".join(out)


@check("configure.enabled_refused", "4.3", "CONFIGURE while ENABLED is NAK BAD_STATE")
def _configure_enabled(ctx: Context) -> str:
    ctx.to_disabled()
    ctx.enabled()
    reply, _ = ctx.link.request(Configure(ctx.top_rate, 50), answer=ctx.zero_answer)
    return _expect_nak(reply, NakCode.BAD_STATE, "CONFIGURE in ENABLED")


def _clock_ratio(seen: list[Received]) -> float:
    """Device seconds per host second, from the least-delayed frame in each half of the window.

    Taking the minimum of (arrival - device time) in each half filters out scheduling stalls of
    either process, as NTP's minimum filter does, so the ratio measures the clocks, not the load.
    """
    t0 = seen[0].msg.device_time_us if isinstance(seen[0].msg, Telemetry) else 0
    points = [(r.t_s, ((r.msg.device_time_us - t0) & 0xFFFFFFFF) / 1e6) for r in seen if isinstance(r.msg, Telemetry)]
    half = len(points) // 2
    a = min(points[:half], key=lambda p: p[0] - p[1])
    b = min(points[half:], key=lambda p: p[0] - p[1])
    return (b[1] - a[1]) / (b[0] - a[0]) if b[0] > a[0] else 0.0


@check(
    "telemetry.rate",
    "4.3",
    "Telemetry runs at each supported rate: period exact on the device clock, and that clock is real-time",
)
def _rates(ctx: Context) -> str:
    link = ctx.link
    out = []
    failures = []
    everything: list[Received] = []
    for rate in sorted(ctx.info.rates_hz):
        ctx.to_disabled(rate_hz=rate, watchdog_ms=max(50, 2 * 1000 // rate + 1))
        window_s = max(0.15, 20 / rate)
        seen = [r for r in link.collect(window_s) if isinstance(r.msg, Telemetry)]
        everything += seen
        if len(seen) < 10:
            failures.append(f"{rate} Hz: {len(seen)} frames in {window_s:.2f} s")
            continue
        tl = [r.msg for r in seen if isinstance(r.msg, Telemetry)]
        dev_dt = [((b.device_time_us - a.device_time_us) & 0xFFFFFFFF) for a, b in itertools.pairwise(tl)]
        seq_ok = all(b.telemetry_seq - a.telemetry_seq == 1 for a, b in itertools.pairwise(tl))
        dev_period = statistics.median(dev_dt)
        wall_s = seen[-1].t_s - seen[0].t_s
        skipped = sum(round(d / (1e6 / rate)) - 1 for d in dev_dt) / max(1, len(dev_dt))
        note = (
            f"{rate} Hz: period {dev_period:.0f} us, wall rate {(len(seen) - 1) / wall_s:.0f} Hz "
            f"({100 * skipped:.1f} % periods coalesced)"
        )
        out.append(note)
        if abs(dev_period * rate / 1e6 - 1) > 0.01 or not seq_ok:
            failures.append(note + ("" if seq_ok else ", telemetry_seq not +1"))
    # device_time_us runs on across CONFIGURE, so the clock is measured over all windows at once.
    if len(everything) >= 20:
        clock = _clock_ratio(everything)
        out.append(f"device clock {clock:.4f} x host clock over {everything[-1].t_s - everything[0].t_s:.2f} s")
        if abs(clock - 1) > 0.02:
            failures.append(out[-1])
    ctx.to_disabled()
    _expect(not failures, "; ".join(failures))
    return "; ".join(out)


# --- 4.4 - 4.6 ENABLE, DISABLE, SET_VOLTAGES -----------------------------------
@check("enable.applies", "4.6", "In ENABLED a SET_VOLTAGES is applied and reported with its seq and turnaround")
def _applies(ctx: Context) -> str:
    ctx.to_disabled()
    ctx.enabled()
    cmd = (150,) + (0,) * (ctx.n_motors - 1)
    link = ctx.link
    sent: dict[int, float] = {}

    def answer(tlm: Telemetry) -> SetVoltages:
        sent[tlm.telemetry_seq] = time.monotonic()
        return SetVoltages(tlm.telemetry_seq, cmd)

    seen = link.collect(0.03, answer)
    link.collect(0.02, ctx.zero_answer)
    tl = [r.msg for r in seen if isinstance(r.msg, Telemetry) and r.msg.applied_seq in sent]
    _expect(len(tl) >= 3, f"only {len(tl)} telemetries reported one of our commands applied")
    bad = [t for t in tl if t.applied_mv != cmd]
    _expect(not bad, f"applied_mv {bad[0].applied_mv if bad else ''} != commanded {cmd}")
    turn = [t.turnaround_us for t in tl]
    _expect(all(0 < t < 1_000_000 for t in turn), f"turnaround_us out of range: {turn[:5]}")
    return f"{len(tl)} cycles applied as commanded; device turnaround median {statistics.median(turn):.0f} us"


@check("set_voltages.clamp", "6.3", "Values beyond the voltage limit are clamped to it and flagged CLAMPED")
def _clamp(ctx: Context) -> str:
    ctx.to_disabled()
    ctx.enabled()
    over = min(ctx.limit_mv + 1000, 32767)
    cmd = (0,) * (ctx.n_motors - 1) + (over,)
    link = ctx.link
    tl: list[Telemetry] = []

    def answer(t: Telemetry) -> SetVoltages:
        if t.applied_mv[-1] != 0:
            tl.append(t)
        # Drive over the limit until three telemetries reported it applied (a few ms on an honest
        # device, bounded below however slowly either side is scheduled), then zero.
        return SetVoltages(t.telemetry_seq, cmd if len(tl) < 3 else ctx.zeros())

    link.wait_for(lambda m: len(tl) >= 3, 0.5, answer)
    link.collect(0.02, ctx.zero_answer)
    _expect(bool(tl), f"no telemetry reported our {over} mV command applied")
    worst = max(abs(t.applied_mv[-1]) for t in tl)
    flagged = all(t.status & Status.CLAMPED for t in tl)
    _expect(worst <= ctx.limit_mv, f"applied {worst} mV beyond the {ctx.limit_mv} mV limit")
    _expect(flagged, "CLAMPED status bit not set while the command was clamped")
    return f"commanded {over} mV, applied {worst} mV, CLAMPED set"


@check("set_voltages.bad_length", "4.6", "SET_VOLTAGES with the wrong motor count is NAK BAD_LENGTH")
def _sv_length(ctx: Context) -> str:
    ctx.to_disabled()
    ctx.enabled()
    link = ctx.link
    tlm = link.telemetry(0.5, ctx.zero_answer)
    assert tlm is not None
    reply, _ = link.request(SetVoltages(tlm.telemetry_seq, (0,) * (ctx.n_motors + 1)), answer=ctx.zero_answer)
    return _expect_nak(reply, NakCode.BAD_LENGTH, f"{ctx.n_motors + 1} voltages")


@check("set_voltages.stale", "4.6", "SET_VOLTAGES for a telemetry not yet sent is NAK STALE and not applied")
def _sv_stale(ctx: Context) -> str:
    ctx.to_disabled()
    ctx.enabled()
    link = ctx.link
    tlm = link.telemetry(0.5, ctx.zero_answer)
    assert tlm is not None
    future = tlm.telemetry_seq + 5000
    cmd = (120,) + (0,) * (ctx.n_motors - 1)
    reply, seen = link.request(SetVoltages(future, cmd))
    later = link.collect(0.02, ctx.zero_answer)
    applied = [r.msg for r in seen + later if isinstance(r.msg, Telemetry) and r.msg.applied_seq == future]
    _expect(not applied, f"the command for future seq {future} was applied")
    return _expect_nak(reply, NakCode.STALE, f"answer to seq {future} (latest {tlm.telemetry_seq})")


@check(
    "set_voltages.stale_after_enable", "4.6",
    "SET_VOLTAGES answering a TELEMETRY sent before the ENABLE, or telemetry_seq 0, is NAK STALE and not applied",
)
def _sv_stale_after_enable(ctx: Context) -> str:
    # Real time: nothing is answered between the ENABLE and these commands, so no command has been applied
    # since the ENABLE and only the ENABLE rule can refuse them (the older-than-applied rule cannot).
    before = ctx.to_disabled()
    link = ctx.link
    reply, _ = link.request(Enable())
    _expect(isinstance(reply, Ack), f"setup: ENABLE answered {_nak_code(reply)}")
    cmd = (140,) + (0,) * (ctx.n_motors - 1)
    out = []
    for ts, what in ((before.telemetry_seq, f"answer to seq {before.telemetry_seq}, sent before ENABLE"),
                     (0, "telemetry_seq 0")):  # fmt: skip
        reply, seen = link.request(SetVoltages(ts, cmd))
        later = link.collect(0.02, ctx.zero_answer)
        applied = [r.msg for r in seen + later if isinstance(r.msg, Telemetry) and r.msg.applied_mv == cmd]
        _expect(not applied, f"{what}: applied after ENABLE (applied_seq {applied[0].applied_seq if applied else 0})")
        out.append(_expect_nak(reply, NakCode.STALE, what))
    return "; ".join(out)


@check("set_voltages.disabled", "4.6", "SET_VOLTAGES outside ENABLED is NAK BAD_STATE and not applied")
def _sv_disabled(ctx: Context) -> str:
    tlm = ctx.to_disabled()
    link = ctx.link
    cmd = (130,) + (0,) * (ctx.n_motors - 1)
    reply, seen = link.request(SetVoltages(tlm.telemetry_seq, cmd))
    tl = [r.msg for r in seen + link.collect(0.02) if isinstance(r.msg, Telemetry)]
    _expect(all(t.applied_mv == ctx.zeros() for t in tl), "a voltage was applied in DISABLED")
    return _expect_nak(reply, NakCode.BAD_STATE, "SET_VOLTAGES in DISABLED")


@check("cycle.late_reuses", "5.4", "A late cycle reuses the last command and is flagged CMD_LATE")
def _late(ctx: Context) -> str:
    link = ctx.link
    cmd = ctx.driving(110)
    skipped = link.telemetry(0.5)  # not answered
    _expect(skipped is not None, "no telemetry")
    nxt = link.telemetry(0.5)
    _expect(nxt is not None, "no telemetry after the skipped one")
    assert nxt is not None
    link.collect(0.02, ctx.zero_answer)
    _expect(
        bool(nxt.status & Status.CMD_LATE), f"CMD_LATE not set after an unanswered telemetry (status {nxt.status:#x})"
    )
    _expect(nxt.applied_mv == cmd, f"applied {nxt.applied_mv}, expected the reused {cmd}")
    return "CMD_LATE set and the previous command kept after one unanswered telemetry"


@check("disable.zeroes", "4.5", "DISABLE from ENABLED is ACKed and zeroes the outputs")
def _disable(ctx: Context) -> str:
    link = ctx.link
    cmd = ctx.driving(100)
    before = link.last_telemetry
    _expect(before is not None and before.applied_mv == cmd, "the command was not applied before DISABLE")
    reply, _ = link.request(Disable())
    _expect(isinstance(reply, Ack), f"DISABLE answered {_nak_code(reply)}")
    tlm = link.telemetry(0.5)
    assert tlm is not None
    tlm = link.telemetry(0.5) or tlm
    _expect(tlm.state == DeviceState.DISABLED, f"state {tlm.state} after DISABLE")
    _expect(tlm.applied_mv == ctx.zeros(), f"outputs {tlm.applied_mv} after DISABLE")
    return "ACK, DISABLED, outputs zero"


# --- 4.7 / 4.8 STOP and CLEAR ---------------------------------------------------
@check("stop.latches", "4.7", "STOP zeroes outputs at once and latches: ENABLE and SET_VOLTAGES are refused")
def _stop(ctx: Context) -> str:
    link = ctx.link
    cmd = ctx.driving(100)
    t0 = time.monotonic()
    reply, _ = link.request(Stop())
    _expect(isinstance(reply, Ack), f"STOP answered {_nak_code(reply)}")
    tlm = link.telemetry(0.5)
    assert tlm is not None
    _expect(tlm.state == DeviceState.STOPPED, f"state {tlm.state} after STOP")
    _expect(tlm.applied_mv == ctx.zeros(), f"outputs {tlm.applied_mv} after STOP")
    _expect(bool(tlm.status & Status.STOP_LATCHED), "STOP_LATCHED status bit not set")
    link.collect(0.02)
    ev = [e for e in link.events_since(t0) if e.code == EventCode.STOP_LATCHED]
    _expect(bool(ev), "no EVENT STOP_LATCHED")
    out = [_expect_nak(link.request(Enable())[0], NakCode.BAD_STATE, "ENABLE while stopped")]
    tlm = link.telemetry(0.5)
    assert tlm is not None
    out.append(
        _expect_nak(
            link.request(SetVoltages(tlm.telemetry_seq, cmd))[0], NakCode.BAD_STATE, "SET_VOLTAGES while stopped"
        )
    )
    reply, _ = link.request(Disable())
    _expect(isinstance(reply, Ack), f"DISABLE while stopped answered {_nak_code(reply)}")
    tlm = link.telemetry(0.5)
    assert tlm is not None
    _expect(tlm.state == DeviceState.STOPPED, f"DISABLE released the latched stop (state {tlm.state})")
    return "STOPPED with outputs zero and EVENT; " + "; ".join(out) + "; DISABLE keeps it latched"


@check("stop.clear", "4.8", "CLEAR leaves STOPPED for DISABLED, then ENABLE works")
def _clear(ctx: Context) -> str:
    ctx.to_disabled()
    link = ctx.link
    link.request(Stop())
    t0 = time.monotonic()
    reply, _ = link.request(Clear())
    _expect(isinstance(reply, Ack), f"CLEAR answered {_nak_code(reply)}")
    tlm = link.telemetry(0.5)
    assert tlm is not None
    _expect(tlm.state == DeviceState.DISABLED, f"state {tlm.state} after CLEAR")
    link.collect(0.02)
    ev = [e for e in link.events_since(t0) if e.code == EventCode.CLEARED]
    _expect(bool(ev), "no EVENT CLEARED")
    ctx.enabled()
    link.request(Disable())
    return "CLEAR -> DISABLED with EVENT CLEARED; ENABLE then ACKed"


# --- 4.9 PING ---------------------------------------------------------------------
@check("ping.pong", "4.9", "PING is answered by PONG with the same token, in any state")
def _ping(ctx: Context) -> str:
    ctx.to_disabled()
    link = ctx.link
    out = []
    for state_name, prep in (("DISABLED", None), ("STOPPED", Stop())):
        if prep is not None:
            link.request(prep)
        token = int.from_bytes(os.urandom(4), "little")
        t0 = time.monotonic()
        link.send(Ping(token))
        match, _ = link.wait_for(_is_pong(token), 0.5)
        _expect(match is not None, f"no PONG for token {token:#x} in {state_name}")
        assert match is not None
        out.append(f"{state_name}: {1e3 * (match.t_s - t0):.2f} ms")
    link.request(Clear())
    return "PONG " + ", ".join(out)


# --- 5.3 Watchdog -----------------------------------------------------------------
def _watchdog_trip(ctx: Context, watchdog_ms: int) -> tuple[Telemetry | None, list[Received], int]:
    """Enable, feed the watchdog, then go quiet; return the first FAULTED telemetry and the last fed seq."""
    ctx.to_disabled(watchdog_ms=watchdog_ms)
    ctx.enabled()
    link = ctx.link
    cmd = (90,) + (0,) * (ctx.n_motors - 1)
    fed = link.collect(0.02, lambda t: SetVoltages(t.telemetry_seq, cmd))  # keeps the configured watchdog
    tl = [r.msg for r in fed if isinstance(r.msg, Telemetry)]
    last_seq = tl[-1].telemetry_seq if tl else 0
    match, seen = link.wait_for(
        lambda m: isinstance(m, Telemetry) and m.state == DeviceState.FAULTED, (watchdog_ms + 500) / 1e3
    )
    return (match.msg if match is not None and isinstance(match.msg, Telemetry) else None), fed + seen, last_seq


@check("watchdog.trips", "5.3", "Without commands for watchdog_ms the outputs go to zero and a WATCHDOG fault latches")
def _watchdog(ctx: Context) -> str:
    wd_us = 50_000
    period_us = 1e6 / ctx.top_rate
    t0 = time.monotonic()
    fault, seen, _ = _watchdog_trip(ctx, wd_us // 1000)
    _expect(fault is not None, f"no FAULTED telemetry within {wd_us / 1e3 + 500:.0f} ms of silence")
    assert fault is not None
    tl = [r.msg for r in seen if isinstance(r.msg, Telemetry)]
    enabled = [t for t in tl if t.applied_seq and t.state == DeviceState.ENABLED]
    _expect(bool(enabled), "no telemetry reported a command applied before the silence")
    last_cmd = enabled[-1].applied_seq
    answered = next((t for t in tl if t.telemetry_seq == last_cmd), None)
    first_report = next((t for t in tl if t.applied_seq == last_cmd), None)
    _expect(answered is not None and first_report is not None, "the last command's telemetry was not seen")
    assert answered is not None and first_report is not None
    # The last command was decoded between the telemetry it answers and the first one reporting it, and the
    # trip happened after the last telemetry still showing ENABLED. These bounds hold whatever the scheduling
    # lateness of either side (a device that falls behind coalesces telemetry and reports the trip late).
    still_enabled = enabled[-1]
    longest = (fault.device_time_us - answered.device_time_us) & 0xFFFFFFFF
    shortest = (still_enabled.device_time_us - first_report.device_time_us) & 0xFFFFFFFF
    _expect(fault.fault == Fault.WATCHDOG, f"fault code {fault.fault}, expected WATCHDOG")
    _expect(fault.applied_mv == ctx.zeros(), f"outputs {fault.applied_mv} in FAULTED")
    _expect(
        longest >= wd_us, f"tripped at most {longest / 1e3:.2f} ms after the last command: earlier than the watchdog"
    )
    _expect(
        shortest < wd_us + period_us,
        f"still ENABLED {shortest / 1e3:.2f} ms after the last command: later than watchdog + one period",
    )
    ctx.link.collect(0.02)
    ev = [e for e in ctx.link.events_since(t0) if e.code == EventCode.WATCHDOG_TRIPPED]
    _expect(bool(ev), "no EVENT WATCHDOG_TRIPPED")
    return (
        f"tripped {shortest / 1e3:.2f}..{longest / 1e3:.2f} ms after the last command (watchdog {wd_us / 1e3:.0f} ms, "
        f"period {period_us / 1e3:.2f} ms), outputs zero, EVENT sent"
    )


@check("watchdog.latches", "5.3", "A watchdog fault refuses ENABLE until CLEAR")
def _watchdog_latch(ctx: Context) -> str:
    fault, _, _ = _watchdog_trip(ctx, 50)
    _expect(fault is not None, "the watchdog did not trip, so its latch cannot be shown")
    link = ctx.link
    out = _expect_nak(link.request(Enable())[0], NakCode.BAD_STATE, "ENABLE while FAULTED")
    reply, _ = link.request(Clear())
    _expect(isinstance(reply, Ack), f"CLEAR answered {_nak_code(reply)}")
    tlm = link.telemetry(0.5)
    assert tlm is not None
    _expect(
        tlm.state == DeviceState.DISABLED and tlm.fault == Fault.NONE,
        f"after CLEAR: state {tlm.state}, fault {tlm.fault}",
    )
    ctx.enabled()
    link.request(Disable())
    return out + "; CLEAR -> DISABLED, fault reset, ENABLE ACKed"


# --- 6.2 NAKs -----------------------------------------------------------------------
@check("nak.unknown_type", "6.2", "An unknown type, or a device-to-host type, is NAK UNKNOWN_TYPE")
def _unknown(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    out = []
    for mtype, what in ((0x55, "type 0x55"), (int(MsgType.TELEMETRY), "TELEMETRY sent to the device")):
        seq = link.send_raw(mtype, b"\x01\x02")
        match, _ = link.wait_for(_is_nak_for(seq), 0.5)
        reply = match.msg if match is not None and isinstance(match.msg, Nak) else None
        out.append(_expect_nak(reply, NakCode.UNKNOWN_TYPE, what))
    return "; ".join(out)


@check("nak.bad_length", "6.2", "A known type with a payload of the wrong size is NAK BAD_LENGTH")
def _bad_length(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    link.send_raw(MsgType.PING, b"\x01\x02\x03")
    match, _ = link.wait_for(lambda m: isinstance(m, (Nak, Pong)), 0.5)
    reply = match.msg if match is not None else None
    _expect(not isinstance(reply, Pong), "a 3-byte PING was answered with PONG")
    return _expect_nak(reply if isinstance(reply, Nak) else None, NakCode.BAD_LENGTH, "PING with 3-byte payload")


# --- 5.2 Streaming pause: what a valid frame is -----------------------------------
@check("stream.nakd_frames_keep_it", "5.2",
       "A frame the device NAKs is a valid frame: with only such frames for 1.5 s, TELEMETRY never pauses")
def _nakd_frames_keep_streaming(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    t0 = time.monotonic()
    seen: list[Received] = []
    naks = 0
    while time.monotonic() - t0 < 1.5:  # past the 1 s pause, with nothing but NAK BAD_LENGTH frames
        seq = link.send_raw(MsgType.PING, b"\x01\x02\x03")
        got = link.collect(0.25)
        naks += sum(1 for r in got if isinstance(r.msg, Nak) and r.msg.rejected_seq == seq)
        seen += got
    seen += link.collect(0.2)  # what the device sent before the window closed but the host had not read yet
    # Judged on the device's own clock: a host descheduled for a while sees telemetry late and in a burst,
    # but a device that paused leaves a hole in device time and stops short of the window.
    dev_us = [r.msg.device_time_us for r in seen if isinstance(r.msg, Telemetry)]
    _expect(naks >= 1, "the 3-byte PINGs were not answered NAK BAD_LENGTH, so this cannot be shown")
    _expect(len(dev_us) >= 2, "no TELEMETRY stream at all while only NAKed frames arrived")
    steps_s = [((b - a) & 0xFFFFFFFF) * 1e-6 for a, b in itertools.pairwise(dev_us)]
    gap = max(steps_s)
    span = sum(steps_s)
    # A device that does not count NAKed frames stops 1 s after the last accepted one and stays silent: its
    # stream ends short of the window. (A gap inside the stream is a late tick coalesced, SPEC 5.8, not a pause.)
    _expect(span >= 1.3, f"TELEMETRY stopped: the stream covered {span:.2f} s of device time in the 1.5 s window "
            "while the host sent only NAKed frames (SPEC 5.2: they are valid frames and restart the 1 s)")  # fmt: skip
    return (f"{len(dev_us)} telemetries over {span:.2f} s of device time with NAKed frames only ({naks} NAKs); "
            f"longest gap {gap * 1e3:.0f} ms")


# --- 5.2 Reopening the port ------------------------------------------------------
@check("link.reopen", "5.2", "After the host closes and reopens the port, HELLO works and telemetry resumes")
def _reopen(ctx: Context) -> str:
    link = ctx.link
    ctx.to_disabled()
    link.reopen()
    t0 = time.monotonic()
    info = link.hello(2.0)
    _expect(info is not None, "no INFO after reopening the port")
    tlm = link.telemetry(0.5)
    _expect(tlm is not None, "no telemetry after reopening")
    return f"INFO {1e3 * (time.monotonic() - t0):.1f} ms after reopening; telemetry resumed"


assert len({c.id for c in CHECKS}) == len(CHECKS), "duplicate check id"
