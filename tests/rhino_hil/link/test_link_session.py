"""Session against hand-made frames on a raw pty, and against the real virtual device."""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pytest
from cobs import cobs
from linkpeer import PtyPeer, answer_info, make_info, make_telemetry

from protocol import Hello, Message, MsgType, Nak, NakCode, SetVoltages, encode, frame
from rhino_hil.errors import HandshakeError, NakError, TransportError, VersionMismatchError
from rhino_hil.link.session import Session, link_timeout_s
from rhino_hil.link.transport import ReopenAction, SpawnTransport, open_transport


def _session(peer: PtyPeer) -> Session:
    return Session(open_transport(peer.path))


def test_handshake_parses_info_into_a_device_description(peer: PtyPeer) -> None:
    with _session(peer) as s:
        dev = s.handshake()
    assert dev.joint_names == ("elbow", "shoulder", "waist", "wrist", "wristrot", "gripper")
    assert dev.counts_per_rad[0] == pytest.approx(500.4)
    assert dev.counts_per_gram.tolist() == [40.0, 40.0, 10.0, 40.0, 40.0, 10.0]
    assert dev.cell_range_g.tolist() == [500, 500, 2000, 500, 500, 2000]
    assert (dev.serial, dev.firmware, dev.voltage_limit_mv) == ("TEST-0001", (1, 2, 3), 12_000)
    assert s.rate_hz == 1000  # SPEC 5.2: the highest rate until CONFIGURE
    assert peer.received[0][1].TYPE == MsgType.HELLO
    assert peer.decoder.rejected["empty"] == 1  # the single 0x00 sent before the first frame (SPEC 2.4)


def test_version_nak_is_refused_with_a_clear_error() -> None:
    def nak(p: PtyPeer, seq: int, msg: Message) -> None:
        p.send(Nak(int(msg.TYPE), seq, int(NakCode.BAD_VERSION)))

    peer = PtyPeer(nak)
    try:
        with _session(peer) as s, pytest.raises(VersionMismatchError, match="BAD_VERSION"):
            s.handshake(timeout_s=0.3)
    finally:
        peer.close()


def test_info_of_another_major_version_is_refused(peer: PtyPeer) -> None:
    peer.respond = answer_info(make_info(proto_major=2))
    with _session(peer) as s, pytest.raises(VersionMismatchError, match=r"protocol 2\.0"):
        s.handshake()


def test_frames_with_another_version_byte_are_refused_not_acted_on(peer: PtyPeer) -> None:
    info = encode(make_info(), 0)
    raw = bytearray(info)

    def v2(p: PtyPeer, seq: int, msg: Message) -> None:  # a v2 device: same layout, version byte 2
        body = bytearray(cobs.decode(bytes(raw[:-1])))[:-2]
        body[0] = 2
        p.send_raw(frame(bytes(body)))

    peer.respond = v2
    with _session(peer) as s, pytest.raises(VersionMismatchError, match="version byte"):
        s.handshake(timeout_s=0.1, attempts=2)
    assert s.device is None


def test_no_answer_is_a_handshake_error() -> None:
    peer = PtyPeer(lambda p, seq, msg: None)
    try:
        with _session(peer) as s, pytest.raises(HandshakeError, match="no INFO after 2 HELLO"):
            s.handshake(timeout_s=0.05, attempts=2)
    finally:
        peer.close()


NOISE = b"\x13\x37garbage\x00"
"""Line noise ending in a delimiter: not valid COBS (the code byte promises 18 bytes)."""


def _bad_crc_frame() -> bytes:
    raw = bytearray(cobs.decode(encode(make_telemetry(99), 99)[:-1]))
    raw[8] ^= 0x04  # one payload bit flipped after the CRC was computed
    return cobs.encode(bytes(raw)) + b"\x00"


def test_garbage_before_and_between_frames_is_dropped_and_counted(peer: PtyPeer) -> None:
    before = NOISE + _bad_crc_frame() + b"\x41" * 300 + b"\x00" + b"\x00"  # noise, bad CRC, oversize, empty
    peer.respond = answer_info(garbage=before)
    with _session(peer) as s:
        s.handshake()
        for seq in range(1, 6):
            peer.send_raw(_bad_crc_frame() + NOISE)
            peer.send(make_telemetry(seq))
        got = [s.read_telemetry(1.0) for _ in range(5)]
        rejected = {k: v for k, v in s.decoder.rejected.items() if v}
    assert [g.telemetry.telemetry_seq for g in got if g is not None] == [1, 2, 3, 4, 5]
    assert rejected == {"cobs": 6, "crc": 6, "oversize": 1, "empty": 1}


def test_device_time_is_unwrapped_across_2_to_the_32(peer: PtyPeer) -> None:
    with _session(peer) as s:
        s.handshake()
        start = 2**32 - 1500
        for i in range(4):
            peer.send(make_telemetry(i + 1, t_us=start + 1000 * i))
        times = [s.read_telemetry(1.0) for _ in range(4)]
    t_s = [t.t_s for t in times if t is not None]
    assert np.diff(t_s) == pytest.approx([1e-3] * 3)
    assert t_s[-1] == pytest.approx((start + 3000) * 1e-6)


def test_send_voltages_rounds_to_mv_and_clamps_to_the_device_limit(peer: PtyPeer) -> None:
    with _session(peer) as s:
        s.handshake()
        s.send_voltages(7, np.array([1.2346, -20.0, 20.0, math.nan, 0.0, -0.0004]))
        s.send_voltages(8, [0.5] * 6)
        sv = peer.wait_for(MsgType.SET_VOLTAGES, 2)
        stats = s.statistics()
        with pytest.raises(ValueError, match="6 motors"):
            s.send_voltages(9, [0.0] * 5)
    assert sv[0] == SetVoltages(7, (1235, -12000, 12000, 0, 0, 0))
    assert sv[1] == SetVoltages(8, (500,) * 6)
    assert (stats["commands"], stats["clamped_commands"], stats["nan_commands"]) == (2, 1, 1)


def test_statistics_count_rtt_turnaround_late_and_missed(peer: PtyPeer) -> None:
    with _session(peer) as s:
        s.handshake()
        peer.send(make_telemetry(1))
        first = s.read_telemetry(1.0)
        assert first is not None
        s.send_voltages(1, [0.1] * 6)
        peer.wait_for(MsgType.SET_VOLTAGES)
        peer.send(make_telemetry(2, applied_seq=1, turnaround_us=123))
        peer.send(make_telemetry(3, applied_seq=1, status=0x0009))  # CMD_LATE: nothing answered 2
        peer.send(make_telemetry(6, applied_seq=1))  # 4 and 5 never arrived
        last = s.read_telemetry(1.0, latest=True)
        while s.stats.telemetry < 4:
            s.read_telemetry(0.2)
        st = s.statistics()
    assert last is not None
    assert st["turnaround_us"]["n"] == 1 and st["turnaround_us"]["p50"] == 123
    assert st["rtt_us"]["n"] == 1 and st["rtt_us"]["p50"] > 0
    assert (st["late"], st["missed"], st["enabled_cycles"]) == (1, 2, 4)
    assert st["rejected_total"] == 0


def test_a_refused_command_raises_nak_error(peer: PtyPeer) -> None:
    def refuse_enable(p: PtyPeer, seq: int, msg: Message) -> None:
        if msg.TYPE == MsgType.ENABLE:
            p.send(Nak(int(msg.TYPE), seq, int(NakCode.BAD_STATE)))
        else:
            answer_info()(p, seq, msg)

    peer.respond = refuse_enable
    with _session(peer) as s:
        s.handshake()
        s.configure(500)
        with pytest.raises(NakError, match="BAD_STATE") as info:
            s.enable()
        with pytest.raises(ValueError, match="not a rate"):
            s.configure(333)
    assert info.value.code == NakCode.BAD_STATE
    assert (s.rate_hz, s.watchdog_ms, s.link_timeout_s) == (500, 50, link_timeout_s(500))
    assert link_timeout_s(1000) == 0.020 and link_timeout_s(100) == pytest.approx(0.05)


def test_handshake_configure_enable_against_the_pty_device_and_restart() -> None:
    t = open_transport("spawn:?scene=free&seed=3&lockstep=1")
    assert isinstance(t, SpawnTransport) and t.pty_path.startswith("/dev/")
    with Session(t) as s:
        first = t.process
        assert first is not None and first.poll() is None
        dev = s.handshake()
        assert dev.lockstep and dev.kind.name == "VIRTUAL" and dev.n_motors == 6
        assert s.ping().rtt_s < 1.0
        s.configure(500)
        s.enable()
        applied = []
        for _ in range(20):
            sample = s.read_telemetry(1.0)
            assert sample is not None
            applied.append(sample.telemetry.applied_mv[0])
            s.send_voltages(sample.telemetry.telemetry_seq, [0.25] * 6)
        assert applied[-1] == 250 and s.stats.late == 0
        # The device process dies: the transport notices and reopen() starts a new one.
        os.kill(first.pid, signal.SIGKILL)
        first.wait(5.0)
        with pytest.raises(TransportError):
            for _ in range(5):
                s.read_telemetry(0.2)
        assert not t.is_open
        reopened = t.reopen()
        assert reopened.action is ReopenAction.RESTARTED and reopened.restarted
        assert reopened.detail.startswith("restarted virtual-rhino") and t.starts == 2
        assert s.handshake().lockstep
        second = t.process
    assert second is not None and second.poll() is not None  # closing the session stopped the device
    s.close()  # idempotent


def test_hello_is_only_what_the_host_sends_first(peer: PtyPeer) -> None:
    with _session(peer) as s:
        s.handshake()
    assert peer.received[0][1] == Hello()
