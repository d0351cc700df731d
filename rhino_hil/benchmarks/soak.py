"""``rhino-hil bench soak``: the full 1 kHz loop for minutes on a faulty link, in figures (issue 9).

:class:`~rhino_hil.loop.client.LoopClient` runs :class:`SoakHandler` in its own process against a
spawned real-time ``virtual-rhino`` injecting ``--faults`` (``corrupt=P,drop=P,latency_ms=X,
jitter_ms=X,disconnect_after_s=T``).  The handler holds the arm's pose plus a small zero-mean
pattern in exact millivolts and checks, in the loop process, every TELEMETRY: the millivolts the
device reports applied for ``applied_seq`` must be what it sent for that seq (a bounded ring),
else the cycle counts in ``bad_commands_applied``.  The client (:func:`run_soak`) warms up,
samples the RSS of the loop and device processes and supervises: a FAULTED or STOPPED device is
cleared and enabled again, a DISABLED one enabled.  :func:`run_benchmark` runs a fault-free
baseline first, in the same session.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlencode

import numpy as np

from protocol import DeviceState, Fault, Status
from rhino_hil.device import DeviceDescription
from rhino_hil.loop.contract import EventKind, LinkState, RobotState
from rhino_hil.testing.handlers import HandlerSnapshot, _BaseHandler

__all__ = [
    "PATTERN_AMPLITUDE_MV", "PATTERN_FREQ_HZ", "SOAK_TARGETS", "SoakHandler", "pattern_table_mv", "register",
    "run_benchmark", "run_soak",
]

PATTERN_FREQ_HZ = 0.5
"""Frequency of the drive pattern in Hz."""
PATTERN_AMPLITUDE_MV = 1500
"""Pattern amplitude in mV: above the arm joints' 0.8 V deadband, so the joints really move."""
PATTERN_MOTORS = ("elbow", "shoulder", "waist")
"""Motors driven, 120 degrees apart in phase; the others get only the hold term."""
HOLD_GAIN_V_PER_RAD = 20.0
"""Hold of the first-ENABLE pose (as HoldHandler): the pattern alone breaks static friction and gravity
sinks the free scene's arm (elbow 2.5, shoulder 0.35 rad) to its end stops in ~20 s; held, it stays within
a few hundredths of a radian."""
RING_SIZE = 4096
"""Commands remembered by telemetry seq (a power of two): 4 s at 1 kHz, far more than any command's latency."""
WARMUP_S = 5.0
"""Streaming before the counters are zeroed and the first RSS sample, so start-up allocation is not growth."""
SUPERVISE_PERIOD_S = 0.05
"""How often the client looks at the snapshot and the events (the loop publishes at 30 Hz)."""
RSS_SAMPLE_PERIOD_S = 10.0
"""Interval of the intermediate memory samples."""
PROGRESS_PERIOD_S = 30.0
"""Interval of the progress lines on stderr."""
SOAK_TARGETS: dict[str, float] = {"bad_commands_applied": 0, "watchdog_trips": 0, "rss_growth_mb_max": 5.0}
"""Issue 9 targets for 10 minutes with ``corrupt=1e-3,drop=1e-3``."""
GAP_S = 0.020
"""A pause this long without a valid TELEMETRY is a lost link (SPEC 6.4 at 1 kHz); gaps are attributed at it."""
MAX_BAD_EXAMPLES = 10
"""Mismatches kept in full for the report."""
START_ATTEMPTS = 3
"""LoopClient starts tried: on a faulty link an INFO, a CONFIGURE or its ACK can be lost, and the first
connection does not retry them (see ``rhino_hil.loop.process._LoopProcess.connect``)."""

_COUNTERS = (
    "verified", "bad_commands_applied", "unchecked_zero", "unchecked_limit", "unchecked_old", "watchdog_trips",
    "other_faults", "stops", "late_seen", "max_consecutive_late", "device_rx_errors", "device_restarts",
    "enabled_seen", "device_gaps", "delivery_gaps",
)
_ENABLED = int(DeviceState.ENABLED)
_FAULTED = int(DeviceState.FAULTED)
_STOPPED = int(DeviceState.STOPPED)
_CMD_LATE = int(Status.CMD_LATE)
_MB = 1024.0 * 1024.0


def pattern_table_mv(rate_hz: int, device: DeviceDescription) -> np.ndarray:
    """One period of the drive pattern in integer millivolts, shape ``(cycles, n_motors)``.

    Parameters
    ----------
    rate_hz
        Loop rate in Hz; the table has ``round(rate_hz / PATTERN_FREQ_HZ)`` rows.
    device
        Motor names and order (motors not in :data:`PATTERN_MOTORS` get 0 mV).
    """
    n_rows = max(1, round(rate_hz / PATTERN_FREQ_HZ))
    table = np.zeros((n_rows, device.n_motors))
    phase = 2.0 * np.pi * np.arange(n_rows) / n_rows
    for j, name in enumerate(PATTERN_MOTORS):
        if name in device.joint_names:
            table[:, device.joint_index(name)] = np.rint(
                PATTERN_AMPLITUDE_MV * np.sin(phase + 2.0 * np.pi * j / len(PATTERN_MOTORS))
            )
    return table


@dataclass(frozen=True, slots=True)
class SoakSnapshot(HandlerSnapshot):
    """:class:`SoakHandler`'s snapshot: the base fields plus its main counters."""

    verified: int
    bad_commands_applied: int


class SoakHandler(_BaseHandler):
    """Holds the first-enable pose plus :func:`pattern_table_mv` and verifies every applied command.

    Commands are rounded to whole millivolts and clipped to the device's limit here, so
    the device applies exactly what is remembered for their seq.  Counters (``soak_reset``
    zeroes them, ``soak_report`` returns them), over ENABLED telemetries unless stated:

    - ``verified``: ``applied_mv`` is what was sent for ``applied_seq``;
      ``bad_commands_applied``: it is not, or that seq was never answered;
      ``unchecked_zero`` (nothing applied since ENABLE), ``unchecked_limit`` (a travel
      limit is active: the device zeroes that motor), ``unchecked_old`` (seq left the ring);
    - ``watchdog_trips``: entering FAULTED with fault WATCHDOG (any telemetry);
      ``other_faults`` entering FAULTED otherwise, ``stops`` entering STOPPED;
    - ``max_consecutive_late``: longest CMD_LATE run, in telemetry seqs (lost ones count);
    - ``device_rx_errors``: growth of the device's u16 ``rx_errors``, unwrapped;
      ``device_restarts``: telemetry seq went backwards (a new device process);
    - ``max_abs_error_rad``: largest distance of a joint from the held pose (sampled);
    - pauses, two handled telemetries more than :data:`GAP_S` apart in wall time (a
      link loss and its reconnection included): ``device_gaps`` if the device sent fewer
      than half the telemetries its clock says were due meanwhile (its process was not
      run), else ``delivery_gaps`` (it sent them: the bytes waited in the pty, its kernel
      worker or the loop process); ``max_device_gap_ms``, ``max_delivery_gap_ms``.

    Parameters
    ----------
    gain_v_per_rad
        Proportional gain of the hold in volts per radian.
    """

    def __init__(self, gain_v_per_rad: float = HOLD_GAIN_V_PER_RAD) -> None:
        super().__init__()
        self.gain_v_per_rad = gain_v_per_rad
        self._ring_seq = [-1] * RING_SIZE
        self._ring_mv: list[tuple[int, ...]] = [()] * RING_SIZE
        self._mask = RING_SIZE - 1
        self._table_mv = np.zeros((1, 0))
        self._target_rad: np.ndarray | None = None
        self._mv = np.zeros(0)
        self._limit_mv = 0.0
        self._k = 0
        self._prev_state = self._last_tseq = self._last_rx = self._late_start = -1
        self._last_t_s = 0.0
        self._last_wall_s = 0.0
        self._reset_counters()

    def _reset_counters(self) -> None:
        self.verified = self.bad_commands_applied = self.unchecked_zero = self.unchecked_limit = 0
        self.unchecked_old = self.watchdog_trips = self.other_faults = self.stops = self.late_seen = 0
        self.max_consecutive_late = self.device_rx_errors = self.device_restarts = self.enabled_seen = 0
        self.device_gaps = self.delivery_gaps = 0
        self.max_abs_error_rad = self.max_device_gap_ms = self.max_delivery_gap_ms = 0.0
        self.bad_examples: list[dict[str, Any]] = []

    def start(self, device: DeviceDescription, period_s: float) -> None:
        """Build the pattern for this device and rate."""
        super().start(device, period_s)
        self._table_mv = pattern_table_mv(round(1.0 / period_s) if period_s > 0 else 1000, device)
        self._mv = np.zeros(device.n_motors)
        self._limit_mv = float(device.voltage_limit_mv)

    def _volts(self, state: RobotState) -> np.ndarray:
        seq = state.telemetry_seq
        st = int(state.state)
        if st != self._prev_state:
            watchdog = state.fault == Fault.WATCHDOG
            self.watchdog_trips += st == _FAULTED and watchdog
            self.other_faults += st == _FAULTED and not watchdog
            self.stops += st == _STOPPED
            self._prev_state = st
        now = time.monotonic()
        if (wall := now - self._last_wall_s) > GAP_S and seq > self._last_tseq >= 0:
            due = (state.t_s - self._last_t_s) / self.period_s  # telemetries the device's clock says were due
            if seq - self._last_tseq < 0.5 * due:
                self.device_gaps += 1
                self.max_device_gap_ms = max(self.max_device_gap_ms, wall * 1e3)
            else:
                self.delivery_gaps += 1
                self.max_delivery_gap_ms = max(self.max_delivery_gap_ms, wall * 1e3)
        self._last_t_s, self._last_wall_s = state.t_s, now
        if seq > self._last_tseq >= 0:
            self.device_rx_errors += (state.rx_errors - self._last_rx) & 0xFFFF
        elif self._last_tseq >= 0:
            self.device_restarts += 1  # a new device: its counters start again
        self._last_tseq, self._last_rx = seq, state.rx_errors
        out = self._out
        if st != _ENABLED:
            self._late_start = -1
            out[:] = 0.0
            return out  # the loop sends nothing outside ENABLED (real-time): remember nothing
        self.enabled_seen += 1
        self._check(state, seq)
        if self._target_rad is None:
            self._target_rad = state.joint_rad.copy()
        k = self._k
        self._k = k + 1 if k + 1 < len(self._table_mv) else 0
        mv = self._mv
        np.subtract(self._target_rad, state.joint_rad, out=mv)
        if self.enabled_seen & 63 == 0:  # how far the pattern moves the arm
            self.max_abs_error_rad = max(self.max_abs_error_rad, float(np.max(np.abs(mv))))
        mv *= self.gain_v_per_rad * 1000.0
        mv += self._table_mv[k]
        np.rint(mv, out=mv)
        np.clip(mv, -self._limit_mv, self._limit_mv, out=mv)
        i = seq & self._mask
        self._ring_seq[i] = seq
        self._ring_mv[i] = tuple([int(x) for x in mv.tolist()])
        np.multiply(mv, 1e-3, out=out)
        return out

    def _check(self, state: RobotState, seq: int) -> None:
        if state.status & _CMD_LATE:
            self.late_seen += 1
            if self._late_start < 0:
                self._late_start = seq
            run = seq - self._late_start + 1
            if run > self.max_consecutive_late:
                self.max_consecutive_late = run
        else:
            self._late_start = -1
        a = state.applied_seq
        if a == 0:
            self.unchecked_zero += 1
            return
        if state.limits:
            self.unchecked_limit += 1
            return
        i = a & self._mask
        got = tuple([round(v * 1000.0) for v in state.applied_v.tolist()])
        if self._ring_seq[i] == a:
            if got == self._ring_mv[i]:
                self.verified += 1
                return
            self._bad(seq, a, got, self._ring_mv[i])
        elif seq - a < RING_SIZE:
            self._bad(seq, a, got, None)  # applied a seq we never answered (or one from the future)
        else:
            self.unchecked_old += 1

    def _bad(self, seq: int, applied_seq: int, got: tuple[int, ...], sent: tuple[int, ...] | None) -> None:
        self.bad_commands_applied += 1
        if len(self.bad_examples) < MAX_BAD_EXAMPLES:
            self.bad_examples.append(
                {"telemetry_seq": seq, "applied_seq": applied_seq, "applied_mv": list(got),
                 "sent_mv": list(sent) if sent is not None else None}
            )

    def report(self) -> dict[str, Any]:
        """The counters as a JSON-ready dict (see the class docstring)."""
        out: dict[str, Any] = {name: getattr(self, name) for name in _COUNTERS}
        out.update(max_abs_error_rad=self.max_abs_error_rad, max_device_gap_ms=self.max_device_gap_ms,
                   max_delivery_gap_ms=self.max_delivery_gap_ms, bad_examples=list(self.bad_examples),
                   handler_cycles=self.cycles)
        return out

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """``soak_reset`` zeroes the counters, ``soak_report`` returns them; else the base commands."""
        if name == "soak_reset":
            self._reset_counters()
            self.cycles = 0
            return self.report()
        if name == "soak_report":
            return self.report()
        return super().command(name, args)

    def snapshot(self) -> SoakSnapshot:
        """The base snapshot plus the main counters."""
        return SoakSnapshot(
            type(self).__name__, self.cycles, tuple(self.commands), self.verified, self.bad_commands_applied
        )


# --------------------------------------------------------------------------- the client side
_STATS_KEYS = (
    "cycles", "enabled_cycles", "naks", "late", "late_fraction", "host_late", "link_losses", "reconnects",
    "turnaround_us", "step_us",
)
_REPORT_KEYS = (
    "bad_commands_applied", "bad_examples", "watchdog_trips", "other_faults", "stops", "max_consecutive_late",
    "device_gaps", "max_device_gap_ms", "delivery_gaps", "max_delivery_gap_ms", "device_restarts", "max_abs_error_rad",
)


def _usage(pid: int | None) -> tuple[float, float]:
    """Resident set size in MiB and user + system CPU time in s of process ``pid`` (NaN if it is gone)."""
    import psutil

    try:
        proc = psutil.Process(pid)
        with proc.oneshot():
            t = proc.cpu_times()
            return float(proc.memory_info().rss) / _MB, float(t.user + t.system)
    except (psutil.Error, ValueError, TypeError):
        return math.nan, math.nan


class _Supervisor:
    """Keeps the device ENABLED from the client side and counts what it had to do and what it heard."""

    def __init__(self, client: Any) -> None:
        self.client = client
        self.events: dict[str, int] = {}
        self.device_events: dict[str, int] = {}
        self.recoveries: dict[str, int] = {}
        self.recovery_errors: list[str] = []
        self.link_loss_gaps_ms: list[float] = []
        self._acted_s = 0.0

    def tick(self) -> None:
        from rhino_hil.errors import RhinoHilError

        c = self.client
        for ev in c.events():
            kind = ev.source if ev.kind is EventKind.HANDLER else ev.kind.value
            self.events[kind] = self.events.get(kind, 0) + 1
            if kind == "device_event":
                code = str(ev.data.get("code"))
                self.device_events[code] = self.device_events.get(code, 0) + 1
            elif kind == "link_lost" and len(self.link_loss_gaps_ms) < 100:
                self.link_loss_gaps_ms.append(round(float(ev.data.get("gap_s", math.nan)) * 1e3, 1))
        snap = c.snapshot()
        if snap is None or snap.loop.link is not LinkState.UP or snap.loop.taken_s <= self._acted_s:
            return  # the loop reconnects on its own; wait for a view newer than our last action
        view = snap.loop
        state = view.device_state.name
        if state not in ("FAULTED", "STOPPED", "DISABLED"):
            return
        key = f"{state}:{Fault(view.fault).name}" if state == "FAULTED" and view.fault in (1, 2, 3) else state
        self.recoveries[key] = self.recoveries.get(key, 0) + 1
        try:
            if state != "DISABLED":
                c.clear()
            c.enable()
        except RhinoHilError as exc:  # e.g. the ACK was lost on the faulty link; look again next time
            if len(self.recovery_errors) < MAX_BAD_EXAMPLES:
                self.recovery_errors.append(f"{type(exc).__name__}: {exc}")
        self._acted_s = time.monotonic()

    def run_for(self, seconds: float, on_tick: Callable[[float], None] | None = None) -> float:
        """Supervise for ``seconds`` s; ``on_tick(elapsed_s)`` after each look; returns the elapsed time."""
        t0 = time.monotonic()
        while True:
            elapsed = time.monotonic() - t0
            if elapsed >= seconds:
                return elapsed
            self.tick()
            if on_tick is not None:
                on_tick(elapsed)
            time.sleep(min(SUPERVISE_PERIOD_S, max(0.0, seconds - (time.monotonic() - t0))))


def run_soak(
    seconds: float, faults: str = "", *, seed: int = 1, rate_hz: int = 1000, warmup_s: float = WARMUP_S,
    realtime: bool = True, device_rt: bool = False, progress: bool = False,
) -> dict[str, Any]:
    """Run the loop for ``seconds`` s of measurement against a device injecting ``faults``.

    Parameters
    ----------
    seconds
        Measured duration in seconds, after the warm-up.
    faults
        ``virtual-rhino --faults`` spec (empty: a perfect link).
    seed
        Seed of the device (plant noise and fault draws).
    rate_hz
        Loop and telemetry rate in Hz.
    warmup_s
        Streaming before the counters are zeroed and RSS is first sampled, in seconds.
    realtime
        Ask for SCHED_FIFO in the loop process.
    device_rt
        Also give the device process SCHED_FIFO (a stand-in for a microcontroller
        that no other task delays).
    progress
        Print a line to stderr every :data:`PROGRESS_PERIOD_S`.

    Returns
    -------
    dict
        JSON-ready figures; see :func:`_print_table` for the main ones.
    """
    from rhino_hil.errors import HandshakeError, LinkError
    from rhino_hil.loop import LoopClient
    from rhino_hil.loop.ipc import RT_PRIORITY

    for start in range(1, START_ATTEMPTS + 1):  # the handshake itself crosses the faulty link
        query = {"scene": "free", "seed": str(seed), "rate": str(rate_hz), **({"faults": faults} if faults else {})}
        url = "spawn:?" + urlencode(query)
        try:
            client = LoopClient(url, handler=f"{__name__}:SoakHandler", rate_hz=rate_hz, realtime=realtime)
            break
        except (HandshakeError, LinkError):
            if start == START_ATTEMPTS:
                raise
            seed += 1  # the device's fault draws are seeded: the same seed would break the same bytes again
    with client as c:
        device_pid = c.stats()["transport"]["pid"]
        device_sched = "SCHED_OTHER"
        if device_rt:
            try:
                os.sched_setscheduler(device_pid, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
                device_sched = f"SCHED_FIFO priority {RT_PRIORITY}"
            except OSError as exc:
                device_sched = f"SCHED_FIFO refused ({exc})"
        _Supervisor(c).run_for(warmup_s)
        c.stats(reset=True)
        c.command("soak_reset")
        sup = _Supervisor(c)  # count from here
        pids = {"loop": c.pid, "device": c.stats()["transport"]["pid"]}
        use0 = {k: _usage(p) for k, p in pids.items()}
        rss0 = {k: u[0] for k, u in use0.items()}
        samples: list[dict[str, float]] = [{"t_s": 0.0, "loop_mb": rss0["loop"], "device_mb": rss0["device"]}]
        marks = {"rss": RSS_SAMPLE_PERIOD_S, "progress": PROGRESS_PERIOD_S}

        def on_tick(elapsed: float) -> None:
            if elapsed >= marks["rss"]:
                marks["rss"] += RSS_SAMPLE_PERIOD_S
                dev = c.stats()["transport"]["pid"]
                samples.append({"t_s": elapsed, "loop_mb": _usage(c.pid)[0], "device_mb": _usage(dev)[0]})
            if progress and elapsed >= marks["progress"]:
                marks["progress"] += PROGRESS_PERIOD_S
                rep = c.command("soak_report")
                st = c.stats()
                print(f"soak {elapsed:6.0f}/{seconds:.0f} s: cycles {st['cycles']}, rejected host "
                      f"{st['rejected_total']} device {rep['device_rx_errors']}, bad {rep['bad_commands_applied']}, "
                      f"watchdog trips {rep['watchdog_trips']}, link losses {st['link_losses']}, "
                      f"loop RSS {samples[-1]['loop_mb']:.1f} MB", file=sys.stderr, flush=True)

        elapsed = sup.run_for(seconds, on_tick)
        sup.tick()
        st = c.stats()
        rep = c.command("soak_report")
        pids["device"] = st["transport"]["pid"]
        use1 = {k: _usage(p) for k, p in pids.items()}
        rss1 = {k: u[0] for k, u in use1.items()}
        samples.append({"t_s": elapsed, "loop_mb": rss1["loop"], "device_mb": rss1["device"]})
        realtime_text = c.realtime
        with contextlib.suppress(Exception):
            c.disable()
    rejected = {k: v for k, v in st["rejected"].items() if v}
    loop_max = max(s["loop_mb"] for s in samples)
    mid = next(s for s in samples if s["t_s"] >= elapsed / 2.0)  # a bounded buffer fills, then stays
    out: dict[str, Any] = {
        "faults": faults or "none", "seconds": elapsed, "seed": seed, "requested_rate_hz": rate_hz, "starts": start,
        "rate_hz": st["command_rate_hz"], "telemetry_rate_hz": st["telemetry_rate_hz"],
        **{k: st[k] for k in _STATS_KEYS},
        **{k: rep[k] for k in _REPORT_KEYS},
        "rejected_frames": {
            "host": rejected, "host_total": st["rejected_total"], "device_rx_errors": rep["device_rx_errors"]
        },
        "host_lost_frames": st["lost_frames"], "missed_telemetry": st["missed"], "skipped_telemetry": st["skipped"],
        "verified_commands": rep["verified"],
        "unchecked": {k: rep[f"unchecked_{k}"] for k in ("zero", "limit", "old")},
        "watchdog_events": sup.device_events.get("WATCHDOG_TRIPPED", 0),
        "link_loss_gaps_ms": list(sup.link_loss_gaps_ms),
        "recoveries": dict(sup.recoveries),
        "recovery_errors": list(sup.recovery_errors),
        "loop_events": dict(sup.events),
        "device_events": dict(sup.device_events),
        "rss_start_mb": rss0["loop"],
        "rss_end_mb": rss1["loop"],
        "rss_growth_mb": rss1["loop"] - rss0["loop"],
        "rss_max_mb": loop_max,
        "rss_growth_second_half_mb": rss1["loop"] - mid["loop_mb"],
        "device_rss_growth_second_half_mb": rss1["device"] - mid["device_mb"],
        "device_rss_start_mb": rss0["device"],
        "device_rss_end_mb": rss1["device"],
        "device_rss_growth_mb": rss1["device"] - rss0["device"],
        "rss_samples": samples,
        "loop_cpu_fraction": (use1["loop"][1] - use0["loop"][1]) / elapsed,
        "device_cpu_fraction": (use1["device"][1] - use0["device"][1]) / elapsed,
        "realtime": realtime_text,
        "device_realtime": device_sched,
        "warmup_s": warmup_s,
        "load_average_1min": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
    }
    out["targets_met"] = {
        "bad_commands_applied": out["bad_commands_applied"] <= SOAK_TARGETS["bad_commands_applied"],
        "watchdog_trips": out["watchdog_trips"] <= SOAK_TARGETS["watchdog_trips"],
        "rss_growth": out["rss_growth_mb"] < SOAK_TARGETS["rss_growth_mb_max"]
        and out["device_rss_growth_mb"] < SOAK_TARGETS["rss_growth_mb_max"],
    }
    return out


def _ratio(value: float, base: float) -> float:
    return value / base if base > 0 else (1.0 if value == 0 else math.inf)


def run_benchmark(minutes: float, faults: str, baseline_minutes: float = 1.0, **options: Any) -> dict[str, Any]:
    """A fault-free baseline of ``baseline_minutes`` (0: none), then ``minutes`` with ``faults``.

    ``options`` go to :func:`run_soak` for both runs.  Ratios compare the faulted run
    with the baseline taken in the same session.
    """
    out: dict[str, Any] = {"targets": dict(SOAK_TARGETS)}
    base = run_soak(baseline_minutes * 60.0, "", **options) if baseline_minutes > 0 else None
    soak = run_soak(minutes * 60.0, faults, **options)
    out["baseline"], out["soak"] = base, soak
    if base is not None:
        out["ratios"] = {
            key: _ratio(float(soak[key]), float(base[key]))
            for key in ("rate_hz", "late_fraction", "loop_cpu_fraction", "device_cpu_fraction")
        }
        out["ratios"]["turnaround_p99"] = _ratio(soak["turnaround_us"]["p99"], base["turnaround_us"]["p99"])
    return out


def _pairs(counts: dict[str, int]) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(counts.items())) or "0"


def _rss(r: dict[str, Any], who: str) -> str:
    return f"{r[who + 'rss_start_mb']:.1f}/{r[who + 'rss_end_mb']:.1f}/{r[who + 'rss_growth_mb']:+.2f}"


_ROWS: tuple[tuple[str, Callable[[dict[str, Any]], Any]], ...] = (
    ("faults", lambda r: r["faults"]),
    ("measured s", lambda r: f"{r['seconds']:.0f}"),
    ("cycles", lambda r: r["cycles"]),
    ("rate Hz", lambda r: f"{r['rate_hz']:.1f}"),
    ("late fraction", lambda r: f"{r['late_fraction']:.4f}"),
    ("max consecutive late", lambda r: r["max_consecutive_late"]),
    ("rejected (host) by reason", lambda r: _pairs(r["rejected_frames"]["host"])),
    ("rejected (device rx_errors)", lambda r: r["rejected_frames"]["device_rx_errors"]),
    ("telemetry missed", lambda r: r["missed_telemetry"]),
    ("verified commands", lambda r: r["verified_commands"]),
    ("bad_commands_applied", lambda r: r["bad_commands_applied"]),
    ("watchdog_trips", lambda r: r["watchdog_trips"]),
    ("link losses / reconnects", lambda r: f"{r['link_losses']} / {r['reconnects']}"),
    ("pauses > 20 ms: device / max ms", lambda r: f"{r['device_gaps']} / {r['max_device_gap_ms']:.0f}"),
    ("pauses > 20 ms: delivery / max", lambda r: f"{r['delivery_gaps']} / {r['max_delivery_gap_ms']:.0f}"),
    ("host step p99 / max us", lambda r: f"{r['step_us']['p99']:.0f} / {r['step_us']['max']:.0f}"),
    ("recoveries", lambda r: _pairs(r["recoveries"])),
    ("turnaround p50/p99 us", lambda r: f"{r['turnaround_us']['p50']:.0f} / {r['turnaround_us']['p99']:.0f}"),
    ("loop RSS start/end/growth MB", lambda r: _rss(r, "")),
    ("device RSS start/end/growth MB", lambda r: _rss(r, "device_")),
    ("RSS growth 2nd half loop/dev", lambda r: f"{r['rss_growth_second_half_mb']:+.2f} / "
     f"{r['device_rss_growth_second_half_mb']:+.2f}"),
    ("CPU loop / device", lambda r: f"{r['loop_cpu_fraction'] * 100:.0f} % / {r['device_cpu_fraction'] * 100:.0f} %"),
    ("max |pose error| rad", lambda r: f"{r['max_abs_error_rad']:.3f}"),
)


def _print_table(result: dict[str, Any]) -> None:
    runs = [(name, result[name]) for name in ("baseline", "soak") if result.get(name) is not None]
    first = runs[0][1]
    print(f"soak benchmark: {first['requested_rate_hz']} Hz, loop {first['realtime']}, device "
          f"{first['device_realtime']}; load average {first['load_average_1min']:.2f} on {first['cpu_count']} cores")
    print(f"{'':<31}" + "".join(f" {name:>30}" for name, _ in runs))
    for label, get in _ROWS:
        print(f"{label:<31}" + "".join(f" {get(r)!s:>30}" for _, r in runs))
    soak = result["soak"]
    met = soak["targets_met"]
    print("targets (issue 9, for 10 minutes with corrupt=1e-3,drop=1e-3):")
    growth = max(soak["rss_growth_mb"], soak["device_rss_growth_mb"])
    for label, value, key in (("bad_commands_applied == 0", soak["bad_commands_applied"], "bad_commands_applied"),
                              ("watchdog_trips == 0", soak["watchdog_trips"], "watchdog_trips"),
                              ("RSS growth < 5 MB (each)", f"{growth:.2f}", "rss_growth")):
        print(f"  {label:<28}{value!s:>8}  {'ok' if met[key] else 'MISSED'}")
    for example in soak["bad_examples"][:3]:
        print(f"  bad command: {example}")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``rhino-hil bench soak``; exit code 1 when a target is missed."""
    result = run_benchmark(
        args.minutes, args.faults, args.baseline_minutes, seed=args.seed, rate_hz=args.rate, warmup_s=args.warmup,
        realtime=not args.no_realtime, device_rt=args.device_rt, progress=not args.quiet,
    )
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        _print_table(result)
    return 0 if all(result["soak"]["targets_met"].values()) else 1


def register(subparsers: Any) -> None:
    """Add ``bench soak``."""
    p = subparsers.add_parser("soak", help="the 1 kHz loop for minutes on a faulty link: rejects, bad commands, RSS")
    p.add_argument("--minutes", type=float, default=10.0, metavar="N", help="measured duration (default 10)")
    p.add_argument("--faults", default="corrupt=1e-3,drop=1e-3", metavar="SPEC",
                   help="virtual-rhino --faults spec (default corrupt=1e-3,drop=1e-3; '' for none)")
    p.add_argument("--baseline-minutes", type=float, default=1.0, metavar="M",
                   help="fault-free baseline run first, in the same session (default 1; 0 skips it)")
    p.add_argument("--rate", type=int, default=1000, metavar="HZ", help="loop rate (default 1000)")
    p.add_argument("--seed", type=int, default=1, metavar="N", help="device seed (default 1)")
    p.add_argument("--warmup", type=float, default=WARMUP_S, metavar="S",
                   help=f"streaming before counters and RSS start (default {WARMUP_S:g} s)")
    p.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO in the loop")
    p.add_argument("--device-rt", action="store_true", help="give the virtual-rhino process SCHED_FIFO too")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)
