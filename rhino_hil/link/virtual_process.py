"""A ``virtual-rhino`` device process that a test or a tool owns, with its port path.

:class:`VirtualRhinoProcess` starts ``python -m virtual_rhino`` with the given
options, waits for the ``PTY /dev/pts/N`` line it prints first, and leaves the
port to whoever opens it, exactly like a board on a USB port.  Stopping it is
idempotent, and it is a context manager.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from types import TracebackType

from rhino_hil.errors import TransportError
from rhino_hil.link.url import flag

__all__ = [
    "SPAWN_FLAG_KEYS",
    "SPAWN_HOST_KEYS",
    "SPAWN_VALUE_KEYS",
    "VirtualRhinoProcess",
    "argv_from_options",
    "device_argv",
    "prioritise_device",
]

DEVICE_RT_PRIORITY = 20
"""SCHED_FIFO priority of a spawned device: the loop's own (a board's firmware is never descheduled
by the host's other work; with both at the same priority neither preempts the other, and both block
on their port between frames)."""
DEVICE_NICE_FALLBACK = -10
"""Where SCHED_FIFO is refused: the best nice value tried, as the loop's fallback."""

START_TIMEOUT_S = 15.0
"""How long to wait for the ``PTY ...`` line (Python start-up on a loaded machine)."""


def prioritise_device(pid: int = 0) -> str:
    """Give process ``pid`` (0: this one) a spawned device's scheduling; the scheduling in words.

    For stand-ins that must be scheduled like the device (the loop benchmark's echo device).
    """
    return VirtualRhinoProcess._prioritise(pid)


def _set_pdeathsig() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Ask Linux to SIGTERM the child when its parent dies (no orphaned devices)."""
    import ctypes

    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


SPAWN_VALUE_KEYS: tuple[str, ...] = (
    "scene", "seed", "rate", "watchdog-ms", "faults", "violate", "record", "link", "scene-set",
)
"""``spawn:`` URL keys passed on to ``virtual-rhino`` as ``--key value``."""
SPAWN_FLAG_KEYS: tuple[str, ...] = ("lockstep",)
"""``spawn:`` URL keys passed on as ``--key`` when true."""
SPAWN_HOST_KEYS: tuple[str, ...] = ("log", "realtime")
"""``spawn:`` URL keys the host itself uses: ``log=PATH`` keeps the device's output there;
``realtime=0`` runs the device at normal priority (default: SCHED_FIFO where granted)."""


def argv_from_options(options: Mapping[str, str], *, url: str = "spawn:") -> list[str]:
    """The ``virtual-rhino`` command line for the options of a ``spawn:`` URL: the one builder.

    Raises
    ------
    TransportError
        An unknown key or a flag that is neither true nor false (``lockstep=maybe``).
    """
    argv: list[str] = []
    for key, value in options.items():
        if key in SPAWN_VALUE_KEYS:
            argv += [f"--{key}", value]
        elif key in SPAWN_FLAG_KEYS:
            if flag(value, key=key, url=url):
                argv.append(f"--{key}")
        elif key not in SPAWN_HOST_KEYS:
            known = ", ".join((*SPAWN_VALUE_KEYS, *SPAWN_FLAG_KEYS, *SPAWN_HOST_KEYS))
            raise TransportError(f"{url}: unknown option {key!r} (known: {known})")
    return argv


def device_argv(
    *,
    scene: str | None = None,
    seed: int | None = None,
    lockstep: bool = False,
    rate_hz: int | None = None,
    faults: str | None = None,
    violate: str | None = None,
    record: str | None = None,
    link: str | None = None,
) -> list[str]:
    """The ``virtual-rhino`` command-line options for these settings (through :func:`argv_from_options`)."""
    values = {"scene": scene, "seed": seed, "rate": rate_hz, "faults": faults, "violate": violate,
              "record": record, "link": link}  # fmt: skip
    options = {key: str(value) for key, value in values.items() if value is not None}
    if lockstep:
        options["lockstep"] = "1"
    return argv_from_options(options)


class VirtualRhinoProcess:
    """Own one virtual Rhino process.

    Parameters
    ----------
    argv
        Options for ``virtual-rhino`` (see :func:`device_argv`).
    python
        The interpreter to run ``-m virtual_rhino`` with.
    log_path
        Where the device's stdout and stderr go (appended, kept on close); a
        private temporary file by default.
    die_with_parent
        On Linux, have the kernel SIGTERM the device if this process dies.
    command
        Program to run instead of ``python -m virtual_rhino`` (the C firmware, see
        :mod:`rhino_hil.link.firmware_device`); ``argv`` follows it.

    Attributes
    ----------
    port
        The pty slave path the device serves (``/dev/pts/N``).
    log_path
        File that receives the device's stdout and stderr.
    """

    def __init__(
        self,
        argv: Sequence[str] = (),
        python: str = sys.executable,
        *,
        log_path: str | None = None,
        die_with_parent: bool = True,
        realtime: bool = True,
        command: Sequence[str] | None = None,
    ) -> None:
        self.argv = [*(command or (python, "-m", "virtual_rhino")), *argv]
        self._tmpdir = "" if log_path else tempfile.mkdtemp(prefix="virtual-rhino-")
        self.log_path = log_path or os.path.join(self._tmpdir, "device.log")
        self._preexec = _set_pdeathsig if die_with_parent and sys.platform.startswith("linux") else None
        self.port = ""
        self.proc: subprocess.Popen[bytes] | None = None
        self.starts = 0
        """How many times the process has been started."""
        self._realtime = realtime
        self.scheduling = "not requested"
        """The scheduling the device process got, in words (``SCHED_FIFO priority 20``, ``nice -10``, ...)."""
        try:
            self.start()
        except BaseException:
            self.close()  # a failed start leaves no process and no /tmp/virtual-rhino-* directory behind
            raise

    def start(self) -> None:
        """Start the process (again, if it was stopped) and wait for its PTY line."""
        if self.proc is not None and self.proc.poll() is None:
            return
        try:
            log = open(self.log_path, "ab")  # noqa: SIM115 - closed below, after the child has its copy
        except OSError as exc:
            raise TransportError(f"cannot write the device log {self.log_path}: {exc.strerror or exc}") from exc
        with log:
            offset = log.tell()
            try:
                self.proc = subprocess.Popen(
                    self.argv,
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    env=dict(os.environ, PYTHONUNBUFFERED="1"),
                    start_new_session=True,  # Ctrl-C in the terminal reaches the host, which stops us in order
                    preexec_fn=self._preexec,
                )
            except OSError as exc:
                raise TransportError(f"cannot start {' '.join(self.argv)}: {exc}") from exc
        self.starts += 1
        self.scheduling = self._prioritise(self.proc.pid) if self._realtime else "not requested"
        self.port = self._wait_for_pty(offset)

    @staticmethod
    def _prioritise(pid: int) -> str:
        """Run the device as firmware runs: SCHED_FIFO where the OS grants it, else the best nice value."""
        try:
            flags = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
            os.sched_setscheduler(pid, flags, os.sched_param(DEVICE_RT_PRIORITY))
            return f"SCHED_FIFO priority {DEVICE_RT_PRIORITY}"
        except (OSError, AttributeError) as exc:
            fifo_error = str(exc)
        for nice in range(DEVICE_NICE_FALLBACK, 0):
            try:
                os.setpriority(os.PRIO_PROCESS, pid, nice)
                return f"SCHED_FIFO refused ({fifo_error}); nice {nice}"
            except (OSError, AttributeError):
                continue
        return f"SCHED_FIFO refused ({fifo_error}); normal priority"

    def _wait_for_pty(self, offset: int) -> str:
        assert self.proc is not None
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            text = self.output(offset)
            for line in text.splitlines():
                if line.startswith("PTY "):
                    return line[4:].strip()
            if self.proc.poll() is not None:
                raise TransportError(
                    f"virtual-rhino exited with code {self.proc.returncode} before its PTY line:\n{text[-2000:]}"
                )
            if time.monotonic() > deadline:
                self.stop()
                raise TransportError(
                    f"virtual-rhino printed no PTY line within {START_TIMEOUT_S:.0f} s:\n{text[-2000:]}"
                )
            time.sleep(0.01)

    def output(self, offset: int = 0) -> str:
        """What the device printed (from byte ``offset`` of its log)."""
        try:
            with open(self.log_path, "rb") as fh:
                fh.seek(offset)
                return fh.read().decode("utf-8", errors="replace")
        except OSError:
            return ""

    @property
    def pid(self) -> int | None:
        """Process id while running, else None."""
        return self.proc.pid if self.proc is not None and self.proc.poll() is None else None

    def kill(self) -> None:
        """SIGKILL the device (for fault tests); :meth:`start` brings it back."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=5.0)

    def stop(self) -> int | None:
        """Stop the device with SIGTERM (SIGKILL after 3 s); return its exit code. Idempotent."""
        proc = self.proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=3.0)
        return proc.returncode

    def close(self) -> None:
        """Stop the device and remove its temporary directory. Idempotent."""
        self.stop()
        tmp, self._tmpdir = self._tmpdir, ""
        if tmp:
            with contextlib.suppress(OSError):
                for name in os.listdir(tmp):
                    os.unlink(os.path.join(tmp, name))
                os.rmdir(tmp)

    def __enter__(self) -> VirtualRhinoProcess:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
