"""``rhino-hil bench codec``: the command works and measures what it claims (no timing asserts).

A tiny run in the default suite keeps the benchmark from rotting; the real measurement is
``rhino-hil bench codec`` (or ``pytest -m bench``), which prints the numbers.
"""

from __future__ import annotations

import argparse
import json

import pytest

from protocol import Decoder, Telemetry, encode
from rhino_hil.benchmarks import BENCH_MODULES, codec
from rhino_hil.benchmarks.codec import format_table, run_codec_benchmark, sample_telemetry

RATES = ("encode_fps", "decode_fps", "floor_encode_fps", "floor_decode_fps", "pymavlink_decode_fps")


def test_codec_benchmark_reports_every_rate_and_ratio() -> None:
    result = run_codec_benchmark(n_frames=40, repeats=2, read_size=100)
    for key in RATES:
        assert result[key] > 0 and len(result["samples_fps"][key]) == 2
    assert result["telemetry_wire_bytes"] == 82
    assert 60 <= result["pymavlink_wire_bytes"] <= 90  # "a message of similar size"
    assert result["decode_vs_pymavlink"] > 0 and result["floor_decode_vs_decode"] > 0
    table = format_table(result)
    assert "decode / pymavlink" in table and "floor / decode" in table


def test_sample_telemetry_is_a_6_motor_6_cell_frame() -> None:
    t = sample_telemetry(5)
    assert isinstance(t, Telemetry) and len(t.encoder_counts) == 6 and len(t.cell_raw) == 6
    assert Decoder("host").feed(encode(t)) == [t]


def test_bench_codec_command_prints_one_json_object(capsys: pytest.CaptureFixture[str]) -> None:
    """``rhino-hil bench codec --json`` (parser built from this module alone, so others cannot break it)."""
    parser = argparse.ArgumentParser()
    codec.register(parser.add_subparsers())
    args = parser.parse_args(["codec", "--json", "--frames", "20", "--repeats", "1"])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(RATES) <= set(doc)
    assert "rhino_hil.benchmarks.codec" in BENCH_MODULES


@pytest.mark.bench
def test_codec_benchmark_full() -> None:
    """The full measurement (``pytest -m bench``): prints the table; targets are reported, not asserted."""
    print(format_table(run_codec_benchmark()))
