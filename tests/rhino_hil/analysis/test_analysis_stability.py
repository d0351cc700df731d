"""The stability map: nested regions, closed-form slopes, the commands."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rhino_hil.analysis import lockstep
from rhino_hil.analysis.sampled import SampledLoop
from rhino_hil.analysis.stability import REGIONS, MapSpec, boundary_slopes, stability_map
from rhino_hil.cli import main


@pytest.fixture(scope="module")
def small_map() -> tuple[MapSpec, object]:
    spec = MapSpec(np.logspace(0, 3, 12), np.logspace(1, 6, 14), loop=SampledLoop(latency_s=0.3e-3))
    return spec, stability_map(spec)


def test_regions_are_nested_and_never_prove_an_unstable_cell(small_map: tuple) -> None:
    _, smap = small_map
    r = smap.regions
    assert set(r) == set(REGIONS)
    assert np.all(r["cond"] <= r["scaled"]) and np.all(r["scaled"] <= r["direct"])
    assert np.all(r["direct"] == r["refined"])  # H = h I: eq. 3-27 is exact
    for name in REGIONS[:5]:
        assert not np.any(r[name] & ~r["exact_sampled"])
    assert np.all(r["exact_sampled"] <= r["continuous"]) and r["continuous"].all()
    cons = smap.conservativeness()
    assert 0 < cons["cond"]["fraction_of_stable_proven"] < cons["direct"]["fraction_of_stable_proven"] < 1


def test_mimo_and_per_eigenvalue_exact_maps_agree(small_map: tuple) -> None:
    spec, smap = small_map
    fast = stability_map(spec, mimo=False)
    assert np.array_equal(fast.regions["exact_sampled"], smap.regions["exact_sampled"])
    assert fast.spectral_radius == pytest.approx(smap.spectral_radius, rel=1e-6)


def test_grid_boundaries_follow_the_closed_form_slopes(small_map: tuple) -> None:
    spec, smap = small_map
    slopes = boundary_slopes(spec)
    ratio = spec.k_env_n_m[None, :] / spec.k_task_n_m[:, None]
    for name in ("cond", "direct", "exact_sampled"):
        predicted = ratio < slopes[name]
        near = np.abs(np.log(ratio / slopes[name])) < 0.05  # cells on the line may go either way
        assert np.array_equal(predicted[~near], smap.regions[name][~near])
    assert slopes["continuous"] == math.inf
    assert slopes["cond"] < slopes["scaled"] < slopes["direct"] < slopes["exact_sampled"]


def test_wall_scene_file_loads_with_the_set_stiffness(tmp_path: Path) -> None:
    from virtual_rhino.scene import load_scene

    path = tmp_path / "wall_map.toml"
    path.write_text(lockstep.wall_scene_text(12345.0), encoding="utf-8")
    scene = load_scene(str(path))
    planes = scene.planes
    assert len(planes) == 1 and planes[0].stiffness_n_m == pytest.approx(12345.0)


def test_classification_of_records() -> None:
    t = np.arange(800) * 1e-3
    settled = {"f_r_n": list(-2.0 + 0.5 * np.exp(-10 * t) * np.sin(150 * t)), "tripped": ""}
    ringing = {"f_r_n": list(-2.0 + 1.0 * np.sin(150 * t)), "tripped": ""}
    growing = {"f_r_n": list(-2.0 + 0.01 * np.exp(3 * t) * np.sin(150 * t)), "tripped": ""}
    drifting = {"f_r_n": list(-2.0 + 0.5 * np.exp(-1.45 * t)), "tripped": ""}
    assert lockstep._classify(settled, 2.0)["stable"]
    assert lockstep._classify(drifting, 2.0)["stable"]  # the slow PI pole is no instability
    assert lockstep._classify(ringing, 2.0)["reason"] == "sustained oscillation"
    assert lockstep._classify(growing, 2.0)["reason"] == "growing oscillation"
    assert not lockstep._classify({"f_r_n": [], "tripped": "cell_saturated"}, 2.0)["stable"]


def test_commands_print_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", "stability", "--n", "6", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["max_k_env_over_k"]["exact_sampled"] > data["max_k_env_over_k"]["direct"] > 0
    assert main(["analyze", "robustness", "--json", "--k-env", "1000"]) == 0
    rob = json.loads(capsys.readouterr().out)
    assert rob["verdicts"]["direct"]["proven_safe"] is False
    assert (
        main(
            [
                "analyze",
                "robustness",
                "--planar",
                "--alpha",
                "30,10",
                "--h",
                "tau:0.02,0.01",
                "--k",
                "100",
                "--b",
                "20",
                "--m",
                "1",
                "--k-env",
                "100",
                "--m-env",
                "0.1",
            ]
        )
        == 0
    )
    assert "refined" in capsys.readouterr().out


def test_some_figures_are_written(tmp_path: Path, small_map: tuple) -> None:
    from rhino_hil.analysis import plots

    _, smap = small_map
    paths = [plots.fig_4_9(tmp_path, smap)]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.bench
def test_lockstep_grid_agrees_with_the_exact_analysis(tmp_path: Path) -> None:
    spec = MapSpec(np.logspace(1, 3, 4), np.logspace(3, 6, 4), axis=0, theta_rad=lockstep.contact_theta())
    sim = lockstep.simulate_grid(spec, 3, cache_dir=str(tmp_path), duration_s=1.0)
    print(json.dumps({k: v for k, v in sim.items() if k != "cells"}))
    assert sim["agreement_with_exact"] >= 2 / 3
