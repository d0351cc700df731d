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
             "predicted_critical_mu", "friction_scale", "predicted_growth_per_s", "predicted_frequency_hz"}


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


def test_the_predicted_mode_is_the_boundarys_and_the_device_runs_without_gear_friction() -> None:
    """At the predicted boundary the least damped mode neither grows nor decays; the plate's device has no friction."""
    mu_c = predicted_critical_mu(SurfaceExperiment())
    growth, hz = contact.predicted_mode(SurfaceExperiment(k_env_n_m=20.0 * (mu_c - 1.0)))
    assert abs(growth) < 0.05 and 20.0 < hz < 23.0  # 21.3 Hz
    assert contact.predicted_mode(SurfaceExperiment(k_env_n_m=5980.0))[0] < -1.0 < 0.4 < contact.predicted_mode(
        SurfaceExperiment(k_env_n_m=9980.0))[0]
    assert "friction.sliding_scale=0" in contact.device_url("plate.toml")
    assert "friction.sliding_scale=1" in contact.device_url("plate.toml", exp=SurfaceExperiment(friction_scale=1.0))


def test_the_linearised_virtual_arm_has_the_velocity_source_models_boundary() -> None:
    """The prediction's joint model (eq. 4-4, a velocity source) against the virtual Rhino's own linearised arm.

    The device's shoulder and elbow at the press pose: reflected rotors plus the link inertia matrix, back-EMF
    damping, gravity's negative stiffness and the plate pushing back through J^T K_E J, sampled exactly (ZOH) under
    the same PI and N_theta = J^-1 (I + K^-1 K_E) J.  Its boundary lies within 1 % of the scalar model's 450.5.
    """
    from scipy.linalg import expm

    from rhino_hil.control import defaults as td
    from rhino_hil.control import kinematics as kin
    from virtual_rhino.physics.arm import ArmModel
    from virtual_rhino.physics.constants import ARM_MASS, ELBOW, LINK_M, MOTORS, SHOULDER

    theta = kin.inverse([contact.SURFACE_RADIUS_M, contact.SURFACE_HEIGHT_M, 0.0], "cylindrical")
    phi2, phi1 = float(theta[0]), float(theta[1])
    arm = ArmModel(ARM_MASS, 9.80665)
    s1, c1, s2, c2 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
    a1, d12, a2, *_ = arm.terms(s1, c1, s2, c2, 0.0, 0.0, 0.0)
    rot = [MOTORS[i].gear_ratio ** 2 * MOTORS[i].rotor_inertia_kg_m2 for i in (SHOULDER, ELBOW)]
    mass = np.array([[a1 + rot[0], d12], [d12, a2 + rot[1]]])
    damping = np.diag([MOTORS[i].damping_nm_s for i in (SHOULDER, ELBOW)])
    ku = np.diag([MOTORS[i].torque_per_volt_nm for i in (SHOULDER, ELBOW)])
    jac = np.array([[LINK_M * c1, LINK_M * c2], [-LINK_M * s1, -LINK_M * s2]])  # (r, z) by (phi1, phi2)
    gravity = np.diag([-arm.b1g * c1, -arm.b2g * c2])
    period, kp, ki = td.LOOP_PERIOD_S, td.PI_KP_V_PER_RAD, td.PI_KI_V_PER_RAD_S

    def radius(k_env: float, k_des: float = 20.0) -> float:
        stiff = k_env * np.outer(jac[1], jac[1]) + gravity
        a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(mass, stiff), -np.linalg.solve(mass, damping)]])
        b = np.vstack([np.zeros((2, 2)), np.linalg.solve(mass, ku)])
        aug = expm(np.block([[a, b], [np.zeros((2, 6))]]) * period)
        phi, gam = aug[:4, :4], aug[:4, 4:]
        n_theta = np.linalg.solve(jac, np.diag([1.0, 1.0 + k_env / k_des]) @ jac)
        e = np.hstack([-n_theta, np.zeros((2, 2))])  # e_k = -N theta_k
        # u_k = (kp + ki T) e_k + I_{k-1};  I_k = I_{k-1} + ki T e_k;  x_{k+1} = Phi x_k + Gamma u_k
        closed = np.block([[phi + gam @ ((kp + ki * period) * e), gam], [ki * period * e, np.eye(2)]])
        return float(np.max(np.abs(np.linalg.eigvals(closed))))

    lo, hi = 1e3, 1e5
    assert radius(lo) < 1.0 < radius(hi)
    for _ in range(50):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if radius(mid) < 1.0 else (lo, mid)
    mu_arm = 1.0 + lo / 20.0
    assert mu_arm == pytest.approx(predicted_critical_mu(SurfaceExperiment()), rel=0.01)  # 451.7 vs 450.5


def test_bad_parameters_are_refused() -> None:
    for bad in ({"k_env_n_m": 0.0}, {"b_env_n_s_m": -1.0}, {"k_desired_n_m": math.inf}, {"latency_ms": 50.0},
                {"arithmetic": "fixed"}, {"friction_scale": -1.0}):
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
    """One stiff-surface run, in process: byte for byte the pty run's (tests/rhino_hil/headless/test_inprocess.py
    compares them), at about half the CPU, which keeps these physics checks inside the suite's budget."""
    from rhino_hil.headless.inprocess import run_scenario_inprocess

    opts = {"k_env_n_m": k_env, "k_desired_n_m": 20.0, "hold_s": 0.8, **extra}
    return run_scenario_inprocess("stiff-surface", seed=1, options=opts)


PREDICTED_MU = 450.5  # the exact sampled loop at no latency, B_E = 0 (test_mu_and_prediction_...)


def test_below_the_predicted_boundary_the_press_rings_down_as_predicted() -> None:
    """mu = 338, 0.75 of the predicted 450.5: the kick rings the loop's mode and it dies away at its predicted rate."""
    res = _run(20.0 * (0.75 * PREDICTED_MU - 1.0))
    assert set(res) >= JSON_KEYS | {"oscillating", "oscillation_frequency_hz", "oscillation_amplitude_g"}
    assert res["mu"] == pytest.approx(0.75 * res["predicted_critical_mu"], rel=1e-3)
    assert res["finished"] and not res["supervisor_tripped"]
    assert res["oscillating"] is False and res["oscillation_amplitude_g"] is None
    assert res["oscillation_rms_g"] > 10.0  # it did ring: "steady" is the ring decaying, not a loop never excited
    assert res["predicted_growth_per_s"] < 0.0
    assert res["oscillation_growth_per_s"] == pytest.approx(res["predicted_growth_per_s"], abs=0.6)  # -1.45 vs -1.12
    assert 100.0 < res["force_max_g"] < 300.0  # the press at 100 g plus the kick (measured 161 g)


def test_just_above_the_predicted_boundary_the_press_oscillates() -> None:
    """mu = 676, 1.5x the predicted boundary: the ring grows until the pen bounces on the plate."""
    res = _run(20.0 * (1.5 * PREDICTED_MU - 1.0))
    assert res["mu"] == pytest.approx(1.5 * res["predicted_critical_mu"], rel=1e-3)
    assert res["predicted_growth_per_s"] > 0.0
    assert res["oscillating"] is True and res["oscillation_growth_per_s"] > 0.0
    assert res["oscillation_amplitude_g"] > 50.0
    # the linear mode is 26.1 Hz; the bouncing it grows into (contact lost every cycle) runs slower, measured 22.2 Hz
    assert 0.7 * res["predicted_frequency_hz"] < res["oscillation_frequency_hz"] < 1.1 * res["predicted_frequency_hz"]


@pytest.mark.soak
def test_far_above_the_predicted_boundary_the_press_oscillates() -> None:
    """mu = 20001 (44x the predicted 450.5): the contact breaks into a growing oscillation."""
    res = _run(4e5)
    assert res["mu"] > 40 * res["predicted_critical_mu"]
    assert res["oscillating"] is True and res["oscillation_frequency_hz"] > 20.0


@pytest.mark.soak
def test_the_arms_friction_holds_the_press_steady_above_the_linear_boundary() -> None:
    """With the virtual Rhino's gear friction on (friction_scale 1), mu = 676 presses steadily: the documented
    disagreement with the linear prediction (README, "The stiff-surface experiment")."""
    res = _run(20.0 * (1.5 * PREDICTED_MU - 1.0), friction_scale=1.0)
    assert res["friction_scale"] == 1.0 and res["predicted_growth_per_s"] > 0.0
    assert res["finished"] and res["oscillating"] is False
    assert res["oscillation_growth_per_s"] < -1.0  # measured -3.85/s: Coulomb friction damps the small ring


@pytest.mark.soak
def test_below_the_boundary_with_latency_and_above_it() -> None:
    """0.5 ms of host latency halves the boundary (225.6): mu = 170 rings down, mu = 340 oscillates."""
    pred = predicted_critical_mu(SurfaceExperiment(latency_ms=0.5))
    low = _run(20.0 * (0.75 * pred - 1.0), latency_ms=0.5)
    high = _run(20.0 * (1.5 * pred - 1.0), latency_ms=0.5)
    assert low["oscillating"] is False and low["finished"]
    assert high["oscillating"] is True


@pytest.mark.soak
def test_the_simulated_fig_4_9_map_agrees_with_the_exact_analysis(tmp_path: Path) -> None:
    """6 x 6 cells (k 10-300 N/m, k_E 1e2-1e6 N/m), a sweep on every core: 36 of 36 agreed when measured."""
    res = contact.simulate_map(np.geomspace(10.0, 300.0, 6), np.geomspace(1e2, 1e6, 6), hold_s=1.0,
                               cache_dir=str(tmp_path), progress=None)
    assert not res["failed"] and len(res["cells"]) == 36
    assert res["agreement"] >= 0.9, res["disagreements"]
    assert any(c["stable"] for c in res["cells"]) and any(not c["stable"] for c in res["cells"])
