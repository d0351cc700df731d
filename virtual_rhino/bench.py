"""``virtual-rhino bench [--json]``: how much faster than real time the lockstep device runs.

The real-time factor (RTF) is simulated seconds per wall second in lockstep at
1 kHz, with a minimal host (written with :mod:`protocol` only) that answers every
TELEMETRY with one SET_VOLTAGES, as fast as it can:

- ``rtf_in_process``: host and :class:`~virtual_rhino.model.DeviceModel` in this
  process, bytes handed over directly (target >= 20).
- ``rtf_pty``: the ``virtual-rhino --lockstep`` process over its pty (target >= 5).

To tell the board logic's cost from the physics', the same in-process loop is
also run on a :class:`FrozenPlant` (no physics at all), and ``Plant.step`` plus
the sensor reads are timed alone, in CPU time of this process (which a busy
machine disturbs less than wall time).  Every figure is the median of
``--repeats`` blocks measured in this run; ``*_best`` are the fastest block.
Over the pty the device process's own CPU time per period is read from
``/proc`` (Linux; 10 ms ticks, so about 5 us resolution at the defaults).

Why the parts do not add up: the physics costs more inside the board loop than
alone, and more again with the host in the same loop, although it executes the
same instructions (valgrind's cachegrind, free scene: about 48 k instructions per
period alone, and the same 47 k more in the board and in the full loop than with
a :class:`FrozenPlant`).  What changes is the CPU front end: a period of the full
loop executes 3x the instructions of the physics alone but has 11x its
(simulated) instruction-cache misses and 4x its mispredicted branches, mostly
the interpreter's bytecode dispatch, so each instruction takes longer.  Not
allocation or GC: collections cost < 1 us per period, there are no page faults
and the system time does not change.  Over the pty the device process sleeps
every period and wakes with cold caches, which widens the gap further; what
helps in every mode is fewer instructions per period.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import statistics
import subprocess
import sys
import time
import tty
from collections.abc import Callable, Sequence

from protocol import CellInfo, Decoder, Enable, Encoder, Hello, MotorInfo, SetVoltages, Telemetry

from .model import DeviceModel, PlantLike
from .server import ServerError

__all__ = [
    "FrozenPlant",
    "main",
    "measure_board",
    "measure_host_codec",
    "measure_in_process",
    "measure_plant_step",
    "measure_pty",
    "run",
]

RATE_HZ = 1000
TARGET_RTF_IN_PROCESS = 20.0
TARGET_RTF_PTY = 5.0
_VOLTS_MV = (1500, -1500, 800, 0, 0, 0)


class FrozenPlant:
    """A plant that does no physics: the baseline that isolates the board logic and codec cost.

    Parameters
    ----------
    like
        The plant whose INFO tables, encoder counts and cell readings it repeats forever.
    """

    def __init__(self, like: PlantLike) -> None:
        self._motors = tuple(like.motor_table())
        self._cells_info = tuple(like.cell_table())
        self._counts = like.encoder_counts()
        self._cells = like.cell_raw()

    def step(self, volts: Sequence[float], dt_s: float) -> None:
        """Do nothing (that is the point)."""

    def encoder_counts(self) -> tuple[int, ...]:
        """The counts of the plant it was made from."""
        return self._counts

    def cell_raw(self) -> tuple[int, ...]:
        """The cell readings of the plant it was made from."""
        return self._cells

    def limit_bits(self) -> int:
        """No limit is ever active."""
        return 0

    def cell_saturated_bits(self) -> int:
        """No channel ever clips."""
        return 0

    def motor_table(self) -> Sequence[MotorInfo]:
        """INFO motors of the plant it was made from."""
        return self._motors

    def cell_table(self) -> Sequence[CellInfo]:
        """INFO cells of the plant it was made from."""
        return self._cells_info


def _make_plant(scene: str, seed: int) -> PlantLike:
    from .physics import Plant
    from .scene import load_scene

    return Plant(load_scene(scene), seed)


def measure_in_process(
    plant: PlantLike, periods: int, repeats: int, clock: Callable[[], float] = time.perf_counter
) -> list[float]:
    """Wall seconds per simulated period, one value per repeat, host and model in this process.

    Parameters
    ----------
    plant
        The physics to run (a real Plant, or a :class:`FrozenPlant` for the baseline).
    periods
        Periods per repeat.
    repeats
        Number of timed blocks.
    """
    model = DeviceModel(plant, lockstep=True, rate_hz=RATE_HZ)
    enc, dec = Encoder(), Decoder(accept="host")
    model.receive(b"\x00" + enc.encode(Hello()) + enc.encode(Enable()), 0)
    seq = [m.telemetry_seq for m in dec.feed(model.take_output()) if isinstance(m, Telemetry)][-1]
    out: list[float] = []
    for _ in range(repeats):
        t0 = clock()
        for _ in range(periods):
            model.receive(enc.encode(SetVoltages(seq, _VOLTS_MV)), 0)
            for msg in dec.feed(model.take_output()):
                if isinstance(msg, Telemetry):
                    seq = msg.telemetry_seq
        out.append((clock() - t0) / periods)
    return out


def measure_host_codec(
    plant: PlantLike, periods: int, repeats: int, clock: Callable[[], float] = time.perf_counter
) -> list[float]:
    """Wall seconds per period spent by the bench's host alone: encode SET_VOLTAGES, decode TELEMETRY.

    The TELEMETRY frames are recorded from a lockstep run first, so only the host side is timed.
    """
    model = DeviceModel(plant, lockstep=True, rate_hz=RATE_HZ)
    enc = Encoder()
    model.receive(b"\x00" + enc.encode(Hello()) + enc.encode(Enable()), 0)
    model.take_output()
    frames = []
    for k in range(periods):
        model.receive(enc.encode(SetVoltages(k + 1, _VOLTS_MV)), 0)
        frames.append(model.take_output())
    out: list[float] = []
    for _ in range(repeats):
        henc, dec = Encoder(), Decoder(accept="host")
        seq = 1
        t0 = clock()
        for data in frames:
            henc.encode(SetVoltages(seq, _VOLTS_MV))
            for msg in dec.feed(data):
                if isinstance(msg, Telemetry):
                    seq = msg.telemetry_seq
        out.append((clock() - t0) / periods)
    return out


def measure_board(
    make_plant: Callable[[], PlantLike], periods: int, repeats: int, clock: Callable[[], float] = time.perf_counter
) -> list[float]:
    """Seconds per period spent in :class:`DeviceModel` alone (receive, tick, TELEMETRY out), host bytes pre-made.

    In lockstep the device's answers are known in advance (SET_VOLTAGES ``k`` answers TELEMETRY ``k``),
    so the host's frames are encoded before the clock starts and its replies are not decoded.
    """
    enc = Encoder()
    start = b"\x00" + enc.encode(Hello()) + enc.encode(Enable())
    frames = [enc.encode(SetVoltages(k + 1, _VOLTS_MV)) for k in range(periods)]
    out: list[float] = []
    for _ in range(repeats):
        model = DeviceModel(make_plant(), lockstep=True, rate_hz=RATE_HZ)
        model.receive(start, 0)
        model.take_output()
        t0 = clock()
        for data in frames:
            model.receive(data, 0)
            model.take_output()
        out.append((clock() - t0) / periods)
        if model.telemetry_seq != periods + 1:
            raise ServerError(f"board benchmark out of step: {model.telemetry_seq} TELEMETRY for {periods} periods")
    return out


def measure_plant_step(
    plant: PlantLike, periods: int, repeats: int, clock: Callable[[], float] = time.perf_counter
) -> list[float]:
    """Wall seconds per ``step(1 ms)`` plus one read of every sensor, one value per repeat."""
    volts = tuple(v * 1e-3 for v in _VOLTS_MV)
    out: list[float] = []
    for _ in range(repeats):
        t0 = clock()
        for _ in range(periods):
            plant.step(volts, 1.0 / RATE_HZ)
            plant.encoder_counts()
            plant.cell_raw()
            plant.limit_bits()
        out.append((clock() - t0) / periods)
    return out


def _read_until(fd: int, dec: Decoder, want: type, timeout_s: float) -> Telemetry | None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        r, _, _ = select.select([fd], [], [], max(0.0, end - time.monotonic()))
        if not r:
            break
        for msg in dec.feed(os.read(fd, 65536)):
            if isinstance(msg, want):
                return msg  # type: ignore[return-value]
    return None


def _process_cpu_s(pid: int) -> float | None:
    """User plus system CPU time of another process from ``/proc`` (None where there is no ``/proc``)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure_pty(
    scene: str, seed: int, periods: int, repeats: int, device_cpu: list[float] | None = None
) -> list[float]:
    """Wall seconds per simulated period over the pty of a ``virtual-rhino --lockstep`` process.

    Parameters
    ----------
    scene, seed
        What the device process simulates.
    periods, repeats
        Periods per timed block and number of blocks.
    device_cpu
        If given, receives the device process's CPU seconds per period for each block
        (nothing where ``/proc`` is missing).

    Raises
    ------
    ServerError
        If the process does not start or stops answering.
    """
    cmd = [sys.executable, "-m", "virtual_rhino", "--lockstep", "--scene", scene, "--seed", str(seed)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    fd = -1
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
        if not line.startswith("PTY "):
            raise ServerError(f"virtual-rhino did not announce its pty (got {line!r})")
        fd = os.open(line[4:], os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        enc, dec = Encoder(), Decoder(accept="host")
        os.write(fd, b"\x00" + enc.encode(Hello()) + enc.encode(Enable()))
        tlm = _read_until(fd, dec, Telemetry, 5.0)
        if tlm is None:
            raise ServerError("no TELEMETRY after HELLO")
        seq = tlm.telemetry_seq
        out: list[float] = []
        for _ in range(repeats):
            c0 = _process_cpu_s(proc.pid)
            t0 = time.perf_counter()
            for _ in range(periods):
                os.write(fd, enc.encode(SetVoltages(seq, _VOLTS_MV)))
                got = None
                while got is None:
                    r, _, _ = select.select([fd], [], [], 2.0)
                    if not r:
                        raise ServerError(f"no TELEMETRY answering seq {seq} within 2 s")
                    for msg in dec.feed(os.read(fd, 65536)):
                        if isinstance(msg, Telemetry):
                            got = msg
                seq = got.telemetry_seq
            out.append((time.perf_counter() - t0) / periods)
            c1 = _process_cpu_s(proc.pid)
            if device_cpu is not None and c0 is not None and c1 is not None:
                device_cpu.append((c1 - c0) / periods)
        return out
    finally:
        if fd >= 0:
            os.close(fd)
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run(scene: str = "free", seed: int = 1, periods: int = 2000, repeats: int = 5) -> dict[str, object]:
    """Run every measurement and return the results (what ``--json`` prints)."""
    plant = _make_plant(scene, seed)
    med = statistics.median
    cpu = time.process_time
    w_proc = measure_in_process(plant, periods, repeats)
    c_dev_pty: list[float] = []
    w_pty = measure_pty(scene, seed, periods, repeats, c_dev_pty)
    s_proc, s_pty = med(w_proc), med(w_pty)
    # The breakdown is in CPU time of this process, which a busy shared machine disturbs less than wall time.
    c_proc = med(measure_in_process(_make_plant(scene, seed), periods, repeats, cpu))
    c_frozen = med(measure_in_process(FrozenPlant(plant), periods, repeats, cpu))
    c_host = med(measure_host_codec(FrozenPlant(plant), periods, repeats, cpu))
    c_step = med(measure_plant_step(_make_plant(scene, seed), periods, repeats, cpu))
    c_board = med(measure_board(lambda: FrozenPlant(plant), periods, repeats, cpu))
    c_board_plant = med(measure_board(lambda: _make_plant(scene, seed), periods, repeats, cpu))
    period_s = 1.0 / RATE_HZ
    return {
        "rtf_in_process": period_s / s_proc,
        "rtf_pty": period_s / s_pty,
        "rtf_in_process_best": period_s / min(w_proc),
        "rtf_pty_best": period_s / min(w_pty),
        "rtf_in_process_cpu": period_s / c_proc,
        "rtf_in_process_frozen_plant_cpu": period_s / c_frozen,
        "wall_us_per_period": {
            "in_process": s_proc * 1e6,
            "pty": s_pty * 1e6,
            "pty_minus_in_process": (s_pty - s_proc) * 1e6,
        },
        "cpu_us_per_period": {
            "in_process": c_proc * 1e6,
            "physics_alone_plant_step_and_sensors": c_step * 1e6,
            "physics_inside_the_board": (c_board_plant - c_board) * 1e6,
            "board_model_frozen_plant": c_board * 1e6,
            "board_model_with_physics": c_board_plant * 1e6,
            "bench_host_codec": c_host * 1e6,
            "board_and_host_frozen_plant": c_frozen * 1e6,
            "pty_device_process": med(c_dev_pty) * 1e6 if c_dev_pty else float("nan"),
        },
        "targets": {"rtf_in_process": TARGET_RTF_IN_PROCESS, "rtf_pty": TARGET_RTF_PTY},
        "targets_met": period_s / s_proc >= TARGET_RTF_IN_PROCESS and period_s / s_pty >= TARGET_RTF_PTY,
        "rate_hz": RATE_HZ,
        "scene": scene,
        "seed": seed,
        "periods_per_repeat": periods,
        "repeats": repeats,
        "statistic": "median",
        "cpu_count": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
    }


def main(argv: Sequence[str] | None = None) -> int:
    """``virtual-rhino bench``; returns the exit code (0: the numbers are information, not a test)."""
    parser = argparse.ArgumentParser(prog="virtual-rhino bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--scene", default="free", help="scene to simulate (default free)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--periods", type=int, default=2000, help="periods per timed block (default 2000)")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks; the median is reported (default 5)")
    args = parser.parse_args(argv)
    res = run(args.scene, args.seed, args.periods, args.repeats)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"rtf_in_process {res['rtf_in_process']:8.1f}x  (target >= {TARGET_RTF_IN_PROCESS:g})")
        print(f"rtf_pty        {res['rtf_pty']:8.1f}x  (target >= {TARGET_RTF_PTY:g})")
        for group in ("wall_us_per_period", "cpu_us_per_period"):
            table = res[group]
            assert isinstance(table, dict)
            print(group)
            for k, v in table.items():
                print(f"  {k:38s} {v:8.1f}")
    return 0
