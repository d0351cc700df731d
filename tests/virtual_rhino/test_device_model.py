"""DeviceModel against SPEC.md: state machine, NAK codes, clamp, watchdog, stop, timing rules.

The model is pure, so real-time behaviour is tested exactly too: the tests pass
the caller's clock (``now_us``) themselves.
"""

from __future__ import annotations

from itertools import pairwise

import pytest
from cobs import cobs
from vrhost import DoublePlant, Host, last_tlm, of

from protocol import (
    Ack,
    Clear,
    Configure,
    Decoder,
    DeviceState,
    Disable,
    Enable,
    Encoder,
    Event,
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
    encode,
    frame,
)
from virtual_rhino.model import DEFAULT_WATCHDOG_MS, IDLE_BATCH_US, VOLTAGE_LIMIT_MV, DeviceModel

Z6 = (0,) * 6


def rt_host(**kw: object) -> Host:
    """A handshaken host on a real-time model at caller time 0."""
    h = Host(DeviceModel(DoublePlant(), **kw))  # type: ignore[arg-type]
    h.handshake()
    return h


def pre_enable_answered(h: Host, t: Telemetry, volts_mv: tuple[int, ...] = (1111,) * 6) -> Telemetry:
    """Answer ``t``, the lockstep TELEMETRY sent before ENABLE: time advances, nothing applied, no NAK (SPEC 4.6, 5.5).

    Returns the first TELEMETRY sent in ENABLED.
    """
    got = h.answer(t, volts_mv)
    nxt = last_tlm(got)
    assert not of(Nak, got) and nxt.state == DeviceState.ENABLED and nxt.telemetry_seq == t.telemetry_seq + 1
    assert nxt.applied_seq == 0 and nxt.applied_mv == Z6
    return nxt


def ls_host(**kw: object) -> tuple[Host, Telemetry]:
    """A handshaken host on a lockstep model, with the first TELEMETRY."""
    h = Host(DeviceModel(DoublePlant(), lockstep=True, **kw))  # type: ignore[arg-type]
    h.handshake()
    return h, last_tlm(h.received)


# ---------------------------------------------------------------- handshake and INFO
def test_boot_event_and_info_describe_the_plant() -> None:
    plant = DoublePlant()
    h = Host(DeviceModel(plant, lockstep=True, seed=42))
    info = h.handshake()
    boot = of(Event, h.received)[0]
    assert (boot.code, boot.state) == (EventCode.BOOT, DeviceState.DISABLED)
    assert info.device_kind == 1 and info.flags == 1
    assert info.motors == tuple(plant.motor_table()) and info.cells == tuple(plant.cell_table())
    assert info.rates_hz == (100, 200, 250, 500, 1000)
    assert (info.voltage_limit_mv, info.watchdog_default_ms) == (12000, 50)
    assert info.serial == "VR1-00000042"
    assert DeviceModel(DoublePlant()).info.flags == 0


def test_no_telemetry_before_hello_then_1khz_default() -> None:
    h = Host(DeviceModel(DoublePlant()))
    assert not of(Telemetry, h.wait(20_000))
    h.handshake()
    tl = of(Telemetry, h.wait(100_000))
    assert len(tl) == 100
    assert [t.telemetry_seq for t in tl] == list(range(1, 101))
    assert {b.device_time_us - a.device_time_us for a, b in pairwise(tl)} == {1000}


@pytest.mark.parametrize("rate", [100, 200, 250, 500, 1000])
def test_configured_rate_is_exact_in_device_time(rate: int) -> None:
    h = rt_host()
    assert of(Ack, h.send(Configure(rate, 50)))
    tl = of(Telemetry, h.wait(200_000))
    assert abs(len(tl) - rate // 5) <= 1
    assert {b.device_time_us - a.device_time_us for a, b in pairwise(tl)} == {1_000_000 // rate}


def test_hello_with_wrong_major_is_refused_and_version_byte_checked() -> None:
    h = rt_host()
    nak = of(Nak, h.send(Hello(2, 0)))
    assert nak and nak[0].code == NakCode.BAD_VERSION and nak[0].rejected_type == MsgType.HELLO
    bad = frame(bytes([2, MsgType.PING, 9, 0]) + Ping(1).pack())
    nak = of(Nak, h.send_bytes(bad))
    assert (nak[0].code, nak[0].rejected_type, nak[0].rejected_seq) == (NakCode.BAD_VERSION, MsgType.PING, 9)


# ---------------------------------------------------------------- state machine
def _in_state(state: DeviceState) -> Host:
    h = rt_host()
    if state == DeviceState.ENABLED:
        h.send(Enable())
    elif state == DeviceState.STOPPED:
        h.send(Stop())
    elif state == DeviceState.FAULTED:
        h.send(Enable())
        h.wait(60_000)  # no SET_VOLTAGES: the watchdog trips
    assert h.model.state == state
    return h


D, E, S, F = DeviceState.DISABLED, DeviceState.ENABLED, DeviceState.STOPPED, DeviceState.FAULTED
TABLE = [
    # command, state before, answer (ACK or a NAK code), state after  (SPEC 4.3 - 4.8)
    (Enable(), D, "ACK", E), (Enable(), E, "ACK", E), (Enable(), S, NakCode.BAD_STATE, S),
    (Enable(), F, NakCode.BAD_STATE, F),
    (Disable(), D, "ACK", D), (Disable(), E, "ACK", D), (Disable(), S, "ACK", S), (Disable(), F, "ACK", F),
    (Stop(), D, "ACK", S), (Stop(), E, "ACK", S), (Stop(), S, "ACK", S), (Stop(), F, "ACK", S),
    (Clear(), D, "ACK", D), (Clear(), E, "ACK", E), (Clear(), S, "ACK", D), (Clear(), F, "ACK", D),
    (Configure(500, 20), D, "ACK", D), (Configure(500, 20), E, NakCode.BAD_STATE, E),
    (Configure(500, 20), S, NakCode.BAD_STATE, S), (Configure(500, 20), F, NakCode.BAD_STATE, F),
]


@pytest.mark.parametrize(("cmd", "before", "answer", "after"), TABLE, ids=lambda x: getattr(x, "name", repr(x)))
def test_state_machine(cmd: Message, before: DeviceState, answer: object, after: DeviceState) -> None:
    h = _in_state(before)
    seq = h.enc.seq
    got = h.send(cmd)
    if answer == "ACK":
        assert of(Ack, got) == [Ack(int(cmd.TYPE), seq)]
        assert not of(Nak, got)
    else:
        assert of(Nak, got) == [Nak(int(cmd.TYPE), seq, int(answer))]  # type: ignore[call-overload]
    assert h.model.state == after
    t = last_tlm(h.wait(2000))
    assert t.state == after
    if after != E:
        assert t.applied_mv == Z6


@pytest.mark.parametrize("state", [D, E, S, F])
def test_ping_and_hello_answered_in_every_state(state: DeviceState) -> None:
    h = _in_state(state)
    pong = of(Pong, h.send(Ping(0xDEADBEEF)))
    assert pong[0].token == 0xDEADBEEF and pong[0].device_time_us == h.now_us
    assert of(Info, h.send(Hello()))
    assert h.model.state == state


def test_fault_latches_until_clear_then_enable() -> None:
    h = _in_state(F)
    assert h.model.fault == Fault.WATCHDOG
    t = last_tlm(h.wait(1000))
    assert t.fault == Fault.WATCHDOG and t.status & Status.FAULT_LATCHED and not t.status & Status.ENABLED
    got = h.send(Clear())
    assert [e.code for e in of(Event, got)] == [EventCode.CLEARED]
    assert h.model.fault == Fault.NONE
    assert of(Ack, h.send(Enable())) and h.model.state == E


# ---------------------------------------------------------------- NAK codes and silent drops
def test_unknown_and_wrong_direction_types_nak_unknown_type() -> None:
    h = rt_host()
    for mtype in (0x42, int(MsgType.TELEMETRY), int(MsgType.ACK)):
        got = of(Nak, h.send_bytes(frame(bytes([1, mtype, 77, 0]))))
        assert got == [Nak(mtype, 77, NakCode.UNKNOWN_TYPE)]


def test_bad_length_for_fixed_payloads_and_motor_count() -> None:
    h = rt_host()
    got = of(Nak, h.send_bytes(frame(bytes([1, MsgType.ENABLE, 5, 0, 0xAA]))))
    assert got == [Nak(int(MsgType.ENABLE), 5, NakCode.BAD_LENGTH)]
    h.send(Enable())
    seq = h.enc.seq
    got = of(Nak, h.send(SetVoltages(0, (0,) * 5)))
    assert got == [Nak(int(MsgType.SET_VOLTAGES), seq, NakCode.BAD_LENGTH)]
    assert h.model.applied_mv == Z6


@pytest.mark.parametrize(("rate", "wd", "ok"), [
    (1000, 5, True), (1000, 4, False), (100, 20, True), (100, 19, False), (250, 8, True), (250, 7, False),
    (1000, 2000, True), (1000, 2001, False), (300, 50, False), (0, 50, False),
])
def test_configure_bounds(rate: int, wd: int, ok: bool) -> None:
    h = rt_host()
    got = h.send(Configure(rate, wd))
    if ok:
        assert of(Ack, got) and h.model.rate_hz == rate
    else:
        assert [n.code for n in of(Nak, got)] == [NakCode.BAD_VALUE]
        assert h.model.rate_hz == 1000 and h.model.period_us == 1000


def test_set_voltages_bad_state_at_most_one_nak_per_period() -> None:
    h = rt_host()
    t = last_tlm(h.wait(1000))
    got = [n for _ in range(5) for n in of(Nak, h.answer(t, (100,) * 6))]
    assert [n.code for n in got] == [NakCode.BAD_STATE]
    t = last_tlm(h.wait(1000))
    assert [n.code for n in of(Nak, h.answer(t))] == [NakCode.BAD_STATE]
    assert h.model.applied_mv == Z6


def test_stale_commands_are_nakked() -> None:
    h = rt_host()
    h.send(Enable())
    tl = of(Telemetry, h.wait(3000))
    assert not of(Nak, h.answer(tl[-1], (500,) * 6))
    older = of(Nak, h.answer(tl[-2], (900,) * 6))
    newer = of(Nak, h.send(SetVoltages(tl[-1].telemetry_seq + 1, (900,) * 6)))
    assert [n.code for n in older + newer] == [NakCode.STALE, NakCode.STALE]
    assert h.model.applied_mv == (500,) * 6
    assert not of(Nak, h.answer(tl[-1], (600,) * 6))  # the same seq again is not older


def test_silent_drops_are_counted_in_rx_errors() -> None:
    h = rt_host()
    base = last_tlm(h.wait(1000)).rx_errors
    raw = bytes([1, MsgType.PING, 100, 0]) + Ping(5).pack()
    bad_crc = cobs.encode(raw + ((crc16(raw) ^ 0x0101).to_bytes(2, "little"))) + b"\x00"
    got = h.send_bytes(bad_crc)
    got += h.send_bytes(b"\x05\x01\x02\x00")  # COBS says 4 more bytes follow: bad COBS
    got += h.send_bytes(frame(b"\x01\x08")[:-1] + b"\x00")  # short frame
    got += h.send_bytes(b"\x01" * 300 + b"\x00")  # oversize
    assert not of(Pong, got) and not of(Nak, got)
    h.send(Ping(1))
    dup = h.send_bytes(encode(Ping(2), h.enc.seq - 1))
    assert not of(Pong, dup)
    assert last_tlm(h.wait(1000)).rx_errors - base == 5


# ---------------------------------------------------------------- SET_VOLTAGES rules
def test_clamp_is_applied_and_reported_never_nakked() -> None:
    h, t = ls_host()
    h.send(Enable())
    t = pre_enable_answered(h, t)
    got = h.answer(t, (20000, -32768, 12000, -12000, 0, 11999))
    assert not of(Nak, got)
    t = last_tlm(got)
    assert t.applied_mv == (VOLTAGE_LIMIT_MV, -VOLTAGE_LIMIT_MV, 12000, -12000, 0, 11999)
    assert t.status & Status.CLAMPED
    t = last_tlm(h.answer(t, (1000,) * 6))
    assert not t.status & Status.CLAMPED


def test_lockstep_advances_one_period_per_answer_and_applies_in_enabled_only() -> None:
    h, t = ls_host()
    assert t.device_time_us == 0 and t.status & Status.LOCKSTEP
    got = h.answer(t, (3000,) * 6)  # DISABLED: advances, not applied, no NAK
    assert not of(Nak, got)
    t = last_tlm(got)
    assert (t.device_time_us, t.telemetry_seq, t.applied_mv) == (1000, 2, Z6)
    h.send(Configure(250, 50))
    h.send(Enable())
    t = pre_enable_answered(h, t, (3000,) * 6)
    for _ in range(3):
        t = last_tlm(h.answer(t, (3000,) * 6))
        assert t.applied_seq == t.telemetry_seq - 1 and not t.status & Status.CMD_LATE
    assert t.device_time_us == 1000 + 4 * 4000
    assert t.applied_mv == (3000,) * 6
    assert h.model.plant.steps[-1] == ((3.0,) * 6, 0.004)  # type: ignore[attr-defined]


def test_lockstep_watchdog_never_trips_while_the_host_answers() -> None:
    h, t = ls_host()
    h.send(Enable())
    for _ in range(500):
        t = last_tlm(h.answer(t, (1000,) * 6, dt_us=10_000))  # 100x slower than real time
    assert t.state == E and t.device_time_us == 500_000


def test_cmd_late_and_turnaround_in_real_time() -> None:
    h = rt_host()
    h.send(Enable())
    t1 = last_tlm(h.wait(1000))
    h.answer(t1, (100,) * 6, dt_us=300)
    t2 = last_tlm(h.wait(1000))
    assert (t2.applied_seq, t2.turnaround_us) == (t1.telemetry_seq, 300)
    assert not t2.status & Status.CMD_LATE
    t3 = last_tlm(h.wait(1000))  # t2 was not answered
    assert t3.status & Status.CMD_LATE and t3.applied_mv == (100,) * 6


def test_turnaround_runs_from_the_write_when_the_caller_stamps_it() -> None:
    """SPEC 4.10: from sending TELEMETRY n to decoding its answer; a write 400 us after the tick does not count."""
    h = rt_host()
    h.send(Enable())
    h.wait(1000)
    end = h.now_us + 1000
    while (nd := h.model.next_deadline_us()) is not None and nd <= end:  # produce the next TELEMETRY ...
        h.now_us = max(h.now_us, nd)
        h.model.advance(h.now_us)
    h.now_us += 400  # ... and write it 400 us later, stamping the write
    t1 = last_tlm(h.dec.feed(h.model.take_output(h.now_us)))
    h.answer(t1, (100,) * 6, dt_us=300)
    t2 = last_tlm(h.wait(1000))
    assert (t2.applied_seq, t2.turnaround_us) == (t1.telemetry_seq, 300)


def test_limit_rule_zeroes_only_the_command_into_the_limit() -> None:
    h, t = ls_host()
    plant = h.model.plant
    assert isinstance(plant, DoublePlant)
    h.send(Enable())
    t = pre_enable_answered(h, t)
    plant.limits = 0b01  # elbow at its lower limit
    got = h.answer(t, (-2000, -2000, 0, 0, 0, 0))
    t = last_tlm(got)
    hits = [e for e in of(Event, got) if e.code == EventCode.LIMIT_HIT]
    assert [(e.arg, e.value) for e in hits] == [(0, 0)]
    assert t.limits == 1 and t.status & Status.LIMIT_ACTIVE
    assert t.applied_mv == (0, -2000, 0, 0, 0, 0)
    got = h.answer(t, (2000, -2000, 0, 0, 0, 0))  # away from the limit: applied; no second event
    assert last_tlm(got).applied_mv == (2000, -2000, 0, 0, 0, 0)
    assert not [e for e in of(Event, got) if e.code == EventCode.LIMIT_HIT]


def test_cell_saturation_status_and_event() -> None:
    h, t = ls_host()
    plant = h.model.plant
    assert isinstance(plant, DoublePlant)
    plant.cells = (22000, 0, 0, 0, 0, -22000)  # 110 % of 500 g x 40 counts/g; Ry at 110 % of 2000 g x 10
    got = h.answer(t)
    assert last_tlm(got).status & Status.CELL_SATURATED
    assert [(e.code, e.arg) for e in of(Event, got)] == [(EventCode.CELL_SATURATED, 0), (EventCode.CELL_SATURATED, 5)]


# ---------------------------------------------------------------- watchdog and latching stop
@pytest.mark.parametrize(("rate", "wd_ms"), [(1000, DEFAULT_WATCHDOG_MS), (100, 20), (250, 10)])
def test_watchdog_trips_within_timeout_plus_one_period(rate: int, wd_ms: int) -> None:
    h = rt_host()
    h.send(Configure(rate, wd_ms))
    h.send(Enable())
    t = last_tlm(h.wait(1_000_000 // rate))
    h.answer(t, (4000,) * 6, dt_us=100)
    fed_at = h.now_us
    got = h.wait(wd_ms * 1000 + 5 * 1_000_000 // rate)
    trip = [e for e in of(Event, got) if e.code == EventCode.WATCHDOG_TRIPPED]
    assert len(trip) == 1 and trip[0].state == F
    period = 1_000_000 // rate
    assert wd_ms * 1000 <= trip[0].device_time_us - fed_at <= wd_ms * 1000 + period
    rows = [r for r in h.model.record if r.device_time_us > fed_at]
    first_zero = next(r for r in rows if r.applied_mv == Z6)
    assert first_zero.device_time_us - fed_at <= wd_ms * 1000 + period
    assert all(r.applied_mv == (4000,) * 6 for r in rows if r.device_time_us < first_zero.device_time_us)
    assert all(r.applied_mv == Z6 and r.state == F for r in rows if r.device_time_us >= first_zero.device_time_us)


def test_watchdog_fed_by_every_applied_command() -> None:
    h = rt_host()
    h.send(Enable())
    for _ in range(300):
        t = last_tlm(h.wait(1000))
        h.answer(t, (1000,) * 6, dt_us=200)
    assert h.model.state == E


def test_stop_latches_zeroes_at_once_and_only_clear_leaves() -> None:
    h, t = ls_host()
    h.send(Enable())
    t = last_tlm(h.answer(t, (5000,) * 6))
    got = h.send(Stop())
    assert of(Ack, got) and [e.code for e in of(Event, got)] == [EventCode.STOP_LATCHED]
    assert h.model.applied_mv == Z6
    assert [n.code for n in of(Nak, h.send(Enable()))] == [NakCode.BAD_STATE]
    got = h.answer(t, (5000,) * 6)  # lockstep: advances, not applied, no NAK (SPEC 5.5)
    t = last_tlm(got)
    assert not of(Nak, got) and t.applied_mv == Z6 and t.status & Status.STOP_LATCHED
    assert [n.code for n in of(Nak, h.send(SetVoltages(t.telemetry_seq - 1, (5000,) * 6)))] == [NakCode.BAD_STATE]
    h.send(Disable())
    assert h.model.state == S
    h.send(Clear())
    assert h.model.state == D
    assert of(Ack, h.send(Enable())) and h.model.state == E


def test_real_time_deadlines_are_absolute_and_late_wakeups_coalesce() -> None:
    h = rt_host()
    h.send(Enable())
    sent: list[Telemetry] = []
    for late_us in (1_700, 900, 3_450, 1_010, 5_999, 1_941):  # irregular, late caller wake-ups (sum 15 ms)
        h.now_us += late_us
        h.model.advance(h.now_us)
        sent += of(Telemetry, h.collect())
    assert all(t.device_time_us % 1000 == 0 for t in sent)  # on the absolute 1 ms grid: no drift
    assert len(sent) == 6 and [t.telemetry_seq for t in sent] == list(range(1, 7))
    assert [r.device_time_us for r in h.model.record] == list(range(1000, 15_001, 1000))  # physics every period
    assert sum(dt for _, dt in h.model.plant.steps) == pytest.approx(0.015)  # type: ignore[attr-defined]


def test_idle_device_ticks_in_batches_but_misses_no_period() -> None:
    h = Host(DeviceModel(DoublePlant()))
    h.model.advance(0)
    assert h.model.next_deadline_us() == 1000 + IDLE_BATCH_US  # no host: nothing observable, no wake-ups
    h.wait(200_000)
    assert [r.device_time_us for r in h.model.record] == list(range(1000, 200_001, 1000))
    h.handshake()
    assert h.model.next_deadline_us() == 201_000  # streaming: every deadline exactly
    h.send(Enable())
    h.wait(1_100_000)  # silent host: streaming paused, but ENABLED (then FAULTED) ticks stay exact
    trip = [e for e in h.received if isinstance(e, Event) and e.code == EventCode.WATCHDOG_TRIPPED]
    assert trip and trip[0].device_time_us == 250_000


# ---------------------------------------------------------------- streaming, re-send, reconnect
def test_streaming_pauses_after_1s_of_silence_and_resumes() -> None:
    h = rt_host()
    tl = of(Telemetry, h.wait(1_500_000))
    assert 995 <= len(tl) <= 1001
    assert not of(Telemetry, h.wait(100_000))
    h.send(Ping(3))
    assert len(of(Telemetry, h.wait(10_000))) == 10


def test_lockstep_resends_latest_telemetry_after_200ms() -> None:
    h, t = ls_host()
    assert not of(Telemetry, h.wait(150_000))
    again = of(Telemetry, h.wait(60_000))
    assert again == [t]
    assert h.model.next_deadline_us() == h.now_us - 10_000 + 200_000
    h.wait(900_000)
    assert len(of(Telemetry, h.wait(2_000_000))) == 0  # paused after 1 s of silence


def test_hello_again_resends_latest_telemetry_in_lockstep() -> None:
    h, t = ls_host()
    h.send(Enable())
    t = last_tlm(h.answer(t, (700,) * 6))
    h.enc.seq = 0  # the host reopened the port and restarted its counter
    got = h.send_bytes(b"\x00" + h.enc.encode(Hello()))
    assert of(Info, got) and last_tlm(got) == t
    assert [e.code for e in of(Event, got)] == [EventCode.LINK_RESET]
    assert last_tlm(h.answer(t, (700,) * 6)).telemetry_seq == t.telemetry_seq + 1


def test_fast_telemetry_packing_matches_the_codec() -> None:
    h, t = ls_host()
    h.send(Enable())
    dec_pairs = []
    for i in range(5):
        before = len(h.raw)
        t = last_tlm(h.answer(t, (i * 1000 - 2000,) * 6))
        dec_pairs.append((bytes(h.raw[before:]), t))
    from protocol import Decoder

    for raw, tlm in dec_pairs:
        seq, msg = Decoder(accept="host").feed_with_seq(raw)[-1]
        assert msg == tlm and encode(tlm, seq) == raw


def test_record_keeps_one_row_per_period_and_sinks_it() -> None:
    rows: list[object] = []
    h = Host(DeviceModel(DoublePlant(), record_sink=rows.append))
    h.handshake()
    h.send(Enable())
    h.wait(10_000)
    assert len(h.model.record) == len(rows) == 10
    assert [r.device_time_us for r in h.model.record] == list(range(1000, 10_001, 1000))
    assert {r.state for r in h.model.record} == {int(E)}


# ---------------------------------------------------------------- with the real physics
def _lockstep_bytes(scene: str, seed: int, periods: int = 400) -> bytes:
    from virtual_rhino.physics import Plant
    from virtual_rhino.scene import load_scene

    model = DeviceModel(Plant(load_scene(scene), seed), lockstep=True, seed=seed)
    enc = Encoder()
    host_bytes = [b"\x00" + enc.encode(Hello()) + enc.encode(Enable())]
    host_bytes += [enc.encode(SetVoltages(k + 1, (k * 53 % 8000 - 4000, 1500, -700, 0, 0, 0))) for k in range(periods)]
    out = bytearray()
    for chunk in host_bytes:  # the same host bytes, whatever the device says
        model.receive(chunk, 0)
        out += model.take_output()
    return bytes(out)


def test_lockstep_is_byte_for_byte_reproducible_with_the_real_plant() -> None:
    a = _lockstep_bytes("table", 5)
    assert a == _lockstep_bytes("table", 5)
    assert a != _lockstep_bytes("table", 6)  # the seed reaches the device (noise, surface offset, serial)
    tl = [m for m in Decoder(accept="host").feed(a) if isinstance(m, Telemetry)]
    assert [t.telemetry_seq for t in tl] == list(range(1, 402))
    assert tl[-1].device_time_us == 400_000 and tl[-1].applied_seq == 400


def test_info_comes_from_the_real_plant_tables() -> None:
    from virtual_rhino.physics import Plant

    plant = Plant("free", 0)
    info = DeviceModel(plant).info
    assert info.motors == plant.motor_table() and info.cells == plant.cell_table()
    assert [mo.name for mo in info.motors] == ["elbow", "shoulder", "waist", "wrist", "wristrot", "gripper"]
