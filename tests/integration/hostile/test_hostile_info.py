"""A hostile INFO cannot raise the host's limits (issue 19, safety items 3 and 4).

The device is a scripted pty peer built on ``protocol/``; the host under test is the real
:class:`~rhino_hil.link.session.Session` on the pty, as it opens a USB port.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time

import pytest
from linkpeer import PtyPeer, answer_info, make_info

from protocol import Configure, SetVoltages
from rhino_hil.control.supervisor import SupervisorLimits
from rhino_hil.device import HOST_VOLTAGE_LIMIT_MV
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport


def _received(peer: PtyPeer, kind: type) -> list:
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        got = [m for _, m in peer.received if isinstance(m, kind)]
        if got:
            return got
        time.sleep(0.01)
    return []


@pytest.mark.parametrize("claimed_mv", [30_000, 65_535])
def test_info_cannot_raise_the_voltage_clamp(claimed_mv: int) -> None:
    """INFO voltage_limit_mv = 30 V (or the u16 maximum) still gives the 12 V motors at most 12 V."""
    peer = PtyPeer(answer_info(dataclasses.replace(make_info(), voltage_limit_mv=claimed_mv)))
    try:
        with Session(open_transport(peer.path)) as s:
            dev = s.handshake()
            assert dev.voltage_limit_mv == HOST_VOLTAGE_LIMIT_MV
            assert dev.info_voltage_limit_mv == claimed_mv
            assert SupervisorLimits.from_device(dev).voltage_limit_v == (HOST_VOLTAGE_LIMIT_MV / 1000,) * 6
            s.send_voltages(0, [30.0, -30.0, 40.0, 0.0, 0.0, 0.0])
            sv = _received(peer, SetVoltages)
        assert sv and max(abs(v) for v in sv[0].voltages_mv) == HOST_VOLTAGE_LIMIT_MV
    finally:
        peer.close()


def test_info_can_lower_the_voltage_clamp() -> None:
    peer = PtyPeer(answer_info(dataclasses.replace(make_info(), voltage_limit_mv=6_000)))
    try:
        with Session(open_transport(peer.path)) as s:
            assert s.handshake().voltage_limit_mv == 6_000
            s.send_voltages(0, [30.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            sv = _received(peer, SetVoltages)
        assert sv[0].voltages_mv[0] == 6_000
    finally:
        peer.close()


def test_info_watchdog_default_out_of_spec_is_not_sent_back() -> None:
    """INFO watchdog_default_ms = 65535: the host's CONFIGURE stays inside SPEC 4.3 (<= 2000 ms)."""
    peer = PtyPeer(answer_info(dataclasses.replace(make_info(), watchdog_default_ms=65_535)))
    try:
        with Session(open_transport(peer.path)) as s:
            s.handshake()
            s.configure(1000)
            cfg = _received(peer, Configure)
            with pytest.raises(ValueError, match=r"outside SPEC 4\.3"):
                s.configure(1000, 100_000)
        assert cfg[0].watchdog_ms == 2000
    finally:
        peer.close()


def test_virtual_rhino_refuses_a_watchdog_outside_the_spec() -> None:
    proc = subprocess.run([sys.executable, "-m", "virtual_rhino", "--watchdog-ms", "100000"],
                          capture_output=True, text=True, timeout=30)  # fmt: skip
    assert proc.returncode == 2
    assert "outside SPEC 4.3" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("n_motors", [3, 11])
def test_the_xr1_controller_refuses_a_device_of_another_shape(n_motors: int) -> None:
    """3 or 11 motors decode fine, but the XR-1 controller says so at the handshake, not as an IndexError."""
    from protocol import MotorInfo
    from rhino_hil.device import DeviceDescription
    from rhino_hil.errors import HandshakeError
    from rhino_hil.teach.application import ImpedanceApp

    info = dataclasses.replace(make_info(), motors=tuple(MotorInfo(f"m{i}", 500_400) for i in range(n_motors)))
    with pytest.raises(HandshakeError, match=f"{n_motors} motors"):
        ImpedanceApp().start(DeviceDescription.from_info(info), 1e-3)
    zero = dataclasses.replace(make_info(), motors=(*make_info().motors[:5], MotorInfo("gripper", 0)))
    with pytest.raises(HandshakeError, match="zero or negative"):
        ImpedanceApp().start(DeviceDescription.from_info(zero), 1e-3)
