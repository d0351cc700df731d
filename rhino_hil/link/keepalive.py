"""When the host answers TELEMETRY, and how it keeps the stream alive when it does not (SPEC 5.2).

A device stops streaming TELEMETRY after 1 s without a valid frame from the host
(SPEC 5.2, ``SILENCE_PAUSE``).  While the device is ENABLED the host answers every
TELEMETRY with SET_VOLTAGES, which keeps the stream going.  Outside ENABLED a
real-time device refuses SET_VOLTAGES (NAK BAD_STATE), so a host sends none
there and sends a PING at least every :data:`KEEPALIVE_INTERVAL_S` instead.  A
lockstep device (INFO flag bit 0) advances its time only when the latest
TELEMETRY is answered, so against it the host answers every TELEMETRY in every
state (SPEC 5.5).  The loop (:mod:`rhino_hil.loop.process`) and the tests that
model it use these two functions, so they cannot drift apart.
"""

from __future__ import annotations

__all__ = ["KEEPALIVE_INTERVAL_S", "KEEPALIVE_TOKEN", "answers_telemetry", "keepalive_due"]

KEEPALIVE_INTERVAL_S = 0.25
"""SPEC 5.2 (1.1): a host that sends no SET_VOLTAGES sends a valid frame at least this often (s).
A quarter of the device's 1 s streaming pause, so three lost PINGs in a row still do not pause it."""
KEEPALIVE_TOKEN = 0x4B41_4C56
"""Token of the keep-alive PING ("KALV"): one fixed token, so the PONGs overwrite each other in the session."""
_ENABLED = 2  # DeviceState.ENABLED, the raw TELEMETRY byte
_LOCKSTEP_BIT = 0x0080  # Status.LOCKSTEP


def answers_telemetry(state: int, status: int) -> bool:
    """Whether the host answers a TELEMETRY with SET_VOLTAGES (SPEC 5.2, 5.5).

    Parameters
    ----------
    state
        TELEMETRY ``state`` byte.
    status
        TELEMETRY ``status`` bits (bit 0x0080: the device runs in lockstep).

    Returns
    -------
    bool
        True in ENABLED, and in every state against a lockstep device.
    """
    return state == _ENABLED or bool(status & _LOCKSTEP_BIT)


def keepalive_due(now_s: float, last_tx_s: float) -> bool:
    """Whether a host that does not answer must send its keep-alive PING now.

    Parameters
    ----------
    now_s
        Host clock, seconds.
    last_tx_s
        Host clock when the host last wrote a frame to the device, seconds.
    """
    return now_s - last_tx_s >= KEEPALIVE_INTERVAL_S
