"""The stale rule of SPEC 4.6 (1.1): which SET_VOLTAGES a device in ENABLED may apply.

Pure functions on u32 ``telemetry_seq`` values, compared by serial-number arithmetic
(``d(a, b) = (a - b) mod 2**32``; "a is at or after b" means ``d(a, b) < 2**31``).  The
device uses :func:`command_is_current`; ``stale_rule.json`` (SPEC 7.1) tabulates it.
"""

from __future__ import annotations

__all__ = ["SEQ_HALF", "SEQ_MASK", "at_or_after", "command_is_current", "next_telemetry_seq"]

SEQ_MASK = 0xFFFF_FFFF
"""``telemetry_seq`` is a u32 (SPEC 4.10)."""
SEQ_HALF = 1 << 31
"""Serial-number arithmetic: ``a`` is at or after ``b`` when ``(a - b) mod 2**32`` is below this."""


def at_or_after(a: int, b: int) -> bool:
    """Whether ``telemetry_seq`` ``a`` is at or after ``b`` (serial-number arithmetic on u32)."""
    return (a - b) & SEQ_MASK < SEQ_HALF


def next_telemetry_seq(seq: int) -> int:
    """The ``telemetry_seq`` after ``seq``: +1, and after ``2**32 - 1`` comes 1 (0 is never sent)."""
    return seq + 1 if seq < SEQ_MASK else 1


def command_is_current(telemetry_seq: int, anchor: int, last: int, applied_seq: int) -> bool:
    """Whether a SET_VOLTAGES answering ``telemetry_seq`` may be applied (SPEC 4.6, the four conditions).

    Parameters
    ----------
    telemetry_seq
        The TELEMETRY the command says it answers.
    anchor
        ``telemetry_seq`` of the first TELEMETRY sent after the ENABLE was acted on (the one
        before it plus one, see :func:`next_telemetry_seq`).
    last
        ``telemetry_seq`` of the latest TELEMETRY sent.
    applied_seq
        The command applied since that ENABLE, or 0 if none.

    Returns
    -------
    bool
        True: apply it; False: NAK STALE.
    """
    return (
        telemetry_seq != 0
        and at_or_after(telemetry_seq, anchor)
        and at_or_after(last, telemetry_seq)
        and (applied_seq == 0 or at_or_after(telemetry_seq, applied_seq))
    )
