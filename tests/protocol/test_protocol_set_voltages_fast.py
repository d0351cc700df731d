"""The decoder's SET_VOLTAGES fast path gives exactly what the general path gives (issue 16).

The general path is :meth:`SetVoltages.unpack` on the payload; the fast path unpacks from the
frame in place.  Every motor count the spec allows, extreme values, bad lengths (CRC-valid, so
they are NAKed with their type and sequence number), byte-at-a-time chunking and a change of
motor count within one feed are compared.
"""

from __future__ import annotations

import random
import struct

import pytest

from protocol import Decoder, SetVoltages, encode
from protocol.decoder import Reject
from protocol.framing import frame
from protocol.messages import PROTOCOL_MAJOR, SET_VOLTAGES_MAX_MOTORS, MsgType, PayloadError

_SV = int(MsgType.SET_VOLTAGES)


def _general(raw_frame_payload: bytes) -> SetVoltages:
    return SetVoltages.unpack(raw_frame_payload)


@pytest.mark.parametrize("n_motors", [1, 2, 5, 6, 7, 64, SET_VOLTAGES_MAX_MOTORS])
def test_fast_path_equals_the_general_path(n_motors: int) -> None:
    rng = random.Random(n_motors)
    dec = Decoder(accept="device")
    for k in range(20):
        mv = tuple(rng.choice((-32768, 32767, 0, rng.randint(-32768, 32767))) for _ in range(n_motors))
        seq = rng.choice((0, 1, 0xFFFFFFFF, rng.getrandbits(32)))
        msg = SetVoltages(seq, mv)
        payload = msg.pack()
        (got,) = dec.feed(encode(msg, k + 1))
        ref = _general(payload)
        assert type(got) is SetVoltages and got == ref == msg
        assert type(got.voltages_mv) is tuple and type(got.telemetry_seq) is int
        assert hash(got) == hash(ref) and got.pack() == payload
    assert dec.rejected_total == 0 and dec.accepted == 20


def test_bad_lengths_are_rejected_as_the_general_path_rejects_them() -> None:
    dec = Decoder(accept="device")
    for k, payload_len in enumerate((0, 3, 4, 5, 7, 2 * SET_VOLTAGES_MAX_MOTORS + 3)):  # the last: odd, 247 bytes
        raw = struct.pack("<BBH", PROTOCOL_MAJOR, _SV, 100 + k) + bytes(range(payload_len))
        with pytest.raises(PayloadError) as info:
            _general(raw[4:])
        assert info.value.reason == "length"
        assert dec.feed(frame(raw)) == []
        assert dec.rejects.pop() == Reject("length", _SV, 100 + k)
    assert dec.rejected["length"] == 6 and dec.accepted == 0


def test_chunking_and_a_change_of_motor_count_in_one_feed() -> None:
    msgs = [SetVoltages(i, tuple(range(-i, -i + n))) for i, n in enumerate((6, 6, 3, 6, 1, 1, 6), start=1)]
    stream = b"".join(encode(m, i) for i, m in enumerate(msgs, start=1))
    whole = Decoder(accept="device").feed_with_seq(stream)
    dec = Decoder(accept="device")
    bytewise = [x for b in stream for x in dec.feed_with_seq(bytes([b]))]
    assert whole == bytewise == list(enumerate(msgs, start=1))


def test_the_host_side_never_takes_the_device_path() -> None:
    dec = Decoder(accept="host")
    assert dec.feed(encode(SetVoltages(1, (1, 2, 3)), 1)) == []
    assert dec.rejects.pop() == Reject("direction", _SV, 1)
