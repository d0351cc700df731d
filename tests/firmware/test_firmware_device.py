"""The native firmware as a device on its pty: process conventions, conformance, the Python physics.

``firmware/build/native/rhino-fw`` (``make -C firmware``) serves the C core on a pty like
``virtual-rhino``, coupled to the Python Plant by ``python -m virtual_rhino.plant_link``.
These tests reach it through ``spawn:?device=firmware`` exactly as a user would.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from protocol import PROTOCOL_MINOR, DeviceState, Enable, SetVoltages, Telemetry
from rhino_hil.conformance.checks import CHECKS
from rhino_hil.conformance.link import RawLink
from rhino_hil.conformance.suite import run_conformance
from rhino_hil.errors import TransportError
from rhino_hil.link.firmware_device import device_command
from rhino_hil.link.transport import open_transport


def test_missing_binary_says_how_to_build_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RHINO_FIRMWARE_DIR", str(tmp_path))
    with pytest.raises(TransportError, match=r"make -C firmware"):
        device_command("firmware", sys.executable)
    with pytest.raises(TransportError, match=r"make -C firmware.*gcc-avr"):
        open_transport("spawn:?device=simavr")
    with pytest.raises(TransportError, match="unknown device"):
        device_command("arduino", sys.executable)


def test_unsupported_options_are_refused(firmware_build: Path) -> None:
    with pytest.raises(TransportError, match="faults"):
        open_transport("spawn:?device=firmware&faults=corrupt=0.1")


def test_pty_line_link_and_clean_exit(firmware_build: Path, tmp_path: Path) -> None:
    link = tmp_path / "rhino"
    record = tmp_path / "record.csv"
    proc = subprocess.Popen(
        [*device_command("firmware", sys.executable), "--link", str(link), "--seed", "4", "--record", str(record)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ),
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().decode()
        assert first.startswith("PTY /dev/pts/")
        assert os.readlink(link) == first.split()[1]
        with RawLink(str(link)) as raw:
            info = raw.hello(2.0)
            assert info is not None and info.serial == "FW1-00000004" and not info.flags & 1
            assert (info.proto_major, info.proto_minor) == (1, 1)  # the firmware implements SPEC 1.1
            assert raw.telemetry(1.0) is not None
            raw.collect(0.2)  # 200 periods at 1 kHz for the record
    finally:
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=10)
    assert code == 0
    assert not link.exists()
    rows = record.read_text().splitlines()
    assert rows[0].startswith("device_time_us,state,fault,applied_mv_elbow,") and rows[0].endswith("tool_tau_psi_nm")
    times = [int(r.split(",")[0]) for r in rows[1:]]
    assert len(times) > 100 and times[:3] == [1000, 2000, 3000]  # one row per 1 ms period, device time


TIMING_CHECKS = frozenset({"telemetry.rate", "enable.applies", "disable.zeroes", "cycle.late_reuses", "watchdog.trips"})
"""Checks that compare the device's clock with the host's wall clock within milliseconds."""


def test_conformance_suite_passes(firmware_build: Path) -> None:
    """Every check passes.  A wall-clock timing check that fails is run again (twice at most) on its own:
    on a shared 2-core machine the host's and the device's processes lose the CPU for milliseconds, and
    one pass shows the firmware meets the check; the soak test below wants every check first time."""
    url = "spawn:?device=firmware"
    fw = run_conformance(url)
    failed = [c for c in fw.checks if not c.passed]
    assert not [c for c in failed if c.id not in TIMING_CHECKS], failed
    for c in failed:
        again = [run_conformance(url, only=[c.id]).checks[0] for _ in range(2)]
        assert any(r.passed for r in again), (c, again)
    assert len(fw.checks) == len(CHECKS)  # every check ran: as many as the Python device passes (all)


@pytest.mark.soak
def test_conformance_side_by_side_with_the_python_device(firmware_build: Path) -> None:
    fw = run_conformance("spawn:?device=firmware")
    py = run_conformance("spawn:")
    assert (fw.passed, fw.failed) == (py.passed, py.failed) == (len(CHECKS), 0)
    assert [c.id for c in fw.checks] == [c.id for c in py.checks]


def _trace(url: str, cycles: int) -> list[Telemetry]:
    """Drive a lockstep device: HELLO, 20 answered periods DISABLED, ENABLE, then a fixed voltage pattern."""
    out: list[Telemetry] = []
    with RawLink(url) as link:
        info = link.hello(5.0)
        assert info is not None and info.flags & 1
        n = len(info.motors)
        tlm = link.telemetry(2.0)
        assert tlm is not None
        for k in range(cycles):
            out.append(tlm)
            if k == 20:
                reply, _ = link.request(Enable())
                assert reply is not None and not hasattr(reply, "code")
            # zero up to the first answer after ENABLE: SPEC 1.1 refuses it, 1.0 applies it
            volts = (0,) * n if k <= 21 else tuple(round(3000 * math.sin(0.01 * k + i)) for i in range(n))
            link.send(SetVoltages(tlm.telemetry_seq, volts))
            nxt = link.telemetry(2.0)
            while nxt is not None and nxt.telemetry_seq == tlm.telemetry_seq:  # the 200 ms re-send (SPEC 5.5)
                assert nxt == tlm
                nxt = link.telemetry(2.0)
            assert nxt is not None and nxt.telemetry_seq == tlm.telemetry_seq + 1, (k, nxt)
            tlm = nxt
    return out


def test_lockstep_physics_is_the_python_devices(firmware_build: Path) -> None:
    """Same scene, seed and host bytes: the same encoder counts and load-cell readings, period for period."""
    query = "lockstep=1&scene=table&seed=3"
    fw = _trace(f"spawn:?device=firmware&{query}", 250)
    py = _trace(f"spawn:?{query}", 250)
    assert [t.device_time_us for t in fw] == [t.device_time_us for t in py]
    assert [t.encoder_counts for t in fw] == [t.encoder_counts for t in py]
    assert [t.cell_raw for t in fw] == [t.cell_raw for t in py]
    assert [t.applied_mv for t in fw] == [t.applied_mv for t in py]
    assert [(t.state, t.status, t.limits) for t in fw] == [(t.state, t.status, t.limits) for t in py]
    moved = {t.encoder_counts for t in fw[100:]}
    assert len(moved) > 30 and fw[-1].state == DeviceState.ENABLED  # the arm moved: the comparison has teeth
    # applied_seq: the firmware (SPEC 1.1) does not apply the one answer to the TELEMETRY before ENABLE;
    # a 1.0 Python device does, and then differs in that one period
    diff = [i for i, (a, b) in enumerate(zip(fw, py, strict=True)) if a.applied_seq != b.applied_seq]
    assert fw[21].applied_seq == 0
    if PROTOCOL_MINOR >= 1:
        assert diff == []
    else:
        assert diff == [21] and py[21].applied_seq == py[20].telemetry_seq
