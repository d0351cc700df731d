"""Screenshots of the pendant's main screens (pytest-textual-snapshot), deterministic by construction.

The pendant renders snapshots recorded from the lockstep virtual Rhino with seed 1
(``record_snapshots.py``), replayed by :class:`ReplayClient`: each poll sees the
same state with the telemetry sequence advanced by 40 cycles per 40 ms of a
simulated clock, so the status bar shows a steady 1000 Hz and a fixed heartbeat.
The terminal is 160 x 50.  ``test_pendant_pilot.test_recorded_keys_match_a_live_snapshot``
keeps the recordings honest when the impedance app's snapshot changes.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import keys as press
from conftest import until
from textual.pilot import Pilot

from protocol import DeviceKind
from rhino_hil.device import DeviceDescription
from rhino_hil.loop.contract import EventKind, LoopEvent, Snapshot
from rhino_hil.pendant.app import PendantApp
from rhino_hil.pendant.screens import ConfirmResetScreen
from rhino_hil.teach.snapshot import AppSnapshot

DATA = Path(__file__).resolve().parents[2] / "data" / "pendant"
SIZE = (160, 50)
CYCLES_PER_POLL = 40
POLL_S = 0.04


def load(name: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((DATA / name).read_text())
    return data


def description(d: dict[str, Any], kind: int) -> DeviceDescription:
    """A DeviceDescription from ``DeviceDescription.to_dict()``."""
    return DeviceDescription(
        kind=DeviceKind(kind),
        lockstep=bool(d["lockstep"]),
        firmware=tuple(int(x) for x in d["firmware"].split(".")),  # type: ignore[arg-type]
        serial=d["serial"],
        proto_version=tuple(int(x) for x in d["protocol"].split(".")),  # type: ignore[arg-type]
        joint_names=tuple(j["name"] for j in d["joints"]),
        counts_per_rad=np.array([j["counts_per_rad"] for j in d["joints"]]),
        cell_names=tuple(c["name"] for c in d["cells"]),
        counts_per_gram=np.array([c["counts_per_gram"] for c in d["cells"]]),
        cell_range_g=np.array([c["range_g"] for c in d["cells"]]),
        rates_hz=tuple(d["rates_hz"]),
        voltage_limit_mv=d["voltage_limit_mv"],
        watchdog_default_ms=d["watchdog_default_ms"],
    )


class ReplayClient:
    """Plays one recorded snapshot back as if the loop kept running; records the commands sent."""

    def __init__(self, recording: dict[str, Any]) -> None:
        self.recording = recording
        self.device = description(recording["device"], recording["device_kind"])
        self.base: Snapshot[AppSnapshot] = Snapshot.from_dict(recording["snapshot"], AppSnapshot)
        self.polls = 0
        self.sent: list[tuple[str, dict[str, Any]]] = []
        self._events = [LoopEvent(**(e | {"kind": EventKind(e["kind"])})) for e in recording["events"]]

    def now_s(self) -> float:
        """The simulated clock: 4 ms after the loop takes the snapshot the next poll reads."""
        return self.base.loop.taken_s + (self.polls + 1) * POLL_S + 0.004

    def snapshot(self) -> Snapshot[AppSnapshot]:
        self.polls += 1
        loop = dataclasses.replace(
            self.base.loop,
            telemetry_seq=self.base.loop.telemetry_seq + CYCLES_PER_POLL * self.polls,
            taken_s=self.base.loop.taken_s + self.polls * POLL_S,
        )
        return dataclasses.replace(self.base, loop=loop)

    def events(self) -> list[LoopEvent]:
        out, self._events = self._events, []
        return out

    def command(self, name: str, /, **args: Any) -> Any:
        self.sent.append((name, args))
        return self.recording["program"] if name == "program_get" else None

    def enable(self) -> None:
        self.sent.append(("enable", {}))

    def disable(self) -> None:
        self.sent.append(("disable", {}))

    def stop(self) -> None:
        self.sent.append(("stop", {}))

    def clear(self) -> None:
        self.sent.append(("clear", {}))

    def stats(self) -> dict[str, Any]:
        return {}

    def close(self) -> None:
        pass


def make_app(recording: str) -> tuple[PendantApp, ReplayClient]:
    rec = load(recording)
    client = ReplayClient(rec)
    app = PendantApp(rec["url"], client=client, clock=client.now_s)  # type: ignore[arg-type]
    return app, client


def settle_then(
    *keys: str, extra: Callable[[PendantApp], bool] | None = None
) -> Callable[[Pilot[Any]], Awaitable[None]]:
    """run_before: wait until the program table and a few polls have arrived, press ``keys``."""

    async def run_before(pilot: Pilot[Any]) -> None:
        app: Any = pilot.app
        await until(pilot, lambda: app.polls >= 4 and app._program.program is not None, what="replay settled")
        await press(pilot, *keys)
        if extra is not None:
            await until(pilot, lambda: extra(app), what="screen ready")
        polls = app.polls
        await until(pilot, lambda: app.polls >= polls + 3, what="more polls")
        await pilot.pause(0.05)

    return run_before


@pytest.mark.parametrize(
    ("screen", "keys", "extra"),
    [
        ("jog", ("m", "n"), None),
        ("compliance", ("2",), lambda app: "not checked" not in app._compliance.robust_text),
        ("program", ("3",), None),
        ("monitor", ("4",), None),
        ("device", ("5",), None),
    ],
)
def test_main_screens(snap_compare: Any, screen: str, keys: tuple[str, ...], extra: Any) -> None:
    app, _ = make_app("enabled.json")
    assert snap_compare(app, terminal_size=SIZE, run_before=settle_then(*keys, extra=extra))


def test_reset_confirmation_after_stop(snap_compare: Any) -> None:
    app, client = make_app("stopped.json")
    ready = settle_then("f4", extra=lambda a: isinstance(a.screen, ConfirmResetScreen))
    assert snap_compare(app, terminal_size=SIZE, run_before=ready)
    assert ("clear", {}) not in client.sent  # the dialog alone clears nothing
