"""The in-process lockstep rig for the impedance app: ``sim:`` transport, Session, ImpedanceApp.

It runs the loop's per-cycle path (read TELEMETRY -> state -> ``app.step`` -> SET_VOLTAGES)
in the test process, so every test is deterministic and needs no loop process.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rhino_hil.errors import SafetyTrip
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport
from rhino_hil.loop.contract import LinkState, LoopEvent, LoopView, RobotState, state_from_telemetry
from rhino_hil.teach.application import ImpedanceApp
from rhino_hil.teach.snapshot import AppSnapshot, Forces, Pose


class Rig:
    """A virtual Rhino in lockstep driven by an :class:`ImpedanceApp` in this process."""

    def __init__(self, scene: str = "table", seed: int = 1, **app_args: Any) -> None:
        self.transport = open_transport(f"sim:?scene={scene}&seed={seed}&lockstep=1")
        self.session = Session(self.transport)
        self.device = self.session.handshake()
        self.session.configure(1000)
        self.app = ImpedanceApp(**app_args)
        self.app.start(self.device, 1e-3)
        self.trips: list[SafetyTrip] = []
        self.events: list[LoopEvent] = []
        self.state: RobotState | None = None

    def enable(self) -> None:
        """ENABLE the device and tell the app, as the loop does."""
        self.session.enable()
        self.app.command("enable", {})

    def cmd(self, command: str, /, **args: Any) -> Any:
        """A client command."""
        return self.app.command(command, args)

    def run(self, seconds: float, until: Callable[[Rig], bool] | None = None) -> int:
        """Run cycles for ``seconds`` of device time (or until ``until(rig)``); return the cycles run."""
        n = round(seconds * 1000)
        for k in range(n):
            sample = self.session.read_telemetry(2.0)
            assert sample is not None, "no telemetry from the in-process device"
            self.state = state_from_telemetry(sample.telemetry, self.device, sample.t_s)
            try:
                volts = self.app.step(self.state)
            except SafetyTrip as exc:
                self.trips.append(exc)
                volts = np.zeros(self.device.n_motors)
                self.session.send_voltages(self.state.telemetry_seq, volts)
                self.session.stop()
                continue
            self.session.send_voltages(self.state.telemetry_seq, volts)
            self.events.extend(self.app.drain_events())
            if until is not None and until(self):
                return k + 1
        return n

    def snap(self) -> AppSnapshot:
        """The app's snapshot."""
        return self.app.snapshot()

    def pose(self) -> Pose:
        """The tool pose in the app's snapshot (after at least one cycle)."""
        pose = self.snap().pose
        assert pose is not None, "no cycle run yet"
        return pose

    def forces(self) -> Forces:
        """The forces in the app's snapshot (after at least one cycle)."""
        forces = self.snap().forces
        assert forces is not None, "no cycle run yet"
        return forces

    def loop_view(self) -> LoopView:
        """What the loop would ship beside the app's snapshot for the latest cycle."""
        assert self.state is not None, "no cycle run yet"
        return LoopView.from_state(self.state, taken_s=0.0, link=LinkState.UP, heartbeat_age_s=0.0, cycles=0)

    def texts(self) -> list[str]:
        """Texts of the events so far."""
        return [e.text for e in self.events]

    def close(self) -> None:
        """Close the log and the device."""
        self.app.close()
        self.transport.close()


