"""The thesis's stiff-surface experiment (§4.5, Fig. 4-9): parameters, prediction, latency, and lockstep runs."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rhino_hil.analysis import contact
from rhino_hil.analysis.contact import ContactApp, SurfaceExperiment, predicted_critical_mu, surface_scene_text
from rhino_hil.analysis.robustness import AnalysisError
from rhino_hil.analysis.sampled import SampledLoop
from rhino_hil.headless.scenarios import SCENARIOS
from rhino_hil.teach.application import ImpedanceApp

JSON_KEYS = {"axis", "p_gain", "k_desired_n_m", "k_env_n_m", "b_env_n_s_m", "latency_ms", "mu",
             "predicted_critical_mu"}


def test_mu_and_prediction_match_the_exact_sampled_loop() -> None:
    exp = SurfaceExperiment(k_env_n_m=5980.0, k_desired_n_m=20.0)
    assert exp.mu == pytest.approx(300.0)
    for lat_ms, true_delay in ((0.0, 450.53), (0.5, 225.31), (1.0, 150.29)):
        pred = predicted_critical_mu(SurfaceExperiment(latency_ms=lat_ms))
        assert pred == pytest.approx(SampledLoop(latency_s=lat_ms * 1e-3, latency_model="blend").critical_gain(),
                                     rel=1e-4)
        assert pred == pytest.approx(true_delay, rel=2e-3)  # the host's blend is within 0.2 % of a true delay
    # environment damping raises the boundary; the loop at the boundary has spectral radius 1
    damped = predicted_critical_mu(SurfaceExperiment(b_env_n_s_m=5.0))
    assert damped > predicted_critical_mu(SurfaceExperiment())
    mu_c = predicted_critical_mu(SurfaceExperiment(latency_ms=0.5))
    rad = SampledLoop(latency_s=0.5e-3, latency_model="blend").scalar_radius(np.array([0.99 * mu_c, 1.01 * mu_c]))
    assert rad[0] < 1.0 < rad[1]


def test_bad_parameters_are_refused() -> None:
    for bad in ({"k_env_n_m": 0.0}, {"b_env_n_s_m": -1.0}, {"k_desired_n_m": math.inf}, {"latency_ms": 50.0},
                {"arithmetic": "fixed"}):
        with pytest.raises(AnalysisError):
            SurfaceExperiment(**bad)


def test_scenario_report_has_exactly_the_issue_keys_and_a_vertical_program() -> None:
    sc = SCENARIOS["stiff-surface"]
    assert sc.report is not None and sc.scene_text is not None
    opts = {"k_env_n_m": 2e4, "b_env_n_s_m": 0.0, "latency_ms": 0.5, "k_desired_n_m": 60.0}
    rep = sc.report(opts)
    assert set(rep) == JSON_KEYS
    assert rep["axis"] == "z" and rep["p_gain"] == 1.0 and rep["mu"] == pytest.approx(1 + 2e4 / 60.0)
    prog = sc.build({}, opts)
    contact_wps = [w for w in prog["waypoints"] if w.get("contact")]
    assert {w["r_m"] for w in prog["waypoints"]} == {contact.SURFACE_RADIUS_M}
    assert all(w["p_gain"] == [1.0, 1.0, 1.0] and w["stiffness"][1] == 60.0 for w in contact_wps)
    assert min(w["z_m"] for w in contact_wps) == pytest.approx(contact.SURFACE_HEIGHT_M - 100 * 9.80665e-3 / 60.0)


def test_scene_is_a_hard_frictionless_plate_the_device_loads(tmp_path: Path) -> None:
    from virtual_rhino.scene import load_scene

    path = tmp_path / "s.toml"
    path.write_text(surface_scene_text(SurfaceExperiment(k_env_n_m=3e4, b_env_n_s_m=0.0)), encoding="utf-8")
    scene = load_scene(str(path))
    (plate,) = scene.planes
    assert plate.stiffness_n_m == 3e4 and plate.damping_n_s_m == 0.0 and plate.friction == 0.0
    assert tuple(plate.normal) == (0.0, 0.0, 1.0)


def test_contact_app_latency_is_a_delay_line_with_a_blended_fraction(monkeypatch: pytest.MonkeyPatch) -> None:
    outputs = iter([np.full(6, float(i)) for i in range(1, 8)])
    monkeypatch.setattr(ImpedanceApp, "step", lambda self, state: next(outputs))
    monkeypatch.setattr(ContactApp, "_update_kick", lambda self, theta: None)

    class State:
        enabled = True
        joint_rad = np.zeros(6)

    app = ContactApp(latency_ms=1.5)
    got = [float(app.step(State())[0]) for _ in range(6)]  # type: ignore[arg-type]
    # u_k = k; 1.5 ms = 1 period + half: out_k = 0.5 u_{k-1} + 0.5 u_{k-2}
    assert got == pytest.approx([0.0, 0.5, 1.5, 2.5, 3.5, 4.5])


def _run(k_env: float, **extra: Any) -> dict[str, Any]:
    from rhino_hil.headless.scenarios import run_scenario

    opts = {"k_env_n_m": k_env, "k_desired_n_m": 20.0, "hold_s": 0.8, **extra}
    return run_scenario("stiff-surface", seed=1, options=opts)


@pytest.mark.soak
def test_below_the_predicted_boundary_the_press_is_steady() -> None:
    """mu = 101, 0.22 of the predicted 450.5: lockstep, deterministic; steady through the kick."""
    res = _run(2000.0)
    assert set(res) >= JSON_KEYS | {"oscillating", "oscillation_frequency_hz", "oscillation_amplitude_g"}
    assert res["mu"] < 0.25 * res["predicted_critical_mu"]
    assert res["finished"] and not res["supervisor_tripped"]
    assert res["oscillating"] is False and res["oscillation_amplitude_g"] is None
    assert 80.0 < res["force_max_g"] < 300.0


@pytest.mark.soak
def test_far_above_the_predicted_boundary_the_press_oscillates() -> None:
    """mu = 20001 (44x the predicted 450.5): the contact breaks into a growing oscillation (125 Hz measured)."""
    res = _run(4e5)
    assert res["mu"] > 40 * res["predicted_critical_mu"]
    assert res["oscillating"] is True and res["oscillation_frequency_hz"] > 20.0


@pytest.mark.skip(reason=(
    "NOT reproduced: just above the predicted boundary (mu = 1.5 x 450.5) the virtual Rhino presses steadily. "
    "The arm's Coulomb friction (0.8 V deadband, about 430 g at the pen) holds the pressing pen; measured (seed 1, "
    "lockstep) the simulated boundary is mu = 4400 +- 200 at 0 ms, 1380 +- 130 at 0.5 ms, 880 +- 130 at 1 ms "
    "(predicted 450.5, 225.6, 150.3): README 'The stiff-surface experiment'."
))
def test_just_above_the_predicted_boundary_the_press_oscillates() -> None:
    res = _run(20.0 * (1.5 * 450.5 - 1.0))
    assert res["oscillating"]
