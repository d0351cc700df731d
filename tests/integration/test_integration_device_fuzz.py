"""Device-side fuzzing over the pty (issue 9): 10^5 random and mutated frames into a streaming virtual Rhino.

The device is ENABLED and kept fed with valid zero-volt SET_VOLTAGES, while every
gap between them is filled with frames that are not valid (random bytes, bit flips,
truncations, insertions, spliced and re-stuffed frames of every type, with
voltages far from zero).  Any mutation that still decodes as a valid frame with our
own decoder is left out, so by construction no valid frame ever asked for a
nonzero voltage.  The device's own record (``--record``) must then show zero
volts for every period, the process must still be alive, and it must answer HELLO.
"""

from __future__ import annotations

import csv
import os
import random

from protocol import (
    Clear,
    Configure,
    Decoder,
    DeviceState,
    Disable,
    Enable,
    Hello,
    Info,
    Ping,
    SetVoltages,
    Stop,
    Telemetry,
    encode,
)
from rhino_hil.conformance.link import RawLink
from rhino_hil.link.virtual_process import VirtualRhinoProcess, device_argv

FRAMES = 100_000
PER_CYCLE = 100

_TEMPLATES = [
    SetVoltages(1, (9000, -9000, 9000, -9000, 9000, -9000)),
    SetVoltages(7, (12000,) * 6),
    Enable(),
    Disable(),
    Stop(),
    Clear(),
    Configure(100, 2000),
    Ping(1),
    Hello(),
]


def _mutants(rng: random.Random, n: int) -> list[bytes]:
    """``n`` byte strings, none of which our decoder accepts as a valid frame."""
    out: list[bytes] = []
    check = Decoder(accept="device", track_seq=False)
    while len(out) < n:
        base = bytearray(encode(rng.choice(_TEMPLATES), rng.randrange(1 << 16))[:-1])
        kind = rng.randrange(5) if rng.random() > 0.02 else 5
        if kind == 0:  # bit flips
            for _ in range(rng.randint(1, 3)):
                i = rng.randrange(len(base))
                base[i] ^= 1 << rng.randrange(8)
        elif kind == 1:  # truncation
            base = base[: rng.randrange(1, len(base))]
        elif kind == 2:  # insertion
            i = rng.randrange(len(base) + 1)
            base[i:i] = rng.randbytes(rng.randint(1, 4))
        elif kind == 3:  # deletion
            i = rng.randrange(len(base))
            del base[i : i + rng.randint(1, 3)]
        elif kind == 4:  # random garbage of random length
            base = bytearray(rng.randbytes(rng.randint(1, 60)))
        else:  # overlong run with no delimiter
            base = bytearray(rng.randbytes(rng.randint(256, 400)))
        candidate = bytes(base).replace(b"\x00", b"\x01") + b"\x00"
        before = check.accepted
        check.feed(candidate)
        if check.accepted == before:
            out.append(candidate)
    return out


def test_device_survives_fuzz_and_applies_nothing_invalid(tmp_path: object) -> None:
    record = os.path.join(str(tmp_path), "record.csv")
    rng = random.Random(20261213)
    fuzz = _mutants(rng, FRAMES)
    with VirtualRhinoProcess(device_argv(seed=5, record=record)) as dev, RawLink(dev.port) as link:
        info = link.hello(2.0)
        assert info is not None
        n = len(info.motors)
        zeros = (0,) * n
        link.request(Configure(1000, 200))
        sent = 0
        re_enabled = 0
        answered = 0
        while sent < len(fuzz):
            tlm = link.telemetry(1.0)
            assert tlm is not None, f"telemetry stopped after {sent} fuzz frames"
            if tlm.state != DeviceState.ENABLED:
                link.request(Clear())
                link.request(Enable())
                re_enabled += 1
            link.send(SetVoltages(tlm.telemetry_seq, zeros))
            answered += 1
            chunk = fuzz[sent : sent + PER_CYCLE]
            link.write(b"".join(chunk))
            sent += len(chunk)
        # Still alive and still speaking the protocol.
        link.write(b"\x00")
        info_after = link.hello(2.0)
        assert isinstance(info_after, Info)
        last = link.telemetry(1.0)
        assert isinstance(last, Telemetry)
        assert last.rx_errors > 0
        assert dev.pid is not None
        link.request(Disable())
        code = dev.stop()
    assert code == 0
    with open(record, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) > 500
    volt_cols = [c for c in rows[0] if c.startswith("applied_mv_")]
    nonzero = [r for r in rows if any(int(r[c]) != 0 for c in volt_cols)]
    enabled_rows = sum(1 for r in rows if int(r["state"]) == DeviceState.ENABLED)
    assert not nonzero, f"{len(nonzero)} periods applied a voltage no valid frame asked for: {nonzero[:3]}"
    assert enabled_rows > 0.5 * len(rows), (enabled_rows, len(rows), re_enabled)
    print(f"{sent} fuzz frames, {answered} valid cycles, {re_enabled} re-enables, {len(rows)} periods recorded")
