"""Thesis claims: our numpy recomputation against python-control and against closed forms."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from rhino_hil.analysis import thesis as th
from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin


@pytest.fixture(scope="module")
def report() -> dict:
    return th.thesis_report()


def test_p_control_poles_are_roots_of_the_closed_loop(report: dict) -> None:
    got = sorted(p[0] for p in report["poles_p_k2"])
    # 0.1 s^2 + s + 2 = 0  ->  s = -5 +- sqrt(5)
    assert got == pytest.approx([-5 - math.sqrt(5), -5 + math.sqrt(5)], abs=1e-12)
    cl = control.feedback(td.NORMALISED_P_ONLY_K * th.motor_tf(), 1)
    assert sorted(np.real(control.poles(cl))) == pytest.approx(got, abs=1e-9)
    assert report["poles_p_k2_agree"]


def test_pi_poles_cross_checked_with_python_control(report: dict) -> None:
    ours = np.array([complex(*p) for p in report["poles_pi_k4"]])
    theirs = control.poles(control.feedback(th.pi_tf() * th.motor_tf(), 1))
    key = lambda z: (round(z.real, 9), round(z.imag, 9))  # noqa: E731
    assert sorted(ours, key=key) == pytest.approx(sorted(theirs, key=key), abs=1e-9)
    assert report["poles_pi_k4_agree"]  # -1.45, -4.28 +- 3.05j to the printed digits


def test_phase_margin_by_bisection_matches_python_control(report: dict) -> None:
    # own numpy: |L(jw)| = 1 by bisection, then the phase there
    def mag(w: float) -> float:
        s = 1j * w
        return abs(4 * (s + 1) / (s * s * (0.1 * s + 1)))

    lo, hi = 0.1, 100.0
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if mag(mid) > 1 else (lo, mid)
    s = 1j * lo
    pm = 180.0 + math.degrees(np.angle(4 * (s + 1) / (s * s * (0.1 * s + 1))))
    assert report["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    assert report["gain_crossover_rad_s"] == pytest.approx(lo, rel=1e-6)
    assert report["phase_margin_agree"]  # 54.4 deg vs the printed 54


def test_bandwidth_limit_is_the_breakaway_real_part(report: dict) -> None:
    bw = report["bandwidth"]
    assert bw["max_slowest_pole_decay_rad_s"] == pytest.approx(1 / (2 * td.MOTOR_TIME_CONSTANT_S), rel=1e-9)
    by_gain = bw["closed_loop_3db_bandwidth_rad_s_by_gain"]
    assert by_gain["50"] > 5.0 > by_gain["2"]  # the -3 dB bandwidth itself is not capped


def test_eq_3_4_minus_sign_gives_unstable_h_with_dc_gain_minus_one(report: dict) -> None:
    sign = report["eq_3_4_sign"]
    assert max(p[0] for p in sign["poles_with_minus_sign"]) > 0
    assert sign["h_dc_with_minus_sign"] == pytest.approx(-1.0, abs=1e-6)
    assert sign["h_dc_with_plus_sign"] == pytest.approx(1.0, abs=1e-9)


def test_table_3_1_svd_matches_eigenvalues_of_eq_3_19(report: dict) -> None:
    for row in report["table_3_1"]:
        a = math.radians(row["alpha_deg"])
        jtj = kin.planar_jacobian(0.3, 0.3 - a).T @ kin.planar_jacobian(0.3, 0.3 - a)
        ev = np.sqrt(np.clip(np.linalg.eigvalsh(jtj), 0, None))
        assert row["sigma_max_computed"] == pytest.approx(ev[1], abs=1e-12)
        assert row["sigma_min_computed"] == pytest.approx(ev[0], abs=1e-7)
        assert row["sigma_max_computed"] == pytest.approx(row["sigma_max_correct_form"], abs=1e-12)
        if 0 < row["alpha_deg"] <= 90:
            assert row["cond_computed"] == pytest.approx(1 / math.tan(a / 2), rel=1e-9)


def test_table_3_1_printed_values_follow_the_misprinted_forms(report: dict) -> None:
    rows = [r for r in report["table_3_1"] if r["cond_thesis"] is not None]
    matches = [r["thesis_matches_printed_forms"] for r in rows]
    assert sum(matches) >= len(rows) - 1  # all but alpha = 30 (printed 7.83, the form gives 7.87)
    assert not any(r["thesis_matches_jacobian"] for r in rows)
    for r in report["table_3_1"]:
        if r["sigma_min_thesis"] is not None:
            assert r["sigma_min_eq_3_20"] == pytest.approx(r["sigma_min_thesis"], abs=6e-5)
    row90 = report["table_3_1"][-1]
    assert row90["cond_computed"] == pytest.approx(1.0) and row90["cond_thesis"] == pytest.approx(3.73)


def test_near_origin_claim(report: dict) -> None:
    near = report["near_origin"]
    r = near["r"]
    assert near["cond_computed"] == pytest.approx(math.sqrt(4 - r * r) / r, rel=1e-9)  # tan(alpha/2) form
    assert near["cond_from_printed_forms"] == pytest.approx(23.0, abs=0.6)
    assert not near["agree"]


def test_det_j_and_singular_set(report: dict) -> None:
    dj = report["det_j"]
    assert dj["max_err_d2_form"] < 1e-12
    assert dj["max_err_printed_form_at_d_m"] > 0.01  # d sin() is wrong for d != 1
    assert dj["singular_alpha_deg"] == [0.0, 180.0]
    assert dj["singular_radii"] == pytest.approx([2.0, 0.0], abs=1e-12)


def test_eq_3_35_and_3_37(report: dict) -> None:
    assert report["d_max"] == pytest.approx(1 / 3, abs=1e-6)
    assert report["eq_3_35"]["omega_tau_at_max"] == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    b = report["eq_3_37"]
    assert b["sup_lambda_minus_1"] == pytest.approx(1.0, abs=1e-4) and b["sup_lambda_minus_1"] < math.sqrt(2)
    for v in b["by_cond"].values():
        assert v["sup_exact_norm"] <= v["sup_of_eq_3_36_right_side"] <= v["printed_bound"]


def test_report_is_json_with_the_issue_keys(report: dict) -> None:
    from rhino_hil.analysis.cli import _finite

    text = json.dumps(_finite(report))
    data = json.loads(text)
    for key in ("table_3_1", "poles_p_k2", "poles_pi_k4", "phase_margin_deg", "d_max"):
        assert key in data
    row = data["table_3_1"][1]
    assert set(row) >= {"alpha_deg", "cond_thesis", "cond_computed", "sigma_min_computed", "sigma_max_computed"}
    assert "XX" in th.format_report(report) and "ok" in th.format_report(report)


def test_eq_3_7_derived_form_and_eq_3_2_sign(report: dict) -> None:
    e = report["eq_3_7"]
    assert e["max_rel_err_derived"] < 1e-12 < 0.01 < e["max_rel_err_as_copied"]
    assert min(p[0] for p in e["poles_with_eq_3_2_minus_b"]) > 0  # -B s: unstable reference model
