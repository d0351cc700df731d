"""``rhino-hil bench loop``: the 1 kHz loop against a bare pty echo, unloaded and under UI load.

RTT is the turnaround seen by the device: from writing TELEMETRY n to having
decoded the SET_VOLTAGES that answers n.  A cycle is late when its answer has
not arrived by the time the next TELEMETRY is sent.  In one run:

1. *baseline*: an echo "device" process writes a small frame on a raw pty every
   period (absolute deadlines, select-timed, skipping periods it woke too late for,
   as :class:`virtual_rhino.model.DeviceModel` does) and a peer process opened
   with pyserial echoes every byte back: no codec, no logic;
2. *loop*: :class:`~rhino_hil.loop.client.LoopClient` with :class:`~rhino_hil.testing.handlers.HoldHandler`
   against a ``virtual-rhino`` process in real-time mode; the device's own
   ``turnaround_us`` and CMD_LATE give RTT and lateness;
3. and 4.: both again with a UI-like load (a thread rendering and allocating for
   ~30 % of a core, polling snapshots at 30 Hz) in the client process, where the
   pendant runs.

Both peers of the baseline get the same scheduling as their counterparts: the
echo peer asks for real-time like the loop, and the echo device gets what a spawned
``virtual-rhino`` gets (SCHED_FIFO where granted, else the best nice:
:func:`rhino_hil.link.virtual_process.prioritise_device`), standing in for a
microcontroller; ``--device-rt`` puts both at the loop's SCHED_FIFO priority explicitly.
Every target is a ratio to the baseline of the same run.

``--handler app`` (issue 16) runs :class:`~rhino_hil.teach.application.ImpedanceApp` in the
loop phases instead: the writing preset, impedance on, on ``spawn:?scene=table``, driven onto
the table (a go-to above it, a go-to onto a point below it) until the pen force is in the
writing band, so the load cells, the reference model, ``J^-1`` and the supervisor work every
cycle, with the per-cycle log written.  The run adds a phase with the hold handler (its
``hold_step_p50_us``/``hold_step_p99_us`` are the step baseline) and the in-process
measurement of :mod:`rhino_hil.benchmarks.app_step` (per-stage breakdown of ``app.step``).

``step_p50_us``/``step_p99_us`` are the host's whole work of a cycle (the state, the handler's
step, the send, and the handler's after-send work: the app's log row); ``command_p50_us`` /
``command_p99_us`` stop when the SET_VOLTAGES is written, which is all RTT waits for.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing
import os
import select
import statistics
import sys
import tempfile
import threading
import time
import tty
from typing import Any

import numpy as np

from protocol import DeviceState
from protocol.errors import RhinoHilError
from rhino_hil.loop.contract import EventKind

__all__ = ["APP_TARGETS", "HANDLERS", "TARGETS", "register", "run_benchmark"]

TARGETS = {
    "rate_within": 0.01,
    "late_ratio_max": 1.5,
    "rtt_p50_ratio_max": 1.5,
    "rtt_p99_ratio_max": 2.0,
    "loaded_late_ratio_max": 1.5,
}
"""Issue 4 targets, as ratios to the same run's baseline (rate: relative error to the requested rate)."""
APP_TARGETS = {
    "rate_within": 0.01,
    "rtt_p50_ratio_max": 2.0,
    "rtt_p99_ratio_max": 3.0,
    "loaded_late_ratio_max": 1.5,
    "step_p50_ratio_max": 1.5,
    "step_p99_ratio_max": 2.0,
}
"""Issue 16 targets with ``--handler app``: device turnaround against the echo, step against the hold handler."""
HANDLERS = ("hold", "app")
"""What ``--handler`` runs in the loop phases."""
APP_HANDLER = "rhino_hil.app:ImpedanceApp"
CONTACT_TIMEOUT_S = 30.0
"""Longest wait for each go-to and for the pen force to enter the writing band."""
UI_FRAME_S = 1.0 / 30.0
"""The pendant's refresh period."""
_PACKET_LEN = 8  # echo frame: the sequence number in 8 hex digits (no 0x00 inside), then a 0x00 delimiter


# --------------------------------------------------------------------------- baseline processes
def _echo_device(conn: Any, rate_hz: int, duration_s: float, device_rt: bool) -> None:
    """The baseline 'device': owns a raw pty, writes a frame per period, times the echoes."""
    if device_rt:
        from rhino_hil.loop.ipc import request_realtime

        scheduling = request_realtime(True)[1]
    else:  # what a spawned virtual-rhino gets by default
        from rhino_hil.link.virtual_process import prioritise_device

        scheduling = prioritise_device(0)
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    conn.send(os.ttyname(slave))
    conn.recv()  # the echo peer has the port open
    period = 1.0 / rate_hz
    n = int(duration_s * rate_hz)
    sent_s = [0.0] * n
    got = bytearray(n)
    rtt_us: list[float] = []
    late = skipped = cycles = 0
    buf = b""
    t0 = time.monotonic() + 0.02
    k = 0
    prev = -1
    while k < n:
        deadline = t0 + k * period
        while True:
            now = time.monotonic()
            if now >= deadline:
                break
            r, _, _ = select.select((master,), (), (), deadline - now)
            if not r:
                continue
            now = time.monotonic()
            parts = (buf + os.read(master, 4096)).split(b"\x00")
            buf = parts.pop()
            for p in parts:
                if len(p) == _PACKET_LEN:
                    seq = int(p, 16)
                    if seq < n and not got[seq]:
                        got[seq] = 1
                        rtt_us.append((now - sent_s[seq]) * 1e6)
        behind = int((now - t0) / period)
        if behind > k:  # woke more than a period late: send only the current frame, like the device
            skipped += min(behind, n) - k
            k = behind
            if k >= n:
                break
        if prev >= 0:
            cycles += 1
            if not got[prev]:
                late += 1
        os.write(master, b"%08x\x00" % k)
        sent_s[k] = time.monotonic()
        prev = k
        k += 1
    elapsed = time.monotonic() - t0
    conn.send({"rtt_us": rtt_us, "late": late, "cycles": cycles, "skipped": skipped, "sent": cycles + 1,
               "elapsed_s": elapsed, "device_scheduling": scheduling})
    os.close(master)
    os.close(slave)


def _echo_peer(conn: Any, path: str, realtime: bool) -> None:
    """The baseline 'host': the same transport and scheduling as the loop, echoing bytes unchanged."""
    from rhino_hil.errors import TransportError
    from rhino_hil.link.transport import SerialTransport
    from rhino_hil.loop.ipc import request_realtime

    port = SerialTransport(path, low_latency=False)
    granted = request_realtime(realtime)
    conn.send(granted)
    read, write = port.read, port.write
    try:
        while True:
            data = read(4096, 1.0)
            if data:
                write(data)
    except TransportError:
        pass  # the device closed the pty: done
    finally:
        port.close()


def _run_baseline(rate_hz: int, seconds: float, realtime: bool, device_rt: bool) -> dict[str, Any]:
    ctx = multiprocessing.get_context("spawn")
    dev_conn, dev_child = ctx.Pipe()
    peer_conn, peer_child = ctx.Pipe()
    device = ctx.Process(target=_echo_device, args=(dev_child, rate_hz, seconds, device_rt), daemon=True)
    device.start()
    path = dev_conn.recv()
    peer = ctx.Process(target=_echo_peer, args=(peer_child, path, realtime), daemon=True)
    peer.start()
    granted = peer_conn.recv()
    dev_conn.send("go")
    if not dev_conn.poll(seconds + 30.0):
        raise RuntimeError("baseline echo device did not finish")
    result: dict[str, Any] = dev_conn.recv()
    device.join(5.0)
    peer.join(5.0)
    for proc in (device, peer):
        if proc.is_alive():
            proc.kill()
    rtt = np.asarray(result["rtt_us"])
    return {
        "rate_hz": result["sent"] / result["elapsed_s"],
        "late_fraction": result["late"] / max(1, result["cycles"]),
        "rtt_p50_us": float(np.percentile(rtt, 50)) if len(rtt) else math.nan,
        "rtt_p99_us": float(np.percentile(rtt, 99)) if len(rtt) else math.nan,
        "cycles": result["cycles"],
        "skipped_periods": result["skipped"],
        "realtime": granted[1],
        "realtime_granted": granted[0],
        "device_scheduling": result["device_scheduling"],
    }


# --------------------------------------------------------------------------- the loop
def _wait_for(client: Any, what: str, ok: Any, timeout_s: float = CONTACT_TIMEOUT_S) -> Any:
    """Poll the typed snapshots until ``ok(snapshot)`` (an app snapshot is there); RuntimeError after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    snap: Any = None
    while time.monotonic() < end:
        snap = client.snapshot()
        if snap is not None and snap.handler is not None and ok(snap):
            return snap
        time.sleep(0.05)
    app = snap.handler if snap is not None else None
    state = snap.loop.device_state.name if snap is not None else None
    why = "; ".join(f"t={e.t_s:.3f} s {e.text}" for e in client.events() if e.level != "info"
                    or e.kind in (EventKind.LINK_LOST, EventKind.RECONNECTED))
    raise RuntimeError(f"bench loop --handler app: {what} not reached in {timeout_s:g} s "
                       f"(device {state}, trip {app.supervisor.trip if app else None!r}, force {_tool_g(snap)}; "
                       f"events: {why or 'none'})")


def _tool_g(snap: Any) -> tuple[float, ...]:
    """The tool force in g of a typed snapshot (NaN before the first reading)."""
    app = snap.handler if snap is not None else None
    return tuple(app.forces.tool_g) if app is not None and app.forces is not None else (math.nan,) * 3


def _into_contact(client: Any) -> float:
    """Drive the app onto the table until f_z is in the writing band (as :mod:`app_step` does); f_z in g."""
    from rhino_hil.benchmarks.app_step import CONTACT_PROGRAM, WRITING_BAND_G

    lo, hi = WRITING_BAND_G
    _wait_for(client, "the enabled state", lambda s: s.loop.device_state is DeviceState.ENABLED)
    client.command("program_set", program=CONTACT_PROGRAM)
    for index in (0, 1):
        for attempt in range(3):
            try:
                t_cmd = time.monotonic()  # the loop's snapshots carry the same system-wide monotonic clock
                client.command("goto", index=index)
                break
            except RhinoHilError:  # a link loss disabled the device: enable again
                if attempt == 2:
                    raise
                client.enable()
                _wait_for(client, "the enabled state", lambda s: s.loop.device_state is DeviceState.ENABLED)
                time.sleep(0.2)
        _wait_for(client, f"waypoint {index}", lambda s, t=t_cmd: s.loop.taken_s > t and s.handler.motion == "hold")
    snap = _wait_for(client, "the writing band", lambda s: lo <= _tool_g(s)[2] <= hi)
    time.sleep(1.0)  # the touch-down transient (the loop runs late now and then on a loaded machine)
    snap = _wait_for(client, "the writing band after settling", lambda s: lo <= _tool_g(s)[2] <= hi, 10.0)
    return float(_tool_g(snap)[2])


def _run_loop(
    rate_hz: int, seconds: float, realtime: bool, device_rt: bool, load: _UiLoad | None, handler: str = "hold"
) -> dict[str, Any]:
    from rhino_hil.loop import LoopClient
    from rhino_hil.loop.ipc import RT_PRIORITY

    app = handler == "app"
    tmp = tempfile.TemporaryDirectory() if app else contextlib.nullcontext("")
    with tmp as log_dir, LoopClient(
        f"spawn:?scene={'table&seed=1' if app else 'free'}&rate={rate_hz}",  # seed: the in-process run's table
        handler=APP_HANDLER if app else "rhino_hil.handlers:HoldHandler", rate_hz=rate_hz, realtime=realtime,
        handler_args={"preset": "writing", "impedance": True, "log_path": os.path.join(log_dir, "cycles.csv")}
        if app else None,
    ) as client:
        transport = client.stats()["transport"]
        if device_rt:
            os.sched_setscheduler(transport["pid"], os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
        client.enable()
        time.sleep(0.3)
        f_start = _into_contact(client) if app else math.nan
        client.stats(reset=True)
        if load is not None:
            load.start(client)
        end = time.monotonic() + seconds
        re_enabled = 0
        while time.monotonic() < end:
            time.sleep(0.05)
            # A link loss (a process stalled past the 20 ms timeout; until freeze_startup_heap, the
            # device's first full garbage collection did it on an idle machine) leaves the device disabled,
            # as it must; the benchmark, not the loop, enables it again to keep measuring.
            if any(e.kind is EventKind.RECONNECTED for e in client.events()):
                with contextlib.suppress(RhinoHilError):
                    client.enable()
                    re_enabled += 1
        st = client.stats()
        if load is not None:
            load.stop()
        f_end = float(_tool_g(client.snapshot())[2]) if app else math.nan
        client.disable()
        realtime_text, granted = client.realtime, client.realtime_granted
    return {
        "rate_hz": st["command_rate_hz"],
        "device_telemetry_rate_hz": st["telemetry_rate_hz"],
        "late_fraction": st["late_fraction"],
        "rtt_p50_us": st["turnaround_us"]["p50"],
        "rtt_p99_us": st["turnaround_us"]["p99"],
        "host_rtt_p50_us": st["rtt_us"]["p50"],
        "host_rtt_p99_us": st["rtt_us"]["p99"],
        "step_p50_us": st["step_us"]["p50"],
        "step_p99_us": st["step_us"]["p99"],
        "command_p50_us": st["command_us"]["p50"],
        "command_p99_us": st["command_us"]["p99"],
        "cycles": st["enabled_cycles"],
        "late": st["late"],
        "missed": st["missed"],
        "skipped": st["skipped"],
        "host_late": st["host_late"],
        "link_losses": st["link_losses"],
        "re_enabled_after_link_loss": re_enabled,
        "rejected_total": st["rejected_total"],
        "realtime": realtime_text,
        "realtime_granted": granted,
        "device_scheduling": f"SCHED_FIFO priority {RT_PRIORITY} (--device-rt)" if device_rt
        else transport.get("device_scheduling", "unknown"),
        "handler": handler,
        "contact_f_z_g": [f_start, f_end],
    }


class _UiLoad:
    """A pendant-like load in this (the client's) process: render and allocate for a share of each frame."""

    def __init__(self, fraction: float) -> None:
        self.fraction = fraction
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.cpu_s = 0.0
        self.wall_s = 0.0

    def start(self, client: Any = None) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, args=(client,), name="ui-load", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _run(self, client: Any) -> None:
        cpu0, wall0 = time.thread_time(), time.monotonic()
        frame = 0
        while not self._stop.is_set():
            start = time.monotonic()
            if client is not None:
                client.snapshot()  # events are the benchmark's own thread's to drain
            # Burn CPU time, not wall time: on a contended machine the thread is itself preempted.
            busy_until = time.thread_time() + self.fraction * UI_FRAME_S
            while time.thread_time() < busy_until:
                rows = [f"{i:4d} {i * 0.37 + frame:10.4f} {'#' * (i % 32)}" for i in range(120)]
                cells = {f"w{i}": (i, str(i), [i] * 4) for i in range(60)}
                _ = "\n".join(rows) + str(len(cells))
            frame += 1
            self._stop.wait(max(0.0, start + UI_FRAME_S - time.monotonic()))
        self.cpu_s += time.thread_time() - cpu0
        self.wall_s += time.monotonic() - wall0


# --------------------------------------------------------------------------- the run
def _ratio(value: float, base: float) -> float:
    if base > 0:
        return value / base
    return 1.0 if value == 0 else math.inf


def run_benchmark(
    rate_hz: int = 1000,
    seconds: float = 10.0,
    rounds: int = 1,
    load_fraction: float = 0.3,
    realtime: bool = True,
    device_rt: bool = False,
    handler: str = "hold",
) -> dict[str, Any]:
    """Run the four phases ``rounds`` times (``seconds`` each) and return medians, ratios and verdicts.

    Parameters
    ----------
    rate_hz
        Loop rate in Hz.
    seconds
        Measured duration of each phase in each round, in seconds.
    rounds
        Repetitions of the four phases; each metric is the median over rounds.
    load_fraction
        Share of one core the UI-like load burns.
    realtime
        Ask for SCHED_FIFO in the loop and in the echo peer.
    device_rt
        Give both device stand-ins (echo device, ``virtual-rhino``) the loop's SCHED_FIFO priority
        explicitly (by default both get a spawned device's scheduling).
    handler
        ``hold`` (the hold handler) or ``app`` (ImpedanceApp writing on the table, plus a hold-handler
        phase and the in-process per-stage measurement).
    """
    if handler not in HANDLERS:
        raise ValueError(f"unknown handler {handler!r}; expected one of {', '.join(HANDLERS)}")
    app = handler == "app"
    phases: dict[str, list[dict[str, Any]]] = {"baseline": [], "loop": [], "baseline_loaded": [], "loop_loaded": []}
    if app:
        phases["hold"] = []
    load = _UiLoad(load_fraction)
    for _ in range(rounds):
        phases["baseline"].append(_run_baseline(rate_hz, seconds, realtime, device_rt))
        phases["loop"].append(_run_loop(rate_hz, seconds, realtime, device_rt, None, handler))
        if app:
            phases["hold"].append(_run_loop(rate_hz, seconds, realtime, device_rt, None, "hold"))
        load.start()
        try:
            phases["baseline_loaded"].append(_run_baseline(rate_hz, seconds, realtime, device_rt))
        finally:
            load.stop()
        phases["loop_loaded"].append(_run_loop(rate_hz, seconds, realtime, device_rt, load, handler))

    def med(phase: str, key: str) -> float:
        return float(statistics.median(float(r[key]) for r in phases[phase]))

    out: dict[str, Any] = {
        "rate_hz": med("loop", "rate_hz"),
        "device_telemetry_rate_hz": med("loop", "device_telemetry_rate_hz"),
        "link_losses": sum(int(r["link_losses"]) for p in ("loop", "loop_loaded") for r in phases[p]),
        "late_fraction": med("loop", "late_fraction"),
        "rtt_p50_us": med("loop", "rtt_p50_us"),
        "rtt_p99_us": med("loop", "rtt_p99_us"),
        "baseline_rate_hz": med("baseline", "rate_hz"),
        "baseline_late_fraction": med("baseline", "late_fraction"),
        "baseline_rtt_p50_us": med("baseline", "rtt_p50_us"),
        "baseline_rtt_p99_us": med("baseline", "rtt_p99_us"),
        "loaded_rate_hz": med("loop_loaded", "rate_hz"),
        "loaded_late_fraction": med("loop_loaded", "late_fraction"),
        "loaded_rtt_p50_us": med("loop_loaded", "rtt_p50_us"),
        "loaded_rtt_p99_us": med("loop_loaded", "rtt_p99_us"),
        "baseline_loaded_late_fraction": med("baseline_loaded", "late_fraction"),
        "baseline_loaded_rtt_p50_us": med("baseline_loaded", "rtt_p50_us"),
        "baseline_loaded_rtt_p99_us": med("baseline_loaded", "rtt_p99_us"),
        "step_p50_us": med("loop", "step_p50_us"),
        "step_p99_us": med("loop", "step_p99_us"),
        "loaded_step_p50_us": med("loop_loaded", "step_p50_us"),
        "loaded_step_p99_us": med("loop_loaded", "step_p99_us"),
        "command_p50_us": med("loop", "command_p50_us"),
        "command_p99_us": med("loop", "command_p99_us"),
        "handler": handler,
        "realtime_granted": bool(phases["loop"][0]["realtime_granted"]),
        "realtime": phases["loop"][0]["realtime"],
        "device_realtime": device_rt,
        "device_scheduling": phases["loop"][0]["device_scheduling"],
        "baseline_device_scheduling": phases["baseline"][0]["device_scheduling"],
        "ui_load_core_fraction": load.cpu_s / load.wall_s if load.wall_s else 0.0,
        "requested_rate_hz": rate_hz,
        "seconds_per_phase": seconds,
        "rounds": rounds,
        "load_average_1min": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
    }
    ratios = {
        "rate": out["rate_hz"] / rate_hz,
        "late": _ratio(out["late_fraction"], out["baseline_late_fraction"]),
        "rtt_p50": _ratio(out["rtt_p50_us"], out["baseline_rtt_p50_us"]),
        "rtt_p99": _ratio(out["rtt_p99_us"], out["baseline_rtt_p99_us"]),
        "loaded_rate": out["loaded_rate_hz"] / rate_hz,
        "loaded_late": _ratio(out["loaded_late_fraction"], out["baseline_loaded_late_fraction"]),
    }
    if app:
        out["hold_step_p50_us"] = med("hold", "step_p50_us")
        out["hold_step_p99_us"] = med("hold", "step_p99_us")
        out["hold_rtt_p50_us"] = med("hold", "rtt_p50_us")
        out["hold_rtt_p99_us"] = med("hold", "rtt_p99_us")
        out["contact_f_z_g"] = [r["contact_f_z_g"] for p in ("loop", "loop_loaded") for r in phases[p]]
        ratios["step_p50"] = _ratio(out["step_p50_us"], out["hold_step_p50_us"])
        ratios["step_p99"] = _ratio(out["step_p99_us"], out["hold_step_p99_us"])
        from rhino_hil.benchmarks.app_step import run_app_step

        inproc = run_app_step(cycles=3000, rounds=3)
        out["stages_p50_us"] = inproc.pop("stages_p50_us")
        out["inprocess"] = inproc
        t = APP_TARGETS
        met = {
            "rate": abs(ratios["rate"] - 1.0) <= t["rate_within"],
            "rtt_p50": ratios["rtt_p50"] <= t["rtt_p50_ratio_max"],
            "rtt_p99": ratios["rtt_p99"] <= t["rtt_p99_ratio_max"],
            "loaded_rate": abs(ratios["loaded_rate"] - 1.0) <= t["rate_within"],
            "loaded_late": ratios["loaded_late"] <= t["loaded_late_ratio_max"],
            "step_p50": ratios["step_p50"] <= t["step_p50_ratio_max"],
            "step_p99": ratios["step_p99"] <= t["step_p99_ratio_max"],
        }
        out["targets"] = dict(APP_TARGETS)
    else:
        met = {
            "rate": abs(ratios["rate"] - 1.0) <= TARGETS["rate_within"],
            "late": ratios["late"] <= TARGETS["late_ratio_max"],
            "rtt_p50": ratios["rtt_p50"] <= TARGETS["rtt_p50_ratio_max"],
            "rtt_p99": ratios["rtt_p99"] <= TARGETS["rtt_p99_ratio_max"],
            "loaded_late": ratios["loaded_late"] <= TARGETS["loaded_late_ratio_max"],
        }
        out["targets"] = dict(TARGETS)
    out["ratios"] = ratios
    out["targets_met"] = met
    out["phases"] = phases
    return out


def _print_table(r: dict[str, Any]) -> None:
    print(f"loop benchmark: {r['requested_rate_hz']} Hz, {r['seconds_per_phase']:g} s x {r['rounds']} per phase; "
          f"real-time: {r['realtime']}; devices real-time: {r['device_realtime']}; "
          f"load average {r['load_average_1min']:.2f} on {r['cpu_count']} cores")
    print(f"{'phase':<18}{'rate Hz':>10}{'late %':>9}{'RTT p50 us':>12}{'RTT p99 us':>12}")
    rows = [
        ("baseline echo", r["baseline_rate_hz"], r["baseline_late_fraction"], r["baseline_rtt_p50_us"],
         r["baseline_rtt_p99_us"]),
        ("loop", r["rate_hz"], r["late_fraction"], r["rtt_p50_us"], r["rtt_p99_us"]),
        ("baseline + UI", math.nan, r["baseline_loaded_late_fraction"], r["baseline_loaded_rtt_p50_us"],
         r["baseline_loaded_rtt_p99_us"]),
        ("loop + UI", r["loaded_rate_hz"], r["loaded_late_fraction"], r["loaded_rtt_p50_us"], r["loaded_rtt_p99_us"]),
    ]
    for name, rate, late, p50, p99 in rows:
        print(f"{name:<18}{rate:>10.1f}{late * 100:>9.2f}{p50:>12.0f}{p99:>12.0f}")
    print(f"device telemetry rate in the loop phase {r['device_telemetry_rate_hz']:.1f} Hz (the loop answers only "
          f"the newest of frames that arrive together); link losses {r['link_losses']}")
    print(f"device scheduling: {r['device_scheduling']}; echo device: {r['baseline_device_scheduling']}; "
          f"handler {r['handler']}, step p50 {r['step_p50_us']:.0f} us p99 {r['step_p99_us']:.0f} us "
          f"(command sent after p50 {r['command_p50_us']:.0f} us p99 {r['command_p99_us']:.0f} us)")
    ratios, met = r["ratios"], r["targets_met"]
    print("targets (ratio to the baseline of this run):")
    print(f"  rate        {ratios['rate']:.4f} of requested (within 1 %)  {'ok' if met['rate'] else 'MISSED'}")
    if r["handler"] == "app":
        print(f"  loaded_rate {ratios['loaded_rate']:.4f} of requested (within 1 %)  "
              f"{'ok' if met['loaded_rate'] else 'MISSED'}")
        limits: tuple[tuple[str, str], ...] = (
            ("rtt_p50", "2.0"), ("rtt_p99", "3.0"), ("loaded_late", "1.5"), ("step_p50", "1.5"), ("step_p99", "2.0"),
        )
        print(f"  hold handler step p50 {r['hold_step_p50_us']:.0f} us p99 {r['hold_step_p99_us']:.0f} us; "
              f"pen force {r['contact_f_z_g']} g")
    else:
        limits = (("late", "1.5"), ("rtt_p50", "1.5"), ("rtt_p99", "2.0"), ("loaded_late", "1.5"))
    for key, limit in limits:
        print(f"  {key:<11} {ratios[key]:.2f}x (<= {limit}x)  {'ok' if met[key] else 'MISSED'}")
    if "stages_p50_us" in r:
        inproc = r["inprocess"]
        print(f"in process (lockstep, in contact): app.step p50 {inproc['step_p50_us']:.1f} us p99 "
              f"{inproc['step_p99_us']:.1f} us, hold handler p50 {inproc['hold_step_p50_us']:.1f} us; stages p50 us:")
        print("  " + ", ".join(f"{k} {v:.1f}" for k, v in r["stages_p50_us"].items()))
    print(f"UI load burned {r['ui_load_core_fraction'] * 100:.0f} % of a core in the client process. "
          "The machine is shared: repeat runs differ; compare ratios, not absolute numbers.")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``rhino-hil bench loop``."""
    result = run_benchmark(args.rate, args.seconds, args.rounds, args.load, not args.no_realtime, args.device_rt,
                           args.handler)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        _print_table(result)
    return 0


def register(subparsers: Any) -> None:
    """Add ``bench loop``."""
    p = subparsers.add_parser("loop", help="1 kHz loop vs a bare pty echo, unloaded and under UI load")
    p.add_argument("--rate", type=int, default=1000, metavar="HZ", help="loop rate (default 1000)")
    p.add_argument("--seconds", type=float, default=10.0, metavar="S", help="duration of each phase (default 10)")
    p.add_argument("--rounds", type=int, default=1, metavar="N", help="repeat the four phases, report medians")
    p.add_argument("--load", type=float, default=0.3, metavar="F", help="UI load as a share of a core (default 0.3)")
    p.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO")
    p.add_argument("--device-rt", action="store_true",
                   help="give both device stand-ins the loop's SCHED_FIFO priority explicitly")
    p.add_argument("--handler", choices=HANDLERS, default="hold",
                   help="hold: the hold handler (default); app: ImpedanceApp writing on the table")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)
