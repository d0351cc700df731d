"""Screenshots of the arm view for other scenes and a real board (pytest-textual-snapshot).

Replayed from the recorded lockstep snapshot of ``test_pendant_snapshots`` (same ReplayClient,
same 160 x 50 terminal); only what the pendant knows of the device's surroundings changes:
the scene named in its ``spawn:`` URL, or none for a real board.
"""

from __future__ import annotations

from typing import Any

from test_pendant_snapshots import SIZE, ReplayClient, load, settle_then

from protocol import DeviceKind
from rhino_hil.pendant.app import PendantApp
from rhino_hil.pendant.arm_view import ArmView


def replay_app(url: str, kind: DeviceKind) -> PendantApp:
    rec = load("enabled.json") | {"url": url, "device_kind": int(kind)}
    client = ReplayClient(rec)
    return PendantApp(url, client=client, clock=client.now_s)


def test_arm_view_wall_scene(snap_compare: Any) -> None:
    app = replay_app("spawn:?scene=wall&seed=1&lockstep=1", DeviceKind.VIRTUAL)
    shows_wall = settle_then(extra=lambda a: "surfaces (nominal): wall" in a.query_one("#arm-jog", ArmView).plain)
    assert snap_compare(app, terminal_size=SIZE, run_before=shows_wall)


def test_arm_view_real_board_draws_no_surfaces(snap_compare: Any) -> None:
    app = replay_app("/dev/ttyUSB0", DeviceKind.BOARD)
    says_so = settle_then(extra=lambda a: "real device: surroundings unknown" in a.query_one("#arm-jog", ArmView).plain)
    assert snap_compare(app, terminal_size=SIZE, run_before=says_so)
