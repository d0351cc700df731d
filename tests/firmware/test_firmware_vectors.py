"""The C codec against the golden vectors (SPEC 7), through ctypes: byte-exact both ways.

Every vector of ``protocol/vectors/messages.json`` is encoded by the C codec from its
fields (``rh_encode``: payload, CRC, COBS, delimiter) and must give ``frame_hex``; its
frame fed byte by byte into the C receiver (``rh_rx_push``) must give the type, seq and
fields back.  ``bad_frames.json`` must be rejected for its reason (and NAK-able ones
reported with their type and seq), and ``sequence.json`` must give each frame's outcome
and the lost count of SPEC 3.2.
"""

from __future__ import annotations

import binascii
import ctypes as C
import json
import os
import random
from pathlib import Path
from typing import Any

import pytest
from cobs import cobs
from fwcore import ACCEPT, REJ_NAMES, RX_FRAME, RX_NONE, RX_REJECTED, Msg, Rx

from protocol import MsgType

VECTORS = Path(os.environ.get("RHINO_VECTORS_DIR") or Path(__file__).resolve().parents[2] / "protocol" / "vectors")
"""The golden vectors of this tree (``RHINO_VECTORS_DIR`` points the tests at another set)."""


def _vectors(name: str) -> list[dict[str, Any]]:
    path = VECTORS / f"{name}.json"
    if not path.exists():  # stale_rule.json and tolerated.json are SPEC 1.1 files
        return []
    doc = json.loads(path.read_text())
    out: list[dict[str, Any]] = doc[doc["kind"]]
    return out


MESSAGES = _vectors("messages")
BAD_FRAMES = _vectors("bad_frames")
SEQUENCES = _vectors("sequence")
STALE_RULE = _vectors("stale_rule")
TOLERATED = _vectors("tolerated")

_SIMPLE = {
    "HELLO": ("hello", ("proto_major", "proto_minor")),
    "CONFIGURE": ("configure", ("telemetry_rate_hz", "watchdog_ms")),
    "PING": ("ping", ("token",)),
    "PONG": ("pong", ("token", "device_time_us")),
    "ACK": ("ack", ("acked_type", "acked_seq")),
    "NAK": ("nak", ("rejected_type", "rejected_seq", "code")),
    "EVENT": ("event", ("code", "severity", "state", "arg", "device_time_us", "value")),
}
_TLM_SCALARS = ("device_time_us", "telemetry_seq", "applied_seq", "turnaround_us", "status", "rx_errors",
                "limits", "state", "fault")  # fmt: skip
_INFO_SCALARS = ("proto_major", "proto_minor", "device_kind", "flags", "voltage_limit_mv", "watchdog_default_ms")


def _hex(s: str) -> bytes:
    return bytes.fromhex(s.replace(" ", ""))


def to_msg(type_name: str, fields: dict[str, Any]) -> Msg:
    """A C message from a vector's fields."""
    m = Msg()
    m.type = int(MsgType[type_name])
    if type_name in _SIMPLE:
        attr, names = _SIMPLE[type_name]
        body = getattr(m.u, attr)
        for n in names:
            setattr(body, n, fields[n])
    elif type_name == "SET_VOLTAGES":
        sv = m.u.set_voltages
        sv.telemetry_seq = fields["telemetry_seq"]
        sv.n = len(fields["voltages_mv"])
        for i, v in enumerate(fields["voltages_mv"]):
            sv.voltages_mv[i] = v
    elif type_name == "TELEMETRY":
        t = m.u.telemetry
        for n in _TLM_SCALARS:
            setattr(t, n, fields[n])
        t.n_motors = len(fields["encoder_counts"])
        t.n_cells = len(fields["cell_raw"])
        for i, v in enumerate(fields["encoder_counts"]):
            t.encoder_counts[i] = v
        for i, v in enumerate(fields["applied_mv"]):
            t.applied_mv[i] = v
        for i, v in enumerate(fields["cell_raw"]):
            t.cell_raw[i] = v
    elif type_name == "INFO":
        f = m.u.info
        for n in _INFO_SCALARS:
            setattr(f, n, fields[n])
        for i, v in enumerate(fields["firmware"]):
            f.firmware[i] = v
        f.serial = fields["serial"].encode("ascii")
        f.n_rates = len(fields["rates_hz"])
        for i, v in enumerate(fields["rates_hz"]):
            f.rates_hz[i] = v
        f.n_motors = len(fields["motors"])
        for i, mo in enumerate(fields["motors"]):
            f.motors[i].name = mo["name"].encode("ascii")
            f.motors[i].counts_per_rad_milli = mo["counts_per_rad_milli"]
        f.n_cells = len(fields["cells"])
        for i, ce in enumerate(fields["cells"]):
            f.cells[i].name = ce["name"].encode("ascii")
            f.cells[i].counts_per_gram_milli = ce["counts_per_gram_milli"]
            f.cells[i].range_g = ce["range_g"]
    return m


def _name(raw: bytes) -> str:
    return raw.split(b"\x00")[0].decode("ascii")


def from_msg(m: Msg) -> tuple[str, dict[str, Any]]:
    """A vector's (type name, fields) from a C message."""
    type_name = MsgType(m.type).name
    if type_name in _SIMPLE:
        attr, names = _SIMPLE[type_name]
        body = getattr(m.u, attr)
        return type_name, {n: getattr(body, n) for n in names}
    if type_name == "SET_VOLTAGES":
        sv = m.u.set_voltages
        return type_name, {"telemetry_seq": sv.telemetry_seq, "voltages_mv": list(sv.voltages_mv[: sv.n])}
    if type_name == "TELEMETRY":
        t = m.u.telemetry
        out = {n: getattr(t, n) for n in _TLM_SCALARS}
        out.update(encoder_counts=list(t.encoder_counts[: t.n_motors]), applied_mv=list(t.applied_mv[: t.n_motors]),
                   cell_raw=list(t.cell_raw[: t.n_cells]))  # fmt: skip
        return type_name, out
    if type_name == "INFO":
        f = m.u.info
        out = {n: getattr(f, n) for n in _INFO_SCALARS}
        out.update(
            firmware=list(f.firmware),
            reserved=f.reserved,
            serial=_name(bytes(f.serial)),  # char[12] read raw: a 12-character serial has no NUL
            rates_hz=list(f.rates_hz[: f.n_rates]),
            motors=[{"name": _name(bytes(x.name)), "counts_per_rad_milli": x.counts_per_rad_milli}
                    for x in f.motors[: f.n_motors]],
            cells=[{"name": _name(bytes(x.name)), "counts_per_gram_milli": x.counts_per_gram_milli,
                    "range_g": x.range_g} for x in f.cells[: f.n_cells]],
        )  # fmt: skip
        return type_name, out
    return type_name, {}


def _feed(lib: C.CDLL, rx: Rx, data: bytes) -> list[tuple[int, int, int, Any]]:
    """Push bytes; return (result, type, seq, decoded-or-reason) per completed frame."""
    out: list[tuple[int, int, int, Any]] = []
    for b in data:
        r = lib.rh_rx_push(C.byref(rx), b)
        if r == RX_FRAME:
            out.append((r, rx.type, rx.seq, from_msg(rx.msg)))
        elif r == RX_REJECTED:
            out.append((r, rx.type, rx.seq, REJ_NAMES[rx.reason]))
    return out


def _new_rx(lib: C.CDLL, accept: str, track_seq: bool) -> Rx:
    rx = Rx()
    lib.rh_rx_init(C.byref(rx), ACCEPT[accept], 1 if track_seq else 0)
    return rx


def test_crc_check_value_and_cobs_against_the_reference(fwlib: C.CDLL) -> None:
    assert fwlib.rh_crc16(b"123456789", 9) == 0x29B1
    rng = random.Random(14)
    cases = [b"", b"\x00", b"\x01" * 254, b"\x01" * 253 + b"\x00", b"\x00" * 254, b"\x01" * 254 + b"\x00"[:0]]
    cases += [rng.randbytes(rng.randint(1, 254)) for _ in range(300)]
    cases += [bytes(rng.choice((0, 0, 1, 255)) for _ in range(rng.randint(1, 254))) for _ in range(300)]
    out = (C.c_uint8 * 300)()
    back = (C.c_uint8 * 300)()
    for data in cases:
        n = fwlib.rh_cobs_encode(data, len(data), out)
        assert bytes(out[:n]) == cobs.encode(data), data.hex()
        assert fwlib.rh_crc16(data, len(data)) == binascii.crc_hqx(data, 0xFFFF)
        k = fwlib.rh_cobs_decode(bytes(out[:n]), n, back)
        assert bytes(back[:k]) == data
    assert fwlib.rh_cobs_decode(b"\x05\x01\x02", 3, back) == -1  # code points past the end (SPEC 2.5)
    ok = C.c_uint8()
    for data in cases:  # the receiver's single pass: unstuff in place and check the CRC on the way
        framed = data + binascii.crc_hqx(data, 0xFFFF).to_bytes(2, "little")
        for payload, want in ((framed, 1), (framed[:-1] + bytes([framed[-1] ^ 0x40]), 0)):
            body = cobs.encode(payload)
            buf = (C.c_uint8 * 300).from_buffer_copy(body.ljust(300, b"\0"))
            k = fwlib.rh_cobs_decode_crc(buf, len(body), C.byref(ok))
            assert bytes(buf[:k]) == payload and ok.value == want, payload.hex()


@pytest.mark.parametrize("vec", MESSAGES, ids=[v["name"] for v in MESSAGES])
def test_message_vector_encodes_byte_exact(fwlib: C.CDLL, vec: dict[str, Any]) -> None:
    msg = to_msg(vec["type"], vec["fields"])
    payload = (C.c_uint8 * 248)()
    n = fwlib.rh_payload_pack(C.byref(msg), payload)
    assert bytes(payload[:n]) == _hex(vec["payload_hex"])
    header, crc = _hex(vec["header_hex"]), _hex(vec["crc_hex"])
    assert fwlib.rh_crc16(header + bytes(payload[:n]), 4 + n).to_bytes(2, "little") == crc
    wire = (C.c_uint8 * 256)()
    w = fwlib.rh_encode(C.byref(msg), vec["seq"], wire)
    assert bytes(wire[:w]) == _hex(vec["frame_hex"])
    assert w == vec["frame_bytes"]


@pytest.mark.parametrize("vec", MESSAGES, ids=[v["name"] for v in MESSAGES])
def test_message_vector_decodes_to_its_fields(fwlib: C.CDLL, vec: dict[str, Any]) -> None:
    rx = _new_rx(fwlib, "any", track_seq=True)
    got = _feed(fwlib, rx, _hex(vec["frame_hex"]))
    assert len(got) == 1
    result, mtype, seq, decoded = got[0]
    assert (result, mtype, seq) == (RX_FRAME, vec["type_code"], vec["seq"])
    assert decoded[0] == vec["type"]
    assert _subset(decoded[1], vec["fields"]) == vec["fields"]
    assert list(rx.rejected) == [0] * len(REJ_NAMES)


def _subset(decoded: dict[str, Any], fields: dict[str, Any]) -> dict[str, Any]:
    """The decoded fields a vector names (INFO's ``reserved`` is implied unless a vector sets it)."""
    assert set(decoded) - set(fields) <= {"reserved"}, set(decoded) ^ set(fields)
    return {k: decoded[k] for k in fields}


@pytest.mark.parametrize("vec", BAD_FRAMES, ids=[v["name"] for v in BAD_FRAMES])
def test_bad_frame_is_rejected_for_its_reason(fwlib: C.CDLL, vec: dict[str, Any]) -> None:
    rx = _new_rx(fwlib, vec["receiver"], track_seq=True)
    if vec.get("info"):  # a host that has seen this INFO checks TELEMETRY counts against it (SPEC 1.1, 6.7)
        info = next(v for v in MESSAGES if v["name"] == vec["info"])["fields"]
        fwlib.rh_rx_expect_counts(C.byref(rx), len(info["motors"]), len(info["cells"]))
    got = _feed(fwlib, rx, _hex(vec["bytes_hex"]))
    counts = dict(zip(REJ_NAMES, rx.rejected, strict=True))
    assert counts == {n: int(n == vec["reason"]) for n in REJ_NAMES}
    if "valid_frame" in vec:  # SPEC 1.1 (5.2): does the rejected frame restart the streaming pause?
        assert rx.valid - len(vec["accepted"]) == int(vec["valid_frame"])
    rejected = [g for g in got if g[0] == RX_REJECTED]
    if vec["nak"] is None:
        assert not rejected
    else:
        assert rejected == [(RX_REJECTED, vec["rejected_type"], vec["rejected_seq"], vec["reason"])]
    accepted = [(MsgType(g[1]).name, g[2], g[3][1]) for g in got if g[0] == RX_FRAME]
    assert [(t, q, _subset(f, a["fields"])) for (t, q, f), a in zip(accepted, vec["accepted"], strict=True)] == [
        (a["type"], a["seq"], a["fields"]) for a in vec["accepted"]
    ]


@pytest.mark.parametrize("vec", SEQUENCES, ids=[v["name"] for v in SEQUENCES])
def test_sequence_vector_outcomes(fwlib: C.CDLL, vec: dict[str, Any]) -> None:
    rx = _new_rx(fwlib, vec["receiver"], track_seq=True)
    for frame in vec["frames"]:
        before = dict(zip(REJ_NAMES, rx.rejected, strict=True))
        got = _feed(fwlib, rx, _hex(frame["frame_hex"]))
        after = dict(zip(REJ_NAMES, rx.rejected, strict=True))
        if frame["outcome"] == "accepted":
            assert [(g[0], g[2]) for g in got] == [(RX_FRAME, frame["seq"])], frame
        else:
            assert got == [], frame
            assert after[frame["outcome"]] == before[frame["outcome"]] + 1, frame
    assert rx.lost == vec["lost"]


def test_receiver_survives_garbage_and_bounds_its_buffer(fwlib: C.CDLL) -> None:
    rx = _new_rx(fwlib, "device", track_seq=False)
    rng = random.Random(9)
    garbage = rng.randbytes(50_000)
    results = _feed(fwlib, rx, garbage)
    assert rx.len <= 255
    total = sum(rx.rejected)
    assert total >= garbage.count(0) - len(results)  # every delimiter ended one counted or reported frame
    ping = _hex(next(v for v in MESSAGES if v["name"] == "ping")["frame_hex"])
    got = _feed(fwlib, rx, b"\x00" + ping)
    assert got[-1][0] == RX_FRAME and got[-1][1] == int(MsgType.PING)
    assert RX_NONE == 0


@pytest.mark.skipif(not STALE_RULE, reason="stale_rule.json is a SPEC 1.1 vector file, not in this tree yet")
@pytest.mark.parametrize("vec", STALE_RULE, ids=[v["name"] for v in STALE_RULE])
def test_stale_rule_vector(fwlib: C.CDLL, vec: dict[str, Any]) -> None:
    got = fwlib.core_command_is_current(vec["telemetry_seq"], vec["anchor"], vec["last"], vec["applied_seq"])
    assert bool(got) == vec["valid"]


@pytest.mark.skipif(not TOLERATED, reason="tolerated.json is a SPEC 1.1 vector file, not in this tree yet")
@pytest.mark.parametrize("vec", TOLERATED, ids=[v["name"] for v in TOLERATED])
def test_tolerated_vector_is_accepted(fwlib: C.CDLL, vec: dict[str, Any]) -> None:
    rx = _new_rx(fwlib, vec["receiver"], track_seq=True)
    got = _feed(fwlib, rx, _hex(vec["bytes_hex"]))
    assert [(g[0], MsgType(g[1]).name, g[2]) for g in got] == [(RX_FRAME, vec["type"], vec["seq"])]
    assert _subset(got[0][3][1], vec["fields"]) == vec["fields"]


def test_stale_rule_wraps(fwlib: C.CDLL) -> None:
    """SPEC 1.1 (4.6): serial-number arithmetic on u32, and seq 0 is never current."""
    top = 0xFFFFFFFF
    assert fwlib.core_command_is_current(1, top, 1, 0)  # sent after the wrap, ENABLE just before it
    assert not fwlib.core_command_is_current(top, 1, 2, 0)  # before the anchor across the wrap
    assert not fwlib.core_command_is_current(0, top, 1, 0)
    assert fwlib.core_command_is_current(5, 3, 6, 4) and not fwlib.core_command_is_current(3, 3, 6, 4)
