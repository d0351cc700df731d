"""One check per section of protocol/SPEC.md that fails if the codec disagrees with the text.

The layout tables, the type table, the status-bit table and the reject-reason table are read
from SPEC.md itself, so an edit to either side without the other fails here.
"""

from __future__ import annotations

import random
import re
import struct
from typing import Any

import pytest

from protocol import (
    CRC_CHECK_VALUE,
    DEVICE_TO_HOST,
    HOST_TO_DEVICE,
    MAX_ENCODED_SIZE,
    MAX_PAYLOAD_SIZE,
    MESSAGE_CLASSES,
    REJECT_REASONS,
    Decoder,
    DeviceState,
    EventCode,
    Fault,
    FramingError,
    Hello,
    Info,
    Message,
    MsgType,
    NakCode,
    Ping,
    Pong,
    SetVoltages,
    Status,
    Telemetry,
    crc16,
    encode,
    frame,
    message_fields,
    unframe,
)
from protocol.framing import CRC_RESIDUES, MAX_RAW_SIZE, MIN_RAW_SIZE, crc_ok
from protocol.golden import SPEC_PATH, _link_frames, load_vectors, message_from_fields

SPEC = SPEC_PATH.read_text(encoding="utf-8")
TYPE_SIZE = {"u8": "B", "u16": "H", "u32": "I", "i16": "h", "i32": "i"}


def _table(anchor: str) -> list[list[str]]:
    """Data rows (cells stripped) of a markdown table in SPEC.md.

    ``anchor`` is either the table's heading line (starting with ``|``) or a marker such as
    ``<!-- layout: INFO -->``, in which case the first table after it is read.
    """
    lines = SPEC[SPEC.index(anchor) :].split("\n")
    if not anchor.startswith("|"):
        lines = lines[1:]
        while not lines[0].startswith("|"):
            lines = lines[1:]
    rows = []
    for line in lines:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    assert set("".join(rows[1])) <= set("-"), anchor
    return rows[2:]


def _section(number: str) -> str:
    m = re.search(rf"^{re.escape(number)} .*?(?=^\d\.\d+ |^## )", SPEC, re.M | re.S)
    assert m, number
    return m.group(0)


# --- 1 Link ------------------------------------------------------------------
def test_1_link_budget_uses_the_real_frame_sizes() -> None:
    """Issue 2: TELEMETRY with 6 motors and 6 cells is 82 bytes on the wire; the table says so."""
    tlm, sv = _link_frames()
    assert (tlm, sv) == (82, 24)
    assert f"TELEMETRY is **{tlm} bytes**" in SPEC and f"SET_VOLTAGES **{sv} bytes**" in SPEC
    rows = {r[0]: r for r in _table("<!-- golden:rates -->")}
    # 1 kHz at 1 Mbaud: 82 % of the link, but TELEMETRY + SET_VOLTAGES take 1060 us > 1000 us.
    assert rows["1000"][4:6] == ["82 %", "late"]
    assert rows["100"][2:4] == ["71 %", "yes"] and rows["200"][3] == "**no**"


# --- 2 Framing ---------------------------------------------------------------
def test_2_1_frame_has_one_delimiter_at_the_end() -> None:
    for vec in load_vectors("messages"):
        data = bytes.fromhex(vec["frame_hex"])
        assert data.index(0) == len(data) - 1


def test_2_2_maximum_sizes() -> None:
    assert "at most 254 bytes (payload <= 248)" in _section("2.2")
    assert (MAX_RAW_SIZE, MAX_PAYLOAD_SIZE, MAX_ENCODED_SIZE, MIN_RAW_SIZE) == (254, 248, 255, 6)
    biggest = encode(SetVoltages(0, (1,) * 122))
    assert len(biggest) == 256  # 255-byte body + delimiter, accepted
    assert Decoder("device").feed(biggest) == [SetVoltages(0, (1,) * 122)]
    with pytest.raises(FramingError):
        frame(bytes(253))  # 253 + CRC = 255 > 254
    dec = Decoder("device")
    assert dec.feed(b"\x01" * 256 + b"\x00" + encode(Ping(1))) == [Ping(1)]
    assert dec.rejected["oversize"] == 1
    dec.feed(b"\x01" * 255)
    assert dec.buffered == 255
    dec.feed(b"\x01")
    assert dec.buffered == 0 and dec.rejected["oversize"] == 2


def _crc_reference(data: bytes) -> int:
    """The bitwise C reference of SPEC 2.7, transcribed."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_2_3_crc_parameters_check_value_and_byte_order() -> None:
    assert "check 0x29B1" in _section("2.3")
    assert crc16(b"123456789") == CRC_CHECK_VALUE == 0x29B1 == _crc_reference(b"123456789")
    rnd = random.Random(3)
    for _ in range(200):
        data = rnd.randbytes(rnd.randrange(64))
        assert crc16(data) == _crc_reference(data)
        assert crc_ok(data + crc16(data).to_bytes(2, "little"))
        assert not crc_ok(data + (crc16(data) ^ (1 << rnd.randrange(16))).to_bytes(2, "little"))
    wire = encode(Ping(0x04030201), 5)
    raw = unframe(wire[:-1])
    assert raw == b"\x01\x08\x05\x00\x01\x02\x03\x04"  # little-endian seq and token
    assert wire[-3:-1] == crc16(raw).to_bytes(2, "little")  # CRC last, low byte first
    assert len(CRC_RESIDUES) == 256


def test_2_4_short_and_empty_frames_are_dropped_and_counted() -> None:
    dec = Decoder("device")
    stuffed_short = [bytes([n + 1]) + b"\x01" * n + b"\x00" for n in range(1, 6)]
    assert dec.feed(b"\x00" + b"".join(stuffed_short)) == []
    assert dec.rejected["empty"] == 1 and dec.rejected["short"] == 5
    assert list(dec.rejects) == []  # never answered


def _cobs_from_spec(data: bytes) -> bytes:
    """COBS encoding exactly as SPEC 2.5 words it."""
    out, block, after_ff = bytearray(), bytearray(), False
    for b in data:
        after_ff = False
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += b"\xff" + block
                block, after_ff = bytearray(), True
    if not after_ff:
        out += bytes([len(block) + 1]) + block  # the last block, unless empty right after 0xFF
    return bytes(out)


def test_2_5_cobs_as_specified() -> None:
    rnd = random.Random(5)
    for _ in range(300):
        data = bytes(rnd.choice((0, 0, 1, 0xFF, rnd.randrange(256))) for _ in range(rnd.randrange(253)))
        raw = data + crc16(data).to_bytes(2, "little")
        body = frame(data)[:-1]
        assert body == _cobs_from_spec(raw)
        assert len(body) == len(raw) + 1  # exactly one byte of overhead
    assert frame(b"\x11" * 252)[:-1] == _cobs_from_spec(b"\x11" * 252 + crc16(b"\x11" * 252).to_bytes(2, "little"))


def test_2_6_resync_at_the_next_delimiter() -> None:
    """Garbage, then a delimiter, then a frame: the frame decodes (full coverage in test_protocol_stream)."""
    dec = Decoder("device")
    assert dec.feed(b"\x13\x37\xff" + b"\x00" + encode(Ping(9))) == [Ping(9)]


# --- 3 Header ----------------------------------------------------------------
def _check_layout(rows: list[list[str]], raw: bytes, values: dict[str, Any], counts: dict[str, int]) -> None:
    """Every row's bytes hold the named value; the rows cover ``raw`` exactly once."""
    covered = bytearray(len(raw))
    for offset, typ, field, *_ in rows:
        name = field.strip("`")
        m = re.fullmatch(r"(\w+)(?:\[(\w)\])?(?:\.(\w+))?", name)
        assert m, name
        base, index, member = m.groups()
        items: list[tuple[int, Any]]
        if index == "i":
            items = [(i, getattr(v, member) if member else v) for i, v in enumerate(values[base])]
        elif index is not None:
            items = [(0, values[base][int(index)])]
        else:
            items = [(0, values[name])]
        for i, expected in items:
            expr = re.sub(r"(\d)([A-Za-z])", r"\1*\2", offset)
            assert re.fullmatch(r"[\d\sRMCi+*]+", expr), offset
            off = eval(expr, {"__builtins__": {}}, {**counts, "i": i})  # a tiny checked expression
            if typ.startswith("char["):
                width = int(typ[5:-1])
                got: Any = raw[off : off + width].rstrip(b"\x00").decode("ascii")
            else:
                width = struct.calcsize("<" + TYPE_SIZE[typ])
                (got,) = struct.unpack_from("<" + TYPE_SIZE[typ], raw, off)
            assert got == expected, (name, i, offset)
            for k in range(off, off + width):
                assert not covered[k], (name, k)
                covered[k] = 1
    assert all(covered), f"bytes not described: {[k for k, c in enumerate(covered) if not c]}"


def test_3_1_header_layout_and_type_ranges() -> None:
    raw = unframe(encode(Ping(7), 0xBEEF)[:-1])
    _check_layout(_table("<!-- layout: HEADER -->"), raw[:4], {"version": 1, "type": 0x08, "seq": 0xBEEF}, {})
    assert {t for t in MsgType if t < 0x80} == HOST_TO_DEVICE
    assert {t for t in MsgType if t >= 0x80} == DEVICE_TO_HOST
    assert set(MESSAGE_CLASSES) == HOST_TO_DEVICE | DEVICE_TO_HOST


def test_3_2_sequence_rules() -> None:
    def outcome(dec: Decoder, seq: int, msg: Message | None = None) -> str:
        msg = Ping(0) if msg is None else msg
        before = dict(dec.rejected)
        if dec.feed(encode(msg, seq)):
            return "ok"
        return next(k for k in dec.rejected if dec.rejected[k] != before[k])

    dec = Decoder("device")
    assert [outcome(dec, s) for s in (10, 13, 13, 12, 14)] == ["ok", "ok", "duplicate", "stale", "ok"]
    assert dec.lost == 2  # 11 and 12 were counted lost at 13; 12 arriving late does not undo that
    assert [outcome(dec, s) for s in (14 + 32767, (14 + 32767 + 32768) & 0xFFFF)] == ["ok", "stale"]
    # Re-anchor: 16 consecutive stale frames are dropped, the 17th is accepted.
    dec = Decoder("device")
    outcome(dec, 5000)
    results = [outcome(dec, s) for s in range(18)]
    assert results == ["stale"] * 16 + ["ok", "ok"]
    # HELLO (to a device) and INFO (to a host) reset the expectation.
    dec = Decoder("device")
    assert [outcome(dec, 900), outcome(dec, 3, Hello()), outcome(dec, 4)] == ["ok", "ok", "ok"]
    info = message_from_fields("INFO", load_vectors("messages")[2]["fields"])
    host = Decoder("host")
    assert [outcome(host, 900, Pong(0, 0)), outcome(host, 0, info), outcome(host, 1, Pong(0, 0))] == ["ok"] * 3
    # A NAKed frame does not move the anchor (SPEC 3.3).
    dec = Decoder("device")
    outcome(dec, 100)
    dec.feed(encode(Telemetry(0, 0, 0, 0, 0, 0, 0, 0, 0, (), (), ()), 500))  # direction reject
    assert outcome(dec, 101) == "ok" and dec.lost == 0


# --- 4 Messages --------------------------------------------------------------
def test_4_0_type_table_matches_the_catalogue() -> None:
    rows = _table("<!-- types -->")
    assert [(r[0], int(r[1], 16)) for r in rows] == [(t.name, int(t)) for t in MsgType]
    assert "Types: " + ", ".join(f"{t.name} 0x{t:02X}" for t in MsgType) + "." in " ".join(SPEC.split())
    for name, _code, direction, size, _ in rows:
        assert (direction == "host to device") == (MsgType[name] < 0x80)
        vec = next(v for v in load_vectors("messages") if v["type"] == name)
        msg = message_from_fields(name, vec["fields"])
        counts = _counts(msg)
        expr = re.sub(r"(\d)([A-Za-z])", r"\1*\2", size)
        assert eval(expr, {"__builtins__": {}}, counts) == len(msg.pack()), name


def _counts(msg: Message) -> dict[str, int]:
    if isinstance(msg, Info):
        return {"R": len(msg.rates_hz), "M": len(msg.motors), "C": len(msg.cells)}
    if isinstance(msg, Telemetry):
        return {"M": len(msg.encoder_counts), "C": len(msg.cell_raw)}
    if isinstance(msg, SetVoltages):
        return {"M": len(msg.voltages_mv)}
    return {}


def _values(msg: Message) -> dict[str, Any]:
    values: dict[str, Any] = {k: getattr(msg, k) for k in message_fields(msg)}
    values["reserved"] = 0
    c = _counts(msg)
    values.update(n_rates=c.get("R"), n_motors=c.get("M"), n_cells=c.get("C"))
    return values


@pytest.mark.parametrize("vec", load_vectors("messages"), ids=lambda v: v["name"])
def test_4_layout_tables_match_the_codec(vec: dict[str, Any]) -> None:
    """4.1-4.13: offsets, types and field names of every layout table, on every vector."""
    msg = message_from_fields(vec["type"], vec["fields"])
    marker = f"<!-- layout: {vec['type']} -->"
    assert marker in SPEC
    payload = msg.pack()
    empty = "Payload: empty (0 bytes). "
    if SPEC[SPEC.index(marker) - len(empty) : SPEC.index(marker)] == empty:
        assert payload == b""
        return
    _check_layout(_table(marker), payload, _values(msg), _counts(msg))


@pytest.mark.parametrize("name", ["HELLO", "CONFIGURE", "PING", "PONG", "ACK", "NAK", "EVENT", "ENABLE", "STOP"])
def test_4_fixed_payload_sizes_are_exact(name: str) -> None:
    """A byte more or less is BAD_LENGTH (SPEC 4.0, 6.2)."""
    vec = next(v for v in load_vectors("messages") if v["type"] == name)
    payload = bytes.fromhex(vec["payload_hex"])
    for bad in (payload + b"\x00", payload[:-1]):
        if bad == payload:
            continue
        raw = bytes([1, MsgType[name]]) + b"\x00\x00" + bad
        dec = Decoder("any")
        assert dec.feed(frame(raw)) == []
        assert dec.rejected["length"] == 1


def test_4_10_status_bits_and_4_12_nak_codes_and_4_13_events() -> None:
    rows = _table("<!-- status -->")
    assert {r[1]: int(r[0], 16) for r in rows} == {f.name: int(f) for f in Status if f}
    tlm = _section("4.10")
    for f in Status:
        if f:
            assert f"0x{int(f):04X} {f.name}" in " ".join(tlm.split())
    nak = _section("6.2")
    for code in NakCode:
        assert f"{code.name} {int(code)}" in " ".join(nak.split())
    events = {int(r[0]): r[1] for r in _table("| Code | Name | Severity")}
    assert events == {int(c): c.name for c in EventCode}
    assert "0 none, 1 WATCHDOG, 2 STALL, 3 INTERNAL" in SPEC
    assert [f.name for f in Fault] == ["NONE", "WATCHDOG", "STALL", "INTERNAL"]


# --- 5 Device behaviour --------------------------------------------------------
def test_5_1_state_codes_and_5_7_state_machine_table() -> None:
    text = " ".join(_section("5.1").split())
    for s in DeviceState:
        assert f"{s.name} ({int(s)}" in text
    heading = SPEC[SPEC.index("<!-- state-machine -->") :].split("\n")[1]
    assert [c.strip() for c in heading.strip("|").split("|")][1:] == [f"{s.name} ({int(s)})" for s in DeviceState]
    rows = _table("<!-- state-machine -->")
    commands = {r[0].split(",")[0] for r in rows if not r[0].startswith("(")}
    assert commands == {MsgType(t).name for t in HOST_TO_DEVICE}
    assert all(len(r) == 1 + len(DeviceState) for r in rows)


# --- 6 Error handling ----------------------------------------------------------
def test_6_reject_reasons_table_matches_the_decoder() -> None:
    rows = _table("| Reason | Check | Device answers |")
    assert [r[0].strip("`") for r in rows] == list(REJECT_REASONS)
    answers = {r[0].strip("`"): r[2] for r in rows}
    for vec in load_vectors("bad_frames"):
        expected = "nothing" if vec["nak"] is None else f"NAK {vec['nak']}"
        assert answers[vec["reason"]] == expected, vec["name"]


def test_6_3_clamping_is_the_devices_job_not_the_codecs() -> None:
    """Values beyond any voltage limit travel unchanged; the device clamps (SPEC 6.3)."""
    msg = SetVoltages(1, (-32768, 32767))
    assert Decoder("device").feed(encode(msg)) == [msg]


# --- 7 Golden vectors ----------------------------------------------------------
def test_7_format_names_the_documented_keys() -> None:
    text = " ".join(_section("7.1").split())
    for key in ("header_hex", "payload_hex", "crc_hex", "frame_hex", "bytes_hex", "rejected_type", "outcome"):
        assert f"`{key}`" in text
    for vec in load_vectors("messages"):
        assert set(vec) == {
            "name", "type", "type_code", "direction", "seq", "note", "fields",
            "header_hex", "payload_hex", "crc_hex", "frame_hex", "frame_bytes",
        }  # fmt: skip
