"""Framing layer of the rhino-hil protocol (SPEC.md section 2).

A frame on the wire is ``COBS(header | payload | crc16_le) | 0x00``.

- COBS removes every 0x00 from the frame body, so the single 0x00 delimiter
  marks the end of a frame and a receiver resynchronises at the next 0x00.
- The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection,
  xorout 0x0000, check value 0x29B1 over ASCII ``123456789``), computed over
  header and payload and appended little-endian.  ``binascii.crc_hqx`` with an
  initial value of 0xFFFF computes exactly this CRC, in C.

This module holds only the byte-level framing; message layouts live in
:mod:`protocol.messages` and the streaming receiver in :mod:`protocol.decoder`.
"""

from __future__ import annotations

import binascii

from cobs import cobs

from .errors import ProtocolError

__all__ = [
    "CRC_CHECK_VALUE",
    "CRC_INIT",
    "CRC_POLY",
    "CRC_RESIDUES",
    "CRC_SIZE",
    "DELIMITER",
    "HEADER_SIZE",
    "MAX_ENCODED_SIZE",
    "MAX_PAYLOAD_SIZE",
    "MAX_RAW_SIZE",
    "MIN_RAW_SIZE",
    "FramingError",
    "crc16",
    "crc_ok",
    "frame",
    "unframe",
]

# --- 2.1 Delimiter and stuffing -------------------------------------------------
DELIMITER = 0x00
"""Byte that ends every frame (SPEC 2.1). Never appears inside a COBS body."""

# --- 2.2 Sizes -----------------------------------------------------------------
HEADER_SIZE = 4
"""version (u8), type (u8), seq (u16 LE) (SPEC 3.1)."""
CRC_SIZE = 2
MAX_RAW_SIZE = 254
"""Largest unstuffed frame (header + payload + CRC). COBS adds exactly one byte
to any block of at most 254 bytes, so every legal frame stuffs to at most 255
bytes plus the delimiter (SPEC 2.2)."""
MAX_PAYLOAD_SIZE = MAX_RAW_SIZE - HEADER_SIZE - CRC_SIZE
"""248 bytes."""
MIN_RAW_SIZE = HEADER_SIZE + CRC_SIZE
MAX_ENCODED_SIZE = MAX_RAW_SIZE + 1
"""Largest COBS body a receiver accepts, delimiter excluded (255 bytes)."""

# --- 2.3 CRC -------------------------------------------------------------------
CRC_POLY = 0x1021
CRC_INIT = 0xFFFF
CRC_CHECK_VALUE = 0x29B1
"""CRC-16/CCITT-FALSE of ASCII ``123456789``."""


CRC_RESIDUES: tuple[int, ...] = tuple(binascii.crc_hqx(b"\x00\x00", (d << 8) | d) for d in range(256))
"""Checking a frame without slicing its CRC off: for this CRC (not reflected,
xorout 0) ``crc16(data + crc_le) == CRC_RESIDUES[lo ^ hi]`` holds exactly when
``crc_le`` (bytes ``lo, hi``) is the little-endian CRC of ``data``.  Proof: feeding
the 16 bits ``B = lo << 8 | hi`` into a register holding ``c = crc16(data)`` leaves
``(c ^ B) * x**16 mod P``; multiplication by ``x**16`` is invertible, and ``c ^ B``
equals ``(lo ^ hi) * 0x0101`` if and only if ``c == hi << 8 | lo``."""


def crc_ok(raw: bytes) -> bool:
    """True if the last two bytes of ``raw`` are the little-endian CRC of the rest.

    Parameters
    ----------
    raw
        An unstuffed frame, header | payload | crc16_le, at least 2 bytes.

    Returns
    -------
    bool
        Whether the CRC matches (same answer as recomputing it, see ``CRC_RESIDUES``).
    """
    return binascii.crc_hqx(raw, CRC_INIT) == CRC_RESIDUES[raw[-1] ^ raw[-2]]


class FramingError(ProtocolError, ValueError):
    """Raised by :func:`unframe` for a body that is not a valid frame.

    The streaming :class:`protocol.decoder.Decoder` never raises; it counts.
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def crc16(data: bytes) -> int:
    """Return CRC-16/CCITT-FALSE of ``data`` (SPEC 2.3).

    Parameters
    ----------
    data
        Bytes to checksum (header and payload of a frame).

    Returns
    -------
    int
        The 16-bit CRC; ``crc16(b"123456789") == 0x29B1``.
    """
    return binascii.crc_hqx(data, CRC_INIT)


def frame(raw: bytes) -> bytes:
    """Append the CRC, COBS-stuff and delimit an unstuffed ``header | payload``.

    Parameters
    ----------
    raw
        Header and payload, at most ``MAX_RAW_SIZE - CRC_SIZE`` bytes.

    Returns
    -------
    bytes
        The complete frame as sent on the wire, ending in 0x00.
    """
    if len(raw) + CRC_SIZE > MAX_RAW_SIZE:
        raise FramingError("oversize", f"frame of {len(raw) + CRC_SIZE} bytes exceeds {MAX_RAW_SIZE}")
    body = raw + binascii.crc_hqx(raw, CRC_INIT).to_bytes(2, "little")
    return cobs.encode(body) + b"\x00"


def unframe(body: bytes) -> bytes:
    """Undo :func:`frame` for one COBS body (without its delimiter).

    Parameters
    ----------
    body
        Bytes between two delimiters.

    Returns
    -------
    bytes
        ``header | payload`` with the CRC checked and removed.

    Raises
    ------
    FramingError
        With ``reason`` one of ``empty``, ``oversize``, ``cobs``, ``short``, ``crc``.
    """
    if not body:
        raise FramingError("empty", "empty frame")
    if len(body) > MAX_ENCODED_SIZE:
        raise FramingError("oversize", f"COBS body of {len(body)} bytes exceeds {MAX_ENCODED_SIZE}")
    try:
        raw = cobs.decode(body)
    except cobs.DecodeError as exc:
        raise FramingError("cobs", f"invalid COBS: {exc}") from exc
    if len(raw) < MIN_RAW_SIZE:
        raise FramingError("short", f"frame of {len(raw)} bytes is shorter than {MIN_RAW_SIZE}")
    if binascii.crc_hqx(raw, CRC_INIT) != CRC_RESIDUES[raw[-1] ^ raw[-2]]:
        raise FramingError("crc", "CRC mismatch")
    return raw[:-2]
