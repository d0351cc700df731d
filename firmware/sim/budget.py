"""Measure the AVR firmware's budgets in simavr: tick cycles at the top rate and UART bytes per period.

Run by ``make -C firmware/sim budget`` (and so by ``make -C firmware size``)::

    python firmware/sim/budget.py --harness firmware/build/sim/rhino-simavr \\
        --firmware firmware/build/avr/rhino-fw.elf --seconds 3 --edge-hz 5000

It starts the harness with all six encoders moving (``--encoder-stress``), connects
the real host (:class:`rhino_hil.link.session.Session`) over the harness's pty, configures
the highest rate INFO offers, enables, answers every TELEMETRY with a SET_VOLTAGES
(alternating signs, so direction pins and PWM change every cycle) for ``--seconds``, and
then reads the cycle counts the harness measured (GPIOR0 tick markers, sleep cycles,
UART bytes; see ``rhino_simavr.c``).  The period itself is the baseline: every figure
is printed as a share of the period (cycles) or of the wire's capacity (bytes) measured
in the same run.  Exit status 1 if the worst tick is not below half the period.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport

TICK_BUDGET_SHARE = 0.5
"""Worst-case tick (and whole-period work) must stay below this share of the period (issue 14)."""
SPEC_TELEMETRY_WIRE_BYTES = 82
"""TELEMETRY with 6 motors and 6 cells on the wire (SPEC 1.2)."""
SPEC_SET_VOLTAGES_WIRE_BYTES = 24
"""SET_VOLTAGES with 6 motors on the wire (SPEC 1.2)."""
START_TIMEOUT_S = 15.0
"""How long to wait for the harness's ``PTY`` line."""


def _start(
    harness: str, firmware: str, edge_hz: float, stats: Path, profile: bool
) -> tuple[subprocess.Popen[bytes], str]:
    extra = ["--profile"] if profile else []
    proc = subprocess.Popen(
        [harness, "--firmware", firmware, "--encoder-stress", str(edge_hz), "--stats", str(stats), "--quiet", *extra],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=sys.stderr,
    )
    assert proc.stdout is not None
    deadline = time.monotonic() + START_TIMEOUT_S
    line = proc.stdout.readline().decode("ascii", errors="replace").strip()
    if not line.startswith("PTY ") or time.monotonic() > deadline:
        proc.kill()
        raise SystemExit(f"budget: {harness} printed {line!r}, not a PTY line")
    return proc, line[4:].strip()


def _drive(port: str, seconds: float, rate_hz: int | None) -> dict[str, Any]:
    """Run the loop at ``rate_hz`` (default: the top rate of INFO) for ``seconds``; return what the host saw."""
    with open_transport(port) as transport, Session(transport) as session:
        device = session.handshake()
        rate_hz = rate_hz or max(device.rates_hz)
        session.configure(rate_hz, 50)
        session.enable()
        n_motors = device.n_motors
        cycles = late = 0
        sign = 1.0
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            sample = session.read_telemetry(0.2, latest=True)
            if sample is None:
                continue
            tlm = sample.telemetry
            if tlm.status & 0x0008:
                late += 1
            sign = -sign
            session.send_voltages(tlm.telemetry_seq, [sign * 3.0 * (1 + i % 3) for i in range(n_motors)])
            cycles += 1
        session.disable()
        return {"rate_hz": rate_hz, "host_cycles": cycles, "host_late": late}


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--harness", required=True)
    ap.add_argument("--firmware", required=True)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--edge-hz", type=float, default=5000.0, help="edges/s on each of the six encoders")
    ap.add_argument("--json", type=Path, default=Path("budget.json"))
    ap.add_argument("--rate", type=int, default=None, help="telemetry rate, Hz (default: the highest in INFO)")
    ap.add_argument("--profile", action="store_true", help="print the firmware's awake time by function")
    args = ap.parse_args(argv)

    stats_path = args.json.with_suffix(".harness.json")
    stats_path.unlink(missing_ok=True)
    proc, port = _start(args.harness, args.firmware, args.edge_hz, stats_path, args.profile)
    try:
        host = _drive(port, args.seconds, args.rate)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
    sim = json.loads(stats_path.read_text())
    period = sim["period_cycles"]
    wire = sim["wire_bytes_per_period"]
    tick_share = sim["tick_cycles_max"] / period
    busy_share = sim["busy_cycles_max"] / period
    out = {
        **host,
        **{k: sim[k] for k in sorted(sim)},
        "tick_share_max": round(tick_share, 4),
        "busy_share_max": round(busy_share, 4),
        "tx_share_max": round(sim["tx_bytes_per_period_max"] / wire, 4),
        "spec_telemetry_share": round(SPEC_TELEMETRY_WIRE_BYTES / wire, 4),
        "spec_cycle_share": round((SPEC_TELEMETRY_WIRE_BYTES + SPEC_SET_VOLTAGES_WIRE_BYTES) / wire, 4),
    }
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    f_mhz = sim["f_cpu_hz"] / 1e6
    print(
        f"sim budget: {sim['periods']} periods at {sim['rate_hz']:.0f} Hz ({period} cycles at {f_mhz:.0f} MHz), "
        f"six encoders at {args.edge_hz:.0f} edges/s each, host answered {host['host_cycles']} "
        f"({host['host_late']} late)"
    )
    print(
        f"sim tick:   cycles median {sim['tick_cycles_median']}, p99 {sim['tick_cycles_p99']}, "
        f"max {sim['tick_cycles_max']} = {100 * tick_share:.1f} % of the period (budget < 50 %)"
    )
    print(
        f"sim period: busy cycles (tick + every ISR) median {sim['busy_cycles_median']}, "
        f"max {sim['busy_cycles_max']} = {100 * busy_share:.1f} % of the period; in the "
        f"{sim['answered_periods']} periods that received a command: median {sim['busy_answered_median']} "
        f"= {100 * sim['busy_answered_median'] / period:.1f} %, max {sim['busy_answered_max']}"
    )
    print(
        f"sim uart:   {sim['baud']:.0f} baud = {wire:.0f} bytes per period (8N1); tx per period median "
        f"{sim['tx_bytes_per_period_median']} max {sim['tx_bytes_per_period_max']} "
        f"({100 * out['tx_share_max']:.0f} %), rx max {sim['rx_bytes_per_period_max']}; SPEC 1.2: TELEMETRY "
        f"{SPEC_TELEMETRY_WIRE_BYTES} B = {100 * out['spec_telemetry_share']:.0f} %, with SET_VOLTAGES "
        f"{SPEC_TELEMETRY_WIRE_BYTES + SPEC_SET_VOLTAGES_WIRE_BYTES} B = {100 * out['spec_cycle_share']:.0f} %"
    )
    print(
        f"sim timing: {sim['sim_s']:.2f} s simulated in {sim['wall_s']:.2f} s wall, lag max {sim['lag_max_ms']:.1f} ms"
    )
    if tick_share >= TICK_BUDGET_SHARE:
        print("sim budget: OVER BUDGET (tick >= 50 % of the period)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
