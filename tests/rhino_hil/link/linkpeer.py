"""Test helpers for the host link: a scripted device on a raw pty and hand-made frames.

:class:`PtyPeer` owns the master side of a pty and answers what the host sends
through a ``respond`` callback (in a thread), so the host code under test opens
the slave path exactly like a USB port.  :func:`make_info` and
:func:`make_telemetry` build the messages a six-motor board would send.
"""

from __future__ import annotations

import contextlib
import os
import select
import subprocess
import sys
import tempfile
import threading
import time
import tty
from collections.abc import Callable

import numpy as np

from protocol import (
    Ack,
    CellInfo,
    Decoder,
    Encoder,
    Info,
    Message,
    MotorInfo,
    MsgType,
    Ping,
    Pong,
    Telemetry,
)
from rhino_hil.loop.contract import RobotState
from rhino_hil.testing.handlers import ZeroHandler

Responder = Callable[["PtyPeer", int, Message], None]

MOTORS = ("elbow", "shoulder", "waist", "wrist", "wristrot", "gripper")
COUNTS_PER_RAD_MILLI = (500_400, 500_400, 416_670, 724_600, 229_180, 500_400)
CELLS = ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry")


def make_info(proto_major: int = 1, lockstep: bool = False) -> Info:
    """INFO of a six-motor, six-channel board with a 12 V limit."""
    return Info(
        proto_major=proto_major,
        proto_minor=0,
        device_kind=0,
        flags=1 if lockstep else 0,
        firmware=(1, 2, 3),
        serial="TEST-0001",
        voltage_limit_mv=12_000,
        watchdog_default_ms=50,
        rates_hz=(100, 250, 500, 1000),
        motors=tuple(MotorInfo(n, c) for n, c in zip(MOTORS, COUNTS_PER_RAD_MILLI, strict=True)),
        cells=tuple(CellInfo(n, 40_000 if n[1] != "y" else 10_000, 500 if n[1] != "y" else 2000) for n in CELLS),
    )


def make_telemetry(
    seq: int,
    t_us: int | None = None,
    *,
    applied_seq: int = 0,
    turnaround_us: int = 0,
    status: int = 0x0001,
    state: int = 2,
    counts: tuple[int, ...] = (500, -250, 0, 0, 0, 0),
    applied_mv: tuple[int, ...] = (0,) * 6,
    cells: tuple[int, ...] = (40, -80, 100, 0, 0, 0),
) -> Telemetry:
    """A TELEMETRY as a board in ``state`` would send it (time 1 ms per seq unless given)."""
    return Telemetry(
        device_time_us=(seq * 1000 if t_us is None else t_us) & 0xFFFFFFFF,
        telemetry_seq=seq,
        applied_seq=applied_seq,
        turnaround_us=turnaround_us,
        status=status,
        rx_errors=0,
        limits=0,
        state=state,
        fault=0,
        encoder_counts=counts,
        applied_mv=applied_mv,
        cell_raw=cells,
    )


def answer_info(info: Info | None = None, garbage: bytes = b"") -> Responder:
    """A responder: INFO (after ``garbage``) for HELLO, PONG for PING, ACK for every other command."""
    reply = info or make_info()

    def respond(peer: PtyPeer, seq: int, msg: Message) -> None:
        if msg.TYPE == MsgType.HELLO:
            peer.send_raw(garbage)
            peer.send(reply)
        elif isinstance(msg, Ping):
            peer.send(Pong(msg.token, 1234))
        elif msg.TYPE != MsgType.SET_VOLTAGES:
            peer.send(Ack(int(msg.TYPE), seq))

    return respond


class PtyPeer:
    """A scripted device on the master side of a raw pty.

    Parameters
    ----------
    respond
        Called in the peer's thread with ``(peer, header_seq, message)`` for every
        valid frame the host sends.
    """

    def __init__(self, respond: Responder | None = None) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self.respond = respond or answer_info()
        self.decoder = Decoder(accept="device", track_seq=False)
        self.encoder = Encoder()
        self.received: list[tuple[int, Message]] = []
        self._lock = threading.Lock()
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            r, _, _ = select.select((self.master,), (), (), 0.02)
            if not r:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for seq, msg in self.decoder.feed_with_seq(data):
                with self._lock:
                    self.received.append((seq, msg))
                self.respond(self, seq, msg)

    def send(self, msg: Message) -> None:
        """Encode and write one frame."""
        self.send_raw(self.encoder.encode(msg))

    def send_raw(self, data: bytes) -> None:
        """Write bytes as given."""
        if data:
            os.write(self.master, data)

    def of_type(self, mtype: MsgType) -> list[Message]:
        """The messages of one type received so far."""
        with self._lock:
            return [m for _, m in self.received if mtype == m.TYPE]

    def wait_for(self, mtype: MsgType, count: int = 1, timeout_s: float = 2.0) -> list[Message]:
        """Wait until ``count`` messages of ``mtype`` have arrived; return them."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = self.of_type(mtype)
            if len(got) >= count:
                return got
            time.sleep(0.002)
        raise AssertionError(f"peer got {len(self.of_type(mtype))} {mtype.name}, expected {count}")

    def close(self) -> None:
        """Stop the thread and close both ends (the host then sees a hangup)."""
        self._stop = True
        self._thread.join(1.0)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)


class DeviceProcess:
    """``virtual-rhino`` started by the test itself, with a stable ``--link`` path."""

    def __init__(self, link: str, *extra: str) -> None:
        self.link = link
        self.stderr = tempfile.TemporaryFile()  # noqa: SIM115 - closed in close(), read on a failed start
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "virtual_rhino", "--link", link, *extra],
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            stdin=subprocess.DEVNULL,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline().decode()
        if not line.startswith("PTY "):
            self.stderr.seek(0)
            raise AssertionError(f"virtual-rhino printed {line!r}; stderr: {self.stderr.read().decode()[-1500:]}")
        deadline = time.monotonic() + 5.0
        while not os.path.exists(link) and time.monotonic() < deadline:
            time.sleep(0.005)

    def kill(self) -> None:
        """SIGKILL and remove the link, like pulling the USB cable (udev removes the node)."""
        self.proc.kill()
        self.proc.wait(5.0)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.link)

    def close(self) -> None:
        """Stop the device if still running."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self.stderr.close()


class BrokenHandler(ZeroHandler):
    """A handler with a bug: it raises on cycle ``fail_on`` (loaded by the loop as ``linkpeer:BrokenHandler``)."""

    def __init__(self, fail_on: int = 30) -> None:
        super().__init__()
        self.fail_on = fail_on

    def step(self, state: RobotState) -> np.ndarray:
        """Zero volts, except for the cycle that raises."""
        out = super().step(state)
        if self.cycles == self.fail_on:
            raise RuntimeError("division by zero in the user's controller")
        return out
