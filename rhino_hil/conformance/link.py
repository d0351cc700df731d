"""A raw protocol link for testing a device from outside: send any frame, see every frame.

:class:`RawLink` deliberately bypasses :class:`rhino_hil.link.session.Session`: the
conformance suite and the pytest plugin must be able to send what a correct
host never would (bad CRCs, wrong versions, stale sequence numbers) and observe
every reply with its header sequence number and arrival time.  It still uses the
one transport interface, so it runs unchanged against a real board.
"""

from __future__ import annotations

import struct
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType

from protocol import (
    Ack,
    Decoder,
    Encoder,
    Event,
    Hello,
    Info,
    Message,
    Nak,
    SetVoltages,
    Telemetry,
    encode,
    frame,
)
from protocol.messages import PROTOCOL_MAJOR
from rhino_hil.errors import TransportError
from rhino_hil.link.transport import Transport, open_transport

__all__ = ["Answer", "RawLink", "Received"]

Answer = Callable[[Telemetry], "SetVoltages | None"]
"""Given a TELEMETRY, the SET_VOLTAGES to answer it with (or None to stay silent)."""


@dataclass(frozen=True, slots=True)
class Received:
    """One accepted frame: host wall time of arrival (s), header sequence number, message."""

    t_s: float
    seq: int
    msg: Message


class RawLink:
    """Frames in and out of one device, with nothing hidden.

    Parameters
    ----------
    url
        Any transport URL or port path (see :func:`rhino_hil.link.transport.open_transport`).
    open_timeout_s
        How long opening the transport may take (a spawned device needs a moment).
    """

    def __init__(self, url: str, open_timeout_s: float = 5.0) -> None:
        self.url = url
        self._open_timeout_s = open_timeout_s
        self.transport: Transport | None = None
        self.decoder = Decoder(accept="host", track_seq=False)
        self.encoder = Encoder()
        self.last_telemetry: Telemetry | None = None
        self.info: Info | None = None
        self.event_log: deque[tuple[float, Event]] = deque(maxlen=512)
        """Every EVENT received, with its host arrival time, whichever call read it."""
        self.open()

    # -- lifetime -------------------------------------------------------------
    def open(self) -> None:
        """Open the transport (again) with a fresh decoder; send the resync 0x00 of SPEC 2.4."""
        if self.transport is None:
            self.transport = open_transport(self.url)
        self.decoder = Decoder(accept="host", track_seq=False)
        self.write(b"\x00")

    def close(self) -> None:
        """Close the transport; safe to call more than once."""
        if self.transport is not None:
            try:
                self.transport.close()
            finally:
                self.transport = None

    def reopen(self) -> None:
        """Close and open the port, as a host that restarts would (a spawned device keeps running)."""
        if self.transport is None:
            self.open()
            return
        self.transport.reopen()
        self.open()

    def __enter__(self) -> RawLink:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # -- sending --------------------------------------------------------------
    def write(self, data: bytes) -> None:
        """Write raw bytes to the device."""
        if self.transport is None:
            raise TransportError(f"{self.url}: link is closed")
        self.transport.write(data)

    def send(self, msg: Message, seq: int | None = None) -> int:
        """Encode and send ``msg``; return the header sequence number it carried.

        Parameters
        ----------
        msg
            Any message.
        seq
            Force this header sequence number (e.g. to send a duplicate); by
            default the link's running counter is used.
        """
        if seq is None:
            seq = self.encoder.seq
            self.write(self.encoder.encode(msg))
        else:
            self.write(encode(msg, seq))
        return seq

    def raw_body(self, mtype: int, payload: bytes, version: int = PROTOCOL_MAJOR) -> tuple[int, bytes]:
        """An unframed ``header | payload`` with any type and version, numbered like every other frame.

        Returns the header sequence number it carries and the bytes (CRC and COBS not yet added).
        """
        seq = self.encoder.seq
        self.encoder.seq = (seq + 1) & 0xFFFF
        return seq, struct.pack("<BBH", version, mtype, seq) + payload

    def send_raw(self, mtype: int, payload: bytes, version: int = PROTOCOL_MAJOR) -> int:
        """Frame and send a hand-made ``header | payload`` (a correct CRC); return its sequence number."""
        seq, body = self.raw_body(mtype, payload, version)
        self.write(frame(body))
        return seq

    # -- receiving ------------------------------------------------------------
    def poll(self, timeout_s: float) -> list[Received]:
        """Read whatever arrives within ``timeout_s`` (returns early once something arrived)."""
        if self.transport is None:
            raise TransportError(f"{self.url}: link is closed")
        data = self.transport.read(4096, timeout_s)
        if not data:
            return []
        now = time.monotonic()
        out = [Received(now, seq, m) for seq, m in self.decoder.feed_with_seq(data)]
        for r in out:
            if isinstance(r.msg, Telemetry):
                self.last_telemetry = r.msg
            elif isinstance(r.msg, Event):
                self.event_log.append((r.t_s, r.msg))
        return out

    def events_since(self, t_s: float) -> list[Event]:
        """EVENTs that arrived at or after host time ``t_s`` (``time.monotonic()``)."""
        return [e for t, e in self.event_log if t >= t_s]

    def collect(self, duration_s: float, answer: Answer | None = None) -> list[Received]:
        """Receive for ``duration_s``; answer each TELEMETRY with ``answer(tlm)`` if given."""
        end = time.monotonic() + duration_s
        got: list[Received] = []
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return got
            for r in self.poll(min(left, 0.02)):
                got.append(r)
                if answer is not None and isinstance(r.msg, Telemetry):
                    reply = answer(r.msg)
                    if reply is not None:
                        self.send(reply)

    def wait_for(
        self, predicate: Callable[[Message], bool], timeout_s: float, answer: Answer | None = None
    ) -> tuple[Received | None, list[Received]]:
        """Receive until a message satisfies ``predicate`` or ``timeout_s`` passes.

        Returns
        -------
        (match, seen)
            The first matching frame (or None) and every frame received meanwhile.
        """
        end = time.monotonic() + timeout_s
        seen: list[Received] = []
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None, seen
            for r in self.poll(min(left, 0.02)):
                seen.append(r)
                if answer is not None and isinstance(r.msg, Telemetry):
                    reply = answer(r.msg)
                    if reply is not None:
                        self.send(reply)
                if predicate(r.msg):
                    return r, seen

    def request(
        self, msg: Message, timeout_s: float = 0.5, answer: Answer | None = None
    ) -> tuple[Ack | Nak | None, list[Received]]:
        """Send ``msg`` and wait for the ACK or NAK that names its sequence number."""
        seq = self.send(msg)

        def is_reply(m: Message) -> bool:
            return (isinstance(m, Ack) and m.acked_seq == seq) or (isinstance(m, Nak) and m.rejected_seq == seq)

        match, seen = self.wait_for(is_reply, timeout_s, answer)
        reply = match.msg if match is not None else None
        assert reply is None or isinstance(reply, (Ack, Nak))
        return reply, seen

    def hello(self, timeout_s: float = 1.0) -> Info | None:
        """Send HELLO and return the INFO that answers it (None on timeout)."""
        self.send(Hello())
        match, _ = self.wait_for(lambda m: isinstance(m, (Info, Nak)), timeout_s)
        if match is not None and isinstance(match.msg, Info):
            self.info = match.msg
            return match.msg
        return None

    def telemetry(self, timeout_s: float = 0.5, answer: Answer | None = None) -> Telemetry | None:
        """The next TELEMETRY to arrive (None on timeout)."""
        match, _ = self.wait_for(lambda m: isinstance(m, Telemetry), timeout_s, answer)
        return match.msg if match is not None and isinstance(match.msg, Telemetry) else None

    def zero_answer(self, n_motors: int) -> Answer:
        """An :data:`Answer` that commands zero volts on every motor."""
        zeros = (0,) * n_motors
        return lambda tlm: SetVoltages(tlm.telemetry_seq, zeros)

    def constant_answer(self, voltages_mv: Sequence[int]) -> Answer:
        """An :data:`Answer` that commands the same voltages every cycle."""
        vals = tuple(int(v) for v in voltages_mv)
        return lambda tlm: SetVoltages(tlm.telemetry_seq, vals)
