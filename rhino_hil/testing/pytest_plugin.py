"""pytest plugin for scripted protocol tests against a virtual Rhino or a real board.

Registered through the ``pytest11`` entry point, so once rhino-hil is
installed, a test file needs no imports to use these fixtures:

``virtual_rhino``
    Starts a ``virtual-rhino`` process for the test and stops it afterwards, even
    when the test fails. Options come from ``@pytest.mark.rhino_device(scene=...,
    seed=..., lockstep=..., faults=..., violate=..., rate_hz=...)`` or from indirect
    parametrisation with a dict of the same keys.
``rhino_port``
    The port under test: ``--rhino-port URL`` from the pytest command line (a real
    board), else the port of ``virtual_rhino``.
``rhino_session``
    A :class:`rhino_hil.link.session.Session` on ``rhino_port`` with the handshake done.
    Disabled and closed afterwards.
``rhino_raw``
    A :class:`rhino_hil.conformance.RawLink` on ``rhino_port``: send any frame,
    see every reply with its sequence number.
``rhino``
    :class:`RhinoTools` bound to ``rhino_session``: ``send_raw``, ``send_frame``
    and ``wait_for_telemetry`` with a clear failure message.

With ``--rhino-port`` the same tests run against a board unchanged; tests that
need the virtual device's fault injection can ask for ``virtual_rhino``
directly, and are skipped on a real board.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import pytest

from protocol import DeviceState, Message, Telemetry, encode
from rhino_hil.conformance.link import RawLink
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport
from rhino_hil.link.virtual_process import VirtualRhinoProcess, device_argv

__all__ = ["RhinoTools", "describe_telemetry"]

_DEVICE_KEYS = ("scene", "seed", "lockstep", "faults", "violate", "rate_hz", "record")


def pytest_addoption(parser: pytest.Parser) -> None:
    """Add ``--rhino-port``."""
    group = parser.getgroup("rhino-hil")
    group.addoption(
        "--rhino-port",
        default=None,
        metavar="URL",
        help="run rhino_session/rhino_raw tests against this device (port path or URL) instead of a virtual Rhino",
    )


def pytest_configure(config: pytest.Config) -> None:
    """Declare the ``rhino_device`` marker."""
    config.addinivalue_line(
        "markers",
        "rhino_device(scene=None, seed=None, lockstep=False, faults=None, violate=None, rate_hz=None): "
        "options of the virtual Rhino the virtual_rhino fixture starts",
    )


def describe_telemetry(tlm: Telemetry | None) -> str:
    """One line a person can read: state, flags, encoders, outputs, load cells."""
    if tlm is None:
        return "no telemetry received"
    try:
        state = DeviceState(tlm.state).name
    except ValueError:
        state = str(tlm.state)
    return (
        f"seq {tlm.telemetry_seq} t={tlm.device_time_us} us state {state} fault {tlm.fault} "
        f"status {tlm.status:#06x} applied_seq {tlm.applied_seq} encoders {list(tlm.encoder_counts)} "
        f"applied_mv {list(tlm.applied_mv)} cells {list(tlm.cell_raw)} limits {tlm.limits:#x}"
    )


class RhinoTools:
    """Helpers bound to one session: raw frames in, telemetry conditions out."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.last: Telemetry | None = None

    def send_raw(self, data: bytes) -> None:
        """Write bytes to the device exactly as given (garbage, hand-made frames)."""
        self.session.transport.write(data)

    def send_frame(self, message: Message, seq: int | None = None) -> int:
        """Send ``message``; with ``seq`` as a hand-chosen header sequence number."""
        if seq is None:
            return self.session.send(message)
        self.session.transport.write(encode(message, seq))
        return seq

    def wait_for_telemetry(
        self,
        condition: Callable[[Telemetry], bool],
        timeout_s: float = 1.0,
        what: str = "the condition",
        volts: Sequence[float] | None = None,
    ) -> Telemetry:
        """Read telemetry until ``condition`` holds; fail the test clearly on timeout.

        Parameters
        ----------
        condition
            Called with each TELEMETRY.
        timeout_s
            How long to wait (wall time).
        what
            Words for the failure message: what was expected.
        volts
            If given, answer every telemetry with these motor voltages (in volts),
            which keeps the device's watchdog fed while ENABLED.

        Returns
        -------
        Telemetry
            The first telemetry that satisfied ``condition``.
        """
        import time

        deadline = time.monotonic() + timeout_s
        seen = 0
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                pytest.fail(
                    f"timed out after {timeout_s:g} s waiting for {what} ({seen} telemetries seen); "
                    f"last telemetry: {describe_telemetry(self.last)}",
                    pytrace=False,
                )
            sample = self.session.read_telemetry(min(left, 0.05))
            if sample is None:
                continue
            tlm = sample.telemetry
            seen += 1
            self.last = tlm
            if volts is not None:
                self.session.send_voltages(tlm.telemetry_seq, volts)
            if condition(tlm):
                return tlm


def _device_options(request: pytest.FixtureRequest) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    marker = request.node.get_closest_marker("rhino_device")
    if marker is not None:
        opts.update(marker.kwargs)
    param = getattr(request, "param", None)
    if isinstance(param, dict):
        opts.update(param)
    unknown = set(opts) - set(_DEVICE_KEYS)
    if unknown:
        raise pytest.UsageError(f"rhino_device: unknown option(s) {sorted(unknown)}; known: {', '.join(_DEVICE_KEYS)}")
    return opts


@pytest.fixture
def virtual_rhino(request: pytest.FixtureRequest) -> Iterator[VirtualRhinoProcess]:
    """A virtual Rhino process for this test, stopped afterwards whatever happens."""
    opts = _device_options(request)
    proc = VirtualRhinoProcess(device_argv(**opts))
    try:
        yield proc
    finally:
        proc.close()


@pytest.fixture
def rhino_port(request: pytest.FixtureRequest) -> str:
    """``--rhino-port`` if given, else the port of a fresh virtual Rhino."""
    port = request.config.getoption("--rhino-port")
    if port:
        return str(port)
    proc: VirtualRhinoProcess = request.getfixturevalue("virtual_rhino")
    return proc.port


@pytest.fixture
def rhino_session(rhino_port: str) -> Iterator[Session]:
    """A handshaken :class:`~rhino_hil.link.session.Session` on the device under test."""
    session = Session(open_transport(rhino_port))
    try:
        session.handshake()
        yield session
    finally:
        with contextlib.suppress(Exception):  # best effort; the device's watchdog covers us
            session.disable()
        session.close()


@pytest.fixture
def rhino_raw(rhino_port: str) -> Iterator[RawLink]:
    """A :class:`~rhino_hil.conformance.RawLink` on the device under test."""
    with RawLink(rhino_port) as link:
        yield link


@pytest.fixture
def rhino(rhino_session: Session) -> RhinoTools:
    """Helpers bound to ``rhino_session``."""
    return RhinoTools(rhino_session)
