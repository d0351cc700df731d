"""The pendant driven by key presses and clicks (Textual Pilot) on a real loop and a lockstep virtual Rhino.

Every test checks the effect where it lands: on the host (the impedance app's
snapshot, ``snap.handler``) and on the device (the state its TELEMETRY reports, ``snap.loop``).
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import psutil
import pytest
from conftest import LOCKSTEP_URL, host, keys, loop_view, pose, run_async, until
from textual.pilot import Pilot
from textual.widgets import Button, Checkbox, DataTable, Input, Select

from rhino_hil.loop import LoopClient
from rhino_hil.loop.contract import Snapshot
from rhino_hil.pendant.app import PendantApp
from rhino_hil.pendant.bridge import spawn_params
from rhino_hil.pendant.program_pane import WaypointEditScreen
from rhino_hil.pendant.screens import ConfirmResetScreen
from rhino_hil.teach.program import load_program
from rhino_hil.teach.snapshot import AppSnapshot

SIZE = (160, 50)
DATA = Path(__file__).resolve().parents[2] / "data" / "pendant"


@pytest.fixture
def client(loop_client: LoopClient) -> Iterator[LoopClient]:
    """The shared loop client, disabled and cleared before each test."""
    loop_client.clear()
    loop_client.disable()
    loop_client.command("abort")
    yield loop_client


async def settled(pilot: Pilot[Any], client: LoopClient, axis: str, quiet_s: float = 0.4) -> float:
    """Wait until the pose coordinate ``axis`` has not changed for ``quiet_s``; return it."""
    value = getattr(pose(client), f"{axis}_m")
    for _ in range(100):
        await asyncio.sleep(quiet_s)
        now = getattr(pose(client), f"{axis}_m")
        if now == value:
            return float(now)
        value = now
    raise AssertionError(f"{axis} never settled")


def device_state(client: LoopClient) -> str:
    return loop_view(client).device_state.name.lower()


@run_async
async def test_enable_step_jog_stop_and_deliberate_reset(client: LoopClient) -> None:
    app = PendantApp(LOCKSTEP_URL, client=client)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: app.link.state == "connected", what="connected")
        await keys(pilot, "f2")
        await until(pilot, lambda: device_state(client) == "enabled",
                    what="enabled on host and device")
        await keys(pilot, "m")  # step mode
        await until(pilot, lambda: app.jog_mode.value == "step", what="step mode")
        r0 = pose(client).r_m
        await keys(pilot, "q")  # radius + one small increment (1 mm)
        await until(pilot, lambda: pose(client).r_m - r0 > 0.0004, what="r + 1 mm")
        dr = await settled(pilot, client, "r") - r0
        # the tool-point resolution is one encoder count, 0.2286 m / 500.4 = 0.46 mm, and the gears' backlash
        # (issue 13's physics: 0.004 rad per joint, read on the motor side) adds up to 0.9 mm at the pen
        assert 0.0004 < dr < 0.0025, f"small step moved r by {dr * 1e3:.2f} mm"
        z0 = pose(client).z_m
        await keys(pilot, "n", "s")  # medium increment (5 mm), height -
        await until(pilot, lambda: z0 - pose(client).z_m > 0.003, what="z - 5 mm")
        dz = await settled(pilot, client, "z") - z0
        assert -0.0065 < dz < -0.0035, f"medium step moved z by {dz * 1e3:.2f} mm"
        assert host(client).jog.step == "medium"

        await pilot.press("space")  # STOP through Pilot: priority binding, whatever has focus
        await until(pilot, lambda: device_state(client) == "stopped", what="device STOPPED")
        await until(pilot, lambda: "STOPPED" in app._status.plain, what="STOPPED on the status bar")
        await keys(pilot, "f2")  # enable is refused while latched
        await asyncio.sleep(0.3)
        assert device_state(client) == "stopped"

        await keys(pilot, "f4")  # reset asks first
        await until(pilot, lambda: isinstance(app.screen, ConfirmResetScreen), what="confirm dialog")
        await keys(pilot, "space")  # the stop key still works inside the dialog
        await keys(pilot, "n")  # keep stopped
        await until(pilot, lambda: not isinstance(app.screen, ConfirmResetScreen), what="dialog closed")
        await asyncio.sleep(0.2)
        assert device_state(client) == "stopped"
        await keys(pilot, "f4")
        await until(pilot, lambda: isinstance(app.screen, ConfirmResetScreen), what="confirm dialog")
        await keys(pilot, "y")
        await until(pilot, lambda: device_state(client) == "disabled", what="cleared to DISABLED")
        await until(pilot, lambda: "DISABLED" in app._status.plain, what="DISABLED on the status bar")


@run_async
async def test_presets_gains_compliant_axes_and_robustness_line(client: LoopClient) -> None:
    app = PendantApp(LOCKSTEP_URL, client=client)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: app.link.state == "connected", what="connected")
        await keys(pilot, "2")
        await until(pilot, lambda: app.active_tab == "compliance", what="compliance tab")
        app.query_one("#preset-writing", Button).press()
        await until(pilot, lambda: host(client).preset == "writing", what="writing preset on the host")
        assert host(client).gains_of("z").stiffness == pytest.approx(20.0)
        assert host(client).compliant_axes == ("r", "z", "psi")
        await until(pilot, lambda: "robustness: " in app._compliance.robust_text and "not checked" not in
                    app._compliance.robust_text, what="robustness verdict")
        assert "K_E = 10000 N/m" in app._compliance.robust_text
        box = app._compliance.query_one("#gain-1-stiffness", Input)
        await until(pilot, lambda: box.value == "20", what="z stiffness shown")
        box.value = "35"
        app.query_one("#gains-apply", Button).press()
        await until(pilot, lambda: host(client).gains_of("z").stiffness == pytest.approx(35.0), what="K_z = 35")
        assert host(client).preset == ""
        check = app._compliance.query_one("#gain-0-compliant", Checkbox)
        await until(pilot, lambda: check.value, what="r shown compliant")
        check.focus()  # as a click would; the pane never overwrites the focused box from the host
        await keys(pilot, "enter")  # untick r (space would be STOP): only z and psi stay compliant
        await until(pilot, lambda: host(client).compliant_axes == ("z", "psi"), what="r made rigid")
        app.query_one("#preset-stiff", Button).press()
        await until(pilot, lambda: host(client).preset == "stiff", what="stiff preset")
        impedance = host(client).impedance
        await keys(pilot, "f5")
        await until(pilot, lambda: host(client).impedance is not impedance, what="impedance toggled")
        app.query_one("#stop", Button).press()  # the STOP button latches like the key
        await until(pilot, lambda: device_state(client) == "stopped", what="STOP button")


@run_async
async def test_teach_reorder_save_load_goto(client: LoopClient, tmp_path: Path) -> None:
    client.command("program_set", program=None)
    app = PendantApp(LOCKSTEP_URL, client=client)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: app.link.state == "connected", what="connected")
        await keys(pilot, "f2")
        await until(pilot, lambda: device_state(client) == "enabled", what="enabled")
        await keys(pilot, "m", "n")  # step mode, medium increments (5 mm)
        await keys(pilot, "3")
        app._program.query_one("#wp-name", Input).value = "home"
        await keys(pilot, "f7")
        table = app._program.query_one("#wp-table", DataTable)
        await until(pilot, lambda: table.row_count == 1, what="one waypoint")
        pose_home = pose(client)
        await keys(pilot, "1", "q")  # jog radius +5 mm
        await until(pilot, lambda: pose(client).r_m > pose_home.r_m + 0.0035, what="moved out")
        await keys(pilot, "3")
        app._program.query_one("#wp-name", Input).value = "out"
        await keys(pilot, "f7")
        await until(pilot, lambda: table.row_count == 2, what="two waypoints")
        names = [wp["name"] for wp in client.command("program_get")["waypoints"]]
        assert names == ["home", "out"]

        table.move_cursor(row=1)
        app.query_one("#wp-up", Button).press()
        await until(pilot, lambda: [w["name"] for w in client.command("program_get")["waypoints"]] == ["out", "home"],
                    what="reordered on the host")
        path = tmp_path / "taught.toml"
        app._program.query_one("#prog-path", Input).value = str(path)
        app.query_one("#prog-save", Button).press()
        await until(pilot, path.exists, what="program saved")
        assert [wp.name for wp in load_program(path).waypoints] == ["out", "home"]

        table.move_cursor(row=0)
        app.query_one("#wp-delete", Button).press()
        await until(pilot, lambda: table.row_count == 1, what="deleted")
        app.query_one("#prog-load", Button).press()
        await until(pilot, lambda: table.row_count == 2, what="loaded back")

        table.move_cursor(row=1)  # "home"
        app.query_one("#wp-goto", Button).press()
        home_r = load_program(path).waypoints[1].pose[0]
        await until(pilot, lambda: abs(pose(client).r_m - home_r) < 1e-3, timeout_s=30, what="went home")
        assert loop_view(client).device_state.name.lower() == "enabled"

        # edit: the dialog changes the segment speed of "out"
        table.move_cursor(row=0)
        app.query_one("#wp-edit", Button).press()
        await until(pilot, lambda: isinstance(app.screen, WaypointEditScreen) and bool(app.screen.query("#ed-ok")),
                    what="edit dialog")
        app.screen.query_one("#ed-speed", Input).value = "35"
        app.screen.query_one("#ed-ok", Button).press()
        await until(pilot, lambda: client.command("program_get")["waypoints"][0]["speed_mm_s"] == 35.0,
                    what="edited speed on the host")

        # run, pause, abort
        app.query_one("#pb-run", Button).press()
        await until(pilot, lambda: host(client).playback.state in ("running", "done"), what="running")
        app.query_one("#pb-pause", Button).press()
        await until(pilot, lambda: host(client).playback.state in ("pausing", "paused", "done"), what="paused")
        app.query_one("#pb-abort", Button).press()
        await until(pilot, lambda: host(client).playback.state in ("aborted", "idle", "done"), what="aborted")
        await until(pilot, lambda: "playback" in app._program.query_one("#pb-status").plain, what="playback line")


def _tree(pid: int) -> list[psutil.Process]:
    proc = psutil.Process(pid)
    return [proc, *proc.children(recursive=True)]


def _gone(procs: list[psutil.Process]) -> bool:
    return not any(p.is_running() and p.status() != psutil.STATUS_ZOMBIE for p in procs)


@run_async
async def test_scene_picker_restarts_the_spawned_device_and_quit_stops_it() -> None:
    app = PendantApp(LOCKSTEP_URL, LoopClient)  # the pendant opens (and owns) its client
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: app.client is not None and app.link.state == "connected", timeout_s=40,
                    what="first device")
        assert app.is_virtual and app.scene == "table"
        first = _tree(app.client.pid)  # type: ignore[union-attr]
        assert len(first) >= 2, "expected the loop process and the virtual Rhino below it"
        await keys(pilot, "5")
        app.query_one("#scene-select", Select).value = "pad"
        app.query_one("#scene-restart", Button).press()
        await until(pilot, lambda: app.scene == "pad" and app.client is not None and app.link.state == "connected",
                    timeout_s=40, what="restarted on the pad scene")
        await until(pilot, lambda: _gone(first), what="the first device and loop gone")
        assert spawn_params(app.url) == {"scene": "pad", "seed": "1", "lockstep": "1"}
        second = _tree(app.client.pid)  # type: ignore[union-attr]
        await app.action_quit()
    deadline = time.monotonic() + 15.0
    while not _gone(second) and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
    assert _gone(second), "quitting the pendant left its loop or device running"


def _fields(plain: Any) -> Any:
    """The field structure of a record's plain form: nested names, no values (a list by its first item)."""
    if isinstance(plain, dict):
        return {k: _fields(v) for k, v in plain.items()}
    if isinstance(plain, list) and plain and isinstance(plain[0], dict):
        return [_fields(plain[0])]
    return None


def test_recorded_fields_match_a_live_snapshot(client: LoopClient) -> None:
    deadline = time.monotonic() + 10.0
    while (live := client.snapshot()) is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert live is not None, "no snapshot from the live loop within 10 s"
    assert isinstance(live.handler, AppSnapshot)
    recorded = json.loads((DATA / "enabled.json").read_text())["snapshot"]
    # every field, nested records included, is in the recording and nothing else: re-run record_snapshots.py
    assert _fields(live.to_dict()) == _fields(recorded), "re-run record_snapshots.py: the snapshot's fields changed"
    replayed: Snapshot[AppSnapshot] = Snapshot.from_dict(recorded, AppSnapshot)  # rebuilds into today's types
    assert type(replayed.loop) is type(live.loop) and type(replayed.handler) is type(live.handler)
