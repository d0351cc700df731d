"""A ser2net-style TCP server for one serial port, for tests: the port is opened once and held;
one client at a time; a new connection replaces the old one (as ser2net's ``kickolduser``).

socat's ``fork`` mode opens the port again for every connection, so for a moment after a
reconnect two processes read the same pty and a reply can land in the one that is closing:
fine for an interactive session, not for a suite that reconnects on purpose.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import termios
import threading
import tty
from types import TracebackType

__all__ = ["TcpSerialBridge"]


class TcpSerialBridge:
    """Serve ``port_path`` on ``127.0.0.1:<port>`` until closed (a context manager)."""

    def __init__(self, port_path: str) -> None:
        self._fd = os.open(port_path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self._fd, termios.TCSANOW)
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = int(self._listener.getsockname()[1])
        self._client: socket.socket | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="tcp-serial-bridge", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The pyserial URL of the served port."""
        return f"socket://127.0.0.1:{self.port}"

    def _run(self) -> None:
        while not self._stop.is_set():
            watch: list[object] = [self._listener, self._fd] + ([self._client] if self._client else [])
            ready, _, _ = select.select(watch, [], [], 0.05)
            for r in ready:
                if r is self._listener:
                    conn, _ = self._listener.accept()
                    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    self._drop_client()
                    self._client = conn
                elif r == self._fd:
                    with contextlib.suppress(BlockingIOError):
                        data = os.read(self._fd, 65536)
                        if self._client is not None:
                            try:
                                self._client.sendall(data)
                            except OSError:
                                self._drop_client()
                elif r is self._client:
                    try:
                        data = self._client.recv(65536)
                    except OSError:
                        data = b""
                    if not data:
                        self._drop_client()
                    else:
                        os.write(self._fd, data)

    def _drop_client(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            with contextlib.suppress(OSError):
                client.close()

    def close(self) -> None:
        """Stop serving; idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(2.0)
        self._drop_client()
        self._listener.close()
        with contextlib.suppress(OSError):
            os.close(self._fd)

    def __enter__(self) -> TcpSerialBridge:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
