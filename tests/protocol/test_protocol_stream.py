"""The streaming decoder on hostile input (SPEC 2.2, 2.6, 6.1; issue 2 "The Python codec").

- any chunking gives the same messages;
- >= 10^5 random and mutated byte strings: no exception, no frame accepted that was not encoded;
- bounded memory on endless garbage;
- a corruption loses at most the frame it hit.
"""

from __future__ import annotations

import random
import tracemalloc

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol import MAX_ENCODED_SIZE, Decoder, Encoder, Message, encode
from protocol.golden import load_vectors, message_from_fields
from protocol.messages import _tlm_struct
from rhino_hil.benchmarks.codec import sample_telemetry

BATCH = 200
"""Byte strings per hypothesis example (issue 2: batches keep 10^5 strings within seconds)."""
FUZZ_EXAMPLES = 260
"""Examples per fuzz test; two tests of 260 x 200 = 104 000 strings together."""

VECTORS = load_vectors("messages")
POOL: list[Message] = [message_from_fields(v["type"], v["fields"]) for v in VECTORS]
POOL += [sample_telemetry(i) for i in range(8)]
_seqs = random.Random(1)
FRAMES: list[tuple[int, Message, bytes]] = [
    (seq, m, encode(m, seq)) for m in POOL for seq in (_seqs.randrange(0x10000) for _ in range(32))
]
"""Every pool message encoded with 32 random header seqs: the fuzz tests' known frames."""
FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _stream(n: int, start_seq: int = 0) -> tuple[bytes, list[tuple[int, Message]]]:
    enc = Encoder(seq=start_seq)
    pairs = [((start_seq + i) & 0xFFFF, POOL[i % len(POOL)]) for i in range(n)]
    return b"".join(enc.encode(m) for _, m in pairs), pairs


def test_one_byte_at_a_time_equals_all_at_once() -> None:
    stream, pairs = _stream(len(POOL) * 2)
    dec = Decoder("any")
    got = [x for b in stream for x in dec.feed_with_seq(bytes([b]))]
    assert got == pairs
    assert dec.rejected_total == 0 and dec.bytes_in == len(stream)


@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(st.lists(st.integers(1, 300), min_size=1, max_size=60), st.binary(max_size=40))
def test_random_chunks_equal_all_at_once(cuts: list[int], garbage: bytes) -> None:
    """Garbage in front costs nothing but itself: the leading 0x00 of SPEC 2.4 re-syncs."""
    stream, pairs = _stream(40)
    data = garbage + b"\x00" + stream
    dec = Decoder("any")
    got, i, k = [], 0, 0
    while i < len(data):
        step = cuts[k % len(cuts)]
        got += dec.feed_with_seq(data[i : i + step])
        i, k = i + step, k + 1
    assert got == pairs


def _mutate(rnd: random.Random, frames: list[bytes], extra: list[tuple[int, Message, bytes]]) -> bytes:
    """Damage the concatenated ``frames``; frames encoded for splicing are appended to ``extra``."""
    data = bytearray(b"".join(frames))
    r, byte = rnd.random, rnd.getrandbits
    for _ in range(1 + int(3 * r())):
        if not data:
            data.extend(rnd.randbytes(3))
            continue
        kind, p = int(9 * r()), int(len(data) * r())
        if kind == 0:
            data[p] ^= 1 << int(8 * r())  # bit flip
        elif kind == 1:
            data[p] = byte(8)  # byte replaced
        elif kind == 2:
            data.insert(p, byte(8))  # byte inserted
        elif kind == 3:
            del data[p]  # byte lost
        elif kind == 4:
            del data[p:]  # truncated
        elif kind == 5:
            data.insert(p, 0)  # delimiter inserted
        elif kind == 6:
            q = int(len(data) * r())
            data[min(p, q) : max(p, q)] = data[min(p, q) : max(p, q)] * 2  # slice repeated
        elif kind == 7:
            data[p : p + 4] = rnd.randbytes(1 + int(6 * r()))  # burst
        else:
            other = FRAMES[int(len(FRAMES) * r())]
            extra.append(other)
            data[p:] = other[2][int(len(other[2]) * r()) :]  # spliced into another frame
    return bytes(data)


SEEDS = st.integers(0, 2**64 - 1)
"""Each example draws one seed; a seeded generator then makes the batch (hypothesis would be slow
drawing 200 byte strings itself, and its buffer would overflow)."""


@FUZZ
@given(SEEDS)
def test_fuzz_random_strings(seed: int) -> None:
    """Random bytes (half of them with 0x00 sprinkled in) never raise and never yield a message."""
    rnd = random.Random(seed)
    dec = Decoder("any", track_seq=False)
    for _ in range(BATCH):
        data = rnd.randbytes(rnd.randrange(0, 300))
        if rnd.random() < 0.5:
            data = data.replace(bytes([rnd.randrange(1, 256)]), b"\x00")
        assert dec.feed(data) == []
    assert dec.buffered <= MAX_ENCODED_SIZE


@FUZZ
@given(SEEDS)
def test_fuzz_mutated_frames(seed: int) -> None:
    """Mutated valid frames: everything accepted is one of the frames encoded (seq and fields)."""
    rnd = random.Random(seed)
    dec = Decoder("any", track_seq=False)  # one per batch: the 0x00 after each string ends any partial frame
    for _ in range(BATCH):
        picked = [FRAMES[int(len(FRAMES) * rnd.random())] for _ in range(1 + rnd.getrandbits(1))]
        extra: list[tuple[int, Message, bytes]] = []
        data = _mutate(rnd, [f for _, _, f in picked], extra)
        sent = {(seq, msg) for seq, msg, _ in picked + extra}
        for got in dec.feed_with_seq(data) + dec.feed_with_seq(b"\x00"):
            assert got in sent


def test_fuzz_covers_10_to_the_5_strings() -> None:
    assert 2 * FUZZ_EXAMPLES * BATCH >= 100_000


def test_bounded_memory_on_endless_garbage() -> None:
    """Neither the buffer nor the reject queue nor the layout cache grows with garbage (SPEC 2.2)."""
    rnd = random.Random(7)
    dec = Decoder("device")
    chunks = [rnd.randbytes(4096) for _ in range(16)] + [bytes(range(1, 256)) * 16, b"\xff" * 4096]
    tlm = encode(sample_telemetry(1))
    for _ in range(20):  # warm up every lazily built structure
        for c in chunks:
            dec.feed(c)
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        for _ in range(40):  # 40 x 73 kB of garbage, with CRC-valid frames NAKed in between
            for c in chunks:
                dec.feed(c)
                assert dec.buffered <= MAX_ENCODED_SIZE
            dec.feed(b"\x00" + tlm)
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert grown < 64 * 1024, grown
    assert len(dec.rejects) <= 64
    assert _tlm_struct.cache_info().currsize <= 256
    assert dec.rejected["direction"] >= 40
    endless = Decoder("host")
    for _ in range(100):
        endless.feed(b"\x5a" * 10_000)  # never a delimiter
        assert endless.buffered <= MAX_ENCODED_SIZE
    assert endless.rejected["oversize"] == 1  # one unterminated frame, counted once
    assert endless.feed(b"\x00" + tlm) == [sample_telemetry(1)]


def _corrupted(stream: bytes, p: int, how: int) -> bytes:
    if how == 0:
        return stream[:p] + bytes([stream[p] ^ 0xA5]) + stream[p + 1 :]
    if how == 1:
        return stream[:p] + stream[p + 1 :]  # byte lost
    if how == 2:
        return stream[:p] + b"\x7e" + stream[p:]  # byte inserted
    return stream[:p] + b"\x00" + stream[p + 1 :]  # byte replaced by a delimiter


def test_a_corruption_loses_at_most_the_frame_it_hit() -> None:
    """SPEC 2.6: every position, four kinds of damage; a damaged delimiter may take both neighbours."""
    kinds = [POOL[i] for i in (0, 3, 4, 5, 7, 10, 11, 12, 13, 14, 15, 17, 19, 22, -1)]  # 13 types
    pairs = list(zip(range(100, 100 + len(kinds)), kinds, strict=True))
    frames = [encode(m, s) for s, m in pairs]
    stream = b"".join(frames)
    owner: list[int] = []
    for k, f in enumerate(frames):
        owner += [k] * len(f)
    worst = 0
    for p in range(len(stream)):
        for how in range(4):
            got = Decoder("any").feed_with_seq(_corrupted(stream, p, how))
            hit = {owner[p]}
            if stream[p] == 0 and how != 2:  # the delimiter of frame owner[p] is gone
                hit.add(owner[p] + 1)
            expected = [x for k, x in enumerate(pairs) if k not in hit]
            assert all(x in pairs for x in got)
            missing = [x for x in expected if x not in got]
            assert missing == [], (p, how)
            worst = max(worst, len(pairs) - len(got))
    assert worst == 2
