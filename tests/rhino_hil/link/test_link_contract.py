"""The typed snapshot contract (rhino_hil.loop.contract, .records): frozen, picklable, plain data both ways."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
from pathlib import Path

import pytest

from protocol import DeviceState
from rhino_hil.loop.contract import EventKind, LinkState, LoopEvent, Snapshot
from rhino_hil.teach.snapshot import AppSnapshot
from rhino_hil.testing.handlers import EchoSnapshot, HandlerSnapshot

RECORDING = Path(__file__).resolve().parents[2] / "data" / "pendant" / "enabled.json"


def recorded() -> Snapshot[AppSnapshot]:
    return Snapshot.from_dict(json.loads(RECORDING.read_text())["snapshot"], AppSnapshot)


def test_snapshot_is_frozen_picklable_and_round_trips_through_json() -> None:
    snap = recorded()
    assert isinstance(snap.handler, AppSnapshot) and snap.loop.device_state is DeviceState.ENABLED
    assert snap.loop.link is LinkState.UP and isinstance(snap.loop.joint_rad, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        snap.loop.cycles = 0  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(snap, protocol=pickle.HIGHEST_PROTOCOL)) == snap
    plain = snap.to_dict()
    assert plain["loop"]["device_state"] == "ENABLED" and plain["loop"]["link"] == "up"
    assert isinstance(plain["loop"]["joint_rad"], list) and isinstance(plain["handler"]["gains"][0], dict)
    assert Snapshot.from_dict(json.loads(json.dumps(plain)), AppSnapshot) == snap


def test_a_rigid_axis_survives_json() -> None:
    snap = recorded()
    app = snap.handler
    assert app is not None
    rigid = dataclasses.replace(app.gains[0], stiffness=math.inf)
    changed = dataclasses.replace(snap, handler=dataclasses.replace(app, gains=(rigid, *app.gains[1:])))
    back = Snapshot.from_dict(json.loads(json.dumps(changed.to_dict())), AppSnapshot)
    assert back.handler is not None and back.handler.gains[0].rigid


def test_from_dict_names_a_missing_unknown_or_mistyped_field() -> None:
    plain = recorded().to_dict()
    loop = plain["loop"]
    with pytest.raises(TypeError, match="missing field 'cycles'"):
        Snapshot.from_dict({**plain, "loop": {k: v for k, v in loop.items() if k != "cycles"}}, AppSnapshot)
    with pytest.raises(TypeError, match=r"unknown fields \['colour'\]"):
        Snapshot.from_dict({**plain, "loop": {**loop, "colour": 1}}, AppSnapshot)
    with pytest.raises(TypeError, match=r"LoopView\.cycles"):
        Snapshot.from_dict({**plain, "loop": {**loop, "cycles": "many"}}, AppSnapshot)
    with pytest.raises(TypeError, match=r"AppSnapshot\.pose"):
        Snapshot.from_dict({**plain, "handler": {**plain["handler"], "pose": {"r_m": 1.0}}}, AppSnapshot)


def test_handler_snapshots_and_events_are_typed() -> None:
    echo = EchoSnapshot("EchoHandler", 10, ("enable",), 9, 0)
    assert isinstance(echo, HandlerSnapshot) and pickle.loads(pickle.dumps(echo)) == echo
    assert echo.to_dict() == {"handler": "EchoHandler", "cycles": 10, "commands": ["enable"], "matched": 9,
                              "mismatched": 0}
    event = LoopEvent(1.0, "fault", "link", "link lost: ...", {"kind": "link_lost"}, EventKind.LINK_LOST)
    assert pickle.loads(pickle.dumps(event)) == event and event.kind == "link_lost"
    assert LoopEvent(0.0, "info", "program", "taught a").kind is EventKind.HANDLER  # a handler's own event
