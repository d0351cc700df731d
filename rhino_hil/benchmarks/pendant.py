"""``rhino-hil bench pendant``: does a running pendant make the loop miss deadlines?

One loop process drives one freshly spawned real-time virtual Rhino (enabled, the
impedance app holding its pose) for the whole run.  Rounds alternate between

``headless``
    this process only reads snapshots at the pendant's poll rate (what any client
    costs), and
``pendant``
    the teach pendant runs in this process, headless (Textual renders every frame
    to a null driver), on the same client, and cycles its tabs so the expensive
    monitor tab with its sparklines is shown half of the time,

and each round reads the loop's own counters (``LoopClient.stats(reset=True)``):
telemetry cycles and late cycles (answer not written before the next TELEMETRY
was due).  The late fraction of each kind is the median over its rounds; the
ratio is pendant / headless with one late cycle added to each count, so that a
round with no late cycle does not divide by zero.  Target (issue 7): at most
:data:`TARGET_RATIO`.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import statistics
import time
from typing import Any

from protocol.errors import RhinoHilError

__all__ = ["TARGET_RATIO", "register", "run_pendant_benchmark"]

TARGET_RATIO = 1.5
"""Issue 7: the loop's late-cycle rate with the pendant running stays within 1.5x of the headless rate."""

TAB_KEYS = ("4", "1", "4", "2", "4", "3")
"""Tabs the pendant shows in turn, :data:`TAB_SECONDS` each: the monitor tab (sparklines, the most
expensive to draw) half of the time, and the jog, compliance and program tabs in turn."""

TAB_SECONDS = 2.5
"""Time on each tab: a user switches tabs now and then, not continuously."""


def _round_stats(stats: dict[str, Any]) -> tuple[int, int]:
    cycles = int(stats.get("telemetry", stats.get("cycles", 0)))
    late = int(stats.get("late", 0))
    return cycles, late


def _headless_round(client: Any, seconds: float, poll_hz: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        client.snapshot()
        time.sleep(1.0 / poll_hz)


async def _pendant_round(client: Any, url: str, seconds: float, first_tab: int) -> tuple[float, int]:
    from rhino_hil.pendant.app import PendantApp

    app = PendantApp(url, client=client)
    cpu0 = time.process_time()
    wall0 = time.monotonic()
    async with app.run_test(size=(160, 50)):
        deadline = wall0 + seconds
        i = first_tab
        while time.monotonic() < deadline:
            app.simulate_key(TAB_KEYS[i % len(TAB_KEYS)])  # as the terminal driver delivers a key
            i += 1
            await asyncio.sleep(min(TAB_SECONDS, max(0.0, deadline - time.monotonic())))
        polls = app.polls
    cpu = (time.process_time() - cpu0) / max(time.monotonic() - wall0, 1e-9)
    return cpu, polls


def run_pendant_benchmark(
    seconds: float = 5.0, rounds: int = 3, rate_hz: int = 1000, scene: str = "table"
) -> dict[str, Any]:
    """Measure the loop's late fraction headless and with the pendant running, in alternating rounds.

    Parameters
    ----------
    seconds
        Length of each round in seconds.
    rounds
        Rounds of each kind.
    rate_hz
        Loop rate.
    scene
        Scene of the spawned virtual Rhino (real time, not lockstep).

    Returns
    -------
    dict
        ``headless_late_fraction``, ``pendant_late_fraction`` (medians), ``ratio``, ``target``,
        ``ok``, per-round lists, the pendant process's CPU share and its achieved poll rate.
    """
    from rhino_hil.loop import LoopClient
    from rhino_hil.pendant.app import POLL_HZ
    from rhino_hil.pendant.bridge import spawn_url

    url = spawn_url(scene, seed=1, lockstep=False)
    rows: dict[str, list[dict[str, float]]] = {"headless": [], "pendant": []}
    with LoopClient(url, rate_hz=rate_hz) as client:
        client.enable()
        time.sleep(0.5)
        client.stats(reset=True)
        for k in range(rounds):
            for kind in ("headless", "pendant"):
                client.stats(reset=True)
                cpu, polls = 0.0, 0
                if kind == "headless":
                    _headless_round(client, seconds, POLL_HZ)
                else:
                    cpu, polls = asyncio.run(_pendant_round(client, url, seconds, 2 * k))
                cycles, late = _round_stats(client.stats(reset=True))
                rows[kind].append(
                    {"cycles": cycles, "late": late, "late_fraction": late / max(cycles, 1), "cpu": cpu,
                     "poll_hz": polls / seconds}
                )
        link_losses = int(client.stats().get("link_losses", 0))
        with contextlib.suppress(RhinoHilError):  # the loop may be reconnecting after a lost link
            client.disable()
        realtime = getattr(client, "realtime", "")

    def med(kind: str, key: str) -> float:
        return float(statistics.median(r[key] for r in rows[kind]))

    smoothed = {k: [(r["late"] + 1) / max(r["cycles"], 1) for r in rows[k]] for k in rows}
    ratio = statistics.median(smoothed["pendant"]) / statistics.median(smoothed["headless"])
    return {
        "rate_hz": rate_hz,
        "seconds_per_round": seconds,
        "rounds": rounds,
        "loop_scheduling": realtime,
        "headless_late_fraction": med("headless", "late_fraction"),
        "pendant_late_fraction": med("pendant", "late_fraction"),
        "ratio": ratio,
        "target": TARGET_RATIO,
        "ok": ratio <= TARGET_RATIO,
        "pendant_cpu_fraction": med("pendant", "cpu"),
        "pendant_poll_hz": med("pendant", "poll_hz"),
        "link_losses": link_losses,
        "rounds_detail": rows,
    }


def register(subparsers: Any) -> None:
    """Add ``pendant`` to the ``bench`` sub-commands."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "pendant", help="loop late-cycle rate with the teach pendant running vs headless"
    )
    parser.add_argument("--seconds", type=float, default=5.0, help="length of each round (default 5)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of each kind (default 3)")
    parser.add_argument("--rate", type=int, default=1000, help="loop rate in Hz (default 1000)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    result = run_pendant_benchmark(args.seconds, args.rounds, args.rate)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(f"loop {result['rate_hz']} Hz, {result['rounds']} x {result['seconds_per_round']:g} s rounds, "
              f"{result['loop_scheduling']}")
        for kind in ("headless", "pendant"):
            fractions = ", ".join(f"{r['late_fraction']:.4%}" for r in result["rounds_detail"][kind])
            print(f"  {kind:<9} late fraction median {result[f'{kind}_late_fraction']:.4%}  (rounds: {fractions})")
        print(f"  pendant process CPU {result['pendant_cpu_fraction']:.0%} of a core, "
              f"polling at {result['pendant_poll_hz']:.1f} Hz")
        verdict = "OK" if result["ok"] else "OVER TARGET"
        print(f"  ratio pendant/headless {result['ratio']:.2f} (target <= {result['target']:g}): {verdict}")
    return 0 if result["ok"] else 1
