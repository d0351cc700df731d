"""``rhino-hil serve``: the pendant in headless Chromium, its STOP checked on the device, nothing left behind.

The browser test drives Debian's ``/usr/bin/chromium`` through the system ``chromedriver`` with
Selenium (nothing downloaded).  The page's terminal (xterm.js inside textual-serve's page) draws on
a canvas; a script added before the page loads keeps a reference to the xterm ``Terminal`` object
when textual.js stores it, so the test reads the screen's text from the terminal's own buffer.
STOP is checked through a second channel: the virtual Rhino's ``--record`` CSV (the device's own
state per period), never the page.
"""

from __future__ import annotations

import csv
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path

import psutil
import pytest

from protocol import DeviceState
from rhino_hil.cli import main
from rhino_hil.pendant.serve import CLOSE_SOCKETS_ON_PAGEHIDE, LOCAL_HOST, ServeSettings, pendant_command

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--window-size=1400,900",
)  # fmt: skip
REPO = Path(__file__).resolve().parents[3]

TERMINAL_HOOK = """
Object.defineProperty(Object.prototype, 'terminal', {configurable: true, set(v) {
  Object.defineProperty(this, 'terminal', {value: v, writable: true, configurable: true, enumerable: true});
  window.__rhinoTerminal = v;
}});
"""
"""Runs before the page's scripts: the first ``x.terminal = ...`` (textual.js storing its xterm) is kept."""

SCREEN_TEXT = """
const t = window.__rhinoTerminal; if (!t) return null;
const b = t.buffer.active, out = [];
for (let y = 0; y < t.rows; y++) { const l = b.getLine(b.viewportY + y); out.push(l ? l.translateToString(true) : ''); }
return out;
"""


PAGE_GONE_QUIT_S = 30.0
"""The pendant must have quit this soon after its page went away (3.1 s measured idle; 55.8 s before the fix)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((LOCAL_HOST, 0))
        return int(s.getsockname()[1])


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


class Served:
    """A ``rhino-hil serve`` subprocess on a free port (stopped with SIGINT, then killed, on close)."""

    def __init__(self, *args: str) -> None:
        self.port = _free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "rhino_hil", "serve", "--http-port", str(self.port), *args],
            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()  # "rhino-hil pendant on URL" once it listens
        if "rhino-hil pendant on" not in line:
            self.close()
            raise AssertionError(f"serve did not start: {line!r} {self.proc.stderr.read() if self.proc.stderr else ''}")
        self.url = line.split(" on ", 1)[1].strip()

    def get(self, path: str, headers: dict[str, str] | None = None) -> int:
        """HTTP status of ``GET path``."""
        req = urllib.request.Request(f"http://{LOCAL_HOST}:{self.port}{path}", headers=headers or {})
        deadline = time.monotonic() + 15.0
        while True:  # the URL line comes from aiohttp's on_startup, a moment before the socket listens
            try:
                with urllib.request.urlopen(req, timeout=10) as resp:
                    return int(resp.status)
            except urllib.error.HTTPError as exc:
                return int(exc.code)
            except urllib.error.URLError as exc:
                if not isinstance(exc.reason, ConnectionRefusedError) or time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()


@pytest.fixture
def served_local() -> Iterator[Served]:
    s = Served()
    yield s
    s.close()


def test_local_server_refuses_foreign_hosts_and_cross_origin_sockets(served_local: Served) -> None:
    s = served_local
    assert s.url == f"http://{LOCAL_HOST}:{s.port}/"
    assert s.get("/") == 200
    assert s.get("/", {"Host": "evil.example:8000"}) == 403  # DNS rebinding onto 127.0.0.1
    assert s.get("/ws") == 403  # no Origin: not a browser page of ours
    assert s.get("/ws", {"Origin": "http://evil.example"}) == 403  # another site's page
    with urllib.request.urlopen(s.url, timeout=10) as resp:
        page = resp.read().decode()
    # the socket-closing script comes first, before textual.js opens the session's WebSocket
    assert page.index(CLOSE_SOCKETS_ON_PAGEHIDE) < page.index("js/textual.js")


def test_exposed_server_warns_and_requires_the_token() -> None:
    s = Served("--host", LOCAL_HOST, "--token", "s3cret-token")
    try:
        assert s.proc.stderr is not None
        warning = s.proc.stderr.readline()
        assert "WARNING: exposing a robot pendant to the network" in warning and "token=s3cret-token" in warning
        assert s.url == f"http://{LOCAL_HOST}:{s.port}/?token=s3cret-token"
        assert s.get("/") == 403 and s.get("/?token=wrong-token") == 403
        assert s.get("/?token=s3cret-token") == 200
        assert s.get("/ws", {"Origin": f"http://{LOCAL_HOST}:{s.port}"}) == 404  # the socket lives under the token
        assert s.get("/ws/wrong", {"Origin": f"http://{LOCAL_HOST}:{s.port}"}) == 404
    finally:
        s.close()


def test_exposing_without_a_token_generates_one() -> None:
    settings = ServeSettings("0.0.0.0", 8000, None, None)
    assert settings.exposed and settings.token and len(settings.token) >= 20
    assert settings.url == f"http://{LOCAL_HOST}:8000/?token={settings.token}"
    assert ServeSettings(None, 8000, None, None).token is None
    assert ServeSettings(None, 8000, None, None).host == LOCAL_HOST


def test_bad_serve_options_get_one_line_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["serve", "--token", "short"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at least 8 characters" in err[0]
    assert main(["serve", "--http-port", "70000"]) == 1
    assert "not a TCP port" in capsys.readouterr().err


def test_pendant_command_runs_the_terminal_pendant() -> None:
    cmd = pendant_command("spawn:?scene=table&seed=1", python="/usr/bin/python3")
    assert cmd == "/usr/bin/python3 -m rhino_hil tui --port 'spawn:?scene=table&seed=1'"


# -- the browser ---------------------------------------------------------------------------------


def _states(record: Path) -> list[int]:
    if not record.exists():
        return []
    with open(record, newline="") as fh:
        return [int(row["state"]) for row in csv.DictReader(fh) if row.get("state", "").isdigit()]


def _wait(cond: Callable[[], bool], timeout_s: float, what: str, seen: Callable[[], str] = str) -> None:
    """Poll ``cond`` (a generous wall-clock bound on a loaded machine, not a timing assert)."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}; seen: {seen()}")
        time.sleep(0.25)


def _browser_or_skip() -> None:
    pytest.importorskip("selenium", reason="the browser test needs selenium (pip install 'rhino-hil[test]')")
    pytest.importorskip("textual_serve", reason="rhino-hil serve needs textual-serve (pip install 'rhino-hil[serve]')")
    for exe in (CHROMIUM, CHROMEDRIVER):
        if not (os.path.exists(exe) and os.access(exe, os.X_OK)):
            pytest.skip(f"no {exe}: install Debian's chromium and chromium-driver (.ci/run does)")


@pytest.mark.browser
@pytest.mark.timeout(480)  # measured 108-156 s at load average 10-15 on 2 cores: Chromium, pendant, loop, device
def test_pendant_in_headless_chromium_stops_the_device_and_leaves_nothing(tmp_path: Path) -> None:
    _browser_or_skip()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    record = tmp_path / "device.csv"
    # lockstep: the device advances only when the loop answers, so a loaded machine cannot lose the link
    served = Served("--port-url", f"spawn:?scene=table&seed=1&lockstep=1&record={record}")
    profile = tempfile.mkdtemp(prefix="rhino-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    pendant: list[psutil.Process] = []
    try:
        driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": TERMINAL_HOOK})
        driver.get(served.url)

        def screen() -> list[str]:
            return list(driver.execute_script(SCREEN_TEXT) or [])

        def status() -> str:
            lines = screen()
            states = sorted(set(_states(record)))
            return f"status line {lines[0] if lines else None!r}, device states recorded {states}"

        _wait(lambda: any(" CONNECTED " in line for line in screen()), 120, "the status line to show CONNECTED", status)
        _wait(lambda: DeviceState.DISABLED in _states(record), 60, "the device's record to show DISABLED", status)
        assert DeviceState.STOPPED not in _states(record)
        origin = {"Origin": f"http://{LOCAL_HOST}:{served.port}"}
        assert served.get("/ws", origin) == 409  # one session drives the robot: a second tab is refused
        pendant = psutil.Process(served.proc.pid).children(recursive=True)
        names = " ".join(" ".join(p.cmdline()) for p in pendant)
        assert "rhino_hil tui" in names and "virtual_rhino" in names, names

        lines = screen()
        row = next(i for i, line in enumerate(lines) if "STOP (space)" in line)
        col = lines[row].index("STOP (space)") + len("STOP (space)") // 2
        term = driver.find_element(By.CSS_SELECTOR, ".xterm-screen")
        cols, rows = driver.execute_script("const t = window.__rhinoTerminal; return [t.cols, t.rows];")
        cell_w, cell_h = term.size["width"] / cols, term.size["height"] / rows
        # Selenium 4 offsets are from the element's centre
        dx = int((col + 0.5) * cell_w - term.size["width"] / 2)
        dy = int((row + 0.5) * cell_h - term.size["height"] / 2)
        ActionChains(driver).move_to_element_with_offset(term, dx, dy).click().perform()
        _wait(lambda: DeviceState.STOPPED in _states(record), 60, "the device's record to show STOPPED", status)
        _wait(lambda: any(" STOPPED " in line for line in screen()), 30, "the status line to show STOPPED", status)
        shot = Path(os.environ.get("RHINO_SERVE_SCREENSHOT", str(tmp_path / "pendant.png")))
        driver.save_screenshot(str(shot))
        assert shot.stat().st_size > 10_000

        # Navigate away: the page closes its WebSocket on pagehide and the pendant quits.  Without that
        # Chromium kept the socket open 55.8 s (the pendant, loop and robot running on); 3.1 s with it.
        driver.get("about:blank")
        _gone, alive = psutil.wait_procs(pendant, timeout=PAGE_GONE_QUIT_S)
        assert not alive, f"left behind: {[' '.join(p.cmdline()) for p in alive if p.is_running()]}"
        assert served.proc.poll() is None  # the server itself keeps serving
        assert psutil.Process(served.proc.pid).children(recursive=True) == []
    finally:
        driver.quit()
        served.close()
        for p in pendant:
            if p.is_running():
                p.kill()
        shutil.rmtree(profile, ignore_errors=True)
