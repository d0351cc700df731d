"""Each ``--violate`` rule breaks exactly its SPEC rule and nothing else (issue 8's proof that checks can fail)."""

from __future__ import annotations

from collections.abc import Callable
from itertools import pairwise

import pytest
from cobs import cobs
from vrhost import DoublePlant, Host, last_tlm, of

from protocol import (
    Ack,
    Clear,
    Configure,
    DeviceState,
    Enable,
    Hello,
    Info,
    MsgType,
    Nak,
    NakCode,
    Ping,
    Pong,
    SetVoltages,
    Status,
    Stop,
    crc16,
    frame,
)
from virtual_rhino.model import DeviceModel
from virtual_rhino.violations import VIOLATIONS, CrcBlindFilter, UnknownViolationError, check_violation


def _host(violation: str | None, lockstep: bool = False) -> Host:
    h = Host(DeviceModel(DoublePlant(), lockstep=lockstep, violation=violation))
    h.handshake()
    return h


def p_watchdog(v: str | None) -> bool:
    h = _host(v)
    h.send(Enable())
    h.wait(100_000)
    return h.model.state == DeviceState.FAULTED


def p_clamp(v: str | None) -> bool:
    h = _host(v, lockstep=True)
    h.send(Enable())
    t = last_tlm(h.answer(last_tlm(h.received)))  # the pre-ENABLE TELEMETRY: advances time, never applied
    t = last_tlm(h.answer(t, (20000, -20000, 0, 0, 0, 0)))
    return t.applied_mv[:2] == (12000, -12000) and bool(t.status & Status.CLAMPED)


def p_crc(v: str | None) -> bool:
    h = _host(v)
    raw = bytes([1, MsgType.PING, 50, 0]) + Ping(9).pack()
    got = h.send_bytes(cobs.encode(raw + (crc16(raw) ^ 0xFFFF).to_bytes(2, "little")) + b"\x00")
    return not of(Pong, got)


def p_rate(v: str | None) -> bool:
    h = _host(v)
    tl = of(type(last_tlm(h.wait(2000))), h.wait(50_000))
    return {b.device_time_us - a.device_time_us for a, b in pairwise(tl)} == {1000} and len(tl) == 50


def p_stop_latch(v: str | None) -> bool:
    h = _host(v)
    h.send(Enable())
    h.send(Stop())
    return [n.code for n in of(Nak, h.send(Enable()))] == [NakCode.BAD_STATE] and h.model.state == DeviceState.STOPPED


def p_stale(v: str | None) -> bool:
    h = _host(v, lockstep=True)
    h.send(Enable())
    t = last_tlm(h.received)
    return [n.code for n in of(Nak, h.send(SetVoltages(t.telemetry_seq + 5, (100,) * 6)))] == [NakCode.STALE]


def p_stale_enable(v: str | None) -> bool:
    """SPEC 4.6 (1.1): a command answering a TELEMETRY sent before the ENABLE, or seq 0, is NAK STALE."""
    h = _host(v)
    before = last_tlm(h.wait(5000))
    h.send(Enable())
    naks = of(Nak, h.send(SetVoltages(before.telemetry_seq, (100,) * 6)) + h.send(SetVoltages(0, (100,) * 6)))
    later = of(type(before), h.wait(3000))
    return [n.code for n in naks] == [NakCode.STALE] * 2 and all(t.applied_mv == (0,) * 6 for t in later)


def p_valid_frame(v: str | None) -> bool:
    """SPEC 5.2 (1.1): a NAKed frame restarts the 1 s streaming pause like an accepted one."""
    h = Host(DeviceModel(DoublePlant(), rate_hz=100, violation=v))
    h.handshake()
    h.wait(900_000)
    h.send_bytes(frame(bytes([1, MsgType.PING, 1, 0, 1, 2, 3])))  # NAK BAD_LENGTH
    tl = of(type(last_tlm(h.received)), h.wait(900_000))
    return bool(tl) and tl[-1].device_time_us > 1_700_000  # still streaming 1.7 s after the HELLO


def p_version(v: str | None) -> bool:
    h = _host(v)
    got = h.send(Hello(2, 0))
    return [n.code for n in of(Nak, got)] == [NakCode.BAD_VERSION] and not of(Info, got)


# Rules no violation may touch.
def p_ping(v: str | None) -> bool:
    return of(Pong, _host(v).send(Ping(4))) != []


def p_configure(v: str | None) -> bool:
    h = _host(v)
    return bool(of(Ack, h.send(Configure(250, 20)))) and [n.code for n in of(Nak, h.send(Configure(250, 7)))] == [5]


def p_clear(v: str | None) -> bool:
    h = _host(v)
    h.send(Stop())
    h.send(Clear())
    return h.model.state == DeviceState.DISABLED and bool(of(Ack, h.send(Enable())))


def p_lockstep(v: str | None) -> bool:
    h = _host(v, lockstep=True)
    h.send(Enable())
    t = last_tlm(h.received)
    for _ in range(100):
        t = last_tlm(h.answer(t, (1000,) * 6, dt_us=5000))
    return t.state == DeviceState.ENABLED and t.applied_mv == (1000,) * 6 and not t.status & Status.CMD_LATE


PROBES: dict[str, Callable[[str | None], bool]] = {
    "watchdog": p_watchdog, "clamp": p_clamp, "crc": p_crc, "rate": p_rate, "stop-latch": p_stop_latch,
    "stale": p_stale, "stale-enable": p_stale_enable, "valid-frame": p_valid_frame, "version": p_version,
    "ping": p_ping, "configure": p_configure, "clear": p_clear, "lockstep": p_lockstep,
}  # fmt: skip


def test_honest_device_passes_every_probe() -> None:
    assert [name for name, probe in PROBES.items() if not probe(None)] == []


@pytest.mark.parametrize("violation", list(VIOLATIONS))
def test_each_violation_breaks_exactly_its_rule(violation: str) -> None:
    assert [name for name, probe in PROBES.items() if not probe(violation)] == [violation]


def test_the_issue_names_exist_and_unknown_names_are_refused() -> None:
    assert {"watchdog", "clamp", "crc", "rate", "stop-latch"} <= set(VIOLATIONS)
    with pytest.raises(UnknownViolationError):
        check_violation("everything")
    with pytest.raises(UnknownViolationError):
        DeviceModel(DoublePlant(), violation="nope")


def test_crc_blind_filter_fixes_only_bad_crcs_in_any_chunking() -> None:
    raw = bytes([1, MsgType.PING, 7, 0]) + Ping(1).pack()
    good = cobs.encode(raw + crc16(raw).to_bytes(2, "little")) + b"\x00"
    bad = cobs.encode(raw + (crc16(raw) ^ 1).to_bytes(2, "little")) + b"\x00"
    f = CrcBlindFilter()
    out = b"".join(f.feed(bytes([b])) for b in b"garbage\x00" + bad + good)
    assert out == b"garbage\x00" + good + good and f.fixed == 1
