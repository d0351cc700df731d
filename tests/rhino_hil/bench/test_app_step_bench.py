"""The in-process part of ``bench loop --handler app`` gets the pen onto the table and reports every stage."""

from __future__ import annotations

import math

from rhino_hil.benchmarks.app_step import WRITING_BAND_G, run_app_step


def test_app_step_bench_measures_the_app_writing_on_the_table() -> None:
    r = run_app_step(cycles=200, rounds=1)
    lo, hi = WRITING_BAND_G
    assert all(lo <= f <= hi for f in r["contact_f_z_g"]) and not r["tripped"]
    stages = r["stages_p50_us"]
    assert set(stages) == {"state", "forces", "motion", "reference_model", "impedance_jinv", "regulator",
                           "supervisor", "log_row", "other", "step"}
    assert all(math.isfinite(v) and v >= 0.0 for k, v in stages.items() if k != "other")
    assert r["step_p50_us"] > 0.0 and r["hold_step_p50_us"] > 0.0
    assert r["ratios"]["step_p50"] == r["step_p50_us"] / r["hold_step_p50_us"]
