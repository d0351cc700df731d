"""The thesis demonstrations (§4.5) against a spawned lockstep virtual Rhino: the issue's targets."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from rhino_hil.cli import main
from rhino_hil.headless.scenarios import SCENARIOS, _load_nominal, check_targets, compliance_for_band, run_scenario

WRITING_BAND_G = (10.0, 200.0)
MAX_LATERAL_MM = 2.0
MAX_CONTACT_LOST = 0.02
CRUSHED_G = 500.0


@pytest.fixture(scope="module")
def uncertain_on() -> dict[str, Any]:
    return run_scenario("writing-uncertain", impedance=True, seed=1)


@pytest.fixture(scope="module")
def frame_on() -> dict[str, Any]:
    return run_scenario("writing-frame", impedance=True, seed=2)


def _assert_writes_well(m: dict[str, Any]) -> None:
    assert m["contact_cycles"] > 1000
    assert WRITING_BAND_G[0] <= m["force_min_g"] and m["force_max_g"] <= WRITING_BAND_G[1]
    assert m["lateral_rms_error_mm"] <= MAX_LATERAL_MM
    assert m["contact_lost_fraction"] <= MAX_CONTACT_LOST
    assert not m["oscillating"]


def test_programs_come_from_the_nominal_facts_only() -> None:
    nominal, _ = _load_nominal("pad")
    prog = SCENARIOS["writing-uncertain"].build(nominal, {})
    k, depth = compliance_for_band(2 * 0.0254 + 0.0127)
    touch = next(wp for wp in prog["waypoints"] if wp["name"] == "touch")
    assert touch["stiffness"][1] == pytest.approx(k)
    assert touch["z_m"] == pytest.approx(0.05 - 0.0254 - depth)
    assert k * depth / 9.80665e-3 == pytest.approx(30.0) and k * (depth + 0.0635) / 9.80665e-3 == pytest.approx(150.0)


def test_writing_with_uncertainty_before_and_after_the_pad(uncertain_on: dict[str, Any]) -> None:
    m = uncertain_on
    assert check_targets(m) == []
    assert m["finished"] and not m["supervisor_tripped"] and m["repetitions"] == 2
    assert not m["pad_during_writing"]
    before, after = m["runs"]
    assert m["pad_at_s"] < after["t_start_s"]
    _assert_writes_well(before)
    _assert_writes_well(after)
    # the 12.7 mm pad raises the paper: the same program presses K_z * 12.7 mm (~24 g) harder
    assert 15.0 < after["force_mean_g"] - before["force_mean_g"] < 35.0
    assert {"force_min_g", "force_mean_g", "force_max_g", "lateral_rms_error_mm", "contact_lost_fraction",
            "supervisor_tripped", "oscillating"} <= set(m)


def test_writing_on_a_moving_frame(frame_on: dict[str, Any]) -> None:
    assert frame_on["finished"] and not frame_on["supervisor_tripped"]
    assert check_targets(frame_on) == []
    _assert_writes_well(frame_on)


def test_impedance_off_crushes_the_pen_or_trips() -> None:
    # writing-frame off trips the same way at its first touch (measured: tool_force at 4.7 s); one run
    # keeps the suite inside its time budget
    m = run_scenario("writing-uncertain", impedance=False, seed=1)
    assert m["impedance"] == "off"
    assert check_targets(m) == []
    assert m["supervisor_tripped"] or (m["peak_force_g"] or 0.0) > CRUSHED_G
    assert not m["finished"]


def test_stiff_surface_oscillates_on_a_very_stiff_plate(capsys: pytest.CaptureFixture[str]) -> None:
    """The thesis's experiment (P = 1, vertical, undamped plate) far above its predicted boundary (mu = 20001)."""
    assert main(["scenario", "run", "stiff-surface", "--json", "-q", "--env-stiffness", "4e5", "--hold-s", "0.8"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["axis"] == "z" and m["p_gain"] == 1.0 and m["b_env_n_s_m"] == 0.0
    assert m["mu"] == pytest.approx(1 + 4e5 / 20.0) and m["mu"] > 40 * m["predicted_critical_mu"]
    assert m["oscillating"]
    assert m["oscillation_amplitude_g"] > 20.0
    assert 5.0 < m["oscillation_frequency_hz"] < 250.0
    assert m["supervisor_tripped"]  # the growing oscillation reaches the force limit
    assert math.isfinite(m["force_max_g"])


def test_scenario_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenario", "list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in SCENARIOS)


def test_oscillation_detector_on_known_signals() -> None:
    from rhino_hil.headless.metrics import oscillation as _oscillation

    t = np.arange(3000) * 1e-3
    noise = np.random.default_rng(0).normal(0.0, 0.7, t.size)  # the load cells' noise
    rms, hz = _oscillation(100.0 + 30.0 * np.sin(2 * np.pi * 23.0 * t) + noise, 1e-3)
    assert rms == pytest.approx(30.0 / math.sqrt(2), rel=0.1) and hz == pytest.approx(23.0, rel=0.05)
    steady = 100.0 + noise
    assert _oscillation(steady, 1e-3)[0] < 1.0
    impact = steady + 50.0 * np.exp(-((t - 1.5) / 0.004) ** 2)  # one bounce is not an oscillation
    assert math.isnan(_oscillation(impact, 1e-3)[1])


def test_check_targets_names_each_miss() -> None:
    good = {"scenario": "writing-frame", "impedance": "on", "supervisor_tripped": False, "force_min_g": 30.0,
            "force_max_g": 150.0, "lateral_rms_error_mm": 1.0, "contact_lost_fraction": 0.0}
    assert check_targets(good) == []
    bad = dict(good, force_max_g=250.0, lateral_rms_error_mm=2.5, contact_lost_fraction=0.05)
    assert check_targets(bad) == ["run 1: pen force 30-250 g not in 10-200", "run 1: lateral RMS error 2.50 mm",
                                  "run 1: contact lost 5.0 %"]
    off = {"scenario": "writing-frame", "impedance": "off", "supervisor_tripped": False, "peak_force_g": 300.0}
    assert check_targets(off) == ["impedance off neither crushed nor tripped"]
    assert check_targets(dict(off, peak_force_g=520.0)) == []
