"""``rhino-hil bench codec``: TELEMETRY frames per second through the protocol codec.

Five rates, all measured in the same run on the same TELEMETRY stream (6 motors,
6 load-cell channels, 82 bytes per frame on the wire):

``encode_fps``
    :class:`protocol.Encoder` turning :class:`protocol.Telemetry` objects into frames.
``decode_fps``
    :class:`protocol.Decoder` turning one long byte stream back into objects,
    with every check of SPEC 2 and 3 (sizes, COBS, CRC, header, length, sequence).
``floor_encode_fps`` / ``floor_decode_fps``
    The floor: the same bytes produced and parsed with bare ``struct`` pack/unpack,
    ``binascii.crc_hqx`` and ``cobs``, with no message objects and no checks
    beyond the CRC; the decode floor returns its unpacked tuples per read like a
    decoder returns its messages (a loop that dropped them at once would let the
    allocator recycle one tuple and measure less than decoding).  No Python
    decoder of this format can be much faster.
``pymavlink_decode_fps``
    pymavlink's MAVLink 2 parser (``MAVLink.parse_buffer``) on a stream of
    HIGHRES_IMU messages (63-byte payload, 75 bytes on the wire), the nearest
    common MAVLink message in size, as installed (its CRC in Rust, via fastcrc).
``pymavlink_python_crc_decode_fps``
    The same with pymavlink's pure-Python CRC fallback: context only, the
    targets use ``pymavlink_decode_fps``.

The three decoders get the same stream in the same ``--read-size`` chunks (a
partial frame at the end of a chunk is carried over).  Each rate is the median
of ``--repeats`` rounds and each ratio the median of the per-round ratios; the
rounds interleave the measurements so that load changes on a shared machine
hit all of them alike.  Times are this process's CPU time
(``time.process_time``), so time spent waiting for a core another process holds
is not counted.
"""

from __future__ import annotations

import argparse
import binascii
import json
import platform
import statistics
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

from cobs import cobs

from protocol import Decoder, Encoder, MsgType, Telemetry, encode
from protocol.framing import CRC_RESIDUES

__all__ = ["format_table", "register", "run_codec_benchmark", "sample_telemetry"]

READ_SIZE = 1024
"""Bytes handed to each decoder per call: a host reads its port in chunks like
this and handles the messages of each chunk before the next, so no decoder
keeps thousands of decoded objects alive (which would measure the allocator)."""
TARGET_VS_PYMAVLINK = 5.0
"""Issue 2: decode at least 5x pymavlink's MAVLink 2 parser."""
TARGET_VS_FLOOR = 2.0
"""Issue 2: decode within 2x of the bare struct + CRC + COBS floor."""


def sample_telemetry(i: int) -> Telemetry:
    """A realistic TELEMETRY (6 motors, 6 cells) whose values change with ``i``.

    Parameters
    ----------
    i
        Frame index; becomes the telemetry sequence and moves the time and counts.

    Returns
    -------
    Telemetry
        The message for frame ``i``.
    """
    k = i % 1000
    return Telemetry(
        device_time_us=1_000_000 + 1000 * i,
        telemetry_seq=i + 1,
        applied_seq=i,
        turnaround_us=350 + k % 50,
        status=0x0001,
        rx_errors=0,
        limits=0,
        state=2,
        fault=0,
        encoder_counts=(-512 + k, 1200 - k, 3 * k, -7 * k, 11, -k),
        applied_mv=(1500 - k, -2200 + k, 300, -400, 0, 12000),
        cell_raw=(400 + k % 7, -30, 12, -405, 28, -9),
    )


def _floor_codec(n_motors: int, n_cells: int) -> tuple[struct.Struct, Callable[[tuple[int, ...]], bytes]]:
    layout = struct.Struct(f"<BBHIIIIHHHBBBB{n_motors}i{n_motors}h{n_cells}h")
    pack = layout.pack
    crc = binascii.crc_hqx
    stuff = cobs.encode

    def encode_floor(values: tuple[int, ...]) -> bytes:
        raw = pack(*values)
        return stuff(raw + crc(raw, 0xFFFF).to_bytes(2, "little")) + b"\x00"

    return layout, encode_floor


def _flat(seq: int, t: Telemetry) -> tuple[int, ...]:
    nm, nc = len(t.encoder_counts), len(t.cell_raw)
    head = (1, int(MsgType.TELEMETRY), seq & 0xFFFF, t.device_time_us, t.telemetry_seq, t.applied_seq)
    mid = (t.turnaround_us, t.status, t.rx_errors, t.limits, t.state, t.fault, nm, nc)
    return head + mid + t.encoder_counts + t.applied_mv + t.cell_raw


def _pymavlink_stream(n_frames: int) -> tuple[bytes, Any]:
    try:
        from pymavlink.dialects.v20 import common as mavlink2
    except ImportError as exc:  # extra "bench" not installed
        raise SystemExit("rhino-hil bench codec needs pymavlink: pip install 'rhino-hil[bench]'") from exc
    sender = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = []
    for i in range(n_frames):
        accel, gyro, mag = (0.1, -0.2, 9.81), (0.01, 0.02, -0.03), (0.3, 0.4, -0.5)
        pressures = (1013.25, 0.5, 120.0, 25.0)
        msg = mavlink2.MAVLink_highres_imu_message(1_000_000 + 1000 * i, *accel, *gyro, *mag, *pressures, 0x1FFF, 1)
        frames.append(msg.pack(sender))
    return b"".join(frames), mavlink2


def run_codec_benchmark(n_frames: int = 500, repeats: int = 41, read_size: int = READ_SIZE) -> dict[str, Any]:
    """Measure the five rates and their ratios; see the module docstring.

    Parameters
    ----------
    n_frames
        TELEMETRY frames per measurement.
    repeats
        Rounds; each rate is the median over rounds.
    read_size
        Bytes per ``feed`` / ``parse_buffer`` call, as a host's serial reads deliver them.

    Returns
    -------
    dict
        ``encode_fps``, ``decode_fps``, ``floor_encode_fps``, ``floor_decode_fps``,
        ``pymavlink_decode_fps`` (frames per second), ratios, frame sizes and the
        per-round samples.
    """
    messages = [sample_telemetry(i) for i in range(n_frames)]
    frames = [encode(m, i) for i, m in enumerate(messages)]
    stream = b"".join(frames)
    nm, nc = len(messages[0].encoder_counts), len(messages[0].cell_raw)
    layout, encode_floor = _floor_codec(nm, nc)
    flats = [_flat(i, m) for i, m in enumerate(messages)]
    if b"".join(encode_floor(v) for v in flats) != stream:
        raise AssertionError("floor encoder does not produce the codec's bytes")
    mav_stream, mavlink2 = _pymavlink_stream(n_frames)
    chunks = [stream[i : i + read_size] for i in range(0, len(stream), read_size)]
    mav_chunks = [mav_stream[i : i + read_size] for i in range(0, len(mav_stream), read_size)]
    unpack_from = layout.unpack_from
    crc = binascii.crc_hqx
    unstuff = cobs.decode
    residues = CRC_RESIDUES  # the decoder's CRC check, so the floor is no slower than it needs to be

    def run_encode() -> int:
        enc = Encoder()
        for m in messages:
            enc.encode(m)
        return n_frames

    def run_floor_encode() -> int:
        for v in flats:
            encode_floor(v)
        return n_frames

    def run_decode() -> int:
        decoder = Decoder("host")
        count = 0
        for chunk in chunks:
            count += len(decoder.feed(chunk))
        return count

    def run_floor_decode() -> int:
        count = 0
        tail = b""
        for chunk in chunks:
            parts = (tail + chunk).split(b"\x00")
            tail = parts.pop()
            values = []  # handed to the caller per read, as every decoder's result is
            for body in parts:
                raw = unstuff(body)
                if crc(raw, 0xFFFF) == residues[raw[-1] ^ raw[-2]]:
                    values.append(unpack_from(raw))
            count += len(values)
        return count

    def run_pymavlink() -> int:
        receiver = mavlink2.MAVLink(None)
        count = 0
        for chunk in mav_chunks:
            count += len(receiver.parse_buffer(chunk) or [])
        return count

    def run_pymavlink_python_crc() -> int:
        # pymavlink computes its CRC with the Rust package fastcrc when installed (it is a
        # dependency); this variant forces its own pure-Python CRC, for context only.
        fast_crc = mavlink2.x25crc
        mavlink2.x25crc = getattr(mavlink2, "_x25crc_slow", fast_crc)
        try:
            return run_pymavlink()
        finally:
            mavlink2.x25crc = fast_crc

    runs: dict[str, Callable[[], int]] = {
        "encode_fps": run_encode,
        "decode_fps": run_decode,
        "floor_encode_fps": run_floor_encode,
        "floor_decode_fps": run_floor_decode,
        "pymavlink_decode_fps": run_pymavlink,
        "pymavlink_python_crc_decode_fps": run_pymavlink_python_crc,
    }
    samples: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, fn in runs.items():
            t0 = time.process_time()
            done = fn()
            elapsed_s = time.process_time() - t0
            if done != n_frames:
                raise AssertionError(f"{name}: {done} of {n_frames} frames")
            samples[name].append(n_frames / elapsed_s)
    result: dict[str, Any] = {name: round(statistics.median(s)) for name, s in samples.items()}
    # Ratios per round, then the median: a load spike slows one round's five
    # measurements together, so per-round ratios are steadier than ratios of medians.
    def ratio(num: str, den: str) -> float:
        return round(statistics.median(a / b for a, b in zip(samples[num], samples[den], strict=True)), 2)

    result["decode_vs_pymavlink"] = ratio("decode_fps", "pymavlink_decode_fps")
    result["floor_decode_vs_decode"] = ratio("floor_decode_fps", "decode_fps")
    result["floor_encode_vs_encode"] = ratio("floor_encode_fps", "encode_fps")
    result["decode_vs_pymavlink_python_crc"] = ratio("decode_fps", "pymavlink_python_crc_decode_fps")
    result["meets_targets"] = bool(
        result["decode_vs_pymavlink"] >= TARGET_VS_PYMAVLINK and result["floor_decode_vs_decode"] <= TARGET_VS_FLOOR
    )
    result["telemetry_wire_bytes"] = len(frames[0])
    result["pymavlink_wire_bytes"] = len(mav_stream) // n_frames
    result["n_frames"] = n_frames
    result["read_size"] = read_size
    result["repeats"] = repeats
    result["python"] = platform.python_version()
    result["samples_fps"] = {name: [round(x) for x in s] for name, s in samples.items()}
    return result


def format_table(result: dict[str, Any]) -> str:
    """Render a benchmark result as a readable table with the ratios.

    Parameters
    ----------
    result
        What :func:`run_codec_benchmark` returned.

    Returns
    -------
    str
        Several lines of text.
    """
    lines = [
        f"codec benchmark: TELEMETRY {result['telemetry_wire_bytes']} B/frame, "
        f"{result['n_frames']} frames x {result['repeats']} rounds (medians), "
        f"{result['read_size']} B reads, Python {result['python']}",
        f"{'measurement':<24}{'frames/s':>12}",
    ]
    for name in ("encode_fps", "floor_encode_fps", "decode_fps", "floor_decode_fps", "pymavlink_decode_fps"):
        lines.append(f"{name:<24}{result[name]:>12,}")
    lines.append(f"{'pymavlink, Python CRC':<24}{result['pymavlink_python_crc_decode_fps']:>12,}  (context only)")
    lines += [
        f"decode / pymavlink      {result['decode_vs_pymavlink']:>11.2f}x  (target >= {TARGET_VS_PYMAVLINK:g}x)",
        f"floor / decode          {result['floor_decode_vs_decode']:>11.2f}x  (target <= {TARGET_VS_FLOOR:g}x)",
        f"floor / encode          {result['floor_encode_vs_encode']:>11.2f}x",
        f"decode / pymavlink (Python CRC) {result['decode_vs_pymavlink_python_crc']:>5.2f}x  (context only)",
        f"targets met: {'yes' if result['meets_targets'] else 'NO'}",
    ]
    return "\n".join(lines)


def _main(args: argparse.Namespace) -> int:
    result = run_codec_benchmark(n_frames=args.frames, repeats=args.repeats, read_size=args.read_size)
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(format_table(result))
    sys.stdout.flush()
    return 0


def register(subparsers: Any) -> None:
    """Add ``codec`` to the ``bench`` sub-commands.

    Parameters
    ----------
    subparsers
        The ``bench`` command's subparsers object.
    """
    parser = subparsers.add_parser("codec", help="protocol encode/decode rate vs struct floor and pymavlink")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--frames", type=int, default=500, help="TELEMETRY frames per measurement")
    parser.add_argument("--repeats", type=int, default=41, help="rounds; rates are medians")
    parser.add_argument("--read-size", type=int, default=READ_SIZE, help="bytes per decoder call")
    parser.set_defaults(func=_main)
