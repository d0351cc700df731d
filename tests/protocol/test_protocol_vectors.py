"""Golden vectors (SPEC 7) both ways, and that the committed files are what the codec produces."""

from __future__ import annotations

import json
from typing import Any

import pytest

from protocol import REJECT_REASONS, Decoder, FramingError, MsgType, NakCode, crc16, encode, unframe
from protocol.golden import (
    FORMAT,
    SPEC_PATH,
    VECTOR_DIR,
    build_files,
    load_vectors,
    message_from_fields,
    message_to_fields,
    stale_files,
    update_spec,
)

MESSAGES = load_vectors("messages")
BAD_FRAMES = load_vectors("bad_frames")
SEQUENCES = load_vectors("sequences")
FRAMING_REASONS = ("empty", "oversize", "cobs", "short", "crc")


def test_committed_vectors_match_the_codec() -> None:
    """`python -m protocol.golden --write` would not change protocol/vectors/."""
    assert stale_files() == []


def test_spec_generated_blocks_match_the_codec() -> None:
    """The frame sizes, link budget, bad-frame table and worked examples in SPEC.md are current."""
    text = SPEC_PATH.read_text(encoding="utf-8")
    assert update_spec(text) == text


def test_vector_files_follow_the_documented_format() -> None:
    """SPEC 7.1: one object with format, protocol, kind, generator and the list."""
    for name in build_files():
        doc = json.loads((VECTOR_DIR / name).read_text(encoding="ascii"))
        assert doc["format"] == FORMAT
        assert doc["protocol"] == "1.1"
        assert set(doc) == {"format", "protocol", "kind", "generator", doc["kind"]}


def test_every_type_and_every_reason_has_a_vector() -> None:
    assert {v["type"] for v in MESSAGES} == {t.name for t in MsgType}
    reasons = {v["reason"] for v in BAD_FRAMES}
    outcomes = {f["outcome"] for s in SEQUENCES for f in s["frames"]}
    assert reasons | outcomes == set(REJECT_REASONS) | {"accepted"}
    assert len({v["name"] for v in MESSAGES}) == len(MESSAGES)


@pytest.mark.parametrize("vec", MESSAGES, ids=[v["name"] for v in MESSAGES])
def test_fields_encode_to_the_exact_frame(vec: dict[str, Any]) -> None:
    msg = message_from_fields(vec["type"], vec["fields"])
    assert int(msg.TYPE) == vec["type_code"]
    frame = encode(msg, vec["seq"])
    assert frame.hex(" ") == vec["frame_hex"]
    assert len(frame) == vec["frame_bytes"]
    assert msg.pack().hex(" ") == vec["payload_hex"]
    header = bytes.fromhex(vec["header_hex"])
    assert header == bytes([1, vec["type_code"]]) + vec["seq"].to_bytes(2, "little")
    assert crc16(header + msg.pack()).to_bytes(2, "little").hex(" ") == vec["crc_hex"]


@pytest.mark.parametrize("vec", MESSAGES, ids=[v["name"] for v in MESSAGES])
def test_frame_decodes_to_the_exact_fields(vec: dict[str, Any]) -> None:
    data = bytes.fromhex(vec["frame_hex"])
    receiver = "device" if vec["direction"] == "host_to_device" else "host"
    dec = Decoder(receiver)
    got = dec.feed_with_seq(data)
    assert len(got) == 1, dec.rejected
    seq, msg = got[0]
    assert seq == vec["seq"]
    assert msg.TYPE.name == vec["type"]
    assert message_to_fields(msg) == vec["fields"]
    raw = unframe(data[:-1])
    assert raw.hex(" ") == f"{vec['header_hex']} {vec['payload_hex']}".strip()
    # The other side's decoder refuses it: direction is part of the contract (SPEC 3.1, 6.2).
    other = Decoder("host" if receiver == "device" else "device")
    assert other.feed(data) == []
    assert other.rejected["direction"] == 1


@pytest.mark.parametrize("vec", BAD_FRAMES, ids=[v["name"] for v in BAD_FRAMES])
def test_bad_frame_is_rejected_for_its_reason(vec: dict[str, Any]) -> None:
    data = bytes.fromhex(vec["bytes_hex"])
    assert data.endswith(b"\x00")
    for chunking in (len(data), 1, 7):
        dec = Decoder(vec["receiver"])
        if vec["info"] is not None:  # SPEC 7.1: the host decoded this INFO first (6.7 layout check)
            info = next(v for v in MESSAGES if v["name"] == vec["info"])["fields"]
            dec.expect_counts(len(info["motors"]), len(info["cells"]))
        got = []
        for i in range(0, len(data), chunking):
            got += dec.feed_with_seq(data[i : i + chunking])
        assert {k: v for k, v in dec.rejected.items() if v} == {vec["reason"]: 1}
        assert [(m.TYPE.name, s, message_to_fields(m)) for s, m in got] == [
            (a["type"], a["seq"], a["fields"]) for a in vec["accepted"]
        ]
        if vec["nak"] is None:
            assert list(dec.rejects) == []  # SPEC 2.4 / 6.1: never answered
        else:
            assert NakCode[vec["nak"]] in NakCode
            (reject,) = dec.rejects
            assert (reject.reason, reject.msg_type, reject.seq) == (
                vec["reason"],
                vec["rejected_type"],
                vec["rejected_seq"],
            )


@pytest.mark.parametrize("vec", [v for v in BAD_FRAMES if v["reason"] in FRAMING_REASONS and not v["accepted"]])
def test_unframe_raises_the_same_reason(vec: dict[str, Any]) -> None:
    """The one-shot :func:`protocol.unframe` agrees with the streaming decoder."""
    body = bytes.fromhex(vec["bytes_hex"])[:-1]
    with pytest.raises(FramingError) as info:
        unframe(body)
    assert info.value.reason == vec["reason"]


@pytest.mark.parametrize("vec", SEQUENCES, ids=[v["name"] for v in SEQUENCES])
def test_sequence_vector(vec: dict[str, Any]) -> None:
    dec = Decoder(vec["receiver"])
    for step in vec["frames"]:
        before = dict(dec.rejected)
        got = dec.feed_with_seq(bytes.fromhex(step["frame_hex"]))
        if step["outcome"] == "accepted":
            assert [(s, m.TYPE.name) for s, m in got] == [(step["seq"], step["type"])]
        else:
            assert got == []
            assert dec.rejected[step["outcome"]] == before[step["outcome"]] + 1
    assert dec.lost == vec["lost"]
