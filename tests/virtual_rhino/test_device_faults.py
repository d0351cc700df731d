"""Fault injection: parsing, seeded byte and frame faults, the delay line, and the model with faults."""

from __future__ import annotations

import pytest
from vrhost import DoublePlant, Host

from protocol import Enable, Encoder, Hello, Ping
from virtual_rhino.faults import DelayLine, FaultConfig, FaultInjector, FaultSpecError, parse_faults
from virtual_rhino.model import DeviceModel


def test_parse_faults() -> None:
    c = parse_faults("corrupt=0.001, drop=0.05,latency_ms=3,jitter_ms=1.5,disconnect_after_s=10,down_s=0.2")
    assert c == FaultConfig(0.001, 0.05, 3.0, 1.5, 10.0, 0.2)
    assert c.byte_faults and c.delays
    assert parse_faults(None) == parse_faults("") == FaultConfig()
    assert not FaultConfig().byte_faults and not FaultConfig().delays


@pytest.mark.parametrize("bad", ["corrupt", "nonsense=1", "drop=x", "drop=1.5", "latency_ms=-1", "disconnect_after_s=0",
                                 "jitter_ms=nan"])
def test_parse_faults_errors_name_the_key(bad: str) -> None:
    with pytest.raises(FaultSpecError, match="--faults"):
        parse_faults(bad)


def test_corruption_is_seeded_and_at_the_requested_rate() -> None:
    data = bytes(range(1, 256)) * 400  # 102000 bytes
    a = FaultInjector(FaultConfig(corrupt=0.01), seed=5)
    b = FaultInjector(FaultConfig(corrupt=0.01), seed=5)
    out_a = b"".join(a.outbound(data[i:i + 97]) for i in range(0, len(data), 97))
    assert out_a == b.outbound(data)
    flips = sum(x != y for x, y in zip(out_a, data, strict=True))
    assert 800 <= flips <= 1250  # 1020 expected; binomial sd 32
    assert flips == a.counts["tx_bytes_corrupted"]
    assert FaultInjector(FaultConfig(corrupt=0.01), seed=6).outbound(data) != out_a


def test_drop_loses_whole_frames_only() -> None:
    enc = Encoder()
    frames = [enc.encode(Ping(i)) for i in range(2000)]
    inj = FaultInjector(FaultConfig(drop=0.25), seed=1)
    out = b"".join(inj.inbound(f[:3]) + inj.inbound(f[3:]) for f in frames)
    kept = out.split(b"\x00")[:-1]
    assert set(kept) <= {f[:-1] for f in frames}
    assert 1350 <= len(kept) <= 1650 and inj.counts["rx_frames_dropped"] == 2000 - len(kept)


def test_delay_line_keeps_order_under_jitter() -> None:
    line = DelayLine()
    inj = FaultInjector(FaultConfig(latency_ms=2, jitter_ms=5), seed=3)
    for i in range(50):
        line.push(bytes([i]), i * 0.001 + inj.delay_s())
    out = b"".join(line.pop_due(t * 0.001) for t in range(0, 100))
    assert out == bytes(range(50)) and len(line) == 0 and line.next_release_s() is None


def test_model_with_drop_all_hears_nothing_and_with_corruption_is_reproducible() -> None:
    deaf = Host(DeviceModel(DoublePlant(), faults=FaultInjector(FaultConfig(drop=1.0))))
    assert deaf.send_bytes(b"\x00" + deaf.enc.encode(Hello())) == []

    def run() -> bytes:
        h = Host(DeviceModel(DoublePlant(), faults=FaultInjector(FaultConfig(corrupt=0.002), seed=9)))
        h.send_bytes(b"\x00" + h.enc.encode(Hello()))
        h.send(Enable())
        h.wait(300_000)
        assert h.dec.rejected_total > 0  # the host saw corrupted frames (about 45 flips expected)
        return bytes(h.raw)

    a, b = run(), run()
    assert a == b
    assert len(a) > 10_000
