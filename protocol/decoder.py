"""Streaming receiver of the rhino-hil protocol (SPEC.md sections 2, 3.2 and 6).

:class:`Decoder` takes bytes in any chunking and returns the messages completed
so far.  It never raises on input: every rejected frame is counted by reason in
``Decoder.rejected``.  Its buffer never holds more than one maximal frame, so
endless garbage costs bounded memory, and a corruption loses at most the frame
it hit (the next 0x00 starts a fresh frame).

Reject reasons (SPEC 6.1), in the order the checks are made:

========== ==============================================================
empty      two delimiters back to back
oversize   more than ``MAX_ENCODED_SIZE`` bytes before a delimiter
cobs       the body is not valid COBS
short      fewer than header + CRC bytes
crc        CRC mismatch
version    header byte 0 is not ``PROTOCOL_MAJOR``
unknown    type code not in the catalogue
direction  a known type that the other side sends (e.g. TELEMETRY to a device)
length     payload size does not fit the type's layout
duplicate  same sequence number as the previous accepted frame
stale      sequence number behind the expected one
========== ==============================================================

Frames rejected for ``version``, ``unknown``, ``direction`` or ``length`` had a
valid CRC, so their type and sequence number are trustworthy; they are also
queued in ``Decoder.rejects`` so that a device can answer them with NAK.
"""

from __future__ import annotations

import binascii
from collections import deque
from typing import NamedTuple

from cobs import cobs

from .framing import CRC_INIT, MAX_ENCODED_SIZE, MIN_RAW_SIZE
from .messages import (
    DEVICE_TO_HOST,
    HOST_TO_DEVICE,
    MESSAGE_CLASSES,
    PROTOCOL_MAJOR,
    Message,
    MsgType,
    PayloadError,
)

__all__ = ["Decoder", "Reject", "REJECT_REASONS", "STALE_RESYNC_COUNT"]

REJECT_REASONS = (
    "empty",
    "oversize",
    "cobs",
    "short",
    "crc",
    "version",
    "unknown",
    "direction",
    "length",
    "duplicate",
    "stale",
)

STALE_RESYNC_COUNT = 16
"""After this many consecutive ``stale`` rejects the receiver accepts the next
frame and re-anchors its expected sequence number on it (SPEC 3.2)."""

_RESET_TYPES = frozenset((int(MsgType.HELLO), int(MsgType.INFO)))
_HALF = 1 << 15


class Reject(NamedTuple):
    """A CRC-valid frame that was refused; enough to answer it with NAK."""

    reason: str
    msg_type: int
    seq: int


class Decoder:
    """Incremental frame decoder for one direction of a link.

    Parameters
    ----------
    accept
        Which message types this receiver accepts: ``"device"`` (a device
        receives host-to-device types), ``"host"`` (a host receives
        device-to-host types) or ``"any"``.
    track_seq
        Apply the sequence rules of SPEC 3.2 (duplicate and stale frames are
        dropped, gaps are counted in ``lost``).
    """

    __slots__ = (
        "_buf",
        "_discarding",
        "_accept",
        "_track",
        "_last_seq",
        "_stale_run",
        "rejected",
        "rejects",
        "accepted",
        "lost",
        "bytes_in",
    )

    def __init__(self, accept: str = "any", track_seq: bool = True) -> None:
        if accept == "device":
            self._accept = HOST_TO_DEVICE
        elif accept == "host":
            self._accept = DEVICE_TO_HOST
        elif accept == "any":
            self._accept = frozenset(MESSAGE_CLASSES)
        else:
            raise ValueError(f"accept must be 'device', 'host' or 'any', not {accept!r}")
        self._buf = b""
        self._discarding = False
        self._track = track_seq
        self._last_seq = -1
        self._stale_run = 0
        self.rejected: dict[str, int] = dict.fromkeys(REJECT_REASONS, 0)
        """Rejected frames by reason since construction."""
        self.rejects: deque[Reject] = deque(maxlen=64)
        """CRC-valid rejected frames not yet answered (bounded)."""
        self.accepted = 0
        """Frames accepted."""
        self.lost = 0
        """Frames inferred lost from sequence gaps."""
        self.bytes_in = 0

    @property
    def rejected_total(self) -> int:
        """Sum of ``rejected`` over all reasons."""
        return sum(self.rejected.values())

    @property
    def buffered(self) -> int:
        """Bytes held waiting for a delimiter (never more than ``MAX_ENCODED_SIZE``)."""
        return len(self._buf)

    def reset_sequence(self) -> None:
        """Forget the expected sequence number; the next frame re-anchors it."""
        self._last_seq = -1
        self._stale_run = 0

    def feed(self, data: bytes) -> list[Message]:
        """Consume ``data`` and return the messages it completed, in order.

        Never raises; rejected frames are counted in ``rejected``.
        """
        return [m for _, m in self.feed_with_seq(data)]

    def feed_with_seq(self, data: bytes) -> list[tuple[int, Message]]:
        """Like :meth:`feed`, returning ``(header_seq, message)`` pairs."""
        self.bytes_in += len(data)
        out: list[tuple[int, Message]] = []
        if 0 not in data:
            if self._discarding:
                return out
            buf = self._buf + data
            if len(buf) > MAX_ENCODED_SIZE:
                self.rejected["oversize"] += 1
                self._discarding = True
                self._buf = b""
            else:
                self._buf = buf
            return out
        parts = (self._buf + data).split(b"\x00")
        tail = parts.pop()
        if self._discarding:
            parts[0] = b""  # rest of the oversize frame, already counted
            self._discarding = False
            skip_first_empty = True
        else:
            skip_first_empty = False
        if len(tail) > MAX_ENCODED_SIZE:
            self.rejected["oversize"] += 1
            self._discarding = True
            tail = b""
        self._buf = tail
        rejected = self.rejected
        for i, body in enumerate(parts):
            if not body:
                if not (i == 0 and skip_first_empty):
                    rejected["empty"] += 1
                continue
            if len(body) > MAX_ENCODED_SIZE:
                rejected["oversize"] += 1
                continue
            try:
                raw = cobs.decode(body)
            except cobs.DecodeError:
                rejected["cobs"] += 1
                continue
            n = len(raw)
            if n < MIN_RAW_SIZE:
                rejected["short"] += 1
                continue
            if binascii.crc_hqx(raw[:-2], CRC_INIT) != raw[-2] | (raw[-1] << 8):
                rejected["crc"] += 1
                continue
            mtype = raw[1]
            seq = raw[2] | (raw[3] << 8)
            if raw[0] != PROTOCOL_MAJOR:
                self._reject("version", mtype, seq)
                continue
            cls = MESSAGE_CLASSES.get(mtype)
            if cls is None:
                self._reject("unknown", mtype, seq)
                continue
            if mtype not in self._accept:
                self._reject("direction", mtype, seq)
                continue
            try:
                msg = cls.unpack(raw[4:-2])
            except PayloadError:
                self._reject("length", mtype, seq)
                continue
            if self._track and not self._sequence_ok(mtype, seq):
                continue
            self.accepted += 1
            out.append((seq, msg))
        return out

    def _reject(self, reason: str, mtype: int, seq: int) -> None:
        self.rejected[reason] += 1
        self.rejects.append(Reject(reason, mtype, seq))

    def _sequence_ok(self, mtype: int, seq: int) -> bool:
        last = self._last_seq
        if last < 0 or mtype in _RESET_TYPES:
            self._last_seq = seq
            self._stale_run = 0
            return True
        delta = (seq - last) & 0xFFFF
        if delta == 0:
            self.rejected["duplicate"] += 1
            return False
        if delta >= _HALF:
            self._stale_run += 1
            if self._stale_run < STALE_RESYNC_COUNT:
                self.rejected["stale"] += 1
                return False
            # The peer restarted its counter without HELLO: re-anchor on it.
        else:
            self.lost += delta - 1
        self._last_seq = seq
        self._stale_run = 0
        return True
