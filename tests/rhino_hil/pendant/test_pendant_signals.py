"""A pendant ended by a signal quits the way ctrl+q does (issue 19): DISABLE reaches the device, the loop
and device processes end, the spawned device's temporary directory goes, the terminal is restored.

Driven as a person would: the pendant runs in a tmux pane (on a virtual Rhino it spawns, or on a
lockstep one of the test's own that outlives it); F2 enables it; then the session is closed with
``tmux kill-session`` (SIGHUP, a closed terminal), or the pendant, started from a shell in the pane,
gets ``kill -TERM``.  Afterwards a new host asks the device its state: DISABLED, not ENABLED.
Before the fix, SIGTERM ended the pendant at once and left its pane in the alternate screen with
mouse reporting on.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest

from protocol.messages import DeviceState
from rhino_hil.link.session import Session
from rhino_hil.link.transport import open_transport

pytestmark = [
    pytest.mark.tmux,
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (apt-get install -y tmux)"),
    pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="finds the device's directory through /proc"),
]

ROOT = Path(__file__).resolve().parents[3]


class Tmux:
    """A private tmux server (its own socket: our environment, nobody else's sessions)."""

    def __init__(self) -> None:
        self.socket = f"h19-{uuid.uuid4().hex[:8]}"
        self.session = "pendant"

    def __call__(self, *args: str) -> str:
        out = subprocess.run(["tmux", "-L", self.socket, *args], capture_output=True, text=True, timeout=30)
        return out.stdout

    def start(self, command: str) -> None:
        self("new-session", "-d", "-s", self.session, "-x", "160", "-y", "50", command)

    def fmt(self, spec: str) -> str:
        return self("display-message", "-p", "-t", self.session, spec).strip()

    def screen(self) -> str:
        return self("capture-pane", "-p", "-t", self.session)

    def wait_screen(self, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.screen():
                return
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {text!r}; screen:\n{self.screen()}")


@pytest.fixture
def tmux() -> Iterator[Tmux]:
    t = Tmux()
    try:
        yield t
    finally:
        t("kill-server")


def _pendant_command(port: str) -> str:
    return (f"env PYTHONPATH={shlex.quote(str(ROOT))} {shlex.quote(sys.executable)} -m rhino_hil tui "
            f"--port {shlex.quote(port)}")  # fmt: skip


@pytest.fixture
def device(tmp_path: Path) -> Iterator[str]:
    """A virtual Rhino of the test's own, in lockstep, that outlives the pendant: its pty link.

    In lockstep its watchdog runs on device time, which stands still once the host is gone: a host
    that vanished without DISABLE leaves it ENABLED, whatever the machine's load; DISABLE leaves it DISABLED.
    """
    link = tmp_path / "rhino"
    proc = subprocess.Popen([sys.executable, "-m", "virtual_rhino", "--scene", "table", "--lockstep",
                             "--link", str(link)], stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))  # fmt: skip
    try:
        assert proc.stdout is not None and proc.stdout.readline().startswith("PTY ")
        yield str(link)
    finally:
        proc.terminate()
        proc.wait(10)


def _device_state(port: str) -> DeviceState:
    """The device's own state, as a new host finds it.

    A lockstep device's latest TELEMETRY dates from before the last frames it got: one SET_VOLTAGES
    of 0 V answering it advances one period (applied as 0 V if ENABLED, ignored otherwise, SPEC 5.5),
    and the next TELEMETRY tells the state now.
    """
    with Session(open_transport(port)) as s:
        device = s.handshake()
        sample = s.read_telemetry(2.0, latest=True)
        assert sample is not None, "no TELEMETRY from the device"
        s.send_voltages(sample.telemetry.telemetry_seq, [0.0] * device.n_motors)
        after = s.read_telemetry(2.0)
        assert after is not None and after.telemetry.telemetry_seq != sample.telemetry.telemetry_seq
        return DeviceState(after.telemetry.state)


def _connect_and_enable(tmux: Tmux, root_pid: int) -> list[psutil.Process]:
    """Wait for the pendant to connect and press F2; the pendant and the processes it started."""
    tmux.wait_screen("CONNECTED", 60.0)
    tmux("send-keys", "-t", tmux.session, "F2")
    tmux.wait_screen(" ENABLED ", 10.0)
    root = psutil.Process(root_pid)
    procs = [root, *root.children(recursive=True)]  # the pane's command may have exec'd into the pendant
    pendants = [p for p in procs if "rhino_hil tui" in " ".join(p.cmdline())]
    assert len(pendants) == 1, [p.cmdline() for p in procs]
    started = pendants[0].children(recursive=True)  # loop, spawned device, resource tracker
    assert any("rhino_hil.loop" in " ".join(p.cmdline()) for p in started), "no loop process"
    return [*pendants, *started]


def _spawned_tmp_dir(procs: list[psutil.Process]) -> Path:
    devices = [p for p in procs if "virtual_rhino" in " ".join(p.cmdline())]
    assert len(devices) == 1, [p.cmdline() for p in procs]
    tmp_dir = Path(os.readlink(f"/proc/{devices[0].pid}/fd/1")).parent  # its stdout: <tmp>/device.log
    assert tmp_dir.name.startswith("virtual-rhino-") and tmp_dir.is_dir()
    return tmp_dir


def _assert_all_gone(procs: list[psutil.Process]) -> None:
    _, alive = psutil.wait_procs(procs, timeout=15.0)
    assert not alive, f"still running: {[p.cmdline() for p in alive]}"


def test_tmux_kill_session_leaves_no_process_and_no_temporary_directory(tmux: Tmux) -> None:
    tmux.start(f"sleep 0.3; {_pendant_command('spawn:?scene=table')}")
    procs = _connect_and_enable(tmux, int(tmux.fmt("#{pane_pid}")))
    tmp_dir = _spawned_tmp_dir(procs)
    tmux("kill-session", "-t", tmux.session)  # SIGHUP: the terminal is gone
    _assert_all_gone(procs)
    assert not tmp_dir.exists(), f"{tmp_dir} left behind"


def test_tmux_kill_session_disables_the_device(tmux: Tmux, device: str) -> None:
    tmux.start(f"sleep 0.3; {_pendant_command(device)}")
    procs = _connect_and_enable(tmux, int(tmux.fmt("#{pane_pid}")))
    tmux("kill-session", "-t", tmux.session)
    _assert_all_gone(procs)
    assert _device_state(device) is DeviceState.DISABLED


def test_sigterm_disables_the_device_and_restores_the_terminal(tmux: Tmux, device: str) -> None:
    tmux.start("bash --norc --noprofile")
    shell = psutil.Process(int(tmux.fmt("#{pane_pid}")))
    tmux("send-keys", "-t", tmux.session, f"sleep 0.3; {_pendant_command(device)}; echo rc=$?", "Enter")
    procs = _connect_and_enable(tmux, shell.pid)
    assert tmux.fmt("#{alternate_on}") == "1"
    procs[0].terminate()  # the pendant
    tmux.wait_screen("rc=143", 20.0)  # 128 + SIGTERM, as the shell reports a signal
    _assert_all_gone(procs)
    assert _device_state(device) is DeviceState.DISABLED
    assert tmux.fmt("#{alternate_on} #{mouse_any_flag} #{cursor_flag}") == "0 0 1", "terminal not restored"
    tmux("send-keys", "-t", tmux.session, "stty -a", "Enter")
    tmux.wait_screen("icanon", 10.0)
    words = tmux.screen().split()
    assert "echo" in words and "icanon" in words and "-echo" not in words and "-icanon" not in words
