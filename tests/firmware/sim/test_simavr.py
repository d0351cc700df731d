"""The AVR build, unmodified, in simavr: build and size, the harness's process conventions, and the
board over its emulated USART0 (handshake, frames, PWM -> motor model -> encoders, limits, load cells).

``make -C firmware/avr`` builds ``firmware/build/avr/rhino-fw.elf`` (the image that is flashed) and
``make -C firmware/sim`` the harness ``firmware/build/sim/rhino-simavr``, which runs that .elf with
USART0 on a pty; the tests reach it through ``spawn:?device=simavr`` as a user would.  Durations are
counted in device time (TELEMETRY ``device_time_us``), not wall time, so a slow emulator (a loaded
machine) only makes a test take longer.  The full conformance run and the budget measurement are
behind ``-m soak`` / ``-m bench``.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from protocol import DeviceState, Status
from rhino_hil.link.session import Session, TelemetrySample
from rhino_hil.link.transport import open_transport

ROOT = Path(__file__).resolve().parents[3]
FIRMWARE = ROOT / "firmware"
ELF = FIRMWARE / "build" / "avr" / "rhino-fw.elf"
HARNESS = FIRMWARE / "build" / "sim" / "rhino-simavr"
APT_HINT = "apt-get install gcc-avr avr-libc binutils-avr simavr libsimavr-dev libsimavrparts1 libelf-dev pkg-config"
MOTORS = ("elbow", "shoulder", "waist", "wrist", "wristrot", "gripper")
WALL_TIMEOUT_S = 30.0
"""Generous: only a stuck emulator reaches it (durations themselves are in device time)."""


def _missing_tools() -> list[str]:
    tools = ("avr-gcc", "avr-objcopy", "avr-size", "make", "cc", "pkg-config")
    missing = [tool for tool in tools if not shutil.which(tool)]
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        missing.append("libsimavr-dev")
    if not Path("/usr/lib/avr/include/avr/io.h").exists():
        missing.append("avr-libc")
    return missing


@pytest.fixture(scope="module")
def simavr_build() -> Path:
    """Build the .elf and the harness once; skip, saying how to install them, where tools are missing."""
    missing = _missing_tools()
    if missing:
        pytest.skip(f"simavr tests need {', '.join(missing)} (Debian: {APT_HINT})")
    for sub in ("avr", "sim"):
        proc = subprocess.run(
            ["nice", "-n", "10", "make", "-s", "-C", str(FIRMWARE / sub)],
            capture_output=True, text=True, timeout=300, check=False,
        )  # fmt: skip
        assert proc.returncode == 0, f"make -C firmware/{sub} failed:\n{proc.stdout}\n{proc.stderr}"
    assert ELF.exists() and os.access(HARNESS, os.X_OK)
    return HARNESS


@pytest.fixture
def session(simavr_build: Path) -> Iterator[Session]:
    """A handshaken session with the emulated board, through ``spawn:?device=simavr``."""
    with open_transport("spawn:?device=simavr&seed=3") as transport, Session(transport) as s:
        s.handshake()
        yield s


def test_size_within_budget(simavr_build: Path) -> None:
    out = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE / "avr"), "size"], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    flash = re.search(r"avr flash: (\d+) of 262144 bytes \(([\d.]+) %", out)
    sram = re.search(r"avr sram:  (\d+) of 8192 bytes static \(([\d.]+) %", out)
    assert flash and sram, out
    assert float(flash.group(2)) < 50.0 and float(sram.group(2)) < 60.0, out
    # The .hex is what avrdude flashes: code and initialised data only, no simavr section.
    hex_bytes = sum(int(line[1:3], 16) for line in (ELF.with_suffix(".hex")).read_text().split() if line[7:9] == "00")
    assert hex_bytes == int(flash.group(1))


def test_pty_line_link_and_clean_exit(simavr_build: Path, tmp_path: Path) -> None:
    link = tmp_path / "board"
    stats = tmp_path / "stats.json"
    proc = subprocess.Popen(
        [str(simavr_build), "--link", str(link), "--seed", "2", "--scene", "free", "--stats", str(stats)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().decode()
        assert re.fullmatch(r"PTY /dev/pts/\d+\n", first), first
        assert os.path.realpath(link) == first.split()[1]
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert not link.exists() and not os.path.islink(link)
    assert '"f_cpu_hz": 16000000' in stats.read_text()


def test_two_instances_have_their_own_ptys(simavr_build: Path) -> None:
    with open_transport("spawn:?device=simavr") as a, open_transport("spawn:?device=simavr") as b:
        assert a.describe()["pty"] != b.describe()["pty"]
        with Session(a) as sa, Session(b) as sb:
            assert sa.handshake().serial == sb.handshake().serial == "MEGA2560"


def test_info_describes_the_board(session: Session) -> None:
    dev = session.handshake()
    assert dev.kind.name.lower() == "board" and not dev.lockstep
    assert dev.joint_names == MOTORS
    assert dev.cell_names == ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry")
    assert dev.rates_hz == (100, 200, 250)
    assert dev.voltage_limit_mv == 12000 and dev.watchdog_default_ms == 50
    assert round(float(dev.counts_per_rad[0]), 1) == 500.4
    assert session.ping().device_time_us > 0


def _run_for(session: Session, device_s: float, volts: list[float]) -> list[TelemetrySample]:
    """Answer every TELEMETRY with ``volts`` until ``device_s`` of device time have passed."""
    seen: list[TelemetrySample] = []
    start = None
    deadline = time.monotonic() + WALL_TIMEOUT_S
    while time.monotonic() < deadline:
        sample = session.read_telemetry(1.0, latest=True)
        if sample is None:
            continue
        seen.append(sample)
        start = sample.t_s if start is None else start
        session.send_voltages(sample.telemetry.telemetry_seq, volts)
        if sample.t_s - start >= device_s:
            return seen
    raise AssertionError(f"only {len(seen)} telemetries in {WALL_TIMEOUT_S} s of wall time")


def test_pwm_drives_the_motor_model_and_encoders_count(session: Session) -> None:
    session.configure(100, 2000)
    session.enable()
    fwd = _run_for(session, 0.4, [2.0, 0.0, 0.0, 0.0, 0.0, -2.0])
    tlm = fwd[-1].telemetry
    assert tlm.state == DeviceState.ENABLED and tlm.applied_mv == (2000, 0, 0, 0, 0, -2000)
    # 2 V -> 0.2 rad/s after tau = 0.1 s: about 0.3 s x 0.2 rad/s x 500.4 counts/rad = 30 counts.
    assert 10 < tlm.encoder_counts[0] < 60, tlm.encoder_counts
    assert -60 < tlm.encoder_counts[5] < -10, tlm.encoder_counts
    assert tlm.encoder_counts[1:5] == (0, 0, 0, 0)
    back = _run_for(session, 0.4, [-2.0, 0.0, 0.0, 0.0, 0.0, 0.0])[-1].telemetry
    assert back.encoder_counts[0] < tlm.encoder_counts[0] - 10
    # The cells read the amplifier's zero with +-1 count of noise, never saturated.
    assert all(abs(c) <= 2 for c in back.cell_raw) and not back.status & Status.CELL_SATURATED
    session.disable()
    after = _run_for(session, 0.05, [0.0] * 6)[-1].telemetry
    assert after.state == DeviceState.DISABLED and after.applied_mv == (0,) * 6


def test_limit_switch_stops_the_joint(session: Session) -> None:
    session.configure(100, 2000)
    session.enable()
    # Elbow: hard stop at -0.30 rad, its switch closes 0.05 rad before: 0.25 rad at 1.2 rad/s.
    seen = _run_for(session, 0.8, [-12.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    last = seen[-1].telemetry
    assert last.limits & 0b01 and last.status & Status.LIMIT_ACTIVE
    assert last.applied_mv[0] == 0, "a command into an active limit is applied as zero (SPEC 5.6)"
    assert -0.30 * 500.4 - 2 <= last.encoder_counts[0] <= -0.25 * 500.4 + 2
    # Driving out of the limit is allowed.
    out = _run_for(session, 0.3, [6.0, 0.0, 0.0, 0.0, 0.0, 0.0])[-1].telemetry
    assert out.applied_mv[0] == 6000 and out.encoder_counts[0] > last.encoder_counts[0]


def test_gripper_squeeze_reaches_the_adc_rails(session: Session) -> None:
    session.configure(100, 2000)
    session.enable()
    # The harness's object touches the jaws at 0.2 rad of gripper; 12 V closes at up to 1.2 rad/s.
    seen = _run_for(session, 1.0, [0.0, 0.0, 0.0, 0.0, 0.0, 12.0])
    ly, ry = 2, 5
    mid = [s.telemetry.cell_raw for s in seen if 50 < s.telemetry.cell_raw[ly] < 450]
    assert mid, [s.telemetry.cell_raw for s in seen]
    assert all(abs(raw[ly] + raw[ry]) <= 3 for raw in mid), mid  # equal and opposite, +-1 count noise each
    assert all(abs(raw[c]) <= 2 for raw in mid for c in (0, 1, 3, 4))
    last = seen[-1].telemetry
    assert last.cell_raw[ly] == 511 and last.cell_raw[ry] == -512, last.cell_raw
    assert last.status & Status.CELL_SATURATED


def test_watchdog_trips_on_device_time(session: Session) -> None:
    session.configure(100, 50)
    session.enable()
    seen = _run_for(session, 0.05, [3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    # Silence: the board must zero the outputs and latch WATCHDOG 50 ms after the last applied
    # command (checked at each 10 ms tick).  Bounds from the telemetries: that command was
    # applied after the one before `shown` was sampled and before `shown` was.
    deadline = time.monotonic() + WALL_TIMEOUT_S
    while seen[-1].telemetry.state != DeviceState.FAULTED:
        assert time.monotonic() < deadline, "the watchdog never tripped"
        sample = session.read_telemetry(1.0)
        if sample is not None:
            seen.append(sample)
    trip = seen[-1]
    enabled = [s for s in seen if s.telemetry.state == DeviceState.ENABLED]
    last_applied = enabled[-1].telemetry.applied_seq
    i = next(k for k, s in enumerate(seen) if s.telemetry.applied_seq == last_applied)
    assert last_applied > 0 and i > 0, "no command was applied before the silence"
    shown, before = seen[i], seen[i - 1]
    assert trip.t_s - before.t_s >= 0.050 - 1e-6, (trip.t_s, before.t_s)
    assert trip.t_s - shown.t_s <= 0.060 + 1e-6, (trip.t_s, shown.t_s)
    tlm = trip.telemetry
    assert tlm.fault == 1 and tlm.applied_mv == (0,) * 6 and tlm.status & Status.FAULT_LATCHED
    assert session.read_telemetry(1.0) is not None  # still streaming, latched


TIMING_CHECKS = frozenset({"telemetry.rate", "enable.applies", "disable.zeroes", "cycle.late_reuses", "watchdog.trips"})
"""Checks that compare the device's clock with the host's wall clock within tens of milliseconds."""
REAL_TIME_LAG_MS = 10.0
"""Largest lag of simulated time behind the wall clock at which the emulated board is a real-time device."""


@pytest.mark.soak
def test_conformance_against_the_emulated_board(simavr_build: Path, tmp_path: Path) -> None:
    """Every check passes; the timing checks count only if the emulator kept real time.

    The harness reports how far simulated time fell behind the wall clock (the log's
    ``lag behind real time max``).  A starved emulator (a loaded machine) is a slow device for
    the checks that time the device against the host's clock; they are not relaxed: the test
    asserts them when the emulator kept up, and otherwise skips, naming the measured lag.
    """
    from rhino_hil.conformance.suite import run_conformance

    log = tmp_path / "simavr.log"
    report = run_conformance(f"spawn:?device=simavr&log={log}")
    lags = [float(x) for x in re.findall(r"lag behind real time max ([\d.]+) ms", log.read_text())]
    assert lags, "the harness printed no timing summary"
    failed = {c.id: c.detail for c in report.checks if not c.passed}
    assert len(report.checks) >= 28
    assert not {k: v for k, v in failed.items() if k not in TIMING_CHECKS}, failed
    if max(lags) > REAL_TIME_LAG_MS:
        pytest.skip(f"emulator fell {max(lags):.0f} ms behind real time (machine too loaded); timing checks {failed}")
    assert not failed, failed


@pytest.mark.bench
def test_budget_in_the_emulator(simavr_build: Path, tmp_path: Path) -> None:
    out = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE / "sim"), "budget", f"PYTHON={sys.executable}"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    print(out.stdout)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "sim tick:" in out.stdout
