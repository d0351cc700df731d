"""A loop process killed with SIGKILL is noticed at once by `rhino-hil run` (issue 19)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

PROGRAM = Path(__file__).resolve().parents[3] / "rhino_hil" / "programs" / "letters.toml"


def test_run_notices_a_killed_loop_process_at_once() -> None:
    cli = subprocess.Popen(
        [sys.executable, "-m", "rhino_hil", "run", str(PROGRAM), "--port", "spawn:?scene=table&seed=1&lockstep=1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        loop = None
        deadline = time.monotonic() + 60.0
        while loop is None and time.monotonic() < deadline:
            for child in psutil.Process(cli.pid).children():
                if "rhino_hil.loop" in child.cmdline():  # LoopClient starts `python -m rhino_hil.loop`
                    loop = child
            time.sleep(0.2)
        assert loop is not None, "no loop process appeared"
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not any(  # the device is up: the run is past the handshake
            "virtual_rhino" in " ".join(c.cmdline()) for c in loop.children()
        ):
            time.sleep(0.1)
        time.sleep(2.0)
        loop.send_signal(signal.SIGKILL)
        t_kill = time.monotonic()
        try:
            _, err = cli.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            cli.kill()
            _, err = cli.communicate()
        noticed_s = time.monotonic() - t_kill
    finally:
        if cli.poll() is None:
            cli.kill()
    assert cli.returncode == 1
    assert "loop process died" in err and "Traceback" not in err, err[-2000:]
    assert noticed_s < 5.0, f"noticed after {noticed_s:.1f} s"
