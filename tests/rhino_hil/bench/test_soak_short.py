"""The soak benchmark's machinery: SoakHandler's counters on scripted telemetry, then a few seconds for real."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from protocol import DeviceState, Fault, Status
from rhino_hil.benchmarks import soak
from rhino_hil.benchmarks.soak import HOLD_GAIN_V_PER_RAD, RING_SIZE, SoakHandler, pattern_table_mv, run_soak
from rhino_hil.device import DeviceDescription
from rhino_hil.loop.contract import RobotState
from virtual_rhino.model import DeviceModel
from virtual_rhino.physics import Plant
from virtual_rhino.scene import load_scene

RATE_HZ = 1000
ENABLED = Status.ENABLED


@pytest.fixture(scope="module")
def xr1() -> DeviceDescription:
    """The virtual XR-1's description, from its own INFO."""
    return DeviceDescription.from_info(DeviceModel(Plant(load_scene("free"), 0)).info)


def tlm(
    seq: int,
    *,
    applied_seq: int = 0,
    applied_mv: tuple[int, ...] = (0,) * 6,
    state: DeviceState = DeviceState.ENABLED,
    status: Status = ENABLED,
    fault: int = 0,
    limits: int = 0,
    rx_errors: int = 0,
    t_s: float | None = None,
    joint_rad: tuple[float, ...] = (0.0,) * 6,
) -> RobotState:
    """A RobotState as the loop would build it from one TELEMETRY (device time 1 ms per seq by default)."""
    return RobotState(
        t_s=seq * 1e-3 if t_s is None else t_s, telemetry_seq=seq, joint_counts=(0,) * 6,
        joint_rad=np.asarray(joint_rad, dtype=float), cell_raw=(0,) * 6, cell_g=np.zeros(6),
        applied_v=np.asarray(applied_mv, dtype=float) * 1e-3, status=status, state=state, fault=fault,
        limits=limits, turnaround_us=300, applied_seq=applied_seq, rx_errors=rx_errors,
    )


def faulted(seq: int, fault: Fault, t_s: float | None = None) -> RobotState:
    """A FAULTED telemetry (outputs zero, fault latched)."""
    return tlm(seq, state=DeviceState.FAULTED, status=Status.FAULT_LATCHED, fault=int(fault), rx_errors=3, t_s=t_s)


def sent_mv(volts: np.ndarray) -> tuple[int, ...]:
    """What Session.send_voltages puts on the wire for these volts."""
    return tuple(round(v * 1000.0) for v in volts.tolist())


def started(device: DeviceDescription) -> SoakHandler:
    h = SoakHandler()
    h.start(device, 1.0 / RATE_HZ)
    return h


def test_pattern_is_whole_millivolts_zero_mean_on_the_three_arm_joints(xr1: DeviceDescription) -> None:
    table = pattern_table_mv(RATE_HZ, xr1)
    assert table.shape == (2000, 6)  # one 0.5 Hz period at 1 kHz
    assert np.array_equal(table, np.rint(table)) and np.abs(table).max() == 1500
    assert np.all(table[:, 3:] == 0)  # wrist, wrist rotate, gripper are only held
    assert np.abs(table.sum(axis=0)).max() <= 3  # zero mean up to rounding


def test_applied_commands_are_verified_by_seq_and_a_wrong_one_is_counted(xr1: DeviceDescription) -> None:
    h = started(xr1)
    table = pattern_table_mv(RATE_HZ, xr1)
    v1 = h.step(tlm(1)).copy()  # nothing applied since ENABLE yet
    assert sent_mv(v1) == tuple(int(x) for x in table[0])  # at the held pose: the pattern alone, exact mV
    v2 = h.step(tlm(2, applied_seq=1, applied_mv=sent_mv(v1))).copy()
    wrong = list(sent_mv(v2))
    wrong[1] += 1
    h.step(tlm(3, applied_seq=2, applied_mv=tuple(wrong)))  # one millivolt off
    h.step(tlm(4, applied_seq=4_000_000, applied_mv=sent_mv(v2)))  # a seq this handler never answered
    h.step(tlm(5, applied_seq=2, applied_mv=sent_mv(v2), limits=0b100))  # at a limit: the device zeroes, unchecked
    h.step(tlm(RING_SIZE + 10, applied_seq=7, applied_mv=sent_mv(v2)))  # too old to know (not in the ring)
    r = h.command("soak_report", {})
    assert (r["unchecked_zero"], r["verified"], r["bad_commands_applied"]) == (1, 1, 2)
    assert (r["unchecked_limit"], r["unchecked_old"]) == (1, 1)
    assert r["bad_examples"][0] == {
        "telemetry_seq": 3, "applied_seq": 2, "applied_mv": wrong, "sent_mv": list(sent_mv(v2))
    }
    assert r["bad_examples"][1]["sent_mv"] is None
    assert h.command("soak_reset", {})["bad_commands_applied"] == 0


def test_hold_term_is_added_in_whole_millivolts_and_clipped_to_the_device_limit(xr1: DeviceDescription) -> None:
    h = started(xr1)
    table = pattern_table_mv(RATE_HZ, xr1)
    h.step(tlm(1))  # captures the pose (all zeros)
    v = h.step(tlm(2, joint_rad=(0.01, 0.0, 0.0, 0.0, 0.0, -0.0123456)))
    expected = table[1].copy()
    expected[0] += round(-0.01 * HOLD_GAIN_V_PER_RAD * 1000.0)
    expected[5] += round(0.0123456 * HOLD_GAIN_V_PER_RAD * 1000.0)
    assert sent_mv(v) == tuple(int(x) for x in expected)
    v = h.step(tlm(3, joint_rad=(5.0, -5.0, 0.0, 0.0, 0.0, 0.0)))
    assert sent_mv(v)[:2] == (-xr1.voltage_limit_mv, xr1.voltage_limit_mv)


def test_watchdog_trips_late_runs_rx_errors_and_device_restarts_are_counted(xr1: DeviceDescription) -> None:
    h = started(xr1)
    late = ENABLED | Status.CMD_LATE
    h.step(tlm(1, rx_errors=65530))
    for seq in (2, 3, 4, 6):  # seq 5 was lost on the link: the run goes on
        h.step(tlm(seq, status=late, rx_errors=65534))
    h.step(tlm(7, rx_errors=3))  # u16 wrap: 65530 -> 3 is 9 more rejected frames
    for seq in (8, 9):
        h.step(tlm(seq, status=late, rx_errors=3))
    zeros = h.step(faulted(10, Fault.WATCHDOG))
    assert not zeros.any()  # outside ENABLED the handler commands nothing
    h.step(faulted(11, Fault.WATCHDOG))  # still the same trip
    h.step(tlm(12, state=DeviceState.DISABLED, status=Status.NONE, rx_errors=3))
    h.step(tlm(13, rx_errors=3))
    h.step(faulted(14, Fault.WATCHDOG))
    h.step(faulted(15, Fault.STALL))  # FAULTED already: no new transition
    h.step(tlm(16, state=DeviceState.STOPPED, status=Status.STOP_LATCHED, rx_errors=3))
    h.step(tlm(3, rx_errors=0))  # seq went backwards: a new device process
    r = h.command("soak_report", {})
    assert (r["watchdog_trips"], r["other_faults"], r["stops"]) == (2, 0, 1)
    assert (r["max_consecutive_late"], r["late_seen"]) == (5, 6)
    assert (r["device_rx_errors"], r["device_restarts"]) == (9, 1)
    assert h.snapshot().handler == "SoakHandler"


@pytest.mark.timeout(90)
def test_a_few_seconds_on_a_faulty_link_reject_frames_and_apply_no_bad_command() -> None:
    """Real time against a spawned virtual Rhino: heavy faults so that every counter moves in 3 s."""
    r = run_soak(3.0, "corrupt=2e-3,drop=5e-3", seed=3, warmup_s=1.0)
    why = {k: v for k, v in r.items() if k not in ("rss_samples", "step_us", "turnaround_us")}  # shown on failure
    assert r["verified_commands"] > 300 and r["bad_commands_applied"] == 0 and r["bad_examples"] == [], why
    rejected = r["rejected_frames"]
    assert rejected["host"].get("crc", 0) > 0 and rejected["device_rx_errors"] > 0, why
    assert sum(rejected["host"].values()) == rejected["host_total"], why
    assert r["missed_telemetry"] > 0 and r["late"] > 0 and r["max_consecutive_late"] >= 1, why
    assert 0.0 < r["late_fraction"] < 1.0 and r["cycles"] > 300 and r["rate_hz"] > 0.0, why
    assert r["max_abs_error_rad"] < 0.25, why  # the hold keeps the arm near its pose, far from every switch
    for who in ("", "device_"):
        assert 10.0 < r[f"{who}rss_start_mb"] < 500.0 and 10.0 < r[f"{who}rss_end_mb"] < 500.0, why
        assert r[f"{who}rss_growth_mb"] == pytest.approx(r[f"{who}rss_end_mb"] - r[f"{who}rss_start_mb"]), why
    assert r["targets_met"]["bad_commands_applied"], why


def test_pauses_are_told_apart_by_what_the_device_sent_meanwhile(
    xr1: DeviceDescription, monkeypatch: pytest.MonkeyPatch
) -> None:
    wall = [100.0]
    monkeypatch.setattr(soak, "time", SimpleNamespace(monotonic=lambda: wall[0]))  # the handler's clock only
    h = started(xr1)
    for dwall_s, seq, t_s in (
        (0.0, 1, 0.001), (0.001, 2, 0.002),
        (0.030, 3, 0.032),  # 30 ms, one telemetry where 30 were due: the device process was not run
        (0.025, 28, 0.057),  # 25 ms and the device sent all 25: they waited on the way (pty, host)
        (0.001, 29, 0.058), (0.019, 48, 0.077),  # 19 ms is no pause
    ):
        wall[0] += dwall_s
        h.step(tlm(seq, t_s=t_s))
    r = h.command("soak_report", {})
    assert (r["device_gaps"], r["delivery_gaps"]) == (1, 1)
    assert r["max_device_gap_ms"] == pytest.approx(30.0) and r["max_delivery_gap_ms"] == pytest.approx(25.0)
