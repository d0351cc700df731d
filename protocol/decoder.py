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
range      (host) INFO or TELEMETRY value out of its range (SPEC 6.7)
layout     (host) TELEMETRY counts differ from :meth:`Decoder.expect_counts`
========== ==============================================================

Frames rejected for ``version``, ``unknown``, ``direction`` or ``length`` had a
valid CRC, so their type and sequence number are trustworthy; they are also
queued in ``Decoder.rejects`` so that a device can answer them with NAK
(SPEC 6.6 maps reasons to NAK codes).

Speed: TELEMETRY, the loop's clock, takes an inlined path (one ``struct`` call
for the payload, wrapped by :meth:`Telemetry.from_flat` without copying);
``rhino-hil bench codec`` measures it against a bare struct + CRC + COBS floor
and against pymavlink.  SET_VOLTAGES, the device's every-cycle message, has the
same kind of path (one ``unpack_from`` on the frame, no payload slice,
:meth:`SetVoltages.from_values`); both give exactly what the general path gives.
"""

from __future__ import annotations

import binascii
import struct
from collections import deque
from collections.abc import Callable
from typing import Any, NamedTuple

from cobs import cobs

from .framing import CRC_INIT, CRC_RESIDUES, HEADER_SIZE, MAX_ENCODED_SIZE, MIN_RAW_SIZE
from .messages import (
    DEVICE_TO_HOST,
    HOST_TO_DEVICE,
    MESSAGE_CLASSES,
    PROTOCOL_MAJOR,
    SET_VOLTAGES_MAX_MOTORS,
    TELEMETRY_FIXED_SIZE,
    TELEMETRY_MAX_FAULT,
    TELEMETRY_MAX_STATE,
    Message,
    MsgType,
    PayloadError,
    SetVoltages,
    Telemetry,
    _sv_struct,
    _tlm_struct,
)

__all__ = ["REJECT_REASONS", "STALE_RESYNC_COUNT", "Decoder", "Reject"]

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
    "range",
    "layout",
)

STALE_RESYNC_COUNT = 16
"""After this many consecutive ``stale`` rejects the receiver accepts the next
frame and re-anchors its expected sequence number on it (SPEC 3.2)."""

_RESET_TYPES = frozenset((int(MsgType.HELLO), int(MsgType.INFO)))
_HALF = 1 << 15
_TELEMETRY = int(MsgType.TELEMETRY)
_TLM_MIN_RAW = MIN_RAW_SIZE + TELEMETRY_FIXED_SIZE
_TLM_UNPACK: dict[int, Callable[[bytes, int], tuple[Any, ...]]] = {}
"""``(n_motors << 8) | n_cells -> unpack_from`` of that TELEMETRY payload."""
_HEADER_UNPACK = struct.Struct("<BBH").unpack_from
_cobs_decode = cobs.decode
_CobsError = cobs.DecodeError
_crc_hqx = binascii.crc_hqx


_from_flat = Telemetry.from_flat
_SET_VOLTAGES = int(MsgType.SET_VOLTAGES)
_sv_from_values = SetVoltages.from_values


def _tlm_unpack_none(raw: bytes, offset: int) -> tuple[Any, ...]:  # pragma: no cover - replaced before use
    raise AssertionError("TELEMETRY layout used before it was chosen")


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
        "_accept",
        "_buf",
        "_discarding",
        "_expect",
        "_last_seq",
        "_parsers",
        "_stale_run",
        "_track",
        "accepted",
        "bytes_in",
        "last_problem",
        "lost",
        "rejected",
        "rejects",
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
        self._parsers: dict[int, Callable[[bytes], Message]] = {t: MESSAGE_CLASSES[t].unpack for t in self._accept}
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
        self._expect = -1
        self.last_problem = ""
        """What the latest ``range`` or ``layout`` reject found, in words (for the host's error message)."""

    @property
    def rejected_total(self) -> int:
        """Sum of ``rejected`` over all reasons."""
        return sum(self.rejected.values())

    @property
    def buffered(self) -> int:
        """Bytes held waiting for a delimiter (never more than ``MAX_ENCODED_SIZE``)."""
        return len(self._buf)

    def expect_counts(self, n_motors: int | None, n_cells: int = 0) -> None:
        """Reject (reason ``layout``) every TELEMETRY whose counts differ from these; None: accept any.

        A host calls this with INFO's counts after the handshake (SPEC 6.7).
        """
        self._expect = -1 if n_motors is None else (n_motors << 8) | n_cells

    def reset_sequence(self) -> None:
        """Forget the expected sequence number; the next frame re-anchors it."""
        self._last_seq = -1
        self._stale_run = 0

    def feed(self, data: bytes) -> list[Message]:
        """Consume ``data`` and return the messages it completed, in order.

        Never raises; rejected frames are counted in ``rejected``.
        """
        return self._feed(data, False)

    def feed_with_seq(self, data: bytes) -> list[tuple[int, Message]]:
        """Like :meth:`feed`, returning ``(header_seq, message)`` pairs."""
        return self._feed(data, True)

    def _feed(self, data: bytes, with_seq: bool) -> list[Any]:
        self.bytes_in += len(data)
        out: list[Any] = []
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
        rejected = self.rejected
        if self._discarding:
            # The rest of an oversize frame, already counted when it overflowed.
            del parts[0]
            self._discarding = False
        if len(tail) > MAX_ENCODED_SIZE:
            rejected["oversize"] += 1
            self._discarding = True
            tail = b""
        self._buf = tail
        parsers = self._parsers
        tlm_type = _TELEMETRY if _TELEMETRY in parsers else -1
        sv_type = _SET_VOLTAGES if _SET_VOLTAGES in parsers else -1
        sv_n = -1
        sv_unpack: Callable[[bytes, int], tuple[Any, ...]] = _tlm_unpack_none
        tlm_layouts = _TLM_UNPACK
        track = self._track
        last = self._last_seq
        stale_run = self._stale_run
        lost = self.lost
        reset_types = _RESET_TYPES
        residues = CRC_RESIDUES
        half = _HALF
        append = out.append
        shape_n = shape_nm = shape_nc = -1
        unpack: Callable[[bytes, int], tuple[Any, ...]] = _tlm_unpack_none
        for body in parts:
            # Checks in the order of SPEC 2 and 3; the common case runs straight through.
            if not body:
                rejected["empty"] += 1
                continue
            if len(body) > MAX_ENCODED_SIZE:
                rejected["oversize"] += 1
                continue
            try:
                raw = _cobs_decode(body)
            except _CobsError:
                rejected["cobs"] += 1
                continue
            n = len(raw)
            if n < MIN_RAW_SIZE:
                rejected["short"] += 1
                continue
            if _crc_hqx(raw, CRC_INIT) != residues[raw[-1] ^ raw[-2]]:  # see framing.CRC_RESIDUES
                rejected["crc"] += 1
                continue
            if raw[1] == tlm_type and raw[0] == PROTOCOL_MAJOR:
                # Fast path for the loop's clock (the rules of Telemetry.unpack, inlined): one
                # Struct call unpacks the payload, Telemetry.from_flat wraps it without copying.
                if n != shape_n or raw[28] != shape_nm or raw[29] != shape_nc:
                    # Not the shape of the previous TELEMETRY: check the size against the counts.
                    if n < _TLM_MIN_RAW or n != _TLM_MIN_RAW + 6 * raw[28] + 2 * raw[29]:
                        self._reject("length", tlm_type, raw[2] | (raw[3] << 8))
                        continue
                    key = (raw[28] << 8) | raw[29]
                    if self._expect >= 0 and key != self._expect:
                        exp = self._expect
                        self._drop("layout", f"TELEMETRY with {raw[28]} motors, {raw[29]} cells; "
                                             f"INFO said {exp >> 8} motors, {exp & 255} cells")  # fmt: skip
                        continue
                    shape_n, shape_nm, shape_nc = n, raw[28], raw[29]
                    layout = tlm_layouts.get(key)
                    if layout is None:  # first frame of this shape; bounded by the frame size
                        layout = _tlm_struct(shape_nm, shape_nc).unpack_from
                        tlm_layouts[key] = layout
                    unpack = layout
                if raw[26] > TELEMETRY_MAX_STATE or raw[27] > TELEMETRY_MAX_FAULT:
                    self._drop("range", f"TELEMETRY state {raw[26]}, fault {raw[27]}: out of range")
                    continue
                mtype = tlm_type
                seq = raw[2] | (raw[3] << 8)
                msg: Message = _from_flat(unpack(raw, HEADER_SIZE))
            elif raw[1] == sv_type and raw[0] == PROTOCOL_MAJOR:
                # Fast path for the device's every-cycle message (the rules of SetVoltages.unpack).
                mtype = sv_type
                seq = raw[2] | (raw[3] << 8)
                if n != sv_n:
                    nm, odd = divmod(n - MIN_RAW_SIZE - 4, 2)
                    if nm < 1 or odd or nm > SET_VOLTAGES_MAX_MOTORS:
                        self._reject("length", mtype, seq)
                        continue
                    sv_n, sv_unpack = n, _sv_struct(nm).unpack_from
                vals = sv_unpack(raw, HEADER_SIZE)
                msg = _sv_from_values(vals[0], vals[1:])
            else:
                version, mtype, seq = _HEADER_UNPACK(raw)
                parse = parsers.get(mtype) if version == PROTOCOL_MAJOR else None
                if parse is None:
                    if version != PROTOCOL_MAJOR:
                        reason = "version"
                    elif mtype in MESSAGE_CLASSES:
                        reason = "direction"
                    else:
                        reason = "unknown"
                    self._reject(reason, mtype, seq)
                    continue
                try:
                    msg = parse(raw[HEADER_SIZE:-2])
                except PayloadError as exc:
                    if exc.reason == "value":  # decodes, but makes no sense (SPEC 6.7)
                        self._drop("range", str(exc))
                    else:
                        self._reject("length", mtype, seq)
                    continue
            if track:
                if last >= 0 and mtype not in reset_types:
                    delta = (seq - last) & 0xFFFF
                    if delta != 1:
                        if delta == 0:
                            rejected["duplicate"] += 1
                            continue
                        if delta >= half:
                            if stale_run < STALE_RESYNC_COUNT:
                                stale_run += 1
                                rejected["stale"] += 1
                                continue
                            # 16 stale frames in a row: the peer restarted; re-anchor on this one.
                        else:
                            lost += delta - 1
                last = seq
                stale_run = 0
            append((seq, msg) if with_seq else msg)
        self._last_seq = last
        self._stale_run = stale_run
        self.lost = lost
        self.accepted += len(out)
        return out

    def _reject(self, reason: str, mtype: int, seq: int) -> None:
        self.rejected[reason] += 1
        self.rejects.append(Reject(reason, mtype, seq))

    def _drop(self, reason: str, problem: str) -> None:
        """A host-side reject (SPEC 6.7): counted, remembered in words, never answered."""
        self.rejected[reason] += 1
        self.last_problem = problem
