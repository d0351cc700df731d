"""Deliberate SPEC violations of the virtual device (``virtual-rhino --violate NAME``).

The conformance suite (``rhino-hil conformance``) must be able to fail.  Each
rule below makes the virtual Rhino break exactly one normative statement of
``protocol/SPEC.md`` and behave honestly in every other respect, so that a test
can assert that exactly the matching checks fail.  :class:`DeviceModel
<virtual_rhino.model.DeviceModel>` consults the active rule at the one place
where the honest behaviour is decided; the CRC rule needs a byte-level pre-pass,
:class:`CrcBlindFilter`, because the protocol decoder (rightly) has no switch
for it.
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass

from cobs import cobs

from protocol.errors import RhinoHilError
from protocol.framing import CRC_INIT, MAX_ENCODED_SIZE, MIN_RAW_SIZE

__all__ = [
    "RATE_VIOLATION_FACTOR",
    "VIOLATIONS",
    "CrcBlindFilter",
    "UnknownViolationError",
    "Violation",
    "check_violation",
    "help_text",
]

RATE_VIOLATION_FACTOR = 0.9
"""Under ``--violate rate`` telemetry runs at this fraction of the configured rate
(1000 Hz becomes 900 Hz, a period of 1111 us): far outside any rate tolerance,
yet close enough that the watchdog and link-loss checks are unaffected."""


@dataclass(frozen=True, slots=True)
class Violation:
    """One rule the device can be told to break.

    Attributes
    ----------
    name
        The ``--violate`` argument.
    section
        The SPEC.md section whose rule is broken.
    behaviour
        What the device does instead, in one sentence.
    """

    name: str
    section: str
    behaviour: str


VIOLATIONS: dict[str, Violation] = {
    v.name: v
    for v in (
        Violation("watchdog", "5.3",
                  "the watchdog never trips: the last command stays applied when the host goes silent"),
        Violation("clamp", "4.6", "SET_VOLTAGES beyond the voltage limit is applied unclamped, without CLAMPED"),
        Violation("crc", "2.4", "frames with a bad CRC are accepted and acted on instead of dropped and counted"),
        Violation("rate", "5.2", "telemetry runs at 0.9 x the configured rate"),
        Violation("stop-latch", "4.7", "ENABLE leaves STOPPED without CLEAR (the stop does not latch)"),
        Violation("stale", "4.6", "SET_VOLTAGES answering a TELEMETRY not yet sent, or older than the command "
                  "applied, is applied instead of NAK STALE"),
        Violation("stale-enable", "4.6", "SET_VOLTAGES answering a TELEMETRY sent before the ENABLE (or "
                  "telemetry_seq 0) is applied after it instead of NAK STALE"),
        Violation("valid-frame", "5.2", "only frames the device accepts restart the 1 s streaming pause; a frame "
                  "it NAKs does not"),
        Violation("version", "4.1", "HELLO with proto_major != 1 is answered with INFO instead of NAK BAD_VERSION"),
    )
}
"""Every ``--violate`` rule by name."""


class UnknownViolationError(RhinoHilError, ValueError):
    """``--violate`` was given a name that is not in :data:`VIOLATIONS`."""


def check_violation(name: str | None) -> str | None:
    """Validate a ``--violate`` argument.

    Parameters
    ----------
    name
        A key of :data:`VIOLATIONS`, or None for an honest device.

    Returns
    -------
    str or None
        ``name`` unchanged.

    Raises
    ------
    UnknownViolationError
        If ``name`` is not a known rule.
    """
    if name is None or name in VIOLATIONS:
        return name
    raise UnknownViolationError(f"unknown violation {name!r}; choose one of {', '.join(VIOLATIONS)}")


def help_text() -> str:
    """One line per rule, for ``virtual-rhino --help``."""
    return "\n".join(f"  {v.name:<12} breaks SPEC {v.section}: {v.behaviour}" for v in VIOLATIONS.values())


class CrcBlindFilter:
    """Byte pre-pass for ``--violate crc``: rewrites a bad CRC into a good one.

    Frames whose COBS body decodes to at least a header and a CRC but whose
    CRC does not match are re-stuffed with the correct CRC, so the decoder that
    follows accepts them.  Everything else passes unchanged, in order.  Holds
    at most one unterminated frame (``MAX_ENCODED_SIZE`` bytes) between calls.
    """

    __slots__ = ("_buf", "fixed")

    def __init__(self) -> None:
        self._buf = b""
        self.fixed = 0
        """Frames whose CRC was rewritten."""

    def feed(self, data: bytes) -> bytes:
        """Return the bytes to hand to the decoder for ``data``.

        Parameters
        ----------
        data
            Received bytes, in any chunking.
        """
        buf = self._buf + data
        if 0 not in data:
            if len(buf) > MAX_ENCODED_SIZE:
                # Oversize: let the decoder see and count it.
                self._buf = b""
                return buf
            self._buf = buf
            return b""
        parts = buf.split(b"\x00")
        self._buf = parts.pop()
        out = []
        for body in parts:
            out.append(self._fix(body))
        return b"\x00".join(out) + b"\x00"

    def _fix(self, body: bytes) -> bytes:
        if not body or len(body) > MAX_ENCODED_SIZE:
            return body
        try:
            raw = cobs.decode(body)
        except cobs.DecodeError:
            return body
        if len(raw) < MIN_RAW_SIZE:
            return body
        crc = binascii.crc_hqx(raw[:-2], CRC_INIT)
        if crc == raw[-2] | (raw[-1] << 8):
            return body
        self.fixed += 1
        return bytes(cobs.encode(raw[:-2] + crc.to_bytes(2, "little")))
