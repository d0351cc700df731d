"""``rhino-hil bench idle``: an idle host never loses the link (issue 12, SPEC 1.1 section 5.2).

The loop runs against a spawned real-time virtual Rhino and does nothing: the first
half of the time the device stays DISABLED, then the benchmark sends one ENABLE and
the second half the handler holds the arm.  It counts the loop's ``link_lost``
events in each half, its reconnections, and the ENABLE attempts and failures.  An
honest host and device give zeros everywhere except one enable attempt.  Before
SPEC 1.1 the disabled half lost the link once a second: a real-time device pauses
its stream 1 s after the last valid frame (5.2), and the loop sent nothing outside
ENABLED.

The numbers are counts of events, not timings, so there is no baseline to divide by:
the expected value of every one of them is known (0, or 1 enable attempt).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

__all__ = ["IDLE_KEYS", "register", "run", "run_idle"]

IDLE_KEYS = ("link_losses_disabled", "link_losses_enabled", "reconnects", "enable_attempts", "enable_failures")
"""The keys ``--json`` prints, in order (named by issue 12)."""
_LINK_KINDS = frozenset({"link_lost", "reconnecting", "reconnected", "device_restarted", "retry"})
_POLL_S = 0.25
"""How often the benchmark drains the loop's events (they queue in a bounded pipe meanwhile)."""


def _wait(client: Any, seconds: float, kinds: list[str], t0_s: float) -> None:
    """Sleep ``seconds`` while draining the client's events; append each event's ``kind``.

    Link events are also printed to stderr, stamped in seconds since ``t0_s`` (host clock).
    """
    end = time.monotonic() + seconds
    while True:
        for e in client.events():
            kind = str(e.data.get("kind", ""))
            kinds.append(kind)
            if kind in _LINK_KINDS:  # the JSON holds only the counts; say what happened on stderr
                print(f"t={e.data.get('host_s', t0_s) - t0_s:.3f} s {kind}: {e.text}", file=sys.stderr)
        left = end - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(_POLL_S, left))


def run_idle(seconds: float, url: str, handler: str, rate_hz: int = 1000, device_rt: bool = False) -> dict[str, int]:
    """Run the idle benchmark and return the five counts of :data:`IDLE_KEYS`.

    Parameters
    ----------
    seconds
        Total duration in seconds: half DISABLED, then half ENABLED.
    url
        Device URL (a real-time ``spawn:`` device by default).
    handler
        ``module:Class`` of the loop's handler.
    rate_hz
        Telemetry rate the loop configures, Hz.
    device_rt
        Give the spawned device process SCHED_FIFO too (as ``bench soak --device-rt``): on a loaded
        machine a device process at normal priority can be kept off the CPU for longer than the
        20 ms link-loss timeout of SPEC 6.4, which this benchmark would count as a loss.
    """
    from rhino_hil.errors import RhinoHilError
    from rhino_hil.loop import LoopClient
    from rhino_hil.loop.ipc import RT_PRIORITY

    disabled: list[str] = []
    enabled: list[str] = []
    attempts = failures = 0
    with LoopClient(url, handler=handler, rate_hz=rate_hz) as client:
        if device_rt:
            pid = client.stats()["transport"].get("pid")
            try:
                os.sched_setscheduler(int(pid), os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
                print(f"device process {pid}: SCHED_FIFO priority {RT_PRIORITY}", file=sys.stderr)
            except (OSError, TypeError, ValueError) as exc:
                print(f"device process {pid}: SCHED_FIFO refused ({exc})", file=sys.stderr)
        t0 = time.monotonic()
        _wait(client, seconds / 2, disabled, t0)
        attempts += 1
        try:
            client.enable()
        except RhinoHilError:
            failures += 1
        _wait(client, seconds / 2, enabled, t0)
        stats = client.stats()
        client.disable()
    return {
        "link_losses_disabled": disabled.count("link_lost"),
        "link_losses_enabled": enabled.count("link_lost"),
        "reconnects": int(stats["reconnects"]),
        "enable_attempts": attempts,
        "enable_failures": failures,
    }


def run(args: argparse.Namespace) -> int:
    """Entry point of ``rhino-hil bench idle``; exit 1 if any count is not its expected value."""
    result = run_idle(args.seconds, args.url, args.handler, args.rate, args.device_rt)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        for key in IDLE_KEYS:
            print(f"{key:<22} {result[key]}")
    expected = dict.fromkeys(IDLE_KEYS, 0) | {"enable_attempts": 1}
    return 0 if result == expected else 1


def register(subparsers: Any) -> None:
    """Add ``bench idle``."""
    from rhino_hil.loop.ipc import DEFAULT_HANDLER

    p = subparsers.add_parser("idle", help="idle loop on a real-time device: half disabled, half enabled; link losses")
    p.add_argument("--seconds", type=float, default=60.0, metavar="S", help="total duration (default 60)")
    p.add_argument("--url", default="spawn:", help="device URL (default: a spawned real-time virtual Rhino)")
    p.add_argument("--handler", default=DEFAULT_HANDLER, help=f"loop handler (default {DEFAULT_HANDLER})")
    p.add_argument("--rate", type=int, default=1000, metavar="HZ", help="telemetry rate (default 1000)")
    p.add_argument("--device-rt", action="store_true", help="give the spawned device process SCHED_FIFO too")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)
