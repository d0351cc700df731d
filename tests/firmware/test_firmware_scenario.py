"""``scenario run writing-uncertain`` through the C firmware in lockstep: the Python device's targets and figures.

Both devices run the same scene, seed and program in lockstep with the one Python physics;
the firmware must meet the same targets and give every figure within 10 % of the Python
device's (SPEC 1.1 refuses the one command answering the TELEMETRY before each ENABLE,
which shifts a run by a period; everything else is the same Plant.step calls).  Each run
takes minutes of wall time, so this is a soak test; the default suite checks the physics
coupling period for period in ``test_firmware_device.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rhino_hil.headless.metrics import check_targets
from rhino_hil.headless.scenarios import run_scenario

FIGURES = ("peak_force_g", "force_min_g", "force_mean_g", "force_max_g", "lateral_rms_error_mm",
           "tracking_rms_error_mm", "device_time_s", "contact_cycles")  # fmt: skip


@pytest.mark.soak
@pytest.mark.timeout(1800)
def test_writing_uncertain_through_the_firmware(firmware_build: Path) -> None:
    fw = run_scenario("writing-uncertain", port="spawn:?device=firmware&lockstep=1")
    py = run_scenario("writing-uncertain", port="spawn:")
    assert check_targets(fw) == [] and check_targets(py) == []
    assert fw["finished"] and not fw["supervisor_tripped"]
    for key in FIGURES:
        assert fw[key] == pytest.approx(py[key], rel=0.10), (key, fw[key], py[key])
    for run_fw, run_py in zip(fw["runs"], py["runs"], strict=True):
        for key in ("force_mean_g", "lateral_rms_error_mm"):
            assert run_fw[key] == pytest.approx(run_py[key], rel=0.10), (key, run_fw[key], run_py[key])
    print({k: (fw[k], py[k]) for k in FIGURES})
