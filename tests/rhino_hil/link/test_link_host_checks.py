"""SPEC 1.1 section 6.7 on the host: layouts that decode but make no sense, fed from the golden vectors.

Each ``range``/``layout`` bad-frame vector gets a clear error or is dropped and counted, never
acted on; each ``tolerated`` vector is accepted.  The device is a scripted pty peer.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from linkpeer import PtyPeer, answer_info, make_info, make_telemetry

from protocol import Hello, Message, MsgType, Nak, Telemetry
from protocol.golden import load_vectors, message_from_fields
from rhino_hil.errors import HandshakeError, NakError
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport

BAD = {v["name"]: v for v in load_vectors("bad_frames")}
TOLERATED = {v["name"]: v for v in load_vectors("tolerated")}
INFO_RANGE = [n for n, v in BAD.items() if v["reason"] == "range" and n.startswith("info_")]


def _bytes(vec: dict[str, Any]) -> bytes:
    return bytes.fromhex(vec["bytes_hex"])


def _answer_hello_with(data: bytes) -> Any:
    def respond(peer: PtyPeer, seq: int, msg: Message) -> None:
        if isinstance(msg, Hello):
            peer.send_raw(data)

    return respond


@pytest.mark.parametrize("name", INFO_RANGE)
def test_an_info_that_makes_no_sense_fails_the_handshake_naming_the_field(name: str) -> None:
    peer = PtyPeer(_answer_hello_with(_bytes(BAD[name])))
    try:
        with Session(open_transport(peer.path)) as s, pytest.raises(HandshakeError) as err:
            s.handshake(timeout_s=0.2, attempts=1)
        assert "makes no sense" in str(err.value)
        assert s.decoder.rejected["range"] == 1 and s.device is None
    finally:
        peer.close()
    field = {"info_no_rates": "n_rates", "info_zero_rate": "rate of 0", "info_no_motors": "n_motors is 0",
             "info_nine_motors": "more than 8", "info_zero_limit": "voltage_limit_mv",
             "info_zero_scale": "counts_per_rad_milli"}[name]  # fmt: skip
    assert field in str(err.value)


def test_telemetry_of_another_layout_or_out_of_range_is_dropped_not_acted_on(peer: PtyPeer) -> None:
    with Session(open_transport(peer.path)) as s:
        s.handshake()  # six motors, six cells
        one_motor = Telemetry(1000, 1, 0, 0, 1, 0, 0, 1, 0, (5,), (0,), ())
        peer.send(one_motor)
        peer.send_raw(_bytes(BAD["telemetry_bad_state"]) + _bytes(BAD["telemetry_bad_fault"]))
        assert s.read_telemetry(0.2) is None
        assert {k: v for k, v in s.decoder.rejected.items() if v} == {"layout": 1, "range": 2}
        assert "6 motors, 6 cells" in s.decoder.last_problem or "fault 9" in s.decoder.last_problem
        peer.send(make_telemetry(2))
        good = s.read_telemetry(1.0)
    assert good is not None and good.telemetry.telemetry_seq == 2


def test_a_new_handshake_expects_the_new_infos_counts() -> None:
    info = make_info()
    small = dataclasses.replace(info, motors=info.motors[:2], cells=())
    peer = PtyPeer(answer_info(small))
    try:
        with Session(open_transport(peer.path)) as s:
            s.handshake()
            peer.send(make_telemetry(1))  # six motors: not this device any more
            assert s.read_telemetry(0.2) is None and s.decoder.rejected["layout"] == 1
            peer.send(Telemetry(2000, 2, 0, 0, 1, 0, 0, 1, 0, (1, 2), (0, 0), ()))
            got = s.read_telemetry(1.0)
    finally:
        peer.close()
    assert got is not None and got.telemetry.encoder_counts == (1, 2)


def test_reserved_bits_and_an_unknown_kind_in_info_are_accepted() -> None:
    for name in ("info_reserved_set", "info_unknown_kind"):
        peer = PtyPeer(_answer_hello_with(_bytes(TOLERATED[name])))
        try:
            with Session(open_transport(peer.path)) as s:
                dev = s.handshake(timeout_s=1.0, attempts=1)
        finally:
            peer.close()
        assert dev.n_motors == 6 and dev.lockstep  # flags bit 0 read, reserved bits ignored
        assert dev.kind.name == ("VIRTUAL" if name == "info_reserved_set" else "BOARD")


def test_reserved_status_bits_unknown_events_and_nak_codes_are_accepted() -> None:
    def respond(peer: PtyPeer, seq: int, msg: Message) -> None:
        if isinstance(msg, Hello):
            peer.send(make_info())
        elif msg.TYPE == MsgType.ENABLE:
            peer.send(Nak(int(MsgType.ENABLE), seq, 9))

    peer = PtyPeer(respond)
    try:
        with Session(open_transport(peer.path)) as s:
            s.handshake()
            for name in ("telemetry_status_reserved", "event_unknown_code"):  # the vectors' fields, our header seq
                vec = TOLERATED[name]
                peer.send(message_from_fields(vec["type"], vec["fields"]))
            tlm = s.read_telemetry(1.0)
            s.read_telemetry(0.1)
            with pytest.raises(NakError) as err:
                s.enable()
            events = list(s.events)
    finally:
        peer.close()
    assert tlm is not None and tlm.telemetry.status == 0x8001
    assert [(e.code, e.severity) for e in events] == [(42, 3)]
    assert err.value.code == 9 and "NAK 9" in str(err.value)
