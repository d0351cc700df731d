"""``rhino-hil tui``: the teach pendant on any device, or on a freshly spawned virtual Rhino.

``rhino-hil`` with no arguments runs ``tui`` with its defaults, which spawn a
virtual Rhino (``spawn:?scene=table&seed=1``); quitting the pendant closes the
loop, and the ``spawn:`` transport stops the device process it started.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register", "run_tui", "url_from_args"]


def register(subparsers: Any) -> None:
    """Add the ``tui`` command."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "tui",
        help="open the teach pendant (default: on a freshly spawned virtual Rhino)",
        description="Terminal teach pendant. Space is STOP; F2 enables; F4 clears a stop after a confirmation.",
    )
    parser.add_argument("--port", metavar="URL", default=None,
                        help="device URL or serial port path (default: spawn a virtual Rhino)")
    parser.add_argument("--scene", default="table", help="scene of the spawned virtual Rhino (default: table)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the spawned virtual Rhino (default: 1)")
    parser.add_argument("--lockstep", action="store_true", help="run the spawned virtual Rhino in lockstep")
    parser.add_argument("--rate", type=int, default=1000, metavar="HZ", help="loop rate in Hz (default: 1000)")
    parser.add_argument("--poll-hz", type=float, default=None, metavar="HZ",
                        help="pendant snapshot rate (default: 25)")
    parser.add_argument("--jog-release-ms", type=float, default=None, metavar="MS",
                        help="release timeout after the first jog key press (default: 700, above autorepeat delays)")
    parser.set_defaults(func=run_tui)


def url_from_args(args: argparse.Namespace) -> str:
    """The device URL: ``--port`` if given, else a ``spawn:`` URL from ``--scene/--seed/--lockstep``."""
    if args.port:
        return str(args.port)
    from rhino_hil.pendant.bridge import spawn_url

    return spawn_url(args.scene, args.seed, args.lockstep)


def run_tui(args: argparse.Namespace) -> int:
    """Run the pendant until the user quits; returns the exit code."""
    from rhino_hil.pendant.app import POLL_HZ, UI_NICE, PendantApp
    from rhino_hil.pendant.bridge import PendantClient
    from rhino_hil.pendant.jog import FIRST_RELEASE_TIMEOUT_S, REPEAT_RELEASE_TIMEOUT_S, JogKeyTracker

    rate_hz = int(args.rate)

    def factory(url: str) -> PendantClient:
        from rhino_hil.loop import LoopClient

        client: PendantClient = LoopClient(url, rate_hz=rate_hz)
        return client

    first = FIRST_RELEASE_TIMEOUT_S if args.jog_release_ms is None else args.jog_release_ms / 1e3
    tracker = JogKeyTracker(first_timeout_s=first, repeat_timeout_s=min(REPEAT_RELEASE_TIMEOUT_S, first))
    app = PendantApp(
        url_from_args(args),
        factory,
        poll_hz=POLL_HZ if args.poll_hz is None else float(args.poll_hz),
        jog_tracker=tracker,
        ui_nice=UI_NICE,
    )
    try:
        result = app.run()
    finally:
        app.shutdown()
    return int(result or 0)
