"""The codec against the rules SPEC 1.1 added (issue 12 part 3): one test per rule, from the vectors."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import pytest

from protocol import PROTOCOL_MINOR, Decoder, Info, PayloadError, Telemetry, encode
from protocol.golden import SPEC_PATH, load_vectors, message_from_fields, message_to_fields
from protocol.messages import MAX_MOTORS, MotorInfo
from protocol.stale import at_or_after, command_is_current, next_telemetry_seq

SPEC = SPEC_PATH.read_text(encoding="utf-8")
TOLERATED = load_vectors("tolerated")
STALE_RULE = load_vectors("stale_rule")
MESSAGES = {v["name"]: v for v in load_vectors("messages")}


def test_this_is_version_1_1_with_a_change_log() -> None:
    assert SPEC.startswith("# rhino-hil serial protocol, version 1.1")
    assert PROTOCOL_MINOR == 1
    log = SPEC[SPEC.index("## 9. Change log") :]
    assert "### 1.1" in log and "### 1.0" in log and "*Mixed pairs:*" in log
    for name in ("hello", "info_virtual_xr1", "info_minimal"):
        assert MESSAGES[name]["fields"]["proto_minor"] == 1


def test_the_normative_text_cites_no_implementation() -> None:
    normative = SPEC[: SPEC.index("## 7. Golden vectors")]
    for cited in ("decoder.py", "framing.py", "messages.py", "pyserial", "rhino_hil", "python -m", "crc_hqx"):
        assert cited not in normative, cited


@pytest.mark.parametrize("vec", TOLERATED, ids=[v["name"] for v in TOLERATED])
def test_tolerated_frame_is_accepted_with_its_raw_values(vec: dict[str, Any]) -> None:
    """SPEC 6.7: reserved bits and informative values out of their lists are accepted, not dropped."""
    dec = Decoder(vec["receiver"])
    got = dec.feed_with_seq(bytes.fromhex(vec["bytes_hex"]))
    assert dec.rejected_total == 0
    assert [(s, m.TYPE.name, message_to_fields(m)) for s, m in got] == [(vec["seq"], vec["type"], vec["fields"])]
    assert encode(message_from_fields(vec["type"], vec["fields"]), vec["seq"]).hex(" ") == vec["bytes_hex"] or (
        vec["name"] == "info_reserved_set"  # INFO's reserved byte is not a field: it re-encodes as 0
    )


@pytest.mark.parametrize("vec", STALE_RULE, ids=[v["name"] for v in STALE_RULE])
def test_stale_rule_vector(vec: dict[str, Any]) -> None:
    assert command_is_current(vec["telemetry_seq"], vec["anchor"], vec["last"], vec["applied_seq"]) is vec["valid"]


def test_serial_arithmetic_and_the_wrap_that_skips_zero() -> None:
    assert at_or_after(1, 0xFFFF_FFFF) and not at_or_after(0xFFFF_FFFF, 1)
    assert at_or_after(5, 5) and at_or_after(0x7FFF_FFFF, 0) and not at_or_after(0x8000_0000, 0)
    assert next_telemetry_seq(0xFFFF_FFFF) == 1 and next_telemetry_seq(41) == 42


def test_info_with_more_than_8_motors_or_no_rates_is_out_of_range() -> None:
    info = message_from_fields("INFO", MESSAGES["info_minimal"]["fields"])
    assert isinstance(info, Info)
    nine = tuple(MotorInfo(f"m{i}", 1) for i in range(MAX_MOTORS + 1))
    for bad in (dataclasses.replace(info, motors=nine), dataclasses.replace(info, rates_hz=())):
        with pytest.raises(PayloadError) as err:
            Info.unpack(bad.pack())
        assert err.value.reason == "value"
    eight = tuple(MotorInfo(f"m{i}", 1) for i in range(MAX_MOTORS))
    assert len(Info.unpack(dataclasses.replace(info, motors=eight).pack()).motors) == 8


def test_telemetry_with_a_state_or_fault_out_of_range_does_not_unpack() -> None:
    payload = bytearray(bytes.fromhex(MESSAGES["telemetry_enabled"]["payload_hex"]))
    assert Telemetry.unpack(bytes(payload)).state == 2
    for offset, value in ((22, 5), (23, 4)):
        bad = bytearray(payload)
        bad[offset] = value
        with pytest.raises(PayloadError) as err:
            Telemetry.unpack(bytes(bad))
        assert err.value.reason == "value"


def test_expect_counts_none_accepts_any_layout_and_counts_reject_others() -> None:
    frame = bytes.fromhex(MESSAGES["telemetry_enabled"]["frame_hex"])
    dec = Decoder("host")
    dec.expect_counts(6, 6)
    assert len(dec.feed(frame)) == 1
    dec.expect_counts(1, 0)
    assert dec.feed(frame) == [] and dec.rejected["layout"] == 1 and "INFO said 1 motors" in dec.last_problem
    dec.expect_counts(None)
    tlm = message_from_fields("TELEMETRY", MESSAGES["telemetry_enabled"]["fields"])
    assert len(dec.feed(encode(tlm, MESSAGES["telemetry_enabled"]["seq"] + 1))) == 1


def test_section_6_7_names_a_vector_for_every_row_and_each_exists() -> None:
    table = SPEC[SPEC.index("6.7 Host checks") : SPEC.index("## 7. Golden vectors")]
    names = set(re.findall(r"`([a-z_]+)`", " ".join(line.split("|")[-2] for line in table.splitlines()
                                                      if line.startswith("| ") and "Vector" not in line)))  # fmt: skip
    known = {v["name"] for v in load_vectors("bad_frames")} | {v["name"] for v in TOLERATED}
    assert names and names <= known, names - known
