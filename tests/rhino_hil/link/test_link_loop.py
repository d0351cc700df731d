"""LoopClient end to end: lockstep echo, safety trip, link loss, reconnection, host death."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from typing import Any

import pytest
from linkpeer import DeviceProcess

from protocol import DeviceState, Fault
from rhino_hil.errors import NakError, RhinoHilError
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport
from rhino_hil.loop import LoopClient
from rhino_hil.loop.contract import EventKind, LinkState, LoopEvent, LoopView
from rhino_hil.testing.handlers import EchoSnapshot

LINK_LOSS_BOUND_S = 0.020
"""SPEC 6.4 and the issue: the loss is reported within 20 ms."""
SCHEDULING_SLACK_S = 0.015
"""Allowance for the loop process being woken late on a shared 2-core machine."""


def wait_until(cond: Callable[[], Any], timeout_s: float = 5.0, what: str = "condition") -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.005)
    raise AssertionError(f"timed out waiting for {what}")


class EventLog:
    def __init__(self, client: LoopClient) -> None:
        self.client = client
        self.seen: list[LoopEvent] = []

    def find(self, kind: str, after_s: float = 0.0) -> LoopEvent | None:
        self.seen += self.client.events()
        want = EventKind(kind)
        found = next((e for e in self.seen if e.kind is want and host_s(e) >= after_s), None)
        assert found is None or found.data["kind"] == kind  # the plain-data word DESIGN section 3 documents
        return found

    def wait(self, kind: str, after_s: float = 0.0, timeout_s: float = 5.0) -> LoopEvent:
        event: LoopEvent = wait_until(lambda: self.find(kind, after_s), timeout_s, f"event {kind}")
        return event


def host_s(event: LoopEvent) -> float:
    """Host monotonic time of a loop event (``t_s`` is device time, like the handler's events)."""
    return float(event.data["host_s"])


def loop_view(client: LoopClient) -> LoopView | None:
    snap = client.snapshot()
    return snap.loop if snap else None


def device_state(client: LoopClient) -> str:
    """The device state in the latest loop view (``ENABLED`` ...), "" before the first."""
    view = loop_view(client)
    return view.device_state.name if view is not None else ""


def view_after(client: LoopClient, t_s: float) -> LoopView:
    """The first snapshot taken after ``t_s`` with the link up."""
    view: LoopView = wait_until(
        lambda: (v := loop_view(client)) is not None and v.taken_s > t_s and v.link is LinkState.UP and v,
        what="a new view",
    )
    return view


def stream(c: LoopClient, cycles: int = 50, attempts: int = 4) -> None:
    """Enable and wait for ``cycles`` enabled cycles.

    On this shared machine a real-time device process can be left unscheduled for
    more than 20 ms, which the host rightly treats as a lost link (and then never
    re-enables on its own): enable again in that case.
    """
    for _ in range(attempts):
        try:
            c.enable()
            start = c.stats()["enabled_cycles"]
            wait_until(lambda: c.stats()["enabled_cycles"] > start + cycles, 1.5, "streaming")  # noqa: B023
            if device_state(c) == "ENABLED" and c.stats()["link"] == "up":
                return
        except (RhinoHilError, AssertionError):
            time.sleep(0.1)
    raise AssertionError(f"could not stream {cycles} enabled cycles in {attempts} attempts")


def test_lockstep_echo_end_to_end() -> None:
    with LoopClient("spawn:?scene=free&lockstep=1", handler="rhino_hil.handlers:EchoHandler", rate_hz=500) as c:
        assert c.device.lockstep and c.device.n_motors == 6
        assert c.enable() == {"handler": "EchoHandler", "command": "enable"}  # forwarded after the ACK
        snap = wait_until(
            lambda: (s := c.snapshot()) and isinstance(s.handler, EchoSnapshot) and s.handler.matched >= 300 and s,
            what="300 checks",
        )
        stats = c.stats()
        assert snap.handler.mismatched == 0  # every command answered its own telemetry, in order
        assert (stats["late"], stats["missed"], stats["host_late"] >= 0, stats["rejected_total"]) == (0, 0, True, 0)
        assert stats["commands"] >= stats["enabled_cycles"] - 1 and stats["naks"] == {}
        assert snap.loop.link is LinkState.UP and snap.loop.device_state is DeviceState.ENABLED
        assert c.command("info").handler == "EchoHandler"
        c.stop()
        wait_until(lambda: device_state(c) == "STOPPED", what="STOPPED")
        with pytest.raises(NakError, match="BAD_STATE"):
            c.enable()  # the stop latches
        c.clear()
        wait_until(lambda: device_state(c) == "DISABLED", what="DISABLED")
        forwarded = [name for name in c.command("info").commands if name != "info"]
        assert forwarded[-3:] == ["enable", "stop", "clear"]  # the refused ENABLE was not forwarded


def test_a_holding_loop_stands_device_time_still_keeps_the_link_and_goes_on_when_told() -> None:
    """LoopClient(hold_at_s=0): no cycle until run_until; a 1.5 s hold (past the device's 1 s streaming pause and
    the host's 250 ms lockstep link timeout) loses nothing; commands land while device time stands still."""
    with LoopClient("spawn:?scene=free&lockstep=1", handler="rhino_hil.handlers:EchoHandler", rate_hz=1000,
                    hold_at_s=0.0) as c:
        assert c.holds
        snap = c.run_until(0.2)
        assert snap is not None and 0.198 <= snap.loop.t_s < 0.2  # the last cycle answered before the hold
        time.sleep(1.5)
        again = c.snapshot()
        assert again is not None and again.loop.t_s == snap.loop.t_s  # device time stood still
        assert c.enable() == {"handler": "EchoHandler", "command": "enable"}  # answered while held
        later = c.run_until(0.5)
        assert later is not None and 0.498 <= later.loop.t_s < 0.5 and later.loop.device_state is DeviceState.ENABLED
        assert c.run_until(None) is None  # on for good
        wait_until(lambda: (s := c.snapshot()) is not None and s.loop.t_s > 0.6, what="device time past 0.6 s")
        stats = c.stats()
        assert stats["link_losses"] == 0 and stats["reconnects"] == 0 and stats["missed"] == 0


def test_a_safety_trip_stops_the_device_and_is_reported() -> None:
    args = {"volts": 0.5, "trip_after_cycles": 40}
    with LoopClient("spawn:?scene=free&lockstep=1", "rhino_hil.handlers:ConstantHandler", 500, args,
                    hold_at_s=0.0) as c:  # held: the ENABLE lands before cycle 40 however slow the client is
        log = EventLog(c)
        c.enable()
        c.run_until(None)
        trip = log.wait("safety_trip")
        assert trip.level == "fault" and trip.data["reason"] == "test_trip"
        wait_until(lambda: device_state(c) == "STOPPED", what="STOPPED after the trip")
        view = loop_view(c)
        assert view is not None and view.tripped == "test_trip" and view.applied_v == (0.0,) * 6
        c.clear()
        wait_until(lambda: (v := loop_view(c)) is not None and v.tripped == "", what="trip cleared")


def test_a_handler_exception_is_a_trip_not_a_dead_loop() -> None:
    # held at the first TELEMETRY: the ENABLE lands before the handler's 25th cycle however slow the client is
    with LoopClient("spawn:?scene=free&lockstep=1", "linkpeer:BrokenHandler", 500, {"fail_on": 25},
                    hold_at_s=0.0) as c:
        log = EventLog(c)
        c.enable()
        c.run_until(None)
        trip = log.wait("safety_trip")
        assert trip.data["reason"] == "handler_error" and "division by zero" in trip.text
        wait_until(lambda: device_state(c) == "STOPPED", what="STOPPED")
        cycles = c.stats()["cycles"]
        wait_until(lambda: c.stats()["cycles"] > cycles + 20, what="the loop running on")  # still answering
        assert c.stats()["handler_errors"] == 1


def _device_pid(c: LoopClient) -> int:
    pid = c.stats()["transport"]["pid"]
    assert isinstance(pid, int)
    return pid


def test_killed_then_frozen_device_link_loss_restart_and_watchdog() -> None:
    with LoopClient("spawn:?scene=free", "rhino_hil.handlers:ConstantHandler", 500, {"volts": 0.3}) as c:
        log = EventLog(c)
        stream(c)
        # 1. Killed mid-stream: the pty hangs up; reported at once, the process is restarted.
        old_pid = _device_pid(c)
        t_kill = time.monotonic()
        os.kill(old_pid, signal.SIGKILL)
        lost = log.wait("link_lost", after_s=t_kill)
        assert lost.data["t_detect_s"] - t_kill <= LINK_LOSS_BOUND_S + SCHEDULING_SLACK_S
        restarted = log.wait("device_restarted", after_s=t_kill, timeout_s=20.0)
        back = log.wait("reconnected", after_s=host_s(restarted))
        assert _device_pid(c) != old_pid
        # A fresh device, and never enabled behind the user's back:
        assert view_after(c, host_s(back)).device_state is DeviceState.DISABLED
        # 2. Frozen mid-stream: the line stays open, only the 20 ms timeout can tell.
        stream(c)
        pid = _device_pid(c)
        t_stop = time.monotonic()
        os.kill(pid, signal.SIGSTOP)
        try:
            lost = log.wait("link_lost", after_s=t_stop)
            frozen = c.stats()["commands"]
            time.sleep(0.15)
            assert c.stats()["commands"] == frozen  # commanding stopped
            assert lost.data["gap_s"] <= LINK_LOSS_BOUND_S + SCHEDULING_SLACK_S
            assert lost.data["t_detect_s"] - t_stop <= LINK_LOSS_BOUND_S + SCHEDULING_SLACK_S
        finally:
            os.kill(pid, signal.SIGCONT)
        back = log.wait("reconnected", after_s=t_stop)
        # The device ran on while frozen: its watchdog saw no commands and latched the fault.
        assert back.data["state"] == int(DeviceState.FAULTED) and back.data["fault"] == int(Fault.WATCHDOG)
        log.wait("device_latched", after_s=t_stop)
        with pytest.raises(NakError, match="BAD_STATE"):
            c.enable()  # the user must clear first
        c.clear()
        stream(c)
        wait_until(lambda: (v := loop_view(c)) is not None and v.applied_v == (0.3,) * 6, what="commanding again")


def test_serial_path_reconnects_and_a_killed_host_leaves_the_device_zeroed(tmp_path: Any) -> None:
    link = os.path.join(str(tmp_path), "rhino")
    dev = DeviceProcess(link)
    c = LoopClient(link, "rhino_hil.handlers:ConstantHandler", 500, {"volts": 1.0})
    try:
        log = EventLog(c)
        stream(c)
        # The board is unplugged: its path disappears until it comes back.
        t_kill = time.monotonic()
        dev.kill()
        log.wait("link_lost", after_s=t_kill)
        frozen = c.stats()["commands"]
        time.sleep(0.15)
        assert c.stats()["commands"] == frozen and c.stats()["link"] == "lost"
        dev = DeviceProcess(link)
        back = log.wait("reconnected", after_s=t_kill, timeout_s=10.0)
        assert view_after(c, host_s(back)).device_state is DeviceState.DISABLED
        # The host dies mid-stream: the device's watchdog zeroes the outputs.
        stream(c)
        wait_until(lambda: (v := loop_view(c)) is not None and v.applied_v == (1.0,) * 6, what="1 V applied")
        os.kill(c.pid or 0, signal.SIGKILL)
        time.sleep(0.2)  # several watchdog periods (50 ms)
        with Session(open_transport(link)) as s:
            s.handshake()
            sample = wait_until(lambda: s.read_telemetry(0.2), what="telemetry")
            tlm = sample.telemetry
        assert (tlm.state, tlm.fault, tlm.applied_mv) == (int(DeviceState.FAULTED), int(Fault.WATCHDOG), (0,) * 6)
    finally:
        c.close()
        dev.close()
