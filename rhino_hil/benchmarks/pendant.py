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

and each round reads the loop's own counters (``LoopClient.stats(reset=True)``) over its
measured part (the pendant's start-up, :data:`WARMUP_S`, is not measured):
telemetry cycles and late cycles (TELEMETRY carrying CMD_LATE: the device saw no
answer to the previous one in time, :class:`rhino_hil.link.session.Session` stats).  The
late fraction of each kind is the median over its rounds; the ratio is pendant /
headless with one late cycle added to each count, so that a round with no late cycle
does not divide by zero.  Target (issue 7): at most :data:`TARGET_RATIO`.

``--device-realtime`` first raises the spawned device process to SCHED_FIFO (the loop
already runs there).  The device is the part that misses deadlines when any busy
neighbour (the pendant, or a plain 12 %-of-a-core busy loop) shares its two cores;
with it raised, the telemetry rate stays at 1000 Hz while the pendant runs.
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

DEVICE_RT_PRIORITY = 10
"""SCHED_FIFO priority ``--device-realtime`` gives the virtual device: below the loop's 20."""

WARMUP_S = 1.5
"""Pendant start-up before each measured round (start-up is once per session, not steady state)."""


def _round_stats(stats: dict[str, Any]) -> tuple[int, int]:
    cycles = int(stats.get("telemetry", stats.get("cycles", 0)))
    late = int(stats.get("late", 0))
    return cycles, late


def _headless_round(client: Any, seconds: float, poll_hz: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        client.snapshot()
        time.sleep(1.0 / poll_hz)


async def _pendant_round(client: Any, url: str, seconds: float, first_tab: int) -> tuple[dict[str, Any], float, int]:
    """Start the pendant, let it settle, then measure ``seconds`` of it running; returns (stats, cpu, polls)."""
    from rhino_hil.pendant.app import UI_NICE, PendantApp

    app = PendantApp(url, client=client, ui_nice=UI_NICE)  # as `rhino-hil tui` runs it
    async with app.run_test(size=(160, 50)):
        # warm-up (not measured): every tab drawn once, the robustness test's imports done
        for key in ("1", "2", "3", "4", "5"):
            app.simulate_key(key)
            await asyncio.sleep(WARMUP_S / 5)
        client.stats(reset=True)
        polls0 = app.polls
        cpu0 = time.process_time()
        wall0 = time.monotonic()
        deadline = wall0 + seconds
        i = first_tab
        while time.monotonic() < deadline:
            app.simulate_key(TAB_KEYS[i % len(TAB_KEYS)])  # as the terminal driver delivers a key
            i += 1
            await asyncio.sleep(min(TAB_SECONDS, max(0.0, deadline - time.monotonic())))
        stats = client.stats(reset=True)
        cpu = (time.process_time() - cpu0) / max(time.monotonic() - wall0, 1e-9)
        polls = app.polls - polls0
    return stats, cpu, polls


def _device_realtime(client: Any, priority: int = DEVICE_RT_PRIORITY) -> str:
    """Give the spawned virtual Rhino (the loop process's children) SCHED_FIFO; say what happened."""
    import os

    import psutil

    done = []
    for child in psutil.Process(client.pid).children(recursive=True):
        try:
            os.sched_setscheduler(child.pid, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as exc:
            return f"device SCHED_FIFO refused: {exc}"
        done.append(child.pid)
    return f"pid {done} SCHED_FIFO priority {priority}" if done else "no device process found"


def run_pendant_benchmark(
    seconds: float = 5.0, rounds: int = 3, rate_hz: int = 1000, scene: str = "table", device_realtime: bool = False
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
    device_realtime
        Raise the spawned device process to SCHED_FIFO (below the loop) before measuring: what the
        ``spawn:`` transport would do if it gave the simulated board real-time priority as the loop
        has.  Off by default, so that the default run measures what ``rhino-hil`` runs.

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
        device_scheduling = _device_realtime(client) if device_realtime else "normal (as spawned)"
        client.enable()
        time.sleep(0.5)
        client.stats(reset=True)
        for k in range(rounds):
            for kind in ("headless", "pendant"):
                cpu, polls = 0.0, 0
                if kind == "headless":
                    client.stats(reset=True)
                    _headless_round(client, seconds, POLL_HZ)
                    stats = client.stats(reset=True)
                else:
                    stats, cpu, polls = asyncio.run(_pendant_round(client, url, seconds, 2 * k))
                cycles, late = _round_stats(stats)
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
        "device_scheduling": device_scheduling,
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
    parser.add_argument("--device-realtime", action="store_true",
                        help="run the spawned virtual Rhino at SCHED_FIFO too (what the spawn transport could do)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    result = run_pendant_benchmark(args.seconds, args.rounds, args.rate, device_realtime=args.device_realtime)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(f"loop {result['rate_hz']} Hz, {result['rounds']} x {result['seconds_per_round']:g} s rounds, "
              f"loop {result['loop_scheduling']}, device {result['device_scheduling']}")
        for kind in ("headless", "pendant"):
            fractions = ", ".join(f"{r['late_fraction']:.4%}" for r in result["rounds_detail"][kind])
            print(f"  {kind:<9} late fraction median {result[f'{kind}_late_fraction']:.4%}  (rounds: {fractions})")
        print(f"  pendant process CPU {result['pendant_cpu_fraction']:.0%} of a core, "
              f"polling at {result['pendant_poll_hz']:.1f} Hz")
        verdict = "OK" if result["ok"] else "OVER TARGET"
        print(f"  ratio pendant/headless {result['ratio']:.2f} (target <= {result['target']:g}): {verdict}")
    return 0 if result["ok"] else 1
