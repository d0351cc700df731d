"""The arm view and the live plots follow a real spawned lockstep virtual Rhino (Textual Pilot)."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from conftest import LOCKSTEP_URL, host, keys, loop_view, pose, run_async, until
from textual.widgets import Button, Input

from rhino_hil.loop import LoopClient
from rhino_hil.pendant.app import PendantApp
from rhino_hil.pendant.arm_view import ArmView
from rhino_hil.pendant.device_picker import DevicePicker, list_serial_ports
from rhino_hil.pendant.plots import LivePlots

SIZE = (160, 50)


@pytest.fixture
def client(loop_client: LoopClient) -> Iterator[LoopClient]:
    """The shared loop client, disabled and cleared."""
    loop_client.clear()
    loop_client.disable()
    loop_client.command("abort")
    yield loop_client


@run_async
async def test_arm_view_and_plots_follow_the_device(client: LoopClient) -> None:
    app = PendantApp(LOCKSTEP_URL, client=client)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: app.link.state == "connected", what="connected")
        arm = app.query_one("#arm-jog", ArmView)
        await until(pilot, lambda: arm.renders > 0, what="arm view drawn")
        # a spawned virtual device: the table scene's surface is known and named
        assert [s.name for s in arm.surfaces] == ["table"]
        assert "scene surfaces (nominal): table" in arm.plain
        first = arm.drawn_joint_rad
        assert first[:3] == pytest.approx(loop_view(client).joint_rad[:3], abs=0.02)
        # jog the radius out: the arm view redraws with the new joints, its pen readout follows
        await keys(pilot, "f2")
        await until(pilot, lambda: loop_view(client).device_state.name == "ENABLED", what="enabled")
        r0 = pose(client).r_m
        await keys(pilot, "q", "q", "q")  # three small radius steps out
        await until(pilot, lambda: pose(client).r_m - r0 > 0.002, what="r moved out")
        await until(pilot, lambda: arm.drawn_joint_rad != first, what="arm redrawn")
        await until(
            pilot,
            lambda: f"pen r {pose(client).r_m * 1000:5.0f}" in arm.plain,
            what="pen readout matches the host pose",
        )
        # the plots sample device time at every poll and draw on the Monitor tab
        await keys(pilot, "4")
        plots = app.query_one(LivePlots)
        await until(pilot, lambda: plots.renders > 0 and len(plots.samples) > 10, what="plots drawn")
        ts = [s.t_s for s in plots.samples]
        assert ts == sorted(ts) and ts[-1] > ts[0]
        last = plots.samples[-1]
        limit_g = host(client).supervisor.force_limit_g
        assert last.force_limit_g == pytest.approx(limit_g)
        assert f"limit {limit_g:.0f}" in plots.plain
        assert "force [g]" in plots.plain and "z [mm]" in plots.plain and "applied [V]" in plots.plain
        assert math.isfinite(last.z_ref_mm) and abs(last.z_mm - pose(client).z_m * 1e3) < 5.0
        await keys(pilot, "f3")


@run_async
async def test_device_picker_connects_to_another_device_without_restarting(client: LoopClient) -> None:
    app = PendantApp(LOCKSTEP_URL, client=client)
    new_url = "spawn:?scene=wall&seed=2&lockstep=1"
    async with app.run_test(size=SIZE) as pilot:
        try:
            await until(pilot, lambda: app.link.state == "connected", what="connected")
            await keys(pilot, "5")
            picker = app.query_one(DevicePicker)
            assert picker.rescan() == len(list_serial_ports())
            app.query_one("#port-url", Input).value = new_url
            app.query_one("#port-connect", Button).press()
            await until(
                pilot,
                lambda: app.url == new_url and app.device is not None and app.link.state == "connected",
                timeout_s=30.0,
                what="connected to the new device",
            )
            assert app.client is not client and app.scene == "wall"
            # the old client (the caller's) is left running; the arm view now draws the wall
            assert client.snapshot() is not None
            await keys(pilot, "1")
            arm = app.query_one("#arm-jog", ArmView)
            await until(pilot, lambda: "surfaces (nominal): wall" in arm.plain, what="wall drawn")
        finally:
            app.shutdown()
