"""The interaction port (analyze port), curve A with P inside the loop, and the unit-consistent cond(J)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rhino_hil.analysis import robustness as rb
from rhino_hil.analysis.port import PortSpec, port_report, port_response, z_width
from rhino_hil.analysis.sampled import SampledLoop
from rhino_hil.analysis.stability import MapSpec, arm_block_cond, boundary_slopes, default_theta, stability_map

W = np.logspace(-2, 3, 200)


def test_curve_a_with_p_is_mu_over_mu_minus_one() -> None:
    k, ke, p = 20.0, 200.0, 0.5
    z = np.zeros((1, 1))
    a = rb.curve_a(z, z, k * np.eye(1), ke * np.eye(1), z, W, p * np.eye(1))
    mu = p * (1 + ke / k)
    assert a == pytest.approx(np.full(W.size, abs(mu / (mu - 1))))
    # P = I: the thesis's 1 + k / k_E; a free channel constrains only when p != p0
    a1 = rb.curve_a(z, z, k * np.eye(1), ke * np.eye(1), z, W)
    assert a1 == pytest.approx(np.full(W.size, 1 + k / ke))
    free = rb.curve_a(z, z, k * np.eye(1), z, z, W, 2.0 * np.eye(1))
    assert free == pytest.approx(np.full(W.size, 2.0))
    assert np.all(np.isinf(rb.curve_a(z, z, k * np.eye(1), z, z, W, 2.0 * np.eye(1), p_nominal=2.0)))


@pytest.mark.parametrize("p_z", [0.3, 3.0])
def test_test_regions_with_p_inside_are_proofs(p_z: float) -> None:
    """Every cell a singular value test proves is stable in the exact continuous and sampled loops."""
    spec = MapSpec(np.logspace(0, 3, 8), np.logspace(1, 6, 8), p_task=(2.0, p_z, 2.0))
    smap = stability_map(spec, mimo=False)
    for name in ("cond", "scaled", "refined", "direct"):
        assert not np.any(smap.regions[name] & ~smap.regions["continuous"]), name
    assert not np.any(smap.regions["direct_sampled"] & ~smap.regions["exact_sampled"])
    slopes = boundary_slopes(spec)
    assert slopes["cond"] <= slopes["refined"] <= slopes["direct"] + 1e-9
    # p_z = 0.3 against lateral P = 2: |2 / (2 - 0.3)| = 1.18 is below the tracking loop's peak, so the
    # free lateral channels already use up curve A and nothing is proven (an honest limit of the test)
    assert (slopes["cond"] > 0.0) == (p_z >= 1.0)


def test_cond_j_is_the_arm_block() -> None:
    spec = MapSpec(np.array([20.0]), np.array([100.0]), theta_rad=default_theta())
    c = arm_block_cond(spec.jacobian)
    assert c == pytest.approx(float(np.linalg.cond(spec.jacobian[:2, :2])))
    assert 1.0 <= c < 1.2 < 4.0 < float(np.linalg.cond(spec.jacobian))  # the mixed-unit 3x3 figure is 4.56
    assert stability_map(spec).cond_j == pytest.approx(c)


def test_port_follows_the_command_at_low_frequency_and_departs_above_the_loop() -> None:
    spec = PortSpec(k_n_m=20.0)
    w = np.array([0.01, 0.1, 100.0])
    r = port_response(spec, w)
    ratio = r["continuous"] / r["commanded"]
    assert abs(ratio[0] - 1) < 1e-3 and abs(ratio[1] - 1) < 5e-3
    assert abs(ratio[2]) > 100  # far above the position loop the velocity-source arm is rigid
    # closed form of Z_cmd / h_p with h_p = p q / (1 + p q)
    lp = SampledLoop()
    s = 1j * w
    q = lp.plant_gain_rad_per_vs / (s * (lp.motor_tau_s * s + 1)) * (lp.kp_v_per_rad + lp.ki_v_per_rad_s / s)
    assert r["continuous"] == pytest.approx(20.0 * (1 + q) / q, rel=1e-12)
    assert abs(r["sampled"][1] / r["continuous"][1] - 1) < 1e-3


def test_z_width_is_the_exact_boundary_and_grows_with_damping() -> None:
    spec = PortSpec(k_n_m=20.0)
    kw = z_width(spec, np.array([0.0, 5.0, 50.0]))
    assert kw[0] == pytest.approx(20.0 * (SampledLoop().critical_gain() - 1), rel=1e-3)
    assert kw[0] < kw[1] < kw[2]
    late = z_width(PortSpec(k_n_m=20.0, latency_ms=1.0), np.array([0.0]))
    assert late[0] < kw[0] / 2


def test_port_report_and_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    rep = port_report(PortSpec(k_n_m=20.0, latency_ms=0.5))
    assert rep["controller"].startswith("position-based impedance")
    assert rep["continuous"]["passive"] is True
    assert rep["sampled"]["passive"] is False and rep["sampled"]["non_passive_from_rad_s"] > 10.0
    assert rep["singular_value_test"]["max_k_env_n_m"] < rep["z_width"][0]["max_k_env_n_m"]
    from rhino_hil.cli import main

    assert main(["analyze", "port", "--json", "--latency-ms", "1"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["spec"]["latency_ms"] == 1.0
    assert math.isfinite(data["z_width"][0]["max_k_env_n_m"])
