"""DeviceModel against the rules SPEC 1.1 added or made precise (one test per rule; issue 12 parts 2 and 3)."""

from __future__ import annotations

from itertools import pairwise

import pytest
from vrhost import DoublePlant, Host, last_tlm, of

from protocol import (
    Ack,
    Configure,
    DeviceState,
    Disable,
    Enable,
    Event,
    EventCode,
    Hello,
    Info,
    Nak,
    NakCode,
    Ping,
    Pong,
    SetVoltages,
    Status,
    Telemetry,
    encode,
)
from protocol.golden import load_vectors
from protocol.stale import command_is_current, next_telemetry_seq
from virtual_rhino.model import DeviceModel

Z6 = (0,) * 6
V6 = (700,) * 6


def rt_host() -> Host:
    h = Host(DeviceModel(DoublePlant()))
    h.handshake()
    return h


# --- 4.6 the stale rule ------------------------------------------------------------
def test_a_command_answering_a_telemetry_sent_before_enable_is_stale_and_never_applied() -> None:
    h = rt_host()
    before = last_tlm(h.wait(5000))
    h.send(Enable())
    naks = of(Nak, h.answer(before, V6)) + of(Nak, h.send(SetVoltages(0, V6)))
    assert [(n.code, n.rejected_type) for n in naks] == [(NakCode.STALE, 0x05)] * 2
    first = of(Telemetry, h.wait(1000))[0]
    assert first.state == DeviceState.ENABLED and first.applied_seq == 0 and first.applied_mv == Z6
    assert not of(Nak, h.answer(first, V6))  # the first TELEMETRY after ENABLE is the anchor: applied
    assert last_tlm(h.wait(1000)).applied_mv == V6
    assert h.model.refused["stale_command"] == 2


def test_right_after_enable_nothing_is_current_until_a_telemetry_is_sent() -> None:
    h = rt_host()
    last = last_tlm(h.wait(1000)).telemetry_seq
    h.send(Enable())
    got = h.send(SetVoltages(last + 1, V6))  # the anchor itself, but not sent yet
    assert [n.code for n in of(Nak, got)] == [NakCode.STALE]


def test_enable_in_enabled_keeps_the_anchor() -> None:
    h = rt_host()
    h.send(Enable())
    t = last_tlm(h.wait(2000))
    assert of(Ack, h.send(Enable())) and not of(Event, h.received[-1:])
    assert not of(Nak, h.answer(t, V6))  # sent after the first ENABLE: still current


def test_telemetry_seq_wraps_to_1_and_the_stale_rule_wraps_with_it() -> None:
    h = rt_host()
    h.model._tlm_seq = 0xFFFF_FFFF - 2  # skip 49 days of telemetry
    h.send(Enable())  # the anchor is 2**32 - 2
    tl = of(Telemetry, h.wait(4000))
    assert [t.telemetry_seq for t in tl] == [0xFFFF_FFFE, 0xFFFF_FFFF, 1, 2]
    assert not of(Nak, h.answer(tl[1], V6))
    assert not of(Nak, h.answer(tl[3], V6))  # 2 is after 2**32 - 1
    assert [n.code for n in of(Nak, h.answer(tl[2], V6))] == [NakCode.STALE]  # older than the applied 2
    assert [n.code for n in of(Nak, h.send(SetVoltages(0, V6)))] == [NakCode.STALE]  # 0 inside the window
    assert last_tlm(h.wait(1000)).applied_seq == 2 and next_telemetry_seq(0xFFFF_FFFF) == 1


def _before(seq: int) -> int:
    """The telemetry_seq sent just before ``seq`` (0 is skipped at the wrap)."""
    return seq - 1 if seq > 1 else 0xFFFF_FFFF


@pytest.mark.parametrize("vec", load_vectors("stale_rule"), ids=lambda v: v["name"])
def test_stale_rule_vector_on_the_model(vec: dict[str, int]) -> None:
    """Each vector of stale_rule.json replayed on the device: ENABLE, TELEMETRY up to ``last``, ``applied``."""
    h = rt_host()
    h.model._tlm_seq = _before(_before(vec["anchor"]))
    h.wait(1000)  # one TELEMETRY: anchor - 1, sent before the ENABLE
    h.send(Enable())
    while h.model.telemetry_seq != vec["last"]:
        h.wait(1000)
    if vec["applied_seq"]:
        assert not of(Nak, h.send(SetVoltages(vec["applied_seq"], (100,) * 6)))
    got = of(Nak, h.send(SetVoltages(vec["telemetry_seq"], V6)))
    assert (not got) == vec["valid"] == command_is_current(
        vec["telemetry_seq"], vec["anchor"], vec["last"], vec["applied_seq"]
    )
    assert all(n.code == NakCode.STALE for n in got)


def test_lockstep_pre_enable_answer_advances_time_unapplied_then_applies() -> None:
    h = Host(DeviceModel(DoublePlant(), lockstep=True))
    h.handshake()
    t = last_tlm(h.received)
    h.send(Enable())
    got = h.answer(t, V6)  # what the loop sends: the answer to the TELEMETRY it had when it enabled
    nxt = last_tlm(got)
    assert not of(Nak, got) and nxt.telemetry_seq == t.telemetry_seq + 1 and nxt.applied_mv == Z6
    nxt = last_tlm(h.answer(nxt, V6))
    assert nxt.applied_mv == V6 and nxt.turnaround_us == 0  # 4.10: 0 in lockstep


# --- 4.10 applied_seq, turnaround, CMD_LATE, rx_errors ---------------------------
def test_applied_seq_and_turnaround_are_kept_outside_enabled_until_the_next_enable() -> None:
    h = rt_host()
    h.send(Enable())
    t = last_tlm(h.wait(2000))
    h.answer(t, V6, dt_us=300)
    h.send(Disable())
    off = last_tlm(h.wait(2000))
    assert (off.state, off.applied_seq, off.turnaround_us, off.applied_mv) == (DeviceState.DISABLED, t.telemetry_seq,
                                                                               300, Z6)  # fmt: skip
    h.send(Enable())
    on = of(Telemetry, h.wait(1000))[0]
    assert (on.applied_seq, on.turnaround_us) == (0, 0)


def test_cmd_late_is_never_set_outside_enabled() -> None:
    h = rt_host()
    h.send(Enable())
    tl = of(Telemetry, h.wait(100_000))  # no answers: late cycles, then the watchdog fault
    assert any(t.status & Status.CMD_LATE for t in tl if t.state == DeviceState.ENABLED)
    faulted = [t for t in tl if t.state == DeviceState.FAULTED]
    assert faulted and not [t for t in faulted if t.status & Status.CMD_LATE]
    assert faulted[0].status == int(Status.FAULT_LATCHED)


def test_rx_errors_counts_every_refusal_under_one_reason() -> None:
    h = rt_host()
    base = last_tlm(h.wait(1000)).rx_errors
    t = last_tlm(h.received)
    h.send(SetVoltages(t.telemetry_seq, V6))  # NAK BAD_STATE
    h.send(SetVoltages(t.telemetry_seq, V6))  # same period: dropped without NAK
    h.send(Configure(123, 50))  # NAK BAD_VALUE
    h.send(Hello(2, 0))  # NAK BAD_VERSION
    h.send(SetVoltages(t.telemetry_seq, (1, 2)))  # NAK BAD_LENGTH (the count is not M)
    h.send(Enable())
    h.send(SetVoltages(0, V6))  # NAK STALE
    refused = {k: v for k, v in h.model.refused.items() if v}
    assert refused == {"bad_state": 1, "throttled": 1, "bad_value": 1, "version": 1, "length": 1,
                       "stale_command": 1}  # fmt: skip
    assert last_tlm(h.wait(1000)).rx_errors - base == 6


# --- 4.3 a new rate: one new period after the last tick ---------------------------
def test_a_new_rate_starts_one_new_period_after_the_last_tick() -> None:
    h = rt_host()
    last_old = last_tlm(h.wait(2500))  # ticks at 1000, 2000 us; now 2500
    h.send(Configure(250, 50))
    tl = of(Telemetry, h.wait(10_000))
    assert tl[0].device_time_us == last_old.device_time_us + 4000
    assert {b.device_time_us - a.device_time_us for a, b in pairwise(tl)} == {4000}


# --- 4.13 BOOT and the first header seqs ------------------------------------------
def test_boot_info_first_telemetry_carry_header_seq_0_1_2() -> None:
    h = Host(DeviceModel(DoublePlant()))
    h.wait(5000)  # booted, nobody listening: BOOT goes out now (a host opening the port later misses it)
    boot = encode(Event(EventCode.BOOT, 0, DeviceState.DISABLED, 0, 0, 0), 0)
    assert bytes(h.raw) == boot
    h.handshake()
    h.wait(1000)
    frames = type(h.dec)(accept="host").feed_with_seq(bytes(h.raw))
    assert [(s, type(m)) for s, m in frames[:3]] == [(0, Event), (1, Info), (2, Telemetry)]


# --- 3.3 HELLO skips the sequence rule --------------------------------------------
def test_a_hello_with_any_seq_is_accepted_and_anchors() -> None:
    h = rt_host()
    h.send(Ping(1))
    h.enc.seq = 0  # behind the PING's seq 2: a PING now would be stale
    assert of(Info, h.send(Hello()))
    assert of(Pong, h.send(Ping(2)))  # checked against the HELLO's seq 0
