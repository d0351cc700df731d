"""Display values from snapshots (rhino_hil.pendant.view) and URL helpers (bridge)."""

from __future__ import annotations

import math

from rhino_hil.pendant.bridge import is_spawn_url, spawn_params, spawn_url, with_params
from rhino_hil.pendant.view import FORCE_WARN_FRACTION, LinkMonitor, SnapshotView, limit_flags
from rhino_hil.vocabulary import G_TO_N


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
    near = SnapshotView({"tool_force_n": [0.0, FORCE_WARN_FRACTION * limit_n + 0.01, 0.0], "force_limit_n": limit_n})
    far = SnapshotView({"tool_force_n": [0.1, 1.0, 0.0], "force_limit_n": limit_n})
    assert near.force_warning() and not far.force_warning()
    assert math.isclose(far.force_magnitude_n, math.hypot(0.1, 1.0))
    assert math.isclose(far.force_magnitude_g, math.hypot(0.1, 1.0) / G_TO_N)
    assert not SnapshotView({"tool_force_n": [0.0, 100.0, 0.0]}).force_warning()  # no limit known: no claim


def test_missing_fields_render_as_nan_and_pose_from_joints() -> None:
    view = SnapshotView({"joint_rad": [0.0, 0.0, 0.0, 0, 0, 0]})
    assert all(math.isnan(v) for v in view.cell_g(6))
    pose = view.pose  # arm straight up: r = 0, z = 0.2286 + 2 * 0.2286 - 0.10
    assert math.isclose(pose["r"], 0.0, abs_tol=1e-12)
    assert math.isclose(pose["z"], 3 * 0.2286 - 0.10)
    assert SnapshotView(None).pose == {}
    assert SnapshotView({"state": 3}).device_state == "stopped"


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
    assert SnapshotView({"fault": 1}).fault_name == "watchdog"
    assert SnapshotView({"fault": 0}).fault_name == ""
    assert SnapshotView({"fault": 99}).fault_name == "code 99"
