"""The ``virtual-rhino`` process on its pty, started with subprocess (lockstep wherever possible)."""

from __future__ import annotations

import io
import os
import re
import select
import signal
import subprocess
import sys
import termios
import time
import tty
from collections.abc import Iterator
from itertools import pairwise
from pathlib import Path

import pytest
import serial
from vrhost import DoublePlant

from protocol import (
    Decoder,
    Enable,
    Encoder,
    Hello,
    Info,
    Message,
    Ping,
    Pong,
    SetVoltages,
    Telemetry,
)
from virtual_rhino.cli import build_parser
from virtual_rhino.cli import main as cli_main
from virtual_rhino.model import DeviceModel
from virtual_rhino.server import LinkPathError, PtyServer

PTY_LINE = re.compile(r"^PTY (/dev/pts/\d+)$")


class Proc:
    """A running ``virtual-rhino`` and the pty path it announced."""

    def __init__(self, *args: str) -> None:
        self.p = subprocess.Popen(
            [sys.executable, "-m", "virtual_rhino", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.first_line = self.readline()
        m = PTY_LINE.match(self.first_line)
        self.path = m.group(1) if m else ""

    def readline(self, timeout_s: float = 15.0) -> str:
        assert self.p.stdout is not None
        r, _, _ = select.select([self.p.stdout], [], [], timeout_s)
        return self.p.stdout.readline().rstrip("\n") if r else ""

    def stop(self, sig: int = signal.SIGTERM) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            return self.p.wait(10)
        finally:
            if self.p.poll() is None:
                self.p.kill()
                self.p.wait()


@pytest.fixture
def spawn() -> Iterator[type[Proc]]:
    started: list[Proc] = []

    class Tracked(Proc):
        def __init__(self, *args: str) -> None:
            super().__init__(*args)
            started.append(self)

    yield Tracked
    for p in started:
        p.stop(signal.SIGKILL)


class RawHost:
    """A minimal host on the pty slave: raw mode, protocol codec, blocking reads with a deadline."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd, termios.TCSANOW)  # no flush: keep the BOOT event, so runs compare byte for byte
        self.enc, self.dec = Encoder(), Decoder(accept="host")
        self.raw = bytearray()

    def send(self, *msgs: Message, lead_zero: bool = False) -> None:
        os.write(self.fd, (b"\x00" if lead_zero else b"") + b"".join(self.enc.encode(m) for m in msgs))

    def read_until(self, kind: type, timeout_s: float = 5.0) -> list[Message]:
        end = time.monotonic() + timeout_s
        got: list[Message] = []
        while time.monotonic() < end:
            r, _, _ = select.select([self.fd], [], [], max(0.0, end - time.monotonic()))
            if not r:
                break
            data = os.read(self.fd, 65536)
            self.raw += data
            got += self.dec.feed(data)
            if any(isinstance(x, kind) for x in got):
                return got
        raise AssertionError(f"no {kind.__name__} within {timeout_s} s; got {got!r}")

    def close(self) -> None:
        os.close(self.fd)


def _last(kind: type, msgs: list[Message]) -> Telemetry:
    return [m for m in msgs if isinstance(m, kind)][-1]  # type: ignore[return-value]


def test_process_announces_serves_raw_records_and_exits_on_sigterm(spawn: type[Proc], tmp_path: Path) -> None:
    link, rec = tmp_path / "rhino", tmp_path / "rec.csv"
    p = spawn("--lockstep", "--seed", "3", "--link", str(link), "--record", str(rec))
    assert PTY_LINE.match(p.first_line), p.first_line
    assert os.readlink(link) == p.path
    h = RawHost(str(link))
    h.send(Hello(), Enable(), lead_zero=True)
    got = h.read_until(Telemetry)
    info = _last(Info, got)
    assert info.device_kind == 1 and info.flags == 1  # type: ignore[attr-defined]
    token = 0x0D03117F  # CR, Ctrl-C, XON, DEL: a cooked pty would mangle or act on these
    h.send(Ping(token))
    assert _last(Pong, h.read_until(Pong)).token == token  # type: ignore[attr-defined]
    t = _last(Telemetry, got)
    for _ in range(50):
        h.send(SetVoltages(t.telemetry_seq, (-3000, 0, 0, 0, 0, 0)))
        t = _last(Telemetry, h.read_until(Telemetry))
    h.close()
    assert p.stop(signal.SIGTERM) == 0
    assert not os.path.lexists(link)
    lines = rec.read_text().splitlines()
    assert lines[0].startswith("device_time_us,state,fault,applied_mv_elbow,applied_mv_shoulder")
    assert len(lines) == 1 + 51  # header, the first TELEMETRY's row, one row per period
    assert lines[-1].split(",")[:4] == [str(t.device_time_us), "2", "0", "-3000"]
    assert lines[0].endswith("applied_mv_gripper,tool_f_r_n,tool_f_z_n,tool_tau_psi_nm")
    assert all(len(row.split(",")) == 3 + 6 + 3 for row in lines[1:])


def test_link_refuses_a_regular_file(spawn: type[Proc], tmp_path: Path) -> None:
    plain = tmp_path / "plain"
    plain.write_text("keep me")
    p = spawn("--link", str(plain))
    assert p.first_line == "" and p.p.wait(10) == 1
    assert plain.read_text() == "keep me"
    assert p.p.stderr is not None and "not a symlink" in p.p.stderr.read()


def test_link_never_follows_a_planted_symlink_and_replaces_a_stale_one(tmp_path: Path) -> None:
    planted, victim = tmp_path / "planted", tmp_path / "victim"
    victim.write_text("x")
    planted.symlink_to(victim)
    out = io.StringIO()
    with PtyServer(DeviceModel(DoublePlant()), link=str(planted), out=out) as srv, pytest.raises(LinkPathError):
        srv.open()
    assert os.readlink(planted) == str(victim) and victim.read_text() == "x" and out.getvalue() == ""
    stale = tmp_path / "stale"
    stale.symlink_to("/dev/pts/98765")
    with PtyServer(DeviceModel(DoublePlant()), link=str(stale), out=out) as srv:
        path = srv.open()
        assert os.readlink(stale) == path and out.getvalue() == f"PTY {path}\n"
        srv.close()
        srv.close()  # idempotent
    assert not os.path.lexists(stale)


def test_host_close_and_reopen_recovers(spawn: type[Proc]) -> None:
    p = spawn("--lockstep")
    port = serial.Serial(p.path, timeout=2.0)
    enc, dec = Encoder(), Decoder(accept="host")

    def exchange(data: bytes, kind: type) -> list[Message]:
        port.write(data)
        got: list[Message] = []
        end = time.monotonic() + 5.0
        while time.monotonic() < end and not any(isinstance(x, kind) for x in got):
            got += dec.feed(port.read(port.in_waiting or 1))
        return got

    t = _last(Telemetry, exchange(b"\x00" + enc.encode(Hello()) + enc.encode(Enable()), Telemetry))
    for _ in range(20):
        t = _last(Telemetry, exchange(enc.encode(SetVoltages(t.telemetry_seq, (500,) * 6)), Telemetry))
    port.close()
    time.sleep(0.3)  # the device re-sends into the void meanwhile
    port = serial.Serial(p.path, timeout=2.0)  # pyserial flushes the input on open
    enc, dec = Encoder(), Decoder(accept="host")
    got = exchange(b"\x00" + enc.encode(Hello()), Telemetry)
    assert any(isinstance(x, Info) for x in got)
    t2 = _last(Telemetry, got)
    assert t2.state == 2 and t2.device_time_us == t.device_time_us
    t3 = _last(Telemetry, exchange(enc.encode(SetVoltages(t2.telemetry_seq, (500,) * 6)), Telemetry))
    assert t3.device_time_us == t.device_time_us + 1000 and t3.applied_mv == (500,) * 6
    port.close()
    assert p.stop(signal.SIGINT) == 0


def test_real_time_pacing_generous_bounds(spawn: type[Proc]) -> None:
    p = spawn("--rate", "500")
    h = RawHost(p.path)
    h.send(Hello(), lead_zero=True)
    h.read_until(Telemetry)
    t0 = time.monotonic()
    got: list[Message] = []
    while time.monotonic() - t0 < 0.5:
        r, _, _ = select.select([h.fd], [], [], 0.05)
        if r:
            got += h.dec.feed(os.read(h.fd, 1 << 16))
    wall = time.monotonic() - t0
    tl = [m for m in got if isinstance(m, Telemetry)]
    assert 0.25 * 500 * wall <= len(tl) <= 1.2 * 500 * wall + 5  # generous: 2 shared cores
    steps = {b.device_time_us - a.device_time_us for a, b in pairwise(tl)}
    assert min(steps) % 2000 == 0  # ticks sit on absolute 2 ms deadlines (drift corrected)
    h.close()
    assert p.stop() == 0


def test_lockstep_bytes_reproducible_over_the_pty(spawn: type[Proc]) -> None:
    procs = [spawn("--lockstep", "--scene", "table", "--seed", "11") for _ in range(2)]  # start both at once
    streams = []
    for p in procs:
        h = RawHost(p.path)
        h.send(Hello(), Enable(), lead_zero=True)
        t = _last(Telemetry, h.read_until(Telemetry))
        for i in range(300):
            h.send(SetVoltages(t.telemetry_seq, (i * 37 % 9000 - 4500, -1200, 600, 0, 0, 0)))
            t = _last(Telemetry, h.read_until(Telemetry))
        h.close()
        assert p.stop() == 0
        streams.append(bytes(h.raw))
    assert len(streams[0]) > 300 * 60
    msgs = [Decoder(accept="host", track_seq=False).feed(s) for s in streams]
    resent = [sum(isinstance(m, Telemetry) for m in ms) != 301 for ms in msgs]  # 301 distinct without re-sends
    if not any(resent):
        assert streams[0] == streams[1]  # byte for byte, header sequence numbers included
    else:  # a host stall of 200 ms made the device re-send (SPEC 5.5): compare what was said
        assert [m for i, m in enumerate(msgs[0]) if m not in msgs[0][:i]] == [
            m for i, m in enumerate(msgs[1]) if m not in msgs[1][:i]
        ]


def test_wall_clock_faults_disconnect_and_latency(spawn: type[Proc], tmp_path: Path) -> None:
    link = tmp_path / "rhino"
    faults = "disconnect_after_s=1.5,down_s=0.1,latency_ms=30,jitter_ms=10"  # 1.5 s: room for the checks below
    p = spawn("--lockstep", "--link", str(link), "--faults", faults)
    second = p.readline(10.0)  # the pty went away and a new one came back (the kernel may reuse its number)
    assert PTY_LINE.match(second), second
    assert os.readlink(link) == second[4:]
    h = RawHost(str(link))
    h.send(Hello(), lead_zero=True)
    h.read_until(Telemetry)
    t0 = time.monotonic()
    h.send(Ping(77))
    h.read_until(Pong)
    assert time.monotonic() - t0 >= 0.060  # 30 ms each way at least; no upper bound on a shared machine
    h.close()
    assert p.stop() == 0
    assert not os.path.lexists(link)


def test_help_lists_the_violations() -> None:
    text = build_parser().format_help()
    for name in ("watchdog", "clamp", "crc", "rate", "stop-latch"):
        assert re.search(rf"^\s+{name}\s+breaks SPEC", text, re.M), name


def test_bad_scene_and_bad_faults_exit_1_with_a_message(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(signal, "signal", lambda *a: None)  # keep pytest's own handlers
    bad = tmp_path / "bad.toml"
    bad.write_text('version = 1\nname = "x"\n[[plane]]\nstiffness_n_m = "soft"\n')
    assert cli_main(["--scene", str(bad)]) == 1
    err = capsys.readouterr()
    assert err.out == "" and err.err.startswith("virtual-rhino: error: ") and str(bad) in err.err
    assert cli_main(["--faults", "drop=2"]) == 1
    assert "drop" in capsys.readouterr().err


def test_the_start_up_heap_is_frozen_before_serving(monkeypatch: pytest.MonkeyPatch) -> None:
    """A full collection of the start-up heap took 15-21 ms in the serving device: the 20 ms link-loss timeout."""
    import virtual_rhino.server as server

    calls: list[str] = []
    monkeypatch.setattr(server, "freeze_startup_heap", lambda: calls.append("frozen"))
    with PtyServer(DeviceModel(DoublePlant()), out=io.StringIO()) as srv:
        srv.request_stop()
        assert srv.serve() == 0
    assert calls == ["frozen"]


def test_freezing_leaves_a_full_collection_almost_nothing_to_scan() -> None:
    # in a child: freezing this test process's heap would outlive the test
    code = ("import gc, virtual_rhino.server as s, virtual_rhino.model; "
            "before = len(gc.get_objects(2)); s.freeze_startup_heap(); "
            "print(before, gc.get_freeze_count(), len(gc.get_objects(2)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    before, frozen, after = map(int, out.stdout.split())
    assert frozen >= before > 5000 and after < 100, out.stdout
