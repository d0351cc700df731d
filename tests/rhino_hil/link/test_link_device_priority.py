"""A spawned virtual device runs as firmware would: SCHED_FIFO where the OS grants it (issue 16)."""

from __future__ import annotations

import os

from rhino_hil.link.transport import open_transport


def test_spawned_device_gets_realtime_priority_where_granted() -> None:
    with open_transport("spawn:?seed=1") as t:
        info = t.describe()
        pid = info["pid"]
        policy = os.sched_getscheduler(pid) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
        if info["device_scheduling"].startswith("SCHED_FIFO priority"):
            assert policy == os.SCHED_FIFO
            assert os.sched_getparam(pid).sched_priority == int(info["device_scheduling"].split()[-1])
        else:  # not permitted here: the fallback is reported, never silently claimed
            assert "refused" in info["device_scheduling"]
            assert policy != os.SCHED_FIFO


def test_realtime_can_be_switched_off_per_url() -> None:
    with open_transport("spawn:?seed=1&realtime=0") as t:
        info = t.describe()
        assert info["device_scheduling"] == "not requested"
        assert os.sched_getscheduler(info["pid"]) == os.SCHED_OTHER
