"""Round trip of every message with hypothesis-generated field values (SPEC 4)."""

from __future__ import annotations

import pickle
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import (
    MESSAGE_CLASSES,
    TELEMETRY_FIELDS,
    Ack,
    CellInfo,
    Clear,
    Configure,
    Decoder,
    Disable,
    Enable,
    Encoder,
    Event,
    FramingError,
    Hello,
    Info,
    Message,
    MotorInfo,
    Nak,
    PayloadError,
    Ping,
    Pong,
    SetVoltages,
    Stop,
    Telemetry,
    encode,
    unframe,
)

SETTINGS = settings(max_examples=12, deadline=None, derandomize=True, database=None)

u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFF_FFFF)
i16 = st.integers(-0x8000, 0x7FFF)
i32 = st.integers(-0x8000_0000, 0x7FFF_FFFF)


def _name(width: int) -> st.SearchStrategy[str]:
    return st.text(st.characters(min_codepoint=0x21, max_codepoint=0x7E), max_size=width)


pos16 = st.integers(1, 0xFFFF)  # SPEC 6.7 (1.1): rates and the voltage limit are never 0
pos32 = st.integers(1, 0xFFFF_FFFF)  # ... nor the encoder and load-cell scales
motor = st.builds(MotorInfo, _name(8), pos32)
cell = st.builds(CellInfo, _name(6), pos32, u16)


@st.composite
def infos(draw: st.DrawFn) -> Info:
    rates = tuple(draw(st.lists(pos16, min_size=1, max_size=8)))
    motors = tuple(draw(st.lists(motor, min_size=1, max_size=8)))
    room = (248 - 27 - 2 * len(rates) - 12 * len(motors)) // 12
    cells = tuple(draw(st.lists(cell, max_size=min(8, room))))
    return Info(
        draw(u8), draw(u8), draw(u8), draw(u8), (draw(u8), draw(u8), draw(u8)), draw(_name(12)),
        draw(pos16), draw(u16), rates, motors, cells,
    )  # fmt: skip


@st.composite
def telemetries(draw: st.DrawFn) -> Telemetry:
    nm = draw(st.integers(0, 37))
    nc = draw(st.integers(0, (248 - 26 - 6 * nm) // 2))
    return Telemetry(
        draw(u32), draw(u32), draw(u32), draw(u32), draw(u16), draw(u16), draw(u16),
        draw(st.integers(0, 4)), draw(st.integers(0, 3)),  # SPEC 6.7 (1.1): other states and faults are dropped
        tuple(draw(st.lists(i32, min_size=nm, max_size=nm))),
        tuple(draw(st.lists(i16, min_size=nm, max_size=nm))),
        tuple(draw(st.lists(i16, min_size=nc, max_size=nc))),
    )  # fmt: skip


MESSAGE_STRATEGIES: dict[type, st.SearchStrategy[Message]] = {
    Hello: st.builds(Hello, u8, u8),
    Info: infos(),
    Configure: st.builds(Configure, u16, u16),
    Enable: st.just(Enable()),
    Disable: st.just(Disable()),
    SetVoltages: st.builds(SetVoltages, u32, st.lists(i16, min_size=1, max_size=122).map(tuple)),
    Stop: st.just(Stop()),
    Clear: st.just(Clear()),
    Ping: st.builds(Ping, u32),
    Pong: st.builds(Pong, u32, u32),
    Telemetry: telemetries(),
    Ack: st.builds(Ack, u8, u16),
    Nak: st.builds(Nak, u8, u16, u8),
    Event: st.builds(Event, u8, u8, u8, u8, u32, u32),
}


def test_every_message_class_has_a_strategy() -> None:
    assert set(MESSAGE_STRATEGIES) == set(MESSAGE_CLASSES.values())


@pytest.mark.parametrize("cls", list(MESSAGE_STRATEGIES), ids=lambda c: c.__name__)
def test_round_trip(cls: type) -> None:
    @SETTINGS
    @given(MESSAGE_STRATEGIES[cls], u16)
    def check(msg: Message, seq: int) -> None:
        frame = encode(msg, seq)
        assert frame.count(0) == 1 and frame[-1] == 0
        assert len(frame) <= 256
        dec = Decoder("any", track_seq=False)
        assert dec.feed_with_seq(frame) == [(seq, msg)]
        raw = unframe(frame[:-1])
        assert type(msg).unpack(raw[4:]) == msg
        assert raw[4:] == msg.pack()

    check()


@SETTINGS
@given(st.lists(st.sampled_from(list(MESSAGE_STRATEGIES.values())).flatmap(lambda s: s), min_size=1, max_size=20))
def test_encoder_numbers_frames_and_stream_decodes_in_order(msgs: list[Message]) -> None:
    """SPEC 3.2: +1 per frame, wrapping at 2**16; a stream decodes in order."""
    enc = Encoder(seq=0xFFFF - 3)
    stream = b"".join(enc.encode(m) for m in msgs)
    assert enc.seq == (0xFFFF - 3 + len(msgs)) & 0xFFFF
    dec = Decoder("any")
    got = dec.feed_with_seq(stream)
    assert [m for _, m in got] == msgs
    assert [s for s, _ in got] == [(0xFFFF - 3 + i) & 0xFFFF for i in range(len(msgs))]
    assert dec.lost == 0


@SETTINGS
@given(telemetries())
def test_fast_telemetry_equals_and_is_as_immutable_as_a_constructed_one(tlm: Telemetry) -> None:
    """The decoder's zero-copy Telemetry is equal to, and as immutable as, Telemetry(...)."""
    (got,) = Decoder("host").feed(encode(tlm))
    assert type(got) is Telemetry
    assert got == tlm and hash(got) == hash(tlm) and repr(got) == repr(tlm)
    assert got.astuple() == tlm.astuple()
    assert [getattr(got, n) for n in TELEMETRY_FIELDS] == [getattr(tlm, n) for n in TELEMETRY_FIELDS]
    with pytest.raises(AttributeError):
        got.state = 3  # type: ignore[misc]
    with pytest.raises(AttributeError):
        got.extra = 1  # type: ignore[attr-defined]
    assert pickle.loads(pickle.dumps(got)) == tlm
    assert Telemetry.unpack(got.pack()) == tlm


@pytest.mark.parametrize(
    "msg",
    [Ping(-1), Ping(1 << 32), Configure(70000, 1), Ack(256, 0), SetVoltages(0, (40000,)), Hello(-1, 0)],
    ids=repr,
)
def test_encode_refuses_out_of_range_fields(msg: Message) -> None:
    with pytest.raises(PayloadError) as info:
        encode(msg)
    assert info.value.reason == "value"


def test_encode_refuses_oversize_and_mismatched_arrays() -> None:
    with pytest.raises(FramingError):
        encode(SetVoltages(0, (0,) * 123))  # 250 payload bytes > 248 (SPEC 2.2)
    with pytest.raises(PayloadError):
        encode(Telemetry(0, 0, 0, 0, 0, 0, 0, 0, 0, (1, 2), (1,), ()))
    with pytest.raises(PayloadError):
        encode(Info(1, 0, 0, 0, (0, 0, 0), "serial-too-long", 0, 0, (1,), (), ()))
    enc = Encoder(seq=7)
    with pytest.raises(PayloadError):
        enc.encode(Ping(-1))
    assert enc.seq == 7  # a refused message does not use up a sequence number


@given(
    st.integers(0, 0xFFFF),
    st.integers(0, 0xFFFFFFFF),
    st.lists(st.integers(-32768, 32767), min_size=1, max_size=18),
)
def test_set_voltages_fast_path_is_byte_identical(seq: int, tseq: int, mv: list[int]) -> None:
    """Encoder.set_voltages (the host's per-cycle path) equals encoding the message."""
    fast, slow = Encoder(seq=seq), Encoder(seq=seq)
    assert fast.set_voltages(tseq, mv) == slow.encode(SetVoltages(tseq, tuple(mv)))
    assert fast.seq == slow.seq == (seq + 1) & 0xFFFF


def test_set_voltages_fast_path_refuses_out_of_range_millivolts() -> None:
    enc = Encoder()
    with pytest.raises(PayloadError):
        enc.set_voltages(1, [40_000])
    assert enc.seq == 0  # nothing was sent, the sequence number is not used up


@given(st.integers(0, 0xFFFF), st.integers(1, 8), st.integers(0, 8), st.randoms())
def test_telemetry_fast_path_is_byte_identical(seq: int, n_m: int, n_c: int, rnd: Any) -> None:
    tlm = Telemetry(
        device_time_us=rnd.randrange(1 << 32), telemetry_seq=rnd.randrange(1 << 32),
        applied_seq=rnd.randrange(1 << 32), turnaround_us=rnd.randrange(1 << 32), status=rnd.randrange(1 << 16),
        rx_errors=rnd.randrange(1 << 16), limits=rnd.randrange(1 << 16), state=rnd.randrange(5), fault=0,
        encoder_counts=[rnd.randrange(-(1 << 31), 1 << 31) for _ in range(n_m)],
        applied_mv=[rnd.randrange(-32768, 32768) for _ in range(n_m)],
        cell_raw=[rnd.randrange(-32768, 32768) for _ in range(n_c)],
    )  # fmt: skip
    flat = (
        tlm.device_time_us, tlm.telemetry_seq, tlm.applied_seq, tlm.turnaround_us, tlm.status, tlm.rx_errors,
        tlm.limits, tlm.state, tlm.fault, n_m, n_c, *tlm.encoder_counts, *tlm.applied_mv, *tlm.cell_raw,
    )  # fmt: skip
    assert Encoder(seq=seq).telemetry(flat, n_m, n_c) == Encoder(seq=seq).encode(tlm)
