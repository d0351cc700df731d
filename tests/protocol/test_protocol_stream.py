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
from protocol.messages import _TLM_CACHE
from rhino_hil.benchmarks.codec import sample_telemetry

BATCH = 200
"""Byte strings per hypothesis example (issue 2: batches keep 10^5 strings within seconds)."""
FUZZ_EXAMPLES = 260
"""Examples per fuzz test; two tests of 260 x 200 = 104 000 strings together."""

VECTORS = load_vectors("messages")
POOL: list[Message] = [message_from_fields(v["type"], v["fields"]) for v in VECTORS]
POOL += [sample_telemetry(i) for i in range(8)]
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


def _mutate(rnd: random.Random, frames: list[bytes], extra: list[bytes]) -> bytes:
    """Damage the concatenated ``frames``; frames encoded for splicing are appended to ``extra``."""
    data = bytearray(b"".join(frames))
    for _ in range(rnd.randint(1, 3)):
        kind = rnd.randrange(9)
        p = rnd.randrange(len(data)) if data else 0
        if not data:
            data.extend(rnd.randbytes(3))
        elif kind == 0:
            data[p] ^= 1 << rnd.randrange(8)  # bit flip
        elif kind == 1:
            data[p] = rnd.randrange(256)  # byte replaced
        elif kind == 2:
            data.insert(p, rnd.randrange(256))  # byte inserted
        elif kind == 3:
            del data[p]  # byte lost
        elif kind == 4:
            del data[p:]  # truncated
        elif kind == 5:
            data.insert(p, 0)  # delimiter inserted
        elif kind == 6:
            q = rnd.randrange(len(data))
            data[min(p, q) : max(p, q)] = data[min(p, q) : max(p, q)] * 2  # slice repeated
        elif kind == 7:
            data[p : p + 4] = rnd.randbytes(rnd.randint(1, 6))  # burst
        else:
            other = encode(rnd.choice(POOL), rnd.randrange(0x10000))
            extra.append(other)
            data[p:] = other[rnd.randrange(len(other)) :]  # spliced into another frame
    return bytes(data)


@FUZZ
@given(st.randoms(use_true_random=False))
def test_fuzz_random_strings(rnd: random.Random) -> None:
    """Random bytes (half of them with 0x00 sprinkled in) never raise and never yield a message."""
    dec = Decoder("any", track_seq=False)
    for _ in range(BATCH):
        data = rnd.randbytes(rnd.randrange(0, 300))
        if rnd.random() < 0.5:
            data = data.replace(bytes([rnd.randrange(1, 256)]), b"\x00")
        assert dec.feed(data) == []
    assert dec.buffered <= MAX_ENCODED_SIZE


@FUZZ
@given(st.randoms(use_true_random=False))
def test_fuzz_mutated_frames(rnd: random.Random) -> None:
    """Mutated valid frames: everything accepted is one of the frames encoded (seq and fields)."""
    for _ in range(BATCH):
        picked = [(rnd.randrange(0x10000), rnd.choice(POOL)) for _ in range(rnd.randint(1, 3))]
        frames = [encode(msg, seq) for seq, msg in picked]
        extra: list[bytes] = []
        data = _mutate(rnd, frames, extra)
        sent = set(frames + extra)
        dec = Decoder("any", track_seq=False)
        for seq, msg in dec.feed_with_seq(data) + dec.feed_with_seq(b"\x00"):
            assert encode(msg, seq) in sent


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
        for rounds in range(40):  # 40 x 73 kB of garbage, with CRC-valid frames NAKed in between
            for c in chunks:
                dec.feed(c)
                assert dec.buffered <= MAX_ENCODED_SIZE
            dec.feed(b"\x00" + tlm)
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert rounds == 39 and grown < 64 * 1024, grown
    assert len(dec.rejects) <= 64
    assert len(_TLM_CACHE) < 200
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
    frames = [encode(m, s) for s, m in zip(range(100, 130), POOL[:30], strict=True)]
    pairs = list(zip(range(100, 130), POOL[:30], strict=True))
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
