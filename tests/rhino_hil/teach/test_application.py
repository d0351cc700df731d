"""ImpedanceApp in the in-process lockstep rig: jog, settings, tare, teach and playback, trips, log."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from app_rig import Rig

from protocol import DeviceState
from rhino_hil.teach import motion as appmod
from rhino_hil.teach.application import LOG_COLUMNS, CommandError
from rhino_hil.teach.datalog import read_log

PENDANT_FIELDS = (
    "loop.telemetry_seq", "loop.t_s", "loop.device_state", "supervisor.trip", "frame", "impedance",
    "speed_override_pct", "jog", "loop.joint_rad", "loop.joint_counts", "loop.applied_v", "forces.cell_g",
    "forces.cell_n", "loop.limits", "pose", "forces.tool_task_n", "forces.tool_g", "forces.magnitude_n",
    "forces.magnitude_g", "supervisor.force_limit_n", "gains", "compliant_axes", "preset", "playback",
    "supervisor", "mode", "command_v",
)  # fmt: skip
"""What the pendant shows: attributes of the app's snapshot, or (``loop.``) of the loop's view."""


def _field(snap: Any, loop: Any, path: str) -> Any:
    obj = loop if path.startswith("loop.") else snap
    for name in path.removeprefix("loop.").split("."):
        obj = getattr(obj, name, None)
    return obj


def test_snapshot_has_everything_a_pendant_shows(rig: Rig) -> None:
    rig.run(0.05)
    snap, loop = rig.snap(), rig.loop_view()
    missing = [k for k in PENDANT_FIELDS if _field(snap, loop, k) is None]
    assert not missing
    assert loop.device_state is DeviceState.DISABLED and snap.supervisor.trip == ""
    pose = snap.pose
    assert pose is not None
    assert (pose.x_m, pose.y_m) == pytest.approx((pose.r_m * math.cos(pose.psi_rad), pose.r_m * math.sin(pose.psi_rad)))
    assert pose.r_m == pytest.approx(0.215, abs=0.002)  # the scene's power-up pose
    assert snap.forces is not None
    assert len(loop.joint_rad) == 6 and len(snap.forces.cell_g) == 6
    assert snap.supervisor.force_limit_n == pytest.approx(450 * 9.80665e-3)
    assert snap.jog.manual_speed_cap_mm_s == appmod.MANUAL_SPEED_CAP_MM_S
    _assert_progress_is_the_snapshots(rig)


def _assert_progress_is_the_snapshots(rig: Rig) -> None:
    """``app.progress()`` (what the in-process runner polls) holds the snapshot's values of the same names."""
    snap, prog = rig.snap(), rig.app.progress()
    assert snap.forces is not None
    assert (prog.magnitude_g, prog.tare_pending) == (snap.forces.magnitude_g, snap.forces.tare_pending)
    assert (prog.playback_state, prog.trip, prog.trip_detail) == (
        snap.playback.state, snap.supervisor.trip, snap.supervisor.trip_detail)


def test_progress_before_the_first_cycle_has_no_forces() -> None:
    from rhino_hil.teach.application import ImpedanceApp

    prog = ImpedanceApp().progress()
    assert (prog.magnitude_g, prog.tare_pending, prog.playback_state, prog.trip) == (None, None, "idle", "")


def test_startup_tare_nulls_the_cells_in_free_air(rig: Rig) -> None:
    rig.run(0.4)  # the start-up tare, then the one the gripped pen's squeeze requests
    forces = rig.snap().forces
    assert forces is not None and not forces.tare_pending
    assert max(abs(v) for v in forces.cell_untared_g) > 5.0  # bias, pen weight and grip preload
    assert max(abs(v) for v in forces.cell_g) < 3.0
    assert rig.cmd("tare") == rig.app.forces.tare_cycles
    assert rig.forces().tare_pending
    rig.run(0.11)
    assert not rig.forces().tare_pending


def test_disabled_device_gets_zero_volts_and_motion_is_refused(rig: Rig) -> None:
    rig.run(0.05)
    assert np.all(rig.app._volts == 0.0)
    with pytest.raises(CommandError, match="not enabled"):
        rig.cmd("jog", space="joint", axis="shoulder", direction=1)


def test_continuous_jog_stops_after_the_release_timeout(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    rig.run(0.05)
    start = rig.app.ctrl.joint_targets_rad[1]
    rig.cmd("jog", space="joint", axis="shoulder", direction=1, mode="continuous")
    rig.run(0.6)
    moved = rig.app.ctrl.joint_targets_rad[1] - start
    expected = appmod.JOINT_JOG_SPEED_RAD_S * appmod.JOG_RELEASE_TIMEOUT_S
    assert moved == pytest.approx(expected, abs=2e-3 * appmod.JOINT_JOG_SPEED_RAD_S + 1e-9)
    assert rig.snap().motion == "hold"


def test_repeated_jog_keeps_moving_at_the_override_speed(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    rig.run(0.05)
    assert rig.cmd("speed_override", percent=50) == 50.0
    start = rig.app.ctrl.joint_targets_rad[2]
    for _ in range(6):  # a held key: repeats every 0.1 s
        rig.cmd("jog", space="joint", axis="waist", direction=-1)
        rig.run(0.1)
    rig.cmd("jog_stop")
    moved = rig.app.ctrl.joint_targets_rad[2] - start
    assert moved == pytest.approx(-0.5 * appmod.JOINT_JOG_SPEED_RAD_S * 0.6, rel=0.01)


def test_step_jog_in_task_space_moves_exactly_one_increment(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    rig.run(0.05)
    rig.cmd("jog", space="cylindrical", axis="z", direction=-1, mode="step", step="medium")
    assert rig.app.ctrl.mode == "task"
    z0 = rig.app.ctrl.r[1] + 0.0  # the reference at the jog
    rig.run(1.5)
    assert rig.app.ctrl.r[1] == pytest.approx(z0 - appmod.STEP_SIZES["medium"]["linear_m"], abs=1e-9)
    assert rig.pose().z_m == pytest.approx(z0 - 0.005, abs=0.0015)  # the arm followed


def test_settings_commands_show_in_the_snapshot(rig: Rig) -> None:
    rig.run(0.05)
    assert rig.cmd("preset", name="writing") == "writing"
    snap = rig.snap()
    assert snap.preset == "writing" and snap.gains_of("z").stiffness == pytest.approx(20.0)
    assert sorted(snap.compliant_axes) == ["psi", "r", "z"]
    rig.cmd("gains", axis="z", stiffness=35.0, p_gain=0.5)
    snap = rig.snap()
    assert snap.gains_of("z").stiffness == 35.0 and snap.gains_of("z").p_gain == 0.5 and snap.preset == ""
    assert rig.cmd("compliant_axes", axes=["z"]) == ["z"]
    assert rig.snap().gains_of("r").stiffness == math.inf and rig.snap().gains_of("r").rigid  # rigid
    assert rig.snap().to_dict()["gains"][0]["stiffness"] == math.inf
    assert rig.cmd("impedance", on=False) is False
    assert rig.snap().compliant_axes == ()
    assert rig.cmd("frame", name="cartesian") == "cartesian"
    assert {g.axis for g in rig.snap().gains} == {"x", "y", "z"}
    assert rig.cmd("speed_override", percent=500) == 100.0


def test_bad_commands_raise_command_errors(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    rig.run(0.02)
    with pytest.raises(CommandError, match="unknown command"):
        rig.cmd("fly")
    with pytest.raises(CommandError, match="unknown axis"):
        rig.cmd("jog", space="cylindrical", axis="w", direction=1)
    with pytest.raises(CommandError, match="speed_mm_s"):
        rig.cmd("program_set", program={"version": 1, "waypoints": [{"r_m": 0.2, "z_m": 0.1, "psi_rad": 0,
                                                                      "speed_mm_s": -3}]})
    with pytest.raises(CommandError, match="workspace"):
        rig.cmd("program_set", program={"version": 1, "waypoints": [{"r_m": 0.9, "z_m": 0.1, "psi_rad": 0}]})
    with pytest.raises(CommandError, match="no program"):
        rig.cmd("run")
    with pytest.raises(CommandError, match="unknown preset"):
        rig.cmd("preset", name="jelly")


FREE_AIR: dict[str, Any] = {
    "version": 1, "name": "square", "frame": "cylindrical",
    "defaults": {"speed_mm_s": 40.0, "accel_mm_s2": 200.0, "impedance": True, "preset": "stiff"},
    "waypoints": [
        {"name": "a", "r_m": 0.23, "z_m": 0.15, "psi_rad": 0.0, "dwell_s": 0.2},
        {"name": "b", "r_m": 0.25, "z_m": 0.14, "psi_rad": 0.05, "dwell_s": 0.2},
        {"name": "c", "r_m": 0.23, "z_m": 0.145, "psi_rad": 0.0, "dwell_s": 1.0},
    ],
}  # fmt: skip


def _running(rig: Rig) -> bool:
    return rig.snap().playback.state in ("running", "goto", "pausing")


def test_run_pauses_resumes_and_plays_every_waypoint(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    rig.cmd("program_set", program=FREE_AIR)
    assert rig.cmd("program_get")["name"] == "square"
    rig.cmd("run")
    rig.run(2.0)
    rig.cmd("pause")
    rig.run(0.5)  # the override ramps to zero in 0.25 s
    assert rig.snap().playback.state == "paused"
    r0 = rig.app.ctrl.r.copy()
    rig.run(0.3)
    np.testing.assert_array_equal(rig.app.ctrl.r, r0)
    rig.cmd("resume")
    rig.run(12.0, until=lambda r: not _running(r))
    assert rig.snap().playback.state == "done"
    assert "program finished" in rig.texts()
    assert [t for t in rig.texts() if t.startswith("reached")] == [
        "reached waypoint 0 (a)", "reached waypoint 1 (b)", "reached waypoint 2 (c)",  # the last is judged too
    ]
    rig.run(2.0)  # the PI's integral works the last millimetres through the joints' Coulomb friction
    pose = rig.pose()
    assert (pose.r_m, pose.z_m, pose.psi_rad) == pytest.approx((0.23, 0.145, 0.0), abs=0.003)
    assert rig.app.motion.playback is None and not rig.trips


def test_step_next_holds_at_each_waypoint(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    rig.cmd("program_set", program=FREE_AIR)
    rig.cmd("step_next")
    rig.run(8.0, until=lambda r: r.snap().playback.state == "held")
    assert rig.snap().playback.index == 0
    rig.cmd("step_next")
    rig.run(0.05)
    rig.run(8.0, until=lambda r: r.snap().playback.state == "held")
    assert rig.snap().playback.index == 1
    assert rig.cmd("abort") == "aborted"
    assert rig.snap().playback.state == "aborted" and rig.snap().motion == "hold"


def test_goto_is_capped_at_the_manual_speed(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    wps = list(FREE_AIR["waypoints"])
    fast = dict(FREE_AIR, waypoints=[*wps[:2], dict(wps[2], speed_mm_s=200.0)])
    rig.cmd("program_set", program=fast)
    rig.cmd("goto", index=2)
    segs = rig.app.motion.playback.segments  # type: ignore[union-attr]
    assert segs[-1].profile.v_max_m_s == pytest.approx(appmod.MANUAL_SPEED_CAP_MM_S * 1e-3)
    rig.run(10.0, until=lambda r: not _running(r))
    assert rig.snap().playback.next_index == 0  # after the last waypoint
    with pytest.raises(CommandError, match="no waypoint"):
        rig.cmd("goto", index=7)


def test_teach_records_the_reference_pose(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    rig.run(0.05)
    first = rig.cmd("teach", name="start")
    rig.cmd("jog", space="cylindrical", axis="r", direction=1, mode="step", step="large")
    rig.run(1.5)
    second = rig.cmd("teach")
    prog = rig.cmd("program_get")
    assert [wp["name"] for wp in prog["waypoints"]] == ["start", "wp2"]
    assert second["pose"][0] - first["pose"][0] == pytest.approx(appmod.STEP_SIZES["large"]["linear_m"], abs=1e-9)


def test_stiff_position_control_into_the_table_trips_the_supervisor(rig: Rig) -> None:
    rig.run(0.4)
    rig.enable()
    crush = {"version": 1, "name": "crush", "waypoints": [
        {"name": "down", "r_m": 0.26, "z_m": 0.0, "psi_rad": 0.0, "impedance": False, "speed_mm_s": 30.0}]}
    rig.cmd("program_set", program=crush)
    rig.cmd("run")
    rig.run(8.0, until=lambda r: bool(r.trips))
    assert rig.trips and rig.trips[0].reason in ("tool_force", "cell_force")
    assert rig.snap().supervisor.trip == rig.trips[0].reason
    _assert_progress_is_the_snapshots(rig)
    assert any(e.level == "fault" for e in rig.events)
    with pytest.raises(CommandError, match="clear first"):
        rig.cmd("run")
    rig.run(0.05)
    assert np.all(rig.app._volts == 0.0)
    rig.session.clear()
    rig.cmd("clear")
    assert rig.snap().supervisor.trip == ""


def test_every_cycle_is_logged(tmp_path: Path) -> None:
    log = tmp_path / "cycles.csv"
    r = Rig(log_path=str(log), log_block_rows=50)
    try:
        r.run(0.12)
        r.enable()
        r.run(0.2)
        r.cmd("log", path=None)
    finally:
        r.close()
    data = read_log(log)
    assert data.columns == LOG_COLUMNS and len(data) == 320
    np.testing.assert_allclose(np.diff(data["t_s"]), 1e-3, atol=1e-9)
    assert data["state"][0] == 1 and data["state"][-1] == 2  # DISABLED then ENABLED
    assert data.meta["device"]["kind"] == "virtual"
