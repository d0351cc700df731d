"""End to end: ``rhino-hil`` in tmux as a user runs it: read the screen, jog, stop, quit.

The pendant runs on a freshly spawned real-time virtual Rhino (the default with no
arguments).  The test reads only what a user sees (``tmux capture-pane -p``) and,
after quitting, checks that the device process the pendant spawned is gone.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import psutil
import pytest

pytestmark = [
    pytest.mark.tmux,
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (apt-get install -y tmux)"),
]

RHINO_HIL = Path(sys.executable).with_name("rhino-hil")


class Pane:
    """One detached tmux session running a command."""

    def __init__(self, command: str, width: int = 160, height: int = 50) -> None:
        self.name = f"pendant-{uuid.uuid4().hex[:8]}"
        subprocess.run(
            ["tmux", "new-session", "-d", "-s", self.name, "-x", str(width), "-y", str(height), command],
            check=True,
        )
        # another tmux client of the same server can shrink new windows to its own size: pin ours
        subprocess.run(["tmux", "set-option", "-t", self.name, "window-size", "manual"], capture_output=True)
        subprocess.run(["tmux", "resize-window", "-t", self.name, "-x", str(width), "-y", str(height)],
                       capture_output=True)
        out = subprocess.run(
            ["tmux", "display-message", "-p", "-t", self.name, "#{pane_pid} #{window_width}x#{window_height}"],
            capture_output=True, text=True,
        )
        pid, size = out.stdout.split()
        self.pid = int(pid)
        self.size = size

    def screen(self) -> str:
        out = subprocess.run(["tmux", "capture-pane", "-p", "-t", self.name], capture_output=True, text=True)
        return out.stdout

    def keys(self, *keys: str) -> None:
        subprocess.run(["tmux", "send-keys", "-t", self.name, *keys], check=True)

    def wait_for(self, predicate: Callable[[str], bool], timeout_s: float, what: str) -> str:
        deadline = time.monotonic() + timeout_s
        text = ""
        while time.monotonic() < deadline:
            text = self.screen()
            if predicate(text):
                return text
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what}; screen was:\n{text}")

    def alive(self) -> bool:
        out = subprocess.run(["tmux", "has-session", "-t", self.name], capture_output=True)
        return out.returncode == 0

    def kill(self) -> None:
        subprocess.run(["tmux", "kill-session", "-t", self.name], capture_output=True)


@pytest.fixture
def pane() -> Iterator[Pane]:
    # `sleep 0.5` first: the window is resized to 160 x 50 after tmux starts it, and an app that
    # starts before that would never see the resize; `; sleep 5` keeps the pane for reading after exit
    p = Pane(f"sleep 0.5; {RHINO_HIL}; sleep 5")
    try:
        yield p
    finally:
        p.kill()


def side_value(screen: str, label: str) -> float:
    """A value of the pose block beside the buttons (``r    123.4 mm``)."""
    m = re.search(rf"\b{label}\s+(-?\d+\.\d+)\s+(mm|deg|g)", screen)
    assert m, f"no {label} readout on screen:\n{screen}"
    return float(m.group(1))


def enable(pane: Pane) -> None:
    """Press F2 once; the status bar must say ENABLED.

    An idle pendant keeps its link (SPEC 1.1, 5.2: the loop sends a keep-alive PING while the
    device is not ENABLED), so one press is enough.  Before issue 12 the link dropped once a
    second while disabled and this test pressed F2 up to three times to get past it.
    """
    pane.keys("F2")
    pane.wait_for(lambda s: " ENABLED " in s, 5.0, "ENABLED after one F2")


def device_processes(root_pid: int) -> list[psutil.Process]:
    """Virtual Rhino processes below the pane's shell."""
    try:
        children = psutil.Process(root_pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    return [c for c in children if "virtual_rhino" in " ".join(c.cmdline()) or "virtual-rhino" in c.name()]


def test_rhino_hil_in_tmux_jog_stop_quit(pane: Pane) -> None:
    assert pane.size == "160x50", f"tmux gave a {pane.size} window"
    screen = pane.wait_for(lambda s: "CONNECTED" in s and "DISABLED" in s, 40.0, "the pendant to connect")
    assert "STOP" in screen and "IMPEDANCE" in screen and "loop" in screen
    devices = device_processes(pane.pid)
    assert devices, "the pendant did not spawn a virtual Rhino"
    enable(pane)
    r0 = side_value(pane.screen(), "r")
    for _ in range(15):  # hold "q" (radius +) the way a terminal autorepeats it: presses ~40 ms apart
        pane.keys("q")
        time.sleep(0.04)
    pane.wait_for(lambda s: side_value(s, "r") > r0 + 2.0, 15.0, "the radius to grow while q is held")
    assert " ENABLED " in pane.screen()
    # released: the jog stops after the release timeout.  A jog still running would move the
    # tool 20 mm/s x override; what is left after that is the position loop settling (~1 mm).
    pane.wait_for(lambda s: "jogging —" in s, 5.0, "the pendant to release the jog")
    time.sleep(1.0)
    r1 = side_value(pane.screen(), "r")
    time.sleep(1.0)
    r2 = side_value(pane.screen(), "r")
    assert abs(r2 - r1) < 3.0, f"the jog kept going after the key was released: {r1} -> {r2} mm in 1 s"
    pane.keys("Space")  # STOP (priority key)
    pane.wait_for(lambda s: "STOPPED" in s, 5.0, "STOPPED")
    time.sleep(0.3)
    assert "STOPPED" in pane.screen(), "the stop did not latch"
    pane.keys("C-q")
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline and any(d.is_running() and d.status() != psutil.STATUS_ZOMBIE for d in devices):
        time.sleep(0.1)
    alive = [d.pid for d in devices if d.is_running() and d.status() != psutil.STATUS_ZOMBIE]
    assert not alive, f"spawned device processes still running after quit: {alive}"
