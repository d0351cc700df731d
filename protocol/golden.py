"""Golden vectors of the protocol (SPEC.md section 7): build, load, check, write.

The vectors are produced by this codec from the cases below and committed as
JSON in ``protocol/vectors/``; a test fails if the committed files differ from
what the codec produces now.  The generated blocks of ``SPEC.md`` (frame sizes,
link budget, bad-frame table, worked examples) come from the same data::

    python -m protocol.golden --check     # exit 1 if vectors or SPEC blocks are stale
    python -m protocol.golden --write     # regenerate both

Files (format in SPEC 7.1): ``messages.json`` (fields <-> exact frame bytes for
every message type), ``bad_frames.json`` (byte strings a receiver must reject,
with the reason and the NAK a device answers), ``sequence.json`` (header
sequence-number scenarios of SPEC 3.2), ``tolerated.json`` (frames with reserved
bits or informative values out of their lists that a host accepts, SPEC 6.7) and
``stale_rule.json`` (the stale rule of SPEC 4.6, with the u32 wrap).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NamedTuple

from cobs import cobs

from .decoder import Decoder
from .framing import CRC_SIZE, HEADER_SIZE, crc16
from .messages import (
    MESSAGE_CLASSES,
    Ack,
    CellInfo,
    Clear,
    Configure,
    DeviceKind,
    DeviceState,
    Disable,
    Enable,
    Event,
    EventCode,
    Fault,
    Hello,
    Info,
    InfoFlags,
    Message,
    MotorInfo,
    MsgType,
    Nak,
    NakCode,
    Ping,
    Pong,
    SetVoltages,
    Severity,
    Status,
    Stop,
    Telemetry,
    encode,
    message_fields,
)
from .stale import command_is_current

__all__ = [
    "SPEC_PATH", "VECTOR_DIR", "MessageCase", "build_files", "load_vectors", "main", "message_cases",
    "message_from_fields", "message_to_fields", "render_spec_blocks", "stale_files", "update_spec",
]

VECTOR_DIR = Path(__file__).with_name("vectors")
SPEC_PATH = Path(__file__).with_name("SPEC.md")
FORMAT = "rhino-hil-golden-vectors/1"
PROTOCOL_VERSION = "1.1"
"""The SPEC version the vectors belong to (major.minor)."""
BITS_PER_BYTE_8N1 = 10
"""A UART byte at 8N1 costs 10 bit times: start, 8 data, stop (SPEC 1)."""
SPEC_BLOCK = re.compile(r"(<!-- golden:(\w+) -->\n)(.*?)(<!-- /golden:\2 -->)", re.S)


class MessageCase(NamedTuple):
    """One golden message: a name, the header seq it is sent with, the message, a note."""

    name: str
    seq: int
    message: Message
    note: str


def _xr1_info() -> Info:
    """A virtual XR-1 in lockstep: scales from the 1983 demo software (field notes), cells of DESIGN.md 1."""
    motors = (
        MotorInfo("elbow", 500_400),  # 500.4 counts/rad
        MotorInfo("shoulder", 500_400),
        MotorInfo("waist", 416_670),
        MotorInfo("wrist", 724_600),
        MotorInfo("wristrot", 229_183),  # 4 counts/deg
        MotorInfo("gripper", 500_400),  # not in the field notes: an example value
    )
    cells = tuple(
        CellInfo(f"{side}{axis}", 10_000 if axis == "y" else 40_000, 2000 if axis == "y" else 500)
        for side in "LR"
        for axis in "zxy"
    )
    rates, flags = (100, 200, 250, 500, 1000), InfoFlags.LOCKSTEP
    return Info(1, 1, DeviceKind.VIRTUAL, flags, (0, 1, 0), "VR1-00000001", 12_000, 50, rates, motors, cells)


def _minimal_info() -> Info:
    """A board with one rate, one motor and no load cells."""
    return Info(1, 1, DeviceKind.BOARD, 0, (2, 3, 4), "S1", 6000, 100, (500,), (MotorInfo("m0", 1000),), ())


def message_cases() -> list[MessageCase]:
    """Every golden message, each type at least once (the order of SPEC 4).

    Returns
    -------
    list of MessageCase
        Names are unique; values are examples (an XR-1 with 6 motors and 6 cells).
    """
    c, on, ds = MessageCase, Status.ENABLED, DeviceState
    faulted = Status.FAULT_LATCHED | Status.LIMIT_ACTIVE  # no CMD_LATE outside ENABLED (4.10)
    zeros = (0,) * 6
    minimal = _minimal_info()
    return [
        c("hello", 0, Hello(1, 1), "host opens a session (SPEC 4.1); protocol 1.1"),
        c("hello_major_2", 0, Hello(2, 0), "a v2 host; a v1 device answers NAK BAD_VERSION"),
        c("info_virtual_xr1", 0, _xr1_info(), "virtual XR-1 in lockstep answers HELLO"),
        c("info_minimal", 1, minimal, "one rate, one motor, no load cells"),
        c("configure", 1, Configure(500, 20), "500 Hz telemetry, 20 ms watchdog"),
        c("enable", 2, Enable(), "DISABLED -> ENABLED"),
        c("disable", 7, Disable(), "ENABLED -> DISABLED"),
        c("set_voltages", 3, SetVoltages(1042, (1500, -2200, 0, 12_000, -12_000, 300)),
          "answers TELEMETRY 1042; volts in mV, motor order of INFO"),
        c("set_voltages_clamped", 4, SetVoltages(1043, (-32_768, 32_767, 12_001, -12_001, 0, 0)),
          "valid frame; a device with a 12 V limit clamps motors 0-3 and sets CLAMPED"),
        c("set_voltages_max_size", 0xFFFF, SetVoltages(0xFFFFFFFF, tuple(range(1, 123))),
          "framing example: 122 voltages make the largest frame (254 bytes unstuffed, 255 stuffed); seq 0xFFFF; "
          "no device has 122 motors (at most 8, SPEC 4.2), so every device answers it NAK BAD_LENGTH"),
        c("stop", 5, Stop(), "latching stop from any state"),
        c("clear", 6, Clear(), "STOPPED/FAULTED -> DISABLED"),
        c("ping", 8, Ping(0xDEADBEEF), "liveness probe"),
        c("pong", 9, Pong(0xDEADBEEF, 4_294_967_000), "answer; device time about to wrap"),
        c("telemetry_enabled", 1043, Telemetry(
            1_043_000, 1043, 1042, 412, on, 0, 0, ds.ENABLED, Fault.NONE, (-1234, 5678, 0, 90_000, -7, 123_456),
            (1500, -2200, 0, 12_000, -12_000, 300), (400, -40, 3, -395, 41, -2)),
          "ENABLED, real time, command 1042 decoded and applied 412 us after TELEMETRY 1042 was sent"),
        c("telemetry_faulted", 79, Telemetry(74_000, 74, 23, 655, faulted, 3, 0b100, ds.FAULTED, Fault.WATCHDOG,
                                             zeros, zeros, zeros),
          "the watchdog scenario of SPEC 8: the TELEMETRY of the tick that tripped; FAULTED, outputs zero, "
          "applied_seq and turnaround_us still those of the last command (4.10), motor 1 at its lower limit; "
          "no CMD_LATE outside ENABLED; many zero bytes"),
        c("telemetry_no_cells", 2, Telemetry(1, 1, 0, 0, 0, 0, 0, ds.DISABLED, 0, (100, -100), (0, 0), ()),
          "first TELEMETRY after power-up of a 2-motor board without cells: header seq 2, after EVENT BOOT (0) "
          "and the INFO answering HELLO (1)"),
        c("ack", 10, Ack(MsgType.ENABLE, 2), "ENABLE with header seq 2 accepted"),
        c("nak_bad_state", 11, Nak(MsgType.SET_VOLTAGES, 3, NakCode.BAD_STATE), "SET_VOLTAGES while DISABLED"),
        c("nak_bad_version", 12, Nak(MsgType.HELLO, 0, NakCode.BAD_VERSION), "answer to hello_major_2"),
        c("event_boot", 0, Event(EventCode.BOOT, Severity.INFO, ds.DISABLED, 0, 1500, 0), "self-test passed"),
        c("event_watchdog", 78, Event(EventCode.WATCHDOG_TRIPPED, Severity.FAULT, ds.FAULTED, 0, 74_000, 50_345),
          "the watchdog scenario of SPEC 8: watchdog_ms 50, last command decoded at 23 655 us, tripped at the "
          "74 000 us tick, 50 345 us (value) later; sent before that tick's TELEMETRY"),
        c("event_limit_hit", 14, Event(EventCode.LIMIT_HIT, Severity.WARNING, ds.ENABLED, 1, 80_000, 0),
          "motor 1 (arg) reached its lower (value 0) travel limit"),
    ]  # fmt: skip


# --- fields <-> messages --------------------------------------------------------
def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Telemetry):
        return {name: _jsonable(getattr(value, name)) for name in message_fields(value)}
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, int):  # IntEnum / IntFlag -> plain int
        return int(value)
    return value


def message_to_fields(message: Message) -> dict[str, Any]:
    """The fields of ``message`` as JSON-ready values (ints, strings, lists, dicts).

    Parameters
    ----------
    message
        Any catalogue message.

    Returns
    -------
    dict
        Field name -> value, in layout order; empty for ENABLE, DISABLE, STOP, CLEAR.
    """
    return {name: _jsonable(getattr(message, name)) for name in message_fields(message)}


def message_from_fields(type_name: str, fields: dict[str, Any]) -> Message:
    """Inverse of :func:`message_to_fields`.

    Parameters
    ----------
    type_name
        ``MsgType`` member name, e.g. ``"TELEMETRY"``.
    fields
        As produced by :func:`message_to_fields`.

    Returns
    -------
    Message
        The message object.
    """
    cls = MESSAGE_CLASSES[int(MsgType[type_name])]
    args = dict(fields)
    if cls is Info:
        args["firmware"] = tuple(args["firmware"])
        args["rates_hz"] = tuple(args["rates_hz"])
        args["motors"] = tuple(MotorInfo(**m) for m in args["motors"])
        args["cells"] = tuple(CellInfo(**c) for c in args["cells"])
    else:
        args = {k: tuple(v) if isinstance(v, list) else v for k, v in args.items()}
    return cls(**args)


def _hex(data: bytes) -> str:
    return data.hex(" ")


def _unhex(text: str) -> bytes:
    return bytes.fromhex(text)


def _message_vector(case: MessageCase) -> dict[str, Any]:
    msg = case.message
    frame = encode(msg, case.seq)
    header = bytes([1, int(msg.TYPE)]) + (case.seq & 0xFFFF).to_bytes(2, "little")
    payload = msg.pack()
    return {
        "name": case.name,
        "type": msg.TYPE.name,
        "type_code": int(msg.TYPE),
        "direction": "host_to_device" if msg.TYPE < 0x80 else "device_to_host",
        "seq": case.seq,
        "note": case.note,
        "fields": message_to_fields(msg),
        "header_hex": _hex(header),
        "payload_hex": _hex(payload),
        "crc_hex": _hex(crc16(header + payload).to_bytes(2, "little")),
        "frame_hex": _hex(frame),
        "frame_bytes": len(frame),
    }


# --- bad frames -----------------------------------------------------------------
def _stuffed(raw_without_crc: bytes, crc_xor: int = 0) -> bytes:
    crc = crc16(raw_without_crc) ^ crc_xor
    return cobs.encode(raw_without_crc + crc.to_bytes(2, "little")) + b"\x00"


_PAYLOAD_AT = HEADER_SIZE
"""Offset of the payload in an unstuffed frame."""


def _patched(message: Message, seq: int, changes: dict[int, int]) -> bytes:
    """``message`` framed with payload bytes changed (offset -> value) and a CRC that fits them."""
    raw = bytearray(encode_raw(message, seq))
    for offset, value in changes.items():
        raw[_PAYLOAD_AT + offset] = value
    return _stuffed(bytes(raw))


def encode_raw(message: Message, seq: int) -> bytes:
    """Header and payload of ``message`` (unstuffed, without CRC)."""
    return bytes([1, int(message.TYPE)]) + (seq & 0xFFFF).to_bytes(2, "little") + message.pack()


def _info_like(**changes: Any) -> Info:
    return dataclasses.replace(_minimal_info(), **changes)


def _range_cases() -> list[tuple[str, str, str, str, bytes, int, str | None]]:
    """SPEC 6.7: host-side frames that decode but make no sense (reasons ``range`` and ``layout``)."""
    tlm = next(c for c in message_cases() if c.name == "telemetry_enabled")
    nine = tuple(MotorInfo(f"m{i}", 1000) for i in range(9))
    infos = [
        ("info_no_rates", "INFO with n_rates 0", _info_like(rates_hz=())),
        ("info_zero_rate", "INFO listing a rate of 0 Hz", _info_like(rates_hz=(0, 500))),
        ("info_no_motors", "INFO with n_motors 0", _info_like(motors=())),
        ("info_nine_motors", "INFO with 9 motors: limits has bits for 8 (SPEC 4.2)", _info_like(motors=nine)),
        ("info_zero_limit", "INFO with voltage_limit_mv 0", _info_like(voltage_limit_mv=0)),
        ("info_zero_scale", "INFO whose motor has counts_per_rad_milli 0", _info_like(motors=(MotorInfo("m0", 0),))),
    ]
    out: list[tuple[str, str, str, str, bytes, int, str | None]] = [
        (name, "host", "range", text, encode(info, 1), 0, None) for name, text, info in infos
    ]
    out += [
        ("telemetry_bad_state", "host", "range", "TELEMETRY with state 7 (states are 0-4)",
         _patched(tlm.message, tlm.seq, {22: 7}), 0, None),
        ("telemetry_bad_fault", "host", "range", "TELEMETRY with fault 9 (faults are 0-3)",
         _patched(tlm.message, tlm.seq, {23: 9}), 0, None),
        ("telemetry_other_layout", "host", "layout",
         "TELEMETRY with 6 motors and 6 cells after INFO info_minimal (1 motor, no cells)",
         encode(tlm.message, tlm.seq), 0, "info_minimal"),
    ]  # fmt: skip
    return out


def _bad_cases() -> list[tuple[str, str, str, str, bytes, int, str | None]]:
    """(name, receiver, reason, description, bytes, number of frames accepted, INFO vector decoded first)."""
    ping = encode(_sequence_message("PING", 0x01020304), 8)
    tlm = next(c for c in message_cases() if c.name == "telemetry_enabled")
    tlm_frame = encode(tlm.message, tlm.seq)
    tlm_raw = cobs.decode(tlm_frame[:-1])
    ping_raw = cobs.decode(ping[:-1])
    ping_body = bytearray(ping[:-1])
    ping_body[5] ^= 0x10  # one bit of the payload
    info_raw = cobs.decode(encode(_xr1_info(), 0)[:-1])
    sv = b"\x01\x05\x07\x00"
    cases: list[tuple[str, str, str, str, bytes, int]] = [
        ("empty", "device", "empty", "a lone delimiter: an empty frame", b"\x00", 0),
        ("bad_crc", "device", "crc", "PING with its CRC inverted", _stuffed(ping_raw[:-2], 0xFFFF), 0),
        ("bit_flip", "device", "crc", "PING with one payload bit flipped on the wire", bytes(ping_body) + b"\x00", 0),
        (
            "truncated", "host", "crc", "TELEMETRY that lost its last 3 unstuffed bytes (1 payload + CRC)",
            cobs.encode(tlm_raw[:-3]) + b"\x00", 0,
        ),
        (
            "truncated_cobs", "host", "cobs",
            "TELEMETRY cut 3 bytes into a COBS block: the block's code byte points past the end",
            tlm_frame[: _cut_inside_block(tlm_frame)] + b"\x00", 0,
        ),
        ("bad_cobs", "device", "cobs", "COBS code 0x05 with only 2 bytes after it", bytes.fromhex("05 11 22 00"), 0),
        ("short", "device", "short", "5 bytes unstuffed (header + 1): shorter than header + CRC",
         _stuffed(b"\x01\x08\x00"), 0),
        ("crc_only", "device", "short", "2 bytes unstuffed", cobs.encode(b"\xff\xff") + b"\x00", 0),
        ("oversize", "device", "oversize", "256 non-zero bytes before a delimiter", b"\x5a" * 256 + b"\x00", 0),
        (
            "oversize_then_frame", "device", "oversize",
            "700 non-zero bytes, then a delimiter and a valid PING: one oversize, the PING accepted",
            b"\xa5" * 700 + b"\x00" + ping, 1,
        ),
        ("unknown_type", "device", "unknown", "type 0x42 is not in the catalogue", _stuffed(b"\x01\x42\x05\x00"), 0),
        ("wrong_direction", "device", "direction", "a TELEMETRY sent to a device", encode(tlm.message, 3), 0),
        ("wrong_version", "device", "version", "PING with header version 2",
         _stuffed(b"\x02\x08\x06\x00\x04\x03\x02\x01"), 0),
        ("bad_length", "device", "length", "PING with a 3-byte payload", _stuffed(b"\x01\x08\x07\x00\x04\x03\x02"), 0),
        ("bad_length_empty", "device", "length", "ENABLE with a 1-byte payload", _stuffed(b"\x01\x03\x07\x00\x00"), 0),
        ("set_voltages_odd", "device", "length", "SET_VOLTAGES with 11 payload bytes", _stuffed(sv + bytes(11)), 0),
        ("set_voltages_none", "device", "length", "SET_VOLTAGES with no voltages", _stuffed(sv + bytes(4)), 0),
        (
            "telemetry_counts", "host", "length", "TELEMETRY whose n_motors (5) disagrees with its size (6 motors)",
            _stuffed(tlm_raw[:28] + b"\x05" + tlm_raw[29:-2]), 0,
        ),
        ("info_truncated", "host", "length", "INFO cut inside its motor table", _stuffed(info_raw[:60]), 0),
    ]
    return [(*case, None) for case in cases] + _range_cases()


def _cut_inside_block(frame: bytes) -> int:
    """Length of a prefix of ``frame`` that ends 3 bytes into a COBS block of at least 4 data bytes."""
    i = 0
    while True:
        code = frame[i]
        if code > 4:
            return i + 4
        i += code


_NAK_FOR = {"version": "BAD_VERSION", "unknown": "UNKNOWN_TYPE", "direction": "UNKNOWN_TYPE", "length": "BAD_LENGTH"}
"""Reject reason -> the NAK a device answers (SPEC 6.2); other reasons are never answered."""


_NOT_VALID_FRAMES = frozenset({"empty", "oversize", "cobs", "short", "crc", "version"})
"""Reasons whose frame is not a valid frame for the streaming pause (SPEC 5.2): framing, CRC, version."""


def _info_vector(name: str) -> Info:
    case = next(c for c in message_cases() if c.name == name)
    assert isinstance(case.message, Info)
    return case.message


def _bad_vector(
    name: str, receiver: str, reason: str, description: str, data: bytes, n_ok: int, info: str | None
) -> dict[str, Any]:
    dec = Decoder(accept=receiver)
    if info is not None:
        described = _info_vector(info)
        dec.expect_counts(len(described.motors), len(described.cells))
    msgs = dec.feed_with_seq(data)
    rejected = {k: v for k, v in dec.rejected.items() if v}
    if rejected != {reason: 1} or len(msgs) != n_ok:
        raise AssertionError(f"bad-frame case {name}: rejected {rejected}, accepted {len(msgs)}; expected {reason}")
    accepted = [{"type": m.TYPE.name, "seq": s, "fields": message_to_fields(m)} for s, m in msgs]
    vec: dict[str, Any] = {"name": name, "receiver": receiver, "info": info, "description": description}
    vec["bytes_hex"] = _hex(data)
    vec.update(reason=reason, nak=_NAK_FOR.get(reason), valid_frame=reason not in _NOT_VALID_FRAMES)
    vec["accepted"] = accepted
    if reason in _NAK_FOR:
        r = dec.rejects[0]
        vec["rejected_type"], vec["rejected_seq"] = r.msg_type, r.seq
    return vec


# --- sequence scenarios (SPEC 3.2) ----------------------------------------------
def _sequence_cases() -> list[tuple[str, str, list[tuple[str, int, str]], int]]:
    """(name, receiver, [(type, header seq, expected outcome)], frames counted lost at the end)."""
    p, ok = "PING", "accepted"
    reanchor = [(p, 5000, ok)] + [(p, i, "stale") for i in range(16)] + [(p, 16, ok), (p, 17, ok)]
    stale = "stale"
    dup_in_run = [(p, 5000, ok), *[(p, i, stale) for i in range(8)], (p, 5000, "duplicate"),
                  *[(p, i, stale) for i in range(8, 16)], (p, 16, ok), (p, 17, ok)]  # fmt: skip
    hello_in_run = [(p, 5000, ok), *[(p, i, stale) for i in range(10)], ("HELLO", 20, ok),
                    *[(p, i, stale) for i in range(4, 20)], (p, 3, ok)]  # fmt: skip
    return [
        ("in_order", "device", [(p, 0, ok), (p, 1, ok), (p, 2, ok)], 0),
        ("gap_counts_lost", "device", [(p, 10, ok), (p, 13, ok)], 2),
        ("duplicate", "device", [(p, 5, ok), (p, 5, "duplicate"), (p, 6, ok)], 0),
        ("stale", "device", [(p, 100, ok), (p, 99, "stale"), (p, 101, ok)], 0),
        ("wrap", "device", [(p, 65534, ok), (p, 65535, ok), (p, 0, ok), (p, 1, ok)], 0),
        ("ahead_32767_accepted", "device", [(p, 0, ok), (p, 32767, ok)], 32766),
        ("ahead_32768_is_stale", "device", [(p, 0, ok), (p, 32768, "stale")], 0),
        ("re_anchor_after_16_stale", "device", reanchor, 0),
        ("duplicate_inside_stale_run", "device", dup_in_run, 0),
        ("hello_resets", "device", [(p, 500, ok), ("HELLO", 3, ok), (p, 4, ok)], 0),
        ("hello_same_seq_resets", "device", [(p, 500, ok), ("HELLO", 500, ok), (p, 501, ok)], 0),
        ("hello_ends_stale_run", "device", hello_in_run, 0),
        ("info_resets", "host", [("PONG", 900, ok), ("INFO", 0, ok), ("PONG", 1, ok)], 0),
    ]


def _sequence_message(type_name: str, i: int) -> Message:
    if type_name == "HELLO":
        return Hello()
    if type_name == "INFO":
        return _xr1_info()
    if type_name == "PONG":
        return Pong(i, 0)
    return Ping(i)


def _sequence_vector(name: str, receiver: str, frames: list[tuple[str, int, str]], lost: int) -> dict[str, Any]:
    dec = Decoder(accept=receiver)
    steps = []
    for i, (type_name, seq, expected) in enumerate(frames):
        data = encode(_sequence_message(type_name, i), seq)
        before = dict(dec.rejected)
        got = dec.feed(data)
        outcome = "accepted" if got else next((k for k, v in dec.rejected.items() if v != before[k]), "?")
        if outcome != expected:
            raise AssertionError(f"sequence case {name} frame {i}: {outcome}, expected {expected}")
        steps.append({"type": type_name, "seq": seq, "outcome": outcome, "frame_hex": _hex(data)})
    if dec.lost != lost:
        raise AssertionError(f"sequence case {name}: lost {dec.lost}, expected {lost}")
    return {"name": name, "receiver": receiver, "frames": steps, "lost": lost}


# --- files ----------------------------------------------------------------------
# --- tolerated frames (SPEC 6.7) ------------------------------------------------
def _tolerated_cases() -> list[tuple[str, str, str, bytes]]:
    """(name, receiver, description, bytes): frames a host MUST accept although values are unusual."""
    tlm = next(c for c in message_cases() if c.name == "telemetry_enabled")
    xr1 = _xr1_info()
    return [
        ("info_reserved_set", "host", "INFO with reserved byte 0x5a and flags 0x81 (LOCKSTEP and reserved bit 7)",
         _patched(xr1, 1, {3: 0x81, 7: 0x5A})),
        ("info_unknown_kind", "host", "INFO with device_kind 7 (not 0 or 1): treated as a board",
         _patched(xr1, 1, {2: 7})),
        ("telemetry_status_reserved", "host", "TELEMETRY with status 0x8001 (ENABLED and reserved bit 15)",
         _patched(tlm.message, tlm.seq, {17: 0x80})),
        ("event_unknown_code", "host", "EVENT with code 42 and severity 3: reported as an unknown event",
         encode(Event(42, 3, DeviceState.DISABLED, 0, 5000, 0), 4)),
        ("nak_unknown_code", "host", "NAK with code 9: the ENABLE with header seq 2 was refused, reason unknown",
         encode(Nak(MsgType.ENABLE, 2, 9), 5)),
    ]  # fmt: skip


def _tolerated_vector(name: str, receiver: str, description: str, data: bytes) -> dict[str, Any]:
    dec = Decoder(accept=receiver)
    msgs = dec.feed_with_seq(data)
    if len(msgs) != 1 or dec.rejected_total:
        raise AssertionError(f"tolerated case {name}: accepted {len(msgs)}, rejected {dict(dec.rejected)}")
    seq, msg = msgs[0]
    return {"name": name, "receiver": receiver, "description": description, "bytes_hex": _hex(data),
            "type": msg.TYPE.name, "seq": seq, "fields": message_to_fields(msg)}  # fmt: skip


# --- the stale rule (SPEC 4.6) ---------------------------------------------------
_TOP = 0xFFFF_FFFF


def _stale_rule_cases() -> list[tuple[str, int, int, int, int, bool]]:
    """(name, anchor, last, applied_seq, telemetry_seq, valid): each case written out, checked against the rule."""
    return [
        ("answers_the_latest", 101, 105, 0, 105, True),
        ("first_after_enable", 101, 101, 0, 101, True),
        ("sent_before_enable", 101, 105, 0, 100, False),
        ("seq_zero", 101, 105, 0, 0, False),
        ("nothing_sent_since_enable", 101, 100, 0, 100, False),
        ("nothing_sent_since_enable_next", 101, 100, 0, 101, False),
        ("not_yet_sent", 101, 105, 0, 106, False),
        ("far_future", 101, 105, 0, 5105, False),
        ("older_than_applied", 101, 105, 104, 103, False),
        ("same_as_applied", 101, 105, 104, 104, True),
        ("late_but_newer_than_applied", 101, 105, 103, 104, True),
        ("wrap_anchor_before_top", _TOP, 2, 0, 1, True),
        ("wrap_anchor_itself", _TOP, 2, 0, _TOP, True),
        ("wrap_before_anchor", _TOP, 2, 0, _TOP - 1, False),
        ("wrap_zero_inside_window", _TOP, 2, 0, 0, False),
        ("wrap_applied_before_top", _TOP - 5, 3, _TOP - 1, 2, True),
        ("wrap_older_than_applied", _TOP - 5, 3, 1, _TOP, False),
        ("enable_at_the_top", 1, 3, 0, _TOP, False),
        ("enable_at_the_top_answered", 1, 3, 0, 1, True),
    ]


def _stale_rule_vector(name: str, anchor: int, last: int, applied: int, ts: int, valid: bool) -> dict[str, Any]:
    if command_is_current(ts, anchor, last, applied) != valid:
        raise AssertionError(f"stale rule case {name}: the rule says {not valid}, the case {valid}")
    return {"name": name, "anchor": anchor, "last": last, "applied_seq": applied, "telemetry_seq": ts, "valid": valid}


def _document(kind: str, items: list[dict[str, Any]]) -> str:
    doc = {"format": FORMAT, "protocol": PROTOCOL_VERSION, "kind": kind}
    doc["generator"] = "python -m protocol.golden --write"
    doc[kind] = items  # type: ignore[assignment]
    return json.dumps(doc, indent=1, ensure_ascii=True) + "\n"


def build_files() -> dict[str, str]:
    """Build every vector file from the codec.

    Returns
    -------
    dict
        File name -> exact JSON text, as committed in ``protocol/vectors/``.
    """
    cases = message_cases()
    return {
        "messages.json": _document("messages", [_message_vector(c) for c in cases]),
        "bad_frames.json": _document("bad_frames", [_bad_vector(*c) for c in _bad_cases()]),
        "sequence.json": _document("sequences", [_sequence_vector(*c) for c in _sequence_cases()]),
        "tolerated.json": _document("tolerated", [_tolerated_vector(*c) for c in _tolerated_cases()]),
        "stale_rule.json": _document("stale_rule", [_stale_rule_vector(*c) for c in _stale_rule_cases()]),
    }


def load_vectors(name: str, directory: Path = VECTOR_DIR) -> list[dict[str, Any]]:
    """Load one committed vector file.

    Parameters
    ----------
    name
        ``messages``, ``bad_frames``, ``sequences`` (file ``sequence.json``), ``tolerated`` or
        ``stale_rule``.
    directory
        Where the files are.

    Returns
    -------
    list of dict
        The vectors, as documented in SPEC 7.1.
    """
    file = "sequence.json" if name == "sequences" else f"{name}.json"
    doc = json.loads((directory / file).read_text(encoding="ascii"))
    if doc.get("format") != FORMAT:
        raise ValueError(f"{file}: format {doc.get('format')!r}, expected {FORMAT!r}")
    items: list[dict[str, Any]] = doc[name]
    return items


def stale_files(directory: Path = VECTOR_DIR) -> list[str]:
    """Names of vector files that are missing or differ from :func:`build_files`."""
    stale = []
    for name, text in build_files().items():
        path = directory / name
        if not path.exists() or path.read_text(encoding="ascii") != text:
            stale.append(name)
    return stale


# --- generated SPEC.md blocks ---------------------------------------------------
def _table(head: Iterable[str], rows: Iterable[Iterable[object]]) -> list[str]:
    head = list(head)
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def _sizes_block() -> list[str]:
    rows = []
    for c in message_cases():
        if c.name in ("hello_major_2", "set_voltages_clamped", "nak_bad_version"):
            continue
        payload = len(c.message.pack())
        raw = HEADER_SIZE + payload + CRC_SIZE
        rows.append((c.message.TYPE.name, f"`{c.name}`", payload, raw, len(encode(c.message, c.seq))))
    lines = _table(("type", "example", "payload B", "unstuffed B", "on the wire B"), rows)
    tlm, sv = _link_frames()
    lines += ["", f"With 6 motors and 6 cells a TELEMETRY is **{tlm} bytes** on the wire and a SET_VOLTAGES "
              f"**{sv} bytes** (COBS adds exactly one byte to every frame, the delimiter one more)."]
    return lines


def _link_frames() -> tuple[int, int]:
    tlm = len(encode(Telemetry(0, 0, 0, 0, 0, 0, 0, 0, 0, (0,) * 6, (0,) * 6, (0,) * 6)))
    return tlm, len(encode(SetVoltages(0, (0,) * 6)))


def _rates_block() -> list[str]:
    tlm, sv = _link_frames()
    bauds = (115_200, 1_000_000, 2_000_000)
    head: list[str] = ["rate Hz", "period us"]
    for baud in bauds:
        head += [f"{baud:,} Bd: TLM link use", f"{baud:,} Bd: fits"]
    rows = []
    for rate in (50, 100, 200, 250, 500, 1000, 2000):
        period_us = 1e6 / rate
        cells: list[object] = [rate, f"{period_us:g}"]
        for baud in bauds:
            byte_us = BITS_PER_BYTE_8N1 * 1e6 / baud
            use = tlm * byte_us / period_us
            if use > 1 or sv * byte_us / period_us > 1:
                verdict = "**no**"
            elif (tlm + sv) * byte_us < period_us:
                verdict = "yes"
            else:
                verdict = "late"
            cells += [f"{100 * use:.0f} %", verdict]
        rows.append(cells)
    lines = _table(head, rows)
    lines.append("")
    for baud in bauds:
        byte_us = BITS_PER_BYTE_8N1 * 1e6 / baud
        lines.append(
            f"- {baud:,} Bd: one byte {byte_us:.2f} us; TELEMETRY ({tlm} B) {tlm * byte_us:.0f} us, "
            f"SET_VOLTAGES ({sv} B) {sv * byte_us:.0f} us, both {(tlm + sv) * byte_us:.0f} us."
        )
    return lines


def _bad_block() -> list[str]:
    rows = [
        (f"`{v['name']}`", v["receiver"] + (f" after `{v['info']}`" if v["info"] else ""), v["description"],
         f"`{v['reason']}`", v["nak"] or "none (drop)", "yes" if v["valid_frame"] else "no")
        for v in json.loads(build_files()["bad_frames.json"])["bad_frames"]
    ]  # fmt: skip
    return _table(("vector", "receiver", "bytes", "reason", "device answers", "valid frame (5.2)"), rows)


_ENUM_FIELDS: dict[str, Callable[[int], str]] = {
    "state": lambda v: DeviceState(v).name if v in DeviceState._value2member_map_ else "?",
    "fault": lambda v: Fault(v).name if v in Fault._value2member_map_ else "?",
    "device_kind": lambda v: DeviceKind(v).name if v in DeviceKind._value2member_map_ else "?",
    "severity": lambda v: Severity(v).name if v in Severity._value2member_map_ else "?",
    "acked_type": lambda v: MsgType(v).name,
    "rejected_type": lambda v: MsgType(v).name,
    "status": lambda v: " | ".join(f.name or "" for f in Status if f and f & v) or "none",
    "flags": lambda v: " | ".join(f.name or "" for f in InfoFlags if f and f & v) or "none",
}
_UNITS = {"_us": "us", "_mv": "mV", "_ms": "ms", "_hz": "Hz", "_g": "g"}


def _field_lines(type_name: str, fields: dict[str, Any]) -> list[str]:
    out = []
    for name, value in fields.items():
        if isinstance(value, list) and value and isinstance(value[0], dict):
            for i, item in enumerate(value):
                out.append(f"{name}[{i}]".ljust(22) + ", ".join(f"{k}={v!r}" for k, v in item.items()))
            continue
        text = json.dumps(value) if not isinstance(value, str) else repr(value)
        if name in _ENUM_FIELDS and isinstance(value, int):
            text += f" ({_ENUM_FIELDS[name](value)})"
        elif name == "code" and isinstance(value, int):
            enum = EventCode if type_name == "EVENT" else NakCode
            text += f" ({enum(value).name})" if value in enum._value2member_map_ else ""
        unit = next((u for suffix, u in _UNITS.items() if name.endswith(suffix)), "")
        out.append(name.ljust(22) + text + (f" {unit}" if unit else ""))
    return out or ["(no fields)"]


def _examples_block() -> list[str]:
    lines: list[str] = []
    for v in json.loads(build_files()["messages.json"])["messages"]:
        lines += [f"**`{v['name']}`**: {v['type']} (0x{v['type_code']:02X}), seq {v['seq']}; {v['note']}.", ""]
        lines += ["```text", f"header  {v['header_hex']}"]
        payload = v["payload_hex"].split()
        for i in range(0, max(len(payload), 1), 24):
            label = "payload" if i == 0 else "       "
            lines.append(f"{label} {' '.join(payload[i : i + 24]) if payload else '(empty)'}")
        lines.append(f"crc     {v['crc_hex']}")
        wire = v["frame_hex"].split()
        for i in range(0, len(wire), 24):
            lines.append(f"{'wire' if i == 0 else '    '}    {' '.join(wire[i : i + 24])}")
        lines += ["", *_field_lines(v["type"], v["fields"]), "```", ""]
    return lines[:-1]


_BLOCKS: dict[str, Callable[[], list[str]]] = {
    "sizes": _sizes_block,
    "rates": _rates_block,
    "bad_frames": _bad_block,
    "examples": _examples_block,
}


def render_spec_blocks() -> dict[str, str]:
    """Text of every generated block of SPEC.md, by block name."""
    return {name: "\n".join(fn()) + "\n" for name, fn in _BLOCKS.items()}


def update_spec(text: str) -> str:
    """Return ``text`` (SPEC.md) with every ``<!-- golden:NAME -->`` block regenerated."""
    blocks = render_spec_blocks()

    def repl(m: re.Match[str]) -> str:
        return m.group(1) + blocks[m.group(2)] + m.group(4)

    return SPEC_BLOCK.sub(repl, text)


def main(argv: list[str] | None = None) -> int:
    """``python -m protocol.golden [--write | --check]``; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m protocol.golden", description=__doc__.split("\n")[0])
    parser.add_argument("--write", action="store_true", help="regenerate protocol/vectors/*.json and SPEC.md blocks")
    parser.add_argument("--check", action="store_true", help="exit 1 if anything is stale (default)")
    args = parser.parse_args(argv)
    spec = SPEC_PATH.read_text(encoding="utf-8")
    if args.write:
        VECTOR_DIR.mkdir(exist_ok=True)
        for name, text in build_files().items():
            (VECTOR_DIR / name).write_text(text, encoding="ascii")
        SPEC_PATH.write_text(update_spec(spec), encoding="utf-8")
        print(f"wrote {', '.join(build_files())} and SPEC.md blocks {', '.join(_BLOCKS)}")
        return 0
    stale = stale_files() + (["SPEC.md"] if update_spec(spec) != spec else [])
    if stale:
        print("stale: " + ", ".join(stale) + " (run python -m protocol.golden --write)")
        return 1
    print("golden vectors and SPEC.md blocks are up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
