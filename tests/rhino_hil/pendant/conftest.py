"""Shared pieces of the pendant tests: a lockstep virtual Rhino behind a real loop client."""

from __future__ import annotations

import asyncio
import functools
import os
import time
from collections.abc import Callable, Coroutine, Iterator
from typing import Any

import pytest
from textual.pilot import Pilot

from rhino_hil.loop import LoopClient
from rhino_hil.loop.contract import LoopView
from rhino_hil.pendant.bridge import spawn_url
from rhino_hil.teach.snapshot import AppSnapshot, Pose

LOCKSTEP_URL = spawn_url("table", seed=1, lockstep=True)
"""Every Pilot test runs on this device: lockstep (device time advances only when the host answers), seed 1."""


@pytest.fixture(scope="module")
def loop_client() -> Iterator[LoopClient]:
    """One loop process and virtual Rhino per test module (starting them costs about 2 s)."""
    with LoopClient(LOCKSTEP_URL) as client:
        yield client


async def until(pilot: Pilot[Any], cond: Callable[[], bool], timeout_s: float = 15.0, what: str = "") -> None:
    """Let the app run until ``cond()`` holds (generous wall-clock bound, no timing assert)."""
    start = time.monotonic()
    deadline = start + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            app: Any = pilot.app
            results = getattr(app, "results", [])[-8:]
            recent = "\n".join(f"  {r.name} {dict(r.args)} ok={r.ok} {r.error}" for r in results)
            raise AssertionError(f"timed out waiting for {what or cond}; last commands:\n{recent}")
        await asyncio.sleep(0.05)  # the app runs meanwhile (pilot.pause also waits for every widget)
    if os.environ.get("PENDANT_TEST_TIMING"):
        print(f"  {time.monotonic() - start:6.2f} s  {what}")


def host(client: LoopClient) -> AppSnapshot:
    """The impedance app's part of the latest snapshot (the host's view)."""
    snap = client.snapshot()
    assert snap is not None and isinstance(snap.handler, AppSnapshot)
    return snap.handler


def pose(client: LoopClient) -> Pose:
    """The tool pose in the app's part of the latest snapshot."""
    value = host(client).pose
    assert value is not None, "the app has not run a cycle yet"
    return value


def loop_view(client: LoopClient) -> LoopView:
    """The loop's part of the latest snapshot (what the device's telemetry said)."""
    snap = client.snapshot()
    assert snap is not None
    return snap.loop


def run_async(fn: Callable[..., Coroutine[Any, Any, None]]) -> Callable[..., None]:
    """Run an async test body with :func:`asyncio.run` (the project uses no asyncio pytest plugin)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> None:
        asyncio.run(fn(*args, **kwargs))

    return wrapper


async def keys(pilot: Pilot[Any], *names: str, gap_s: float = 0.03) -> None:
    """Press keys the way the terminal driver delivers them, without Pilot's wait for an idle CPU.

    ``pilot.press`` waits up to 1 s per key for the process to look idle, which a pendant
    polling at 25 Hz on a loaded machine never does; the keys still go through the same
    bindings (``App.simulate_key`` posts the same ``Key`` event the driver does).
    """
    for name in names:
        pilot.app.simulate_key(name)
        await asyncio.sleep(gap_s)
