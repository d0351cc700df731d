"""The ``virtual-rhino`` process's I/O: a :class:`DeviceModel` served on a pseudo-terminal.

:class:`PtyServer` owns the pty pair, the optional ``--link`` symlink and the
``--record`` file, and runs one selector loop on the pty master: bytes read
are handed to the model with the monotonic time, the model's deadlines set the
select timeout (no busy waiting, no threads) and its output is written back.
All protocol logic lives in the model; this module only moves bytes and time.

Field notes that shaped it: a fresh pty is in cooked mode (0x03 would become
Ctrl-C), so both ends are put in raw mode before any traffic; reading the
master gives EIO once the last slave fd closes, so the server keeps its own
slave fd open for as long as the pty exists, which also lets a host close and
reopen the port at will (pyserial's open flushes what was queued meanwhile).
"""

from __future__ import annotations

import contextlib
import errno
import gc
import os
import secrets
import select
import selectors
import signal
import sys
import time
import tty
from types import FrameType, TracebackType
from typing import TextIO

from protocol.errors import RhinoHilError

from .faults import DelayLine, FaultConfig, FaultInjector
from .model import DeviceModel

__all__ = ["LinkPathError", "PtyServer", "ServerError", "freeze_startup_heap"]

_READ_SIZE = 65536


def freeze_startup_heap() -> None:
    """Collect once, then leave everything alive now out of every later collection (``gc.freeze``).

    A device must answer every period.  CPython's full collection scans every tracked object, and
    the start-up heap (the imports, numpy, the scene and the model) is ~26 000 of them: in the
    spawned virtual Rhino the first automatic one came ~12 s after start and took 15.5-21.3 ms
    (measured with ``gc.callbacks``), as long as the host's 20 ms link-loss timeout at 1 kHz
    (SPEC 6.4), so one run in ~12 lost its link on an idle machine.  Frozen, those objects are
    never scanned again; what the serving loop allocates afterwards is still collected
    automatically, and it is little.
    """
    gc.collect()
    gc.freeze()


class ServerError(RhinoHilError):
    """The pty could not be created or served."""


class LinkPathError(ServerError):
    """``--link PATH`` exists and is not a symlink this program may replace."""


def _now_us() -> int:
    return time.monotonic_ns() // 1000


class PtyServer:
    """Serve a :class:`DeviceModel` on a raw-mode pty until asked to stop.

    Parameters
    ----------
    model
        The board; the server never looks inside it.
    link
        Optional stable symlink to the pty slave, replaced atomically.
    faults
        Wall-clock faults: latency, jitter and periodic disconnects (byte faults
        belong to the model's :class:`~virtual_rhino.faults.FaultInjector`).
    fault_seed
        Seed of the delay jitter.
    out
        Where the ``PTY /dev/pts/N`` lines go (stdout).
    """

    def __init__(
        self,
        model: DeviceModel,
        *,
        link: str | None = None,
        faults: FaultConfig | None = None,
        fault_seed: int = 0,
        out: TextIO | None = None,
    ) -> None:
        self.model = model
        self.link = os.path.abspath(link) if link else None
        self.faults = faults or FaultConfig()
        self._delays = FaultInjector(self.faults, fault_seed) if self.faults.delays else None
        self._out = out if out is not None else sys.stdout
        self._master = -1
        self._slave = -1
        self.pty_path = ""
        # select(2) takes a microsecond timeout; epoll and poll round up to whole milliseconds.
        self._sel = selectors.SelectSelector()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._sel.register(self._wake_r, selectors.EVENT_READ)
        self._rx_line = DelayLine()
        self._tx_line = DelayLine()
        self._stop = False
        self._closed = False
        self.bytes_lost = 0
        """Output bytes discarded because nobody read the pty."""

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> PtyServer:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def open(self) -> str:
        """Create the pty (and the link), announce it, and return the slave path."""
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise ServerError(f"cannot open a pty: {exc}") from exc
        try:
            tty.setraw(master)
            tty.setraw(slave)
            os.set_blocking(master, False)
            path = os.ttyname(slave)
        except OSError as exc:
            os.close(master)
            os.close(slave)
            raise ServerError(f"cannot set up the pty: {exc}") from exc
        self._master, self._slave, self.pty_path = master, slave, path
        if self.link:
            try:
                self._install_link(path)
            except LinkPathError:
                self._close_pty()
                raise
        self._sel.register(master, selectors.EVENT_READ)
        self._write(b"\x00")  # SPEC 2.4: end whatever partial frame a reader may hold
        # A parent that stopped reading stdout must not kill the device; --link still finds it.
        with contextlib.suppress(OSError, ValueError):
            self._out.write(f"PTY {path}\n")
            self._out.flush()
        return path

    def request_stop(self, signum: int | None = None, frame: FrameType | None = None) -> None:
        """Ask :meth:`serve` to return; safe to call from a signal handler."""
        self._stop = True
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")

    def install_signal_handlers(self) -> None:
        """Make SIGINT and SIGTERM end :meth:`serve` cleanly."""
        signal.signal(signal.SIGINT, self.request_stop)
        signal.signal(signal.SIGTERM, self.request_stop)

    def close(self) -> None:
        """Close the pty, remove the link if it is still ours; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._close_pty()
        self._sel.close()
        os.close(self._wake_r)
        os.close(self._wake_w)

    def _close_pty(self) -> None:
        if self._master >= 0:
            with contextlib.suppress(KeyError, ValueError):
                self._sel.unregister(self._master)
            self._remove_link()
            os.close(self._master)
            os.close(self._slave)
            self._master = self._slave = -1
        self._rx_line.clear()
        self._tx_line.clear()

    # ------------------------------------------------------------------ link
    def _install_link(self, target: str) -> None:
        """Point ``self.link`` at ``target`` without ever following or clobbering a foreign file."""
        assert self.link is not None
        link = self.link
        if os.path.lexists(link):
            if not os.path.islink(link):
                raise LinkPathError(f"--link {link} exists and is not a symlink; refusing to replace it")
            current = os.readlink(link)
            ours = current == self.pty_path or current == target
            stale_pty = current.startswith("/dev/pts/") and not os.path.exists(current)
            if not (ours or stale_pty):
                raise LinkPathError(f"--link {link} is a symlink to {current}, not a stale pty link; refusing")
        tmp = os.path.join(os.path.dirname(link), f".{os.path.basename(link)}.{os.getpid()}.{secrets.token_hex(4)}")
        try:
            os.symlink(target, tmp)
            os.replace(tmp, link)
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise LinkPathError(f"cannot create --link {link}: {exc}") from exc

    def _remove_link(self) -> None:
        if self.link and os.path.islink(self.link):
            with contextlib.suppress(OSError):
                if os.readlink(self.link) == self.pty_path:
                    os.unlink(self.link)

    # ------------------------------------------------------------------ loop
    def serve(self) -> int:
        """Run until :meth:`request_stop`; returns the exit code (0)."""
        if self._master < 0:
            self.open()
        freeze_startup_heap()  # no full collection of the start-up heap while serving
        if self._delays is None and not self.faults.disconnect_after_s:
            return self._serve_direct()
        model = self.model
        period_s = self.faults.disconnect_after_s
        down_at = time.monotonic() + period_s if period_s else None
        up_at: float | None = None
        while not self._stop:
            now = time.monotonic()
            if down_at is not None and now >= down_at:
                self._close_pty()
                up_at, down_at = now + self.faults.down_s, None
            if up_at is not None and now >= up_at:
                self.open()
                up_at = None
                down_at = now + period_s if period_s else None
            timeout = self._timeout(now, down_at, up_at)
            for key, mask in self._sel.select(timeout):
                if key.fd == self._wake_r:
                    with contextlib.suppress(OSError):
                        os.read(self._wake_r, 64)
                    continue
                if mask & selectors.EVENT_READ:
                    self._read()
            if self._master < 0:
                model.advance(_now_us())
                model.take_output()  # the link is down: output goes nowhere
                continue
            if self._delays is not None:
                due = self._rx_line.pop_due(time.monotonic())
                if due:
                    model.receive(due, _now_us())
            model.advance(_now_us())
            out = model.take_output(_now_us())
            if self._delays is not None:
                if out:
                    self._tx_line.push(out, time.monotonic() + self._delays.delay_s())
                out = self._tx_line.pop_due(time.monotonic())
            if out:
                self._write(out)
        return 0

    def _serve_direct(self) -> int:
        """:meth:`serve` without wall-clock faults: the pty never goes down and nothing is delayed.

        The same steps as the general loop (wait for bytes or the model's next deadline, feed,
        advance, write), with ``select(2)`` called directly on the two descriptors: this loop
        runs once per period in lockstep, and the selector's bookkeeping was a measurable part of it.
        """
        model = self.model
        master, wake = self._master, self._wake_r
        fds = [master, wake]
        wait, clock = select.select, time.monotonic
        while not self._stop:
            nd = model.next_deadline_us()
            timeout = None if nd is None else max(0.0, nd * 1e-6 - clock())  # same clock as monotonic()
            ready = wait(fds, (), (), timeout)[0]
            if ready:
                if wake in ready:
                    with contextlib.suppress(OSError):
                        os.read(wake, 64)
                if master in ready:
                    self._read()
            model.advance(_now_us())
            out = model.take_output(_now_us())
            if out:
                self._write(out)
        return 0

    def _timeout(self, now: float, down_at: float | None, up_at: float | None) -> float | None:
        cands: list[float] = []
        nd = self.model.next_deadline_us()
        if nd is not None:
            cands.append(nd * 1e-6)  # same clock as time.monotonic()
        for t in (down_at, up_at, self._rx_line.next_release_s(), self._tx_line.next_release_s()):
            if t is not None:
                cands.append(t)
        if not cands:
            return None
        return max(0.0, min(cands) - now)

    def _read(self) -> None:
        try:
            data = os.read(self._master, _READ_SIZE)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # cannot happen while we hold the slave; be safe anyway
                return
            raise ServerError(f"reading the pty failed: {exc}") from exc
        if not data:
            return
        if self._delays is not None:
            self._rx_line.push(data, time.monotonic() + self._delays.delay_s())
        else:
            self.model.receive(data, _now_us())
            out = self.model.take_output(_now_us())
            if out:
                self._write(out)

    def _write(self, data: bytes) -> None:
        """Write to the pty; what it will not take is lost, as on a UART nobody listens to.

        Keeping it instead would hand a host that reopens the port (and flushed
        the pty) stale frames from before its HELLO.
        """
        try:
            n = os.write(self._master, data)
        except BlockingIOError:
            n = 0
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise ServerError(f"writing the pty failed: {exc}") from exc
            n = 0
        if n < len(data):
            self.bytes_lost += len(data) - n
