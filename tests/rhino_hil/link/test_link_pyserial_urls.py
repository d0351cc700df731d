"""pyserial's URL handlers pass through the transport registry: a virtual Rhino served over TCP.

A remote lab serves a board over TCP (ser2net, or socat bridging its serial port); pyserial
opens such ports as ``socket://host:port``.  Here a ``virtual-rhino`` pty is bridged to a
loopback TCP port by socat and the whole conformance suite runs through ``socket://``.
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import time
from collections.abc import Iterator

import pytest
from tcp_bridge import TcpSerialBridge

from rhino_hil.conformance import run_conformance
from rhino_hil.errors import TransportError
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport, register_transport, transport_schemes
from rhino_hil.link.url import DeviceURL
from rhino_hil.link.virtual_process import VirtualRhinoProcess, device_argv


@pytest.fixture
def tcp_bridged_device() -> Iterator[str]:
    """A virtual Rhino whose pty is served on a loopback TCP port (ser2net style); yields the socket:// URL."""
    with VirtualRhinoProcess(device_argv(seed=3)) as dev, TcpSerialBridge(dev.port) as bridge:
        yield bridge.url


def _listening(port: int) -> bool:
    """Whether a socket listens on 127.0.0.1:``port`` (read from /proc/net/tcp: state 0A is LISTEN)."""
    entry = f"0100007F:{port:04X}"
    with open("/proc/net/tcp", encoding="ascii") as fh:
        return any(f.split()[1] == entry and f.split()[3] == "0A" for f in fh.readlines()[1:])


@pytest.fixture
def socat_bridged_device() -> Iterator[str]:
    """The same through socat (one connection), the way the README shows it."""
    if shutil.which("socat") is None:
        pytest.skip("socat is not installed (apt-get install socat)")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    with VirtualRhinoProcess(device_argv(seed=4)) as dev:
        bridge = subprocess.Popen(
            ["socat", f"TCP-LISTEN:{port},bind=127.0.0.1,reuseaddr", f"FILE:{dev.port},raw,echo=0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 10.0
            while True:  # probe by connecting would use up socat's one connection: wait for the listener
                if _listening(port):
                    break
                if time.monotonic() > deadline:
                    pytest.fail("socat did not start listening")
                time.sleep(0.05)
            yield f"socket://127.0.0.1:{port}"
        finally:
            bridge.terminate()
            bridge.wait(5)


def test_conformance_suite_passes_through_a_tcp_bridge(tcp_bridged_device: str) -> None:
    report = run_conformance(tcp_bridged_device)
    failed = [f"{c.id}: {c.detail}" for c in report.checks if not c.passed]
    assert not failed, "\n".join(failed)
    assert report.passed == len(report.checks) > 20


def test_loop_url_opens_through_pyserial() -> None:
    """``loop://`` (pyserial's loopback) is a pyserial URL, not refused as "not a transport URL"."""
    with open_transport("loop://") as t:
        t.write(b"\x00abc\x00")
        got = b""
        deadline = time.monotonic() + 2.0
        while len(got) < 5 and time.monotonic() < deadline:
            got += t.read(64, 0.05)
        assert got == b"\x00abc\x00"
        assert t.describe()["kind"] == "pyserial-url"


def test_session_handshake_through_socat(socat_bridged_device: str) -> None:
    with open_transport(socat_bridged_device) as t:
        desc = Session(t).handshake()
        assert desc.n_motors == 6


@pytest.mark.parametrize(
    ("url", "words"),
    [
        ("spawn:?lockstep=maybe", "not a flag"),
        ("spawn:?seed=1&seed=2", "given twice"),
        ("serial:///dev/ptmx?baud=999999999999999", "outside"),
        ("serial:///dev/ptmx?baud=fast", "integer"),
        ("nosuchscheme://x", "not a transport URL"),
        ("", "empty"),
    ],
)
def test_bad_urls_get_a_clear_error(url: str, words: str) -> None:
    with pytest.raises(TransportError, match=words):
        open_transport(url)


def test_a_vendor_transport_is_one_registration() -> None:
    """A scheme registered from outside is opened by URL like the built-ins (entry points do the same)."""
    opened: list[DeviceURL] = []

    def factory(url: DeviceURL) -> object:
        opened.append(url)
        return open_transport("loop://")

    register_transport("vendortest", factory)  # type: ignore[arg-type]
    assert "vendortest" in transport_schemes()
    with open_transport("vendortest:board7?speed=2") as t:
        assert t.is_open
    assert opened[0].target == "board7" and opened[0].params == {"speed": "2"}
