"""The device picker on the Device tab: the serial ports ``rhino-hil ports`` lists, or any device URL.

Choosing one and pressing Connect posts :class:`DevicePicker.ConnectTo`; the pendant closes its
loop client and opens one on the new URL (off the UI thread), without restarting.
"""

from __future__ import annotations

from textual import on
from textual.app import ComposeResult
from textual.containers import Horizontal
from textual.message import Message
from textual.widgets import Button, Input, Label, Select

__all__ = ["DevicePicker", "list_serial_ports"]


def list_serial_ports() -> list[tuple[str, str]]:
    """``(label, device path)`` of the serial ports pyserial finds, as ``rhino-hil ports`` lists them."""
    from serial.tools import list_ports

    out = []
    for port in sorted(list_ports.comports(), key=lambda p: p.device):
        desc = port.description if port.description and port.description != "n/a" else ""
        out.append((f"{port.device} {desc}".strip(), port.device))
    return out


class DevicePicker(Horizontal):
    """A port list, a URL field, Rescan and Connect."""

    class ConnectTo(Message):
        """The user asked to connect to ``url``."""

        def __init__(self, url: str) -> None:
            super().__init__()
            self.url = url

    def compose(self) -> ComposeResult:
        yield Label("device ", classes="inline-label")
        yield Select[str]([], prompt="serial port (Rescan lists them)", id="port-select", allow_blank=True)
        yield Input(placeholder="or a URL: /dev/ttyUSB0, spawn:?scene=pad ...", id="port-url", classes="short-input")
        yield Button("Rescan", id="port-rescan")
        yield Button("Connect", id="port-connect", variant="warning")

    def on_mount(self) -> None:
        self.rescan()

    def rescan(self) -> int:
        """Refresh the port list; returns how many ports were found."""
        ports = list_serial_ports()
        select = self.query_one("#port-select", Select)
        select.set_options(ports)  # the prompt stays the same: the screen does not depend on the machine's ports
        return len(ports)

    @on(Button.Pressed, "#port-rescan")
    def _rescan(self) -> None:
        self.rescan()

    @on(Select.Changed, "#port-select")
    def _chosen(self, event: Select.Changed) -> None:
        if isinstance(event.value, str):
            self.query_one("#port-url", Input).value = event.value

    @on(Button.Pressed, "#port-connect")
    @on(Input.Submitted, "#port-url")
    def _connect(self) -> None:
        url = self.query_one("#port-url", Input).value.strip()
        if url:
            self.post_message(self.ConnectTo(url))
