"""pyserial's own URL handlers as a transport: ``socket://``, ``rfc2217://``, ``loop://`` ...

A board in a remote lab is often served over TCP (ser2net, or ``socat`` bridging a pty to a
port), and pyserial already speaks those URLs through :func:`serial.serial_for_url`.  Any
scheme for which pyserial has a handler module (``serial.urlhandler.protocol_<scheme>``) and
that is not one of ours is passed through unchanged, so ``rhino-hil info --port
socket://127.0.0.1:17001`` works as it does in pyserial's own tools.

These handlers have no file descriptor that ``poll`` can wait on in general (``loop://`` has
none), so reads go through pyserial's timeout API; a frame-driven loop still gets every byte
as soon as it arrives, because the first byte is awaited with the timeout and the rest of
what is buffered is read without waiting.
"""

from __future__ import annotations

import contextlib
import importlib.util
from typing import Any

from rhino_hil.errors import TransportError
from rhino_hil.link.transport import ReopenAction, Reopened, Transport

__all__ = ["PySerialURLTransport", "has_pyserial_handler"]


def has_pyserial_handler(scheme: str) -> bool:
    """Whether pyserial has a URL handler for ``scheme`` (``socket``, ``rfc2217``, ``loop``, ``spy``, ...)."""
    if not scheme.isidentifier():
        return False
    try:
        return importlib.util.find_spec(f"serial.urlhandler.protocol_{scheme}") is not None
    except (ImportError, ValueError):
        return False


class PySerialURLTransport(Transport):
    """A port opened with :func:`serial.serial_for_url`.

    Parameters
    ----------
    url
        The URL exactly as pyserial expects it (its query options are pyserial's).
    baud
        Line rate for handlers that have one (RFC 2217 sets the remote port's rate).
    """

    def __init__(self, url: str, baud: int) -> None:
        self.url = url
        self.baud = baud
        self._serial: Any = None
        self._open()

    def _open(self) -> None:
        import serial

        try:
            self._serial = serial.serial_for_url(self.url, baudrate=self.baud, timeout=0, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise TransportError(f"cannot open {self.url}: {exc}") from exc

    @property
    def is_open(self) -> bool:
        return self._serial is not None and bool(self._serial.is_open)

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        import serial

        ser = self._serial
        if ser is None:
            raise TransportError(f"{self.url} is closed")
        try:
            ser.timeout = max(0.0, timeout_s)
            data = bytes(ser.read(1))
            if data and max_bytes > 1:
                ser.timeout = 0  # the rest of what is buffered, without waiting (in_waiting is 0/1 on sockets)
                data += bytes(ser.read(max_bytes - 1))
            return data
        except (serial.SerialException, OSError) as exc:
            self._drop()
            raise TransportError(f"read from {self.url} failed: {exc}") from exc

    def write(self, data: bytes) -> None:
        import serial

        ser = self._serial
        if ser is None:
            raise TransportError(f"{self.url} is closed")
        try:
            ser.write(data)
        except (serial.SerialException, OSError) as exc:
            self._drop()
            raise TransportError(f"write to {self.url} failed: {exc}") from exc

    def reopen(self) -> Reopened:
        self._drop()
        self._open()
        return Reopened(ReopenAction.REOPENED, f"reopened {self.url}")

    def _drop(self) -> None:
        ser, self._serial = self._serial, None
        if ser is not None:
            with contextlib.suppress(Exception):
                ser.close()

    def close(self) -> None:
        self._drop()

    def describe(self) -> dict[str, Any]:
        return {"kind": "pyserial-url", "url": self.url, "baud": self.baud}
