"""Load cells: readings against the true contact force, noise, saturation, grip offsets, nonlinearity."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from plantkit import ik, run, scene_from_text, servo

from virtual_rhino.physics import Plant
from virtual_rhino.physics.constants import (
    CELL_COUNTS_PER_G,
    CELL_NOISE_G,
    CELL_RANGE_G,
    ELBOW,
    GRAMS_PER_N,
    GRIPPER,
    SHOULDER,
)
from virtual_rhino.physics.loadcell import LoadCells

Z, X, Y = 0, 1, 2  # channel offsets within a cell


def _mean_grams(plant: Plant, volts: Callable[[Plant], np.ndarray] | np.ndarray, samples: int) -> np.ndarray:
    """Average of the six channels in grams over ``samples`` steps (one cell sample per step)."""
    acc = np.zeros(6)
    for _ in range(samples):
        plant.step(volts(plant) if callable(volts) else volts, 1e-3)
        acc += np.array(plant.cell_raw()) / np.array(CELL_COUNTS_PER_G)
    return acc / samples


SOFT_TABLE = """
version = 1
name = "soft_table"
[tool]
mass_g = 10.0
width_m = 0.010
preload_n = 8.0
[[plane]]
name = "table"
point_m = [0.0, 0.0, 0.05]
normal = [0.0, 0.0, 1.0]
stiffness_n_m = 2000.0
damping_n_s_m = 10.0
friction = 0.25
"""


def test_readings_match_a_known_contact_force_after_tare(tmp_path: Path) -> None:
    """A soft table, so that a force within the cells' z range is millimetres of penetration."""
    plant = Plant(scene_from_text(tmp_path, SOFT_TABLE), seed=5)
    h = plant.surfaces[0].q0[2]
    phi1, phi2 = ik(0.25, h + 0.01)
    above = servo({ELBOW: phi2, SHOULDER: phi1})
    run(plant, above, 1.5)
    tare = _mean_grams(plant, above, 400)  # bias + pen weight + grip offset, in the air
    phi1, phi2 = ik(0.25, h - 0.003)
    press = servo({ELBOW: phi2, SHOULDER: phi1})
    run(plant, press, 1.5)
    f_r, f_z, tau_psi = plant.tool_force_n()
    assert 2.0 < f_z < 9.0  # within the z range of the pair (2 x 500 g)
    reading = _mean_grams(plant, press, 400) - tare
    assert plant.tool_force_n() == (f_r, f_z, tau_psi)  # at rest during the average
    expect_z, expect_x = f_z * GRAMS_PER_N, f_r * GRAMS_PER_N
    # 1 % nonlinearity at full scale, noise 0.5 g / sqrt(400) per channel
    assert reading[Z] + reading[3 + Z] == pytest.approx(expect_z, rel=0.01, abs=0.5)
    assert reading[X] + reading[3 + X] == pytest.approx(expect_x, rel=0.01, abs=0.5)
    assert abs(reading[Y] + reading[3 + Y]) < 0.5  # no tangential force at psi = 0
    assert reading[Z] == pytest.approx(reading[3 + Z], abs=0.5)  # the tool is held symmetrically


def test_noise_is_half_a_gram_rms() -> None:
    plant = Plant("free", seed=9)
    counts = []
    for _ in range(3000):
        plant.step(np.zeros(6), 1e-3)
        counts.append(plant.cell_raw())
    grams = np.array(counts) / np.array(CELL_COUNTS_PER_G)
    sd = grams.std(axis=0)
    assert sd == pytest.approx(np.full(6, CELL_NOISE_G), rel=0.1)


def test_squeeze_cancels_in_l_plus_r_but_the_grip_offset_does_not() -> None:
    plant = Plant("free", seed=21)
    assert plant.grip_force_n() == pytest.approx(8.0)
    first = _mean_grams(plant, np.zeros(6), 300)
    open_v = np.zeros(6)
    open_v[GRIPPER] = -3.0
    run(plant, open_v, 0.5)
    assert plant.grip_force_n() == 0.0
    released = _mean_grams(plant, np.zeros(6), 300)
    close_v = np.zeros(6)
    close_v[GRIPPER] = 2.0
    run(plant, close_v, 1.5)
    run(plant, np.zeros(6), 1.5)  # motor off: the squeeze back-drives the gear until its friction holds
    grip = plant.grip_force_n()
    assert grip > 5.0
    second = _mean_grams(plant, np.zeros(6), 300)
    # the squeeze itself: +grip on Ly, -grip on Ry
    squeeze_g = grip * GRAMS_PER_N
    assert second[Y] - released[Y] == pytest.approx(squeeze_g, rel=0.1)
    assert second[3 + Y] - released[3 + Y] == pytest.approx(-squeeze_g, rel=0.1)
    # the offsets of the two grips differ per channel and do not cancel in L + R: nulling matters
    shift = (second[[Z, X]] + second[[3 + Z, 3 + X]]) - (first[[Z, X]] + first[[3 + Z, 3 + X]])
    assert np.abs(shift).max() > 5.0  # g; noise of these means is 0.04 g


def test_saturation_at_110_percent_of_range() -> None:
    plant = Plant("free", seed=2)
    close_v = np.zeros(6)
    close_v[GRIPPER] = 12.0
    run(plant, close_v, 2.0)
    raw = plant.cell_raw()
    limit_y = round(1.10 * CELL_RANGE_G[Y] * CELL_COUNTS_PER_G[Y])
    assert raw[Y] == limit_y and raw[3 + Y] == -limit_y
    assert plant.cell_saturated_bits() == (1 << Y) | (1 << (3 + Y))
    assert all(-32768 <= c <= 32767 for c in raw)


def test_nonlinearity_is_one_percent_at_full_scale() -> None:
    cells = LoadCells(seed=0, noise_g=0.0)
    cells.bias_g = (0.0,) * 6
    for per_cell_g in (100.0, 250.0, 500.0):
        fz = 2 * per_cell_g / GRAMS_PER_N
        raw = cells.raw(fz, 0.0, 0.0, 0.0, 0.0)
        reading = raw[Z] / CELL_COUNTS_PER_G[Z]
        expect = per_cell_g * (1 - 0.01 * per_cell_g / CELL_RANGE_G[Z])
        assert reading == pytest.approx(expect, abs=0.5 / CELL_COUNTS_PER_G[Z])
    assert math.isclose(cells.raw(2 * 500.0 / GRAMS_PER_N, 0, 0, 0, 0)[Z] / 40.0, 495.0, abs_tol=0.02)


def test_every_channel_uses_its_design_scale() -> None:
    """Each channel alone at half its range reads range/2 x (1 - 0.5 %) x counts_per_g."""
    cells = LoadCells(seed=0, noise_g=0.0)
    for ch in range(6):
        bias = [0.0] * 6
        bias[ch] = CELL_RANGE_G[ch] / 2  # drive one channel through its bias
        cells.bias_g = tuple(bias)
        raw = cells.raw(0.0, 0.0, 0.0, 0.0, 0.0)
        expect = [0] * 6
        expect[ch] = round(CELL_RANGE_G[ch] / 2 * (1 - 0.005) * CELL_COUNTS_PER_G[ch])
        assert raw == tuple(expect)


def test_counts_computed_ahead_are_those_of_the_sample_by_sample_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """Runs of equal inputs are computed ahead in numpy: the same counts and clip bits, bit for bit.

    The input script crosses a noise refill (1024 samples), changes inputs in the middle of a
    computed-ahead chunk, and holds an input that clips (those runs stay sample by sample).
    """
    import virtual_rhino.physics.loadcell as loadcell

    script: list[tuple[float, float, float, float, float]] = []
    script += [(0.0, 0.0, 0.0, 8.0, 10.0)] * 700  # pen gripped in the air
    script += [(0.5 + 1e-3 * i, -0.2, 0.1, 8.0, 10.0) for i in range(50)]  # contact: changes every sample
    script += [(2.0, 0.3, 0.0, 8.0, 10.0)] * 300  # pressing at rest
    script += [(2.0, 0.3, 0.0, 200.0, 10.0)] * 200  # squeeze beyond the y range: clips
    script += [(0.0, 0.0, 0.0, 0.0, 0.0)] * 900
    ahead = LoadCells(seed=11)
    used_ahead = False
    out_ahead = []
    for args in script:
        out_ahead.append((ahead.raw(*args), ahead.saturated_bits))
        used_ahead = used_ahead or ahead._pre_hi > 0  # white-box: the fast path did run
    monkeypatch.setattr(loadcell, "_RUN_BEFORE_CHUNK", 1 << 30)
    single = LoadCells(seed=11)
    out_single = [(single.raw(*args), single.saturated_bits) for args in script]
    assert used_ahead
    assert out_ahead == out_single
    assert any(bits for _, bits in out_single)  # the clipping run was exercised
