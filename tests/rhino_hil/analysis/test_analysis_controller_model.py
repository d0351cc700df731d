"""The implemented controller against the analysed model: same loop, same eigenvalues."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rhino_hil.analysis.lockstep import simulate_model_plant
from rhino_hil.analysis.sampled import SampledLoop


def test_controller_on_the_thesis_plant_decays_at_the_predicted_rate() -> None:
    k, ratio = 200.0, 200.0  # radial axis, P_r = 2: mu = 2 (1 + 200) = 402, below mu_crit = 450
    mu = 2.0 * (1.0 + ratio)
    predicted = math.log(float(SampledLoop().scalar_radius(np.array([mu]))[0])) / 1e-3
    got = simulate_model_plant(k, k * ratio, seconds=2.6)
    assert predicted < 0
    assert got["growth_rate_per_s"] == pytest.approx(predicted, rel=0.2)
    assert not got["saturated"] and got["contact_fraction_late"] == 1.0


def test_controller_beyond_the_exact_boundary_bounces_off_the_wall() -> None:
    # mu = 602 > mu_crit: the oscillation grows until the tool leaves the one-sided wall (chatter)
    unstable = simulate_model_plant(200.0, 200.0 * 300.0, seconds=2.0)
    stable = simulate_model_plant(200.0, 200.0 * 150.0, seconds=2.0)
    assert unstable["contact_fraction_late"] < 0.9
    assert stable["contact_fraction_late"] == 1.0
