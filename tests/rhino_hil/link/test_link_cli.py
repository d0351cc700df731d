"""``rhino-hil ports`` and ``rhino-hil info``, and the loop benchmark (bench marker only)."""

from __future__ import annotations

import json

import pytest
from linkpeer import PtyPeer

from rhino_hil.cli import main
from rhino_hil.link.cli import probe_port


def test_info_json_reports_the_device_and_the_transport(
    peer: PtyPeer, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["info", "--port", peer.path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["device"]["kind"] == "board" and out["device"]["serial"] == "TEST-0001"
    assert [j["name"] for j in out["device"]["joints"]][:3] == ["elbow", "shoulder", "waist"]
    assert out["transport"]["kind"] == "serial" and out["ping_rtt_us"] > 0


def test_info_text_and_probe_on_a_scripted_board(peer: PtyPeer, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "--port", peer.path]) == 0
    text = capsys.readouterr().out
    assert "TEST-0001" in text and "low-latency: not supported" in text and "elbow 500.4/rad" in text
    assert probe_port(peer.path)["rhino"] is True


def test_probe_of_a_silent_port_is_not_a_rhino() -> None:
    silent = PtyPeer(lambda p, seq, msg: None)
    try:
        result = probe_port(silent.path, timeout_s=0.05)
    finally:
        silent.close()
    assert result["rhino"] is False and "no INFO" in result["reason"]


def test_ports_lists_without_probing(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ports", "--no-probe", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert isinstance(rows, list) and all("device" in r and "rhino" not in r for r in rows)


def test_info_on_a_missing_port_fails_cleanly(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "--port", "/nonexistent/ttyRHINO"]) == 1
    assert "cannot open serial port /nonexistent/ttyRHINO" in capsys.readouterr().err


@pytest.mark.bench
def test_bench_loop_prints_its_ratios(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "loop", "--seconds", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("rate_hz", "late_fraction", "rtt_p50_us", "rtt_p99_us", "baseline_late_fraction",
                "baseline_rtt_p50_us", "baseline_rtt_p99_us", "loaded_late_fraction",
                "baseline_loaded_late_fraction", "realtime_granted"):
        assert key in result
    print(json.dumps({k: v for k, v in result.items() if k != "phases"}, indent=1))
