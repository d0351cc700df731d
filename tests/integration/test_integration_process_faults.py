"""Process faults of issue 9: a host killed mid-motion, a host that closes and reopens the port.

The device is a real ``virtual-rhino`` process on a pty in real-time mode; hosts are
real processes or sessions opened with pyserial, as with a board on USB.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

from protocol import Clear, DeviceState, Enable, Fault, NakCode, SetVoltages
from rhino_hil.conformance.link import RawLink
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport
from rhino_hil.link.virtual_process import VirtualRhinoProcess, device_argv

WATCHDOG_MS = 50
PERIOD_US = 1000

HOST = """
import sys
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport
s = Session(open_transport(sys.argv[1]))
s.handshake()
s.configure(1000, int(sys.argv[2]))
s.enable()
print("RUNNING", flush=True)
while True:
    smp = s.read_telemetry(1.0)
    if smp is not None:
        seq = smp.telemetry.telemetry_seq
        # every fresh command differs from the one before, so the device record shows when they stop
        s.send_voltages(seq, [2.0 + (seq % 200) * 0.001, 0, 0, 0, 0, 0])
"""


def _read_record(path: str) -> list[dict[str, int]]:
    with open(path, newline="") as fh:
        return [{k: int(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def test_host_killed_mid_motion_outputs_zero_within_watchdog(tmp_path: object) -> None:
    record = os.path.join(str(tmp_path), "record.csv")
    with VirtualRhinoProcess(device_argv(seed=9, record=record)) as dev:
        host = subprocess.Popen(
            [sys.executable, "-c", HOST, dev.port, str(WATCHDOG_MS)], stdout=subprocess.PIPE, text=True
        )
        try:
            assert host.stdout is not None
            assert host.stdout.readline().strip() == "RUNNING"
            time.sleep(0.3)
        finally:
            host.send_signal(signal.SIGKILL)
            host.wait(timeout=5)
        time.sleep(0.2)
        # A new host finds the fault latched: nothing moves until it clears it.
        with RawLink(dev.port) as link:
            assert link.hello(2.0) is not None
            tlm = link.telemetry(1.0)
            assert tlm is not None
            assert (tlm.state, tlm.fault) == (DeviceState.FAULTED, Fault.WATCHDOG)
            assert tlm.applied_mv == (0,) * len(tlm.applied_mv)
            reply, _ = link.request(Enable())
            assert reply is not None and getattr(reply, "code", None) == NakCode.BAD_STATE
            reply, _ = link.request(SetVoltages(tlm.telemetry_seq, (1000, 0, 0, 0, 0, 0)))
            assert getattr(reply, "code", None) == NakCode.BAD_STATE
            link.request(Clear())
            tlm = link.telemetry(1.0)
            assert tlm is not None and tlm.state == DeviceState.DISABLED
        assert dev.stop() == 0
    rows = _read_record(record)
    elbow = next(c for c in rows[0] if c.startswith("applied_mv_"))
    fault_i = next(i for i, r in enumerate(rows) if r["state"] == DeviceState.FAULTED)
    driven = [i for i in range(fault_i) if rows[i][elbow] != 0]
    assert len(driven) > 100, "the host never drove the arm"
    last_change = max(i for i in driven[1:] if rows[i][elbow] != rows[i - 1][elbow])
    gap_us = rows[fault_i]["device_time_us"] - rows[last_change]["device_time_us"]
    assert WATCHDOG_MS * 1000 - PERIOD_US <= gap_us <= WATCHDOG_MS * 1000 + 2 * PERIOD_US, gap_us
    assert rows[fault_i]["fault"] == Fault.WATCHDOG
    after = rows[fault_i:]
    assert all(r[c] == 0 for r in after for c in r if c.startswith("applied_mv_")), "a voltage after the trip"


def test_close_and_reopen_while_streaming_acts_on_no_stale_frame() -> None:
    with VirtualRhinoProcess(device_argv(seed=11)) as dev:
        first = Session(open_transport(dev.port))
        first.handshake()
        first.configure(1000, WATCHDOG_MS)
        first.enable()
        last_seq = last_time_us = 0
        for _ in range(100):
            smp = first.read_telemetry(1.0)
            assert smp is not None
            last_seq, last_time_us = smp.telemetry.telemetry_seq, smp.telemetry.device_time_us
            first.send_voltages(last_seq, [1.0, 0, 0, 0, 0, 0])
        first.transport.close()  # abrupt: no DISABLE, bytes still in flight both ways

        second = Session(open_transport(dev.port))
        try:
            second.handshake()
            fresh = []
            for _ in range(80):
                smp = second.read_telemetry(1.0)
                assert smp is not None
                fresh.append(smp.telemetry)
            # The host acted on nothing from before the reopen ...
            assert all(t.telemetry_seq > last_seq for t in fresh)
            assert all(0 < (t.device_time_us - last_time_us) & 0xFFFFFFFF < 1 << 31 for t in fresh)
            # ... and neither did the device: the old session's commands stopped, its watchdog tripped,
            # and nothing is applied again until the new host clears the fault.
            states = {(t.state, t.fault) for t in fresh[-10:]}
            assert states == {(DeviceState.FAULTED, Fault.WATCHDOG)}, states
            assert all(t.applied_mv == (0,) * len(t.applied_mv) for t in fresh[-10:])
            second.clear()
            second.enable()
            # Answer the newest TELEMETRY each time, as the loop does: TELEMETRY queued while ENABLE waited for
            # its ACK is stale (SPEC 4.6), and a host that answers the oldest one first never catches up on a
            # busy machine (measured: 0 mV applied after 5 answers under the two-worker suite).
            applied = []
            for _ in range(50):
                smp = second.read_telemetry(1.0, latest=True)
                assert smp is not None
                applied.append(smp.telemetry.applied_mv[0])
                if applied[-1] == 500:
                    break
                second.send_voltages(smp.telemetry.telemetry_seq, [0.5, 0, 0, 0, 0, 0])
            assert applied[-1] == 500, applied
            second.disable()
        finally:
            second.close()
