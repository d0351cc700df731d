"""The pytest11 plugin: a user's test file with no imports gets a virtual Rhino, a session and helpers."""

from __future__ import annotations

import os

import pytest

USER_TEST = """
import pytest


def test_enable_and_drive(rhino_session, rhino):
    rhino_session.enable()
    tlm = rhino.wait_for_telemetry(lambda t: t.state == 2, what="ENABLED", volts=[0.5, 0, 0, 0, 0, 0])
    tlm = rhino.wait_for_telemetry(lambda t: t.applied_mv[0] == 500, what="500 mV applied on the elbow",
                                   volts=[0.5, 0, 0, 0, 0, 0])
    assert tlm.applied_mv[0] == 500


@pytest.mark.rhino_device(violate="stop-latch", seed=2)
def test_marker_reaches_the_device(virtual_rhino):
    assert "--violate" in virtual_rhino.argv and "stop-latch" in virtual_rhino.argv
    assert virtual_rhino.port.startswith("/dev/")


def test_raw_frames(rhino_raw):
    from protocol import Ping, Pong
    rhino_raw.write(b"garbage" + bytes(1))
    rhino_raw.send(Ping(42))
    match, _ = rhino_raw.wait_for(lambda m: isinstance(m, Pong) and m.token == 42, 1.0)
    assert match is not None


def test_timeout_message(rhino):
    rhino.wait_for_telemetry(lambda t: t.state == 4, timeout_s=0.2, what="a fault that never comes")
"""


def test_user_file_without_imports(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_user=USER_TEST)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-q")
    result.assert_outcomes(passed=3, failed=1)
    result.stdout.fnmatch_lines(["*timed out after 0.2 s waiting for a fault that never comes*last telemetry: seq*"])


def test_virtual_rhino_is_stopped_even_when_the_test_fails(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytester.makepyfile(
        test_fail="""
import os
def test_boom(virtual_rhino):
    with open(os.environ["PIDFILE"], "w") as fh:
        fh.write(str(virtual_rhino.pid))
    raise AssertionError("boom")
"""
    )
    pidfile = pytester.path / "pid"
    monkeypatch.setenv("PIDFILE", str(pidfile))
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-q")
    result.assert_outcomes(failed=1)
    pid = int(pidfile.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
