"""Byte transports to a Rhino device, chosen by URL (DESIGN section 3).

Every transport has the same small interface, :class:`Transport`:
``read(max_bytes, timeout_s)``, ``write(data)``, ``reopen()``, ``close()``
(idempotent) and use as a context manager.  Code above this module never asks
what kind of device is on the other end.

URLs
----
``/dev/ttyUSB0``, ``serial:///dev/ttyACM0?baud=1000000``
    A serial port through pyserial, raw 8N1, with the FTDI low-latency mode
    requested (``set_low_latency_mode``; the result is in ``low_latency``).
``spawn:?scene=table&seed=1&lockstep=1``
    Starts ``virtual-rhino`` (``sys.executable -m virtual_rhino``), reads the
    ``PTY /dev/pts/N`` line it prints first and opens that pty with pyserial
    exactly like a USB port.  The process is stopped on close; ``reopen()``
    restarts it if it died, or follows it to a new pty.  Keys: ``scene seed rate
    watchdog_ms faults violate record link``,
    the flag ``lockstep`` and ``log=PATH`` (keep the device's output there).
    ``device=firmware`` starts the C firmware built by ``make -C firmware`` instead
    (``device=simavr`` its AVR build in simavr; :mod:`rhino_hil.link.firmware_device`).
``sim:?scene=free&seed=1&lockstep=1``
    An in-process :class:`virtual_rhino.model.DeviceModel`, for unit tests only.
``spy:<url>``
    Wraps another transport and hex-logs every chunk with a decoded summary of
    each frame (pyserial's ``spy://`` is the model).  ``spy_file=PATH`` in the
    inner URL's query sends the log to a file instead of stderr.
``socket://host:port``, ``rfc2217://host:port``, ``loop://`` ...
    Any other scheme pyserial has a URL handler for goes to :func:`serial.serial_for_url`
    unchanged (:mod:`rhino_hil.link.pyserial_url`): a board behind ser2net, or a pty
    bridged to TCP by socat.

The schemes live in a registry (:func:`register_transport`), as pyserial's protocol
handlers and python-can's backends do; a package outside this repository adds one
through the ``rhino_hil.transports`` entry-point group.  URLs are parsed once, by
:class:`rhino_hil.link.url.DeviceURL`; a key given twice and a flag that is neither
true nor false are errors.
"""

from __future__ import annotations

import abc
import contextlib
import enum
import os
import select
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import IO, Any
from urllib.parse import urlencode

from protocol import Decoder, MsgType
from rhino_hil.errors import TransportError
from rhino_hil.link.firmware_device import FIRMWARE_ONLY_UNSUPPORTED, device_command
from rhino_hil.link.url import DeviceURL, flag
from rhino_hil.link.virtual_process import VirtualRhinoProcess, argv_from_options

__all__ = [
    "DEFAULT_BAUD",
    "ENTRY_POINT_GROUP",
    "ReopenAction",
    "Reopened",
    "SerialTransport",
    "SimTransport",
    "SpawnTransport",
    "SpyTransport",
    "Transport",
    "open_transport",
    "register_transport",
    "transport_schemes",
]

DEFAULT_BAUD = 1_000_000
"""SPEC 1: a UART link runs at >= 1 Mbaud 8N1 (irrelevant on ptys and USB CDC)."""
MIN_BAUD = 50
"""Lowest rate a ``baud=`` option may ask for (the slowest standard rate)."""
MAX_BAUD = 12_000_000
"""Highest rate a ``baud=`` option may ask for (USB 2.0 full-speed serial bridges top out near 12 Mbaud)."""




class ReopenAction(enum.StrEnum):
    """What :meth:`Transport.reopen` had to do to get the line back."""

    REOPENED = "reopened"
    """The same device on a reopened line (port, pty)."""
    RESTARTED = "restarted"
    """The device itself is new: a dead ``virtual-rhino`` process was started again."""
    CREATED = "created"
    """A new in-process device (``sim:``)."""
    UNCHANGED = "unchanged"
    """Nothing needed doing."""


@dataclass(frozen=True, slots=True)
class Reopened:
    """The result of :meth:`Transport.reopen`: what was done, and the same in words for logs."""

    action: ReopenAction
    detail: str

    @property
    def restarted(self) -> bool:
        """Whether the device is a new one (its state, counters and pose start afresh)."""
        return self.action is ReopenAction.RESTARTED

    def __str__(self) -> str:
        return self.detail


class Transport(abc.ABC):
    """A full-duplex byte stream to one device.

    ``read`` returns ``b""`` on timeout and raises :class:`TransportError` when
    the line is gone (EOF, EIO, unplugged); after that ``is_open`` is false until
    :meth:`reopen` succeeds.
    """

    url: str = ""

    @abc.abstractmethod
    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        """Return up to ``max_bytes`` bytes, waiting at most ``timeout_s`` seconds for the first."""

    @abc.abstractmethod
    def write(self, data: bytes) -> None:
        """Write all of ``data`` or raise :class:`TransportError`."""

    @abc.abstractmethod
    def reopen(self) -> Reopened:
        """Re-establish the line after a loss; return what was done.

        Raises ``TransportError`` while the device is not back.
        """

    @abc.abstractmethod
    def close(self) -> None:
        """Release the line (and any process); safe to call more than once."""

    @property
    @abc.abstractmethod
    def is_open(self) -> bool:
        """Whether reads and writes can be attempted."""

    def fileno(self) -> int | None:
        """The OS file descriptor to wait on, where there is one."""
        return None

    def describe(self) -> dict[str, Any]:
        """A JSON-ready description (kind, url and transport-specific facts)."""
        return {"kind": type(self).__name__, "url": self.url}

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


class SerialTransport(Transport):
    """A serial port (USB CDC, FTDI, pty) opened with pyserial in raw mode.

    I/O goes through the port's file descriptor with ``poll`` and ``os.read``:
    pyserial's own ``read`` waits for ``size`` bytes, which a frame-driven loop
    must not do.

    Parameters
    ----------
    port
        Device path.
    baud
        Line rate in baud (ignored by ptys and USB CDC).
    low_latency
        Ask the driver for low-latency mode (FTDI latency timer 16 ms -> 1 ms).
    """

    def __init__(self, port: str, baud: int = DEFAULT_BAUD, *, low_latency: bool = True) -> None:
        self.port = port
        self.baud = baud
        self.url = port
        self._want_low_latency = low_latency
        self.low_latency = "not requested"
        """Outcome of the low-latency request, in words."""
        self._serial: Any = None
        self._fd = -1
        self._poll = select.poll()
        self._open()

    def _open(self) -> None:
        import serial  # pyserial; imported here so `rhino-hil --help` stays quick

        try:
            ser = serial.Serial(
                port=self.port, baudrate=self.baud, timeout=0, write_timeout=1.0, exclusive=True
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise TransportError(f"cannot open serial port {self.port}: {exc}") from exc
        if self._want_low_latency:
            try:
                ser.set_low_latency_mode(True)
                self.low_latency = "enabled"
            except (ValueError, OSError, AttributeError, NotImplementedError) as exc:
                self.low_latency = f"not supported by this driver ({exc})"
        self._serial = ser
        self._fd = ser.fileno()
        self._poll = select.poll()
        self._poll.register(self._fd, select.POLLIN)

    @property
    def is_open(self) -> bool:
        return self._fd >= 0

    def fileno(self) -> int | None:
        return self._fd if self._fd >= 0 else None

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        fd = self._fd
        if fd < 0:
            raise TransportError(f"{self.port} is not open")
        ready = self._poll.poll(timeout_s * 1000.0 if timeout_s > 0.0 else 0)
        if not ready:
            return b""
        try:
            data = os.read(fd, max_bytes)
        except BlockingIOError:
            return b""
        except OSError as exc:
            self._drop()
            raise TransportError(f"read from {self.port} failed: {exc}") from exc
        # A raw tty (VMIN = VTIME = 0) also reads 0 bytes when merely empty: only a hangup is EOF.
        if not data and ready[0][1] & (select.POLLHUP | select.POLLERR | select.POLLNVAL):
            self._drop()
            raise TransportError(f"{self.port} hung up (EOF): the device went away")
        return data

    def write(self, data: bytes) -> None:
        fd = self._fd
        if fd < 0:
            raise TransportError(f"{self.port} is not open")
        view = memoryview(data)
        deadline = 0.0
        while view:
            try:
                n = os.write(fd, view)
            except BlockingIOError:
                n = 0
            except OSError as exc:
                self._drop()
                raise TransportError(f"write to {self.port} failed: {exc}") from exc
            view = view[n:]
            if view:  # output buffer full: the device is not reading
                now = time.monotonic()
                if not deadline:
                    deadline = now + 0.1
                elif now > deadline:
                    raise TransportError(f"{self.port}: output stalled for 100 ms, the device is not reading")
                time.sleep(0.0005)

    def reopen(self) -> Reopened:
        self._drop()
        self._open()
        return Reopened(ReopenAction.REOPENED, f"reopened {self.port}")

    def _drop(self) -> None:
        ser, self._serial, self._fd = self._serial, None, -1
        if ser is not None:
            with contextlib.suppress(Exception):
                ser.close()

    def close(self) -> None:
        self._drop()

    def describe(self) -> dict[str, Any]:
        info = {"kind": "serial", "url": self.url, "port": self.port, "baud": self.baud}
        return {**info, "low_latency": self.low_latency}


class SpawnTransport(Transport):
    """Starts a ``virtual-rhino`` process and talks to its pty through :class:`SerialTransport`.

    The process itself is a :class:`~rhino_hil.link.virtual_process.VirtualRhinoProcess`
    (start, wait for the ``PTY`` line, stop); this class adds the port on top of it.

    Parameters
    ----------
    options
        URL query keys (see the module docstring), passed on as ``--key value``.
    python
        Interpreter that runs ``-m virtual_rhino`` (the current one by default).
    """

    def __init__(self, options: dict[str, str], *, python: str = sys.executable, url: str = "spawn:") -> None:
        self.url = url
        options = dict(options)
        kind = options.pop("device", "virtual")
        command = None
        if kind != "virtual":
            if unsupported := [k for k in FIRMWARE_ONLY_UNSUPPORTED if k in options]:
                raise TransportError(f"spawn: device={kind} has no {', '.join(unsupported)} (virtual-rhino only)")
            command = device_command(kind, python)
        self._argv = argv_from_options(options, url=url)
        self._serial: SerialTransport | None = None
        realtime = flag(options.get("realtime", "1"), key="realtime", url=url)
        self._device = VirtualRhinoProcess(
            self._argv, python=python, log_path=options.get("log"), realtime=realtime, command=command
        )
        self._open_serial()

    def _open_serial(self) -> None:
        try:
            self._serial = SerialTransport(self._device.port, low_latency=False)
        except TransportError:
            self._device.close()
            raise

    @property
    def pty_path(self) -> str:
        """The pty the device serves."""
        return self._device.port

    @property
    def starts(self) -> int:
        """How many times the device process has been started."""
        return self._device.starts

    @property
    def log_path(self) -> str:
        """File holding the device process's stdout and stderr."""
        return self._device.log_path

    @property
    def pid(self) -> int | None:
        """Process id of the running device, or None."""
        return self._device.pid

    @property
    def process(self) -> subprocess.Popen[bytes] | None:
        """The device process (for tests that kill it)."""
        return self._device.proc

    @property
    def is_open(self) -> bool:
        return self._serial is not None and self._serial.is_open and self.pid is not None

    def fileno(self) -> int | None:
        return self._serial.fileno() if self._serial is not None else None

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        if self._serial is None:
            raise TransportError("spawn: device is not running")
        return self._serial.read(max_bytes, timeout_s)

    def write(self, data: bytes) -> None:
        if self._serial is None:
            raise TransportError("spawn: device is not running")
        self._serial.write(data)

    def reopen(self) -> Reopened:
        proc = self._device.proc
        if self.pid is not None and self._serial is not None:
            self._serial.reopen()
            return Reopened(
                ReopenAction.REOPENED, f"reopened {self.pty_path} (virtual-rhino pid {self.pid} still running)"
            )
        code = proc.returncode if proc is not None else None
        self._close_serial()
        self._device.stop()
        self._device.start()
        self._open_serial()
        return Reopened(
            ReopenAction.RESTARTED,
            f"restarted virtual-rhino (previous exit code {code}) as pid {self.pid} on {self.pty_path}",
        )

    def _close_serial(self) -> None:
        ser, self._serial = self._serial, None
        if ser is not None:
            ser.close()

    def close(self) -> None:
        self._close_serial()
        self._device.close()

    def describe(self) -> dict[str, Any]:
        return {"kind": "spawn", "url": self.url, "pty": self.pty_path, "pid": self.pid, "argv": self._argv,
                "device_scheduling": self._device.scheduling}  # fmt: skip


class SimTransport(Transport):
    """An in-process :class:`virtual_rhino.model.DeviceModel` (unit tests only).

    Device time follows the host's monotonic clock; ``read`` advances the model
    and waits in short sleeps until it has output or the timeout passes.
    """

    def __init__(self, options: dict[str, str], *, url: str = "sim:", model: Any = None) -> None:
        self.url = url
        self._options = dict(options)
        if set(options) - {"scene", "seed", "lockstep", "rate", "scene-set"}:
            raise TransportError(
                f"sim: unknown option(s) in {sorted(options)} (known: scene, seed, lockstep, rate, scene-set)"
            )
        self._model: Any = model
        self._t0 = time.monotonic()
        self._pending = b""
        if model is None:
            self._open()

    def _open(self) -> None:
        from virtual_rhino.model import DeviceModel
        from virtual_rhino.physics import Plant
        from virtual_rhino.scene import load_scene, override_scene, parse_scene_sets

        opts = self._options
        try:
            seed = int(opts.get("seed", "0"))
            rate = int(opts["rate"]) if "rate" in opts else None
            scene = load_scene(opts.get("scene", "free"))
            if opts.get("scene-set"):  # as virtual-rhino --scene-set (docs/PHYSICS_INTERFACE.md)
                scene = override_scene(scene, parse_scene_sets(opts["scene-set"]))
            plant = Plant(scene, seed)
            lockstep = flag(opts.get("lockstep", "0"), key="lockstep", url=self.url)
            self._model = DeviceModel(plant, lockstep=lockstep, rate_hz=rate, seed=seed)
        except (ValueError, OSError) as exc:
            raise TransportError(f"sim: cannot build the device from {opts}: {exc}") from exc
        self._t0 = time.monotonic()
        self._pending = b""

    def _now_us(self) -> int:
        return int((time.monotonic() - self._t0) * 1e6)

    @property
    def model(self) -> Any:
        """The device model (tests may inject faults through it)."""
        return self._model

    @property
    def is_open(self) -> bool:
        return self._model is not None

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        model = self._model
        if model is None:
            raise TransportError("sim: closed")
        deadline = time.monotonic() + timeout_s
        while not self._pending:
            model.advance(self._now_us())
            self._pending = bytes(model.take_output())
            if self._pending or time.monotonic() >= deadline:
                break
            time.sleep(min(0.0002, max(0.0, deadline - time.monotonic())))
        out, self._pending = self._pending[:max_bytes], self._pending[max_bytes:]
        return out

    def write(self, data: bytes) -> None:
        if self._model is None:
            raise TransportError("sim: closed")
        self._model.receive(bytes(data), self._now_us())

    def reopen(self) -> Reopened:
        if self._model is None:
            self._open()
            return Reopened(ReopenAction.CREATED, "created a new in-process device")
        return Reopened(ReopenAction.UNCHANGED, "in-process device still present")

    def close(self) -> None:
        self._model = None

    def describe(self) -> dict[str, Any]:
        return {"kind": "sim", "url": self.url, "options": self._options}


class SpyTransport(Transport):
    """Hex-logs all traffic of another transport, with one summary line per decoded frame.

    Parameters
    ----------
    inner
        The transport that carries the bytes.
    log
        Text stream for the log (stderr by default).
    """

    def __init__(self, inner: Transport, log: IO[str] | None = None, *, owns_log: bool = False) -> None:
        self.inner = inner
        self.url = f"spy:{inner.url}"
        self._log: IO[str] = log if log is not None else sys.stderr
        self._owns_log = owns_log
        self._t0 = time.monotonic()
        self._rx = Decoder(accept="any", track_seq=False)
        self._tx = Decoder(accept="any", track_seq=False)

    def _record(self, direction: str, data: bytes, decoder: Decoder) -> None:
        t = time.monotonic() - self._t0
        lines = [f"{t:12.6f} {direction} {data.hex(' ')}"]
        for seq, msg in decoder.feed_with_seq(data):
            lines.append(f"{t:12.6f} {direction} # {MsgType(msg.TYPE).name} seq={seq} {msg!r}")
        self._log.write("\n".join(lines) + "\n")
        self._log.flush()

    @property
    def is_open(self) -> bool:
        return self.inner.is_open

    def fileno(self) -> int | None:
        return self.inner.fileno()

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        data = self.inner.read(max_bytes, timeout_s)
        if data:
            self._record("RX", data, self._rx)
        return data

    def write(self, data: bytes) -> None:
        self._record("TX", data, self._tx)
        self.inner.write(data)

    def reopen(self) -> Reopened:
        note = self.inner.reopen()
        self._log.write(f"{time.monotonic() - self._t0:12.6f} -- {note}\n")
        return note

    def close(self) -> None:
        self.inner.close()
        if self._owns_log and not self._log.closed:
            self._log.close()

    def describe(self) -> dict[str, Any]:
        return {"kind": "spy", "url": self.url, "inner": self.inner.describe()}


# --- the registry: URL scheme -> transport factory ---------------------------------------

TransportFactory = Callable[[DeviceURL], Transport]
"""Builds an open transport from a parsed URL (raises :class:`TransportError`)."""

ENTRY_POINT_GROUP = "rhino_hil.transports"
"""Entry-point group for transports outside this package: ``scheme = "package.module:factory"``."""

_REGISTRY: dict[str, TransportFactory] = {}
_entry_points_loaded = False


def register_transport(scheme: str, factory: TransportFactory | None = None) -> Any:
    """Register ``factory`` for URLs ``scheme:...`` (usable as a decorator).

    A vendor transport is one file outside this repository: a function taking a
    :class:`~rhino_hil.link.url.DeviceURL` and returning a :class:`Transport`, named in the
    ``rhino_hil.transports`` entry-point group of its package (as python-can's ``can.interface``
    backends are), or registered by calling this function.
    """

    def add(f: TransportFactory) -> TransportFactory:
        _REGISTRY[scheme.lower()] = f
        return f

    return add(factory) if factory is not None else add


def transport_schemes() -> tuple[str, ...]:
    """The registered schemes (built-in and from entry points), sorted."""
    _load_entry_points()
    return tuple(sorted(_REGISTRY))


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name.lower() in _REGISTRY:
            continue  # a built-in scheme cannot be taken over
        try:
            _REGISTRY[ep.name.lower()] = ep.load()
        except Exception as exc:  # a broken plug-in must not break the built-in transports
            print(f"rhino-hil: transport entry point {ep.name!r} ({ep.value}) failed to load: {exc}", file=sys.stderr)


def open_transport(url: str) -> Transport:
    """Open the transport a URL names (see the module docstring for the forms).

    Parameters
    ----------
    url
        Port path, ``serial://``, ``spawn:``, ``sim:``, ``spy:`` URL, a scheme from the
        ``rhino_hil.transports`` entry points, or a pyserial URL (``socket://``, ``rfc2217://``,
        ``loop://``).

    Returns
    -------
    Transport
        An open transport; close it (or use it as a context manager).

    Raises
    ------
    TransportError
        The URL is malformed or the device cannot be opened.
    """
    parsed = DeviceURL.parse(url)
    if parsed.scheme in ("", "serial"):
        return _open_serial(parsed)
    _load_entry_points()
    factory = _REGISTRY.get(parsed.scheme)
    if factory is not None:
        return factory(parsed)
    from rhino_hil.link.pyserial_url import PySerialURLTransport, has_pyserial_handler

    if has_pyserial_handler(parsed.scheme):
        return PySerialURLTransport(url, _baud(parsed))
    known = ", ".join(f"{s}:" for s in transport_schemes())
    raise TransportError(
        f"not a transport URL: {url!r} (a port path, serial://PATH, {known} or a pyserial URL such as socket://)"
    )


def _baud(url: DeviceURL) -> int:
    text = url.params.get("baud", str(DEFAULT_BAUD))
    try:
        baud = int(text)
    except ValueError as exc:
        raise TransportError(f"{url}: baud must be an integer, not {text!r}") from exc
    if not MIN_BAUD <= baud <= MAX_BAUD:
        raise TransportError(f"{url}: baud {baud} is outside {MIN_BAUD}..{MAX_BAUD}")
    return baud


def _open_serial(url: DeviceURL) -> Transport:
    if not url.target:
        raise TransportError(f"{url}: no port path")
    if set(url.params) - {"baud", "low_latency"}:
        raise TransportError(f"{url}: unknown serial option(s) {sorted(url.params)} (known: baud, low_latency)")
    low_latency = flag(url.params.get("low_latency", "1"), key="low_latency", url=url.text)
    transport = SerialTransport(url.target, _baud(url), low_latency=low_latency)
    transport.url = url.text
    return transport


@register_transport("spawn")
def _open_spawn(url: DeviceURL) -> Transport:
    return SpawnTransport(url.params, url=url.text)


@register_transport("sim")
def _open_sim(url: DeviceURL) -> Transport:
    return SimTransport(url.params, url=url.text)


@register_transport("spy")
def _open_spy(url: DeviceURL) -> Transport:
    options = dict(url.params)
    spy_file = options.pop("spy_file", None)
    inner = open_transport(url.target + ("?" + urlencode(options) if options else ""))
    if spy_file:
        try:
            log = open(spy_file, "a", encoding="utf-8")  # noqa: SIM115 - owned and closed by the SpyTransport
        except OSError as exc:
            inner.close()
            raise TransportError(f"{url}: cannot open spy_file {spy_file}: {exc}") from exc
        return SpyTransport(inner, log, owns_log=True)
    return SpyTransport(inner)
