"""Display values from snapshots (rhino_hil.pendant.view) and URL helpers (bridge)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from protocol import DeviceState
from rhino_hil.loop.contract import LinkState, Snapshot
from rhino_hil.pendant.bridge import is_spawn_url, spawn_params, spawn_url, with_params
from rhino_hil.pendant.view import FORCE_WARN_FRACTION, LinkMonitor, SnapshotView, limit_flags
from rhino_hil.teach.snapshot import AppSnapshot
from rhino_hil.vocabulary import G_TO_N

DATA = Path(__file__).resolve().parents[2] / "data" / "pendant"


def recorded() -> Snapshot[AppSnapshot]:
    """The recorded snapshot of the enabled arm (tests/data/pendant/enabled.json)."""
    return Snapshot.from_dict(json.loads((DATA / "enabled.json").read_text())["snapshot"], AppSnapshot)


def with_forces(snap: Snapshot[AppSnapshot], tool_n: tuple[float, float, float], limit_n: float) -> SnapshotView:
    """``snap`` with the host's tool force ``tool_n`` (gripper frame, N) and force limit ``limit_n``."""
    app = snap.handler
    assert app is not None and app.forces is not None
    mag = math.sqrt(sum(v * v for v in tool_n))
    forces = dataclasses.replace(app.forces, tool_gripper_n=tool_n, magnitude_n=mag, magnitude_g=mag / G_TO_N)
    sup = dataclasses.replace(app.supervisor, force_limit_n=limit_n)
    return SnapshotView(dataclasses.replace(snap, handler=dataclasses.replace(app, forces=forces, supervisor=sup)))


def test_link_monitor_rate_heartbeat_and_states() -> None:
    mon = LinkMonitor()
    assert mon.update(None, 0.0).state == "connecting"
    # 1 kHz telemetry polled at 25 Hz: 40 cycles per poll
    status = None
    for i in range(50):
        status = mon.update(40 * i, 0.04 * i)
    assert status is not None and status.state == "connected"
    assert status.heartbeat_age_s == 0.0
    assert math.isclose(status.rate_hz, 1000.0, rel_tol=1e-9)
    t_last = 0.04 * 49
    assert mon.update(40 * 49, t_last + 0.30).state == "stale"
    lost = mon.update(40 * 49, t_last + 1.2)
    assert lost.state == "lost" and lost.rate_hz == 0.0
    assert math.isclose(lost.heartbeat_age_s, 1.2)
    assert mon.update(40 * 50, t_last + 1.24).state == "connected"
    mon.mark_lost()
    assert mon.update(40 * 50, t_last + 1.25).state == "lost"


def test_force_warning_near_limit() -> None:
    limit_n = 4.41
    snap = recorded()
    near = with_forces(snap, (0.0, 0.0, FORCE_WARN_FRACTION * limit_n + 0.01), limit_n)
    far = with_forces(snap, (0.1, 0.3, 1.0), limit_n)
    assert near.force_warning() and not far.force_warning()
    # the magnitude shown is the host's, the norm of the whole tool force (not of f_r and f_z alone)
    assert math.isclose(far.force_magnitude_n, math.sqrt(0.1**2 + 0.3**2 + 1.0**2))
    assert math.isclose(far.force_magnitude_g, math.sqrt(0.1**2 + 0.3**2 + 1.0**2) / G_TO_N)
    assert not with_forces(snap, (0.0, 0.0, 100.0), math.nan).force_warning()  # no limit known: no claim


def test_no_snapshot_renders_as_nan_and_the_loop_view_is_read_as_is() -> None:
    empty = SnapshotView(None)
    assert not empty.present and empty.device_state == "unknown" and empty.telemetry_seq is None
    assert all(math.isnan(v) for v in empty.cell_g(6) + empty.joint_rad(6))
    assert all(math.isnan(v) for v in (empty.pose.r_m, empty.pose.z_m, empty.force_magnitude_n))
    snap = recorded()
    view = SnapshotView(snap)
    app = snap.handler
    assert app is not None and app.pose is not None
    assert view.pose == app.pose and view.joint_rad(6) == list(snap.loop.joint_rad)
    stopped = SnapshotView(dataclasses.replace(snap, loop=dataclasses.replace(snap.loop, device_state=DeviceState(3))))
    assert stopped.device_state == "stopped"
    assert view.gains["r"]["stiffness"] == app.gains_of("r").stiffness
    lost = dataclasses.replace(snap, loop=dataclasses.replace(snap.loop, link=LinkState.LOST))
    assert LinkMonitor().update_from(SnapshotView(lost), snap.loop.taken_s).state == "lost"
    assert LinkMonitor().update_from(view, snap.loop.taken_s).state == "connected"


def test_limit_flags_decode_bits() -> None:
    names = ("elbow", "shoulder", "waist")
    assert limit_flags(0b100001, names) == [("elbow", "lower"), ("waist", "upper")]


def test_spawn_urls() -> None:
    url = spawn_url("table", 3, lockstep=True)
    assert is_spawn_url(url) and not is_spawn_url("/dev/ttyUSB0")
    assert spawn_params(url) == {"scene": "table", "seed": "3", "lockstep": "1"}
    new = with_params(url, scene="pad")
    assert spawn_params(new) == {"scene": "pad", "seed": "3", "lockstep": "1"}


def test_fault_names() -> None:
    snap = recorded()

    def fault(code: int) -> str:
        return SnapshotView(dataclasses.replace(snap, loop=dataclasses.replace(snap.loop, fault=code))).fault_name

    assert fault(1) == "watchdog"
    assert fault(0) == ""
    assert fault(99) == "code 99"
