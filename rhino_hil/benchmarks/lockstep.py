"""``rhino-hil bench lockstep``: one scenario in process against the same run through the pty.

Both runs are the same scenario and seed: :func:`rhino_hil.headless.inprocess.run_scenario_inprocess`
(``sim:`` DeviceModel, Session, ImpedanceApp in this process) and
:func:`rhino_hil.headless.scenarios.run_scenario` (a spawned ``virtual-rhino`` on a pty, the loop
process, the client), alternated ``--repeats`` times; the medians are reported.

Keys: ``rtf`` (device seconds per wall second in process), ``pty_rtf`` (the same through the
pty, start-up included, the baseline), ``speedup`` (``rtf / pty_rtf``), ``runs_per_s`` (in-process
runs per wall second, start-up included), and the CPU-time figures ``rtf_cpu`` and ``pty_rtf_cpu``
(device seconds per CPU second of every process of the run: on a loaded machine the wall figure
measures the neighbours as much as the code), ``cycle_cpu_us`` (CPU per cycle in process) against
``floor_cycle_cpu_us`` (the same pieces with a handler that returns zeros: what the device, codec,
Session and state cost alone; ``device_cycle_cpu_us`` the device model's part of it, the time inside
the ``sim:`` transport's reads and writes; ``handler_cycle_cpu_us`` what the scenario's handler adds,
``cycle_cpu_us - floor_cycle_cpu_us``; ``rtf_cpu_bound_free_handler`` the real-time factor a handler
costing nothing would reach, ``1000 / floor_cycle_cpu_us``), and ``outcomes`` (finished or the trip,
per run and path: the pty path lands its commands at wall-clock-dependent cycles, so a borderline
run may end differently).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import time
from typing import Any

__all__ = ["register"]


def _cpu_s() -> float:
    """CPU time of this process and of its reaped children (the loop process and the device it spawned)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _measure(fn: Any) -> tuple[dict[str, Any], float, float]:
    w0, c0 = time.perf_counter(), _cpu_s()
    result = fn()
    return result, time.perf_counter() - w0, _cpu_s() - c0


FLOOR_CYCLES = 3000
"""Cycles of the floor measurement: the device, codec, Session and state with a handler returning zeros."""


def _floor_cycle_cpu_us(scene: str, seed: int) -> tuple[float, float]:
    """CPU per cycle with a handler returning zeros, and the device model's part of it (both us)."""
    from rhino_hil.headless.inprocess import InProcessLoop

    with InProcessLoop(scene, seed, handler="rhino_hil.testing.handlers:ZeroHandler") as loop:
        transport = loop.transport
        clock = time.process_time
        device_s = [0.0]

        def timed(fn: Any) -> Any:  # the sim: transport runs the model inside its reads and writes
            def call(*args: Any) -> Any:
                c = clock()
                try:
                    return fn(*args)
                finally:
                    device_s[0] += clock() - c

            return call

        transport.read, transport.write = timed(transport.read), timed(transport.write)  # type: ignore[method-assign]
        c0 = clock()
        for _ in range(FLOOR_CYCLES):
            loop.cycle()
        total_s = clock() - c0
        return total_s / FLOOR_CYCLES * 1e6, device_s[0] / FLOOR_CYCLES * 1e6


def _cmd(args: argparse.Namespace) -> int:
    from rhino_hil.headless.inprocess import run_scenario_inprocess
    from rhino_hil.headless.scenarios import SCENARIOS, run_scenario

    sim: list[tuple[float, float, float]] = []
    pty: list[tuple[float, float, float]] = []
    outcomes: dict[str, list[str]] = {"in_process": [], "pty": []}
    for _ in range(args.repeats):
        a, w, c = _measure(lambda: run_scenario_inprocess(args.scenario, seed=args.seed))
        sim.append((a["device_time_s"], w, c))
        b, w, c = _measure(lambda: run_scenario(args.scenario, seed=args.seed))
        pty.append((b["device_time_s"], w, c))
        for key, r in (("in_process", a), ("pty", b)):
            end = "finished" if r.get("finished") else f"trip {r.get('trip')}" if r.get("trip") else "not finished"
            outcomes[key].append(end)
    med = statistics.median
    out = {
        "scenario": args.scenario, "seed": args.seed, "repeats": args.repeats,
        "device_time_s": med(r[0] for r in sim),
        "rtf": med(r[0] / r[1] for r in sim),
        "pty_rtf": med(r[0] / r[1] for r in pty),
        "rtf_cpu": med(r[0] / r[2] for r in sim),
        "pty_rtf_cpu": med(r[0] / r[2] for r in pty),
        "runs_per_s": med(1.0 / r[1] for r in sim),
        "wall_s": med(r[1] for r in sim),
        "pty_wall_s": med(r[1] for r in pty),
        "outcomes": outcomes,
    }
    out["cycle_cpu_us"] = 1e3 / out["rtf_cpu"]  # one 1 kHz cycle: 1 ms of device time
    floor_us, device_us = _floor_cycle_cpu_us(SCENARIOS[args.scenario].scene, args.seed)
    out["floor_cycle_cpu_us"] = floor_us
    out["device_cycle_cpu_us"] = device_us
    out["handler_cycle_cpu_us"] = out["cycle_cpu_us"] - floor_us
    out["rtf_cpu_bound_free_handler"] = 1e3 / floor_us
    out["speedup"] = out["rtf"] / out["pty_rtf"]
    out["speedup_cpu"] = out["rtf_cpu"] / out["pty_rtf_cpu"]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for key, value in out.items():
            print(f"{key:16s} {value:.3f}" if isinstance(value, float) else f"{key:16s} {value}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``lockstep`` under ``bench``."""
    p = subparsers.add_parser("lockstep", help="a scenario in process vs. through the pty: real-time factors")
    p.add_argument("--scenario", default="writing-uncertain")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--repeats", type=int, default=3, help="alternated runs of each path (medians reported)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd)
