"""Transports: URL forms, a serial port on a pty, hang-up detection, the spy log, spawn and sim."""

from __future__ import annotations

import io
import os

import pytest
from linkpeer import PtyPeer

from protocol import Hello, encode
from rhino_hil.errors import TransportError
from rhino_hil.link.session import Session
from rhino_hil.link.transport import SerialTransport, SpyTransport, open_transport


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("foo://bar", "not a transport URL"),
        ("spawn:?colour=red", "unknown option 'colour'"),
        ("/dev/ttyUSB0?parity=E", "unknown serial option"),
        ("serial:///dev/ttyACM0?baud=fast", "baud must be an integer"),
        ("/nonexistent/rhino", "cannot open serial port /nonexistent/rhino"),
        ("sim:?colour=red", "unknown option"),
    ],
)
def test_bad_urls_raise_transport_errors_that_say_why(url: str, message: str) -> None:
    with pytest.raises(TransportError, match=message):
        open_transport(url)


def test_serial_path_round_trip_and_hangup(peer: PtyPeer) -> None:
    peer.respond = lambda p, seq, msg: p.send_raw(b"pong\x00")
    t = open_transport(f"serial://{peer.path}?baud=1000000")
    assert isinstance(t, SerialTransport) and t.is_open and t.fileno() is not None
    assert t.low_latency.startswith("not supported")  # ptys have no ASYNC_LOW_LATENCY; a FTDI port would
    assert t.read(100, 0.0) == b""  # empty raw tty: nothing, and not mistaken for a hang-up
    t.write(encode(Hello(), 0))
    assert t.read(100, 1.0) == b"pong\x00"
    peer.close()  # the device goes away
    with pytest.raises(TransportError, match=r"hung up|failed"):
        for _ in range(3):
            t.read(100, 0.5)
    assert not t.is_open
    with pytest.raises(TransportError, match="cannot open"):
        t.reopen()  # the pty is gone for good
    t.close()
    t.close()  # idempotent


def test_spy_logs_hex_and_decoded_frames(peer: PtyPeer, tmp_path: pytest.TempPathFactory) -> None:
    log = io.StringIO()
    with SpyTransport(open_transport(peer.path), log) as spy, Session(spy) as s:
        s.handshake()
    text = log.getvalue()
    assert " TX 00" in text  # the leading delimiter
    assert "TX # HELLO seq=0" in text and "RX # INFO seq=0" in text
    path = os.path.join(str(tmp_path), "spy.log")
    with open_transport(f"spy:{peer.path}?spy_file={path}") as spy2:
        spy2.write(b"\x01\x02\x00")
    with open(path, encoding="utf-8") as f:
        assert "TX 01 02 00" in f.read()


def test_sim_transport_speaks_the_same_protocol() -> None:
    with Session(open_transport("sim:?scene=free&seed=1&lockstep=1")) as s:
        dev = s.handshake()
        s.enable()
        before = s.read_telemetry(1.0)  # sent before the ENABLE was acted on (DISABLED)
        assert before is not None and before.telemetry.state == 1
        s.send_voltages(before.telemetry.telemetry_seq, [1.0] * dev.n_motors)  # SPEC 1.1 4.6/5.5: ticks only
        sample = s.read_telemetry(1.0)
        assert sample is not None and sample.telemetry.state == 2 and sample.telemetry.applied_mv == (0,) * 6
        s.send_voltages(sample.telemetry.telemetry_seq, [1.0] * dev.n_motors)
        nxt = s.read_telemetry(1.0)
    assert nxt is not None and nxt.telemetry.applied_mv == (1000,) * 6
    assert nxt.t_s > sample.t_s > before.t_s
