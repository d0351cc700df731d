"""The fuzz of issue 9 against the native firmware over its pty: it never stops answering, never applies a bad frame.

The frames and the procedure are those of ``tests/integration/test_integration_device_fuzz.py``
(its mutant generator is loaded from that file, so both devices meet the same fuzz): the
firmware is ENABLED and kept fed with valid zero-volt SET_VOLTAGES while every gap is filled
with frames our decoder rejects, most of them mutated frames asking for large voltages.  The
firmware's ``--record`` must show zero volts in every period.  10^4 frames run by default,
the full 10^5 under ``-m soak``.
"""

from __future__ import annotations

import csv
import importlib.util
import os
import random
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from protocol import Clear, Configure, DeviceState, Disable, Enable, Info, SetVoltages, Telemetry
from rhino_hil.conformance.link import RawLink
from rhino_hil.link.firmware_device import device_command
from rhino_hil.link.virtual_process import VirtualRhinoProcess, device_argv

PER_CYCLE = 100


def _mutant_generator() -> Callable[[random.Random, int], list[bytes]]:
    path = Path(__file__).resolve().parents[1] / "integration" / "test_integration_device_fuzz.py"
    spec = importlib.util.spec_from_file_location("_issue9_fuzz", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    gen: Callable[[random.Random, int], list[bytes]] = mod._mutants
    return gen


def _fuzz(tmp_path: Path, frames: int) -> None:
    record = os.path.join(str(tmp_path), "record.csv")
    fuzz = _mutant_generator()(random.Random(20261214), frames)
    command = device_command("firmware", sys.executable)
    with VirtualRhinoProcess(device_argv(seed=5, record=record), command=command) as dev, RawLink(dev.port) as link:
        info = link.hello(2.0)
        assert info is not None
        zeros = (0,) * len(info.motors)
        link.request(Configure(1000, 200))
        sent = re_enabled = 0
        while sent < len(fuzz):
            tlm = link.telemetry(1.0)
            assert tlm is not None, f"telemetry stopped after {sent} fuzz frames"
            if tlm.state != DeviceState.ENABLED:
                link.request(Clear())
                link.request(Enable())
                re_enabled += 1
            link.send(SetVoltages(tlm.telemetry_seq, zeros))
            chunk = fuzz[sent : sent + PER_CYCLE]
            link.write(b"".join(chunk))
            sent += len(chunk)
        link.write(b"\x00")
        assert isinstance(link.hello(2.0), Info)  # still alive, still speaking the protocol
        last = link.telemetry(1.0)
        assert isinstance(last, Telemetry) and last.rx_errors > 0
        assert dev.pid is not None
        link.request(Disable())
        code = dev.stop()
    assert code == 0
    with open(record, newline="") as fh:
        rows = list(csv.DictReader(fh))
    volt_cols = [c for c in rows[0] if c.startswith("applied_mv_")]
    nonzero = [r for r in rows if any(int(r[c]) != 0 for c in volt_cols)]
    enabled_rows = sum(1 for r in rows if int(r["state"]) == DeviceState.ENABLED)
    assert not nonzero, f"{len(nonzero)} periods applied a voltage no valid frame asked for: {nonzero[:3]}"
    assert len(rows) > 50 and enabled_rows > 0.5 * len(rows), (enabled_rows, len(rows), re_enabled)
    print(f"{sent} fuzz frames, {re_enabled} re-enables, {len(rows)} periods recorded")


def test_firmware_survives_fuzz(firmware_build: Path, tmp_path: Path) -> None:
    _fuzz(tmp_path, 10_000)


@pytest.mark.soak
def test_firmware_survives_full_fuzz(firmware_build: Path, tmp_path: Path) -> None:
    _fuzz(tmp_path, 100_000)
