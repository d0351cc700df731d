"""Same seed, same calls: bit-identical outputs; another seed: another world."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from virtual_rhino.physics import Plant


def _trace(scene: str, seed: int) -> list[tuple[object, ...]]:
    plant = Plant(scene, seed=seed)
    out: list[tuple[object, ...]] = []
    for i in range(1500):
        t = i * 1e-3
        volts = np.array([3 * math.sin(3 * t), 4 * math.sin(2 * t) + 2, 2 * math.cos(t), 1.0, -1.0, 0.5 * math.sin(t)])
        plant.step(volts, 1e-3)
        out.append((plant.encoder_counts(), plant.cell_raw(), plant.limit_bits(), plant.tool_force_xyz_n()))
    return out


def test_same_seed_gives_bit_identical_outputs() -> None:
    a = _trace("table", 42)
    random.seed(1)  # global generators must not matter
    np.random.seed(1)
    b = _trace("table", 42)
    assert a == b
    assert any(row[3] != (0.0, 0.0, 0.0) for row in a)  # the trace did touch the table


def test_another_seed_gives_another_world() -> None:
    a, b = Plant("table", seed=1), Plant("table", seed=2)
    assert a.truth() != b.truth()
    assert a.cell_raw() != b.cell_raw()
    c1, c2 = Plant("crank", seed=1), Plant("crank", seed=2)
    assert c1.truth()["crank.radius_m"] != c2.truth()["crank.radius_m"]


def test_cell_sample_is_cached_per_step() -> None:
    plant = Plant("free", seed=3)
    plant.step(np.zeros(6), 1e-3)
    first = plant.cell_raw()
    assert plant.cell_raw() == first  # reading twice in one period does not advance the noise
    plant.step(np.zeros(6), 1e-3)
    assert plant.cell_raw() != first


def test_a_long_step_is_split_into_substeps() -> None:
    """One 10 ms step equals ten 1 ms steps of the same voltages (equal substeps, same integrator)."""
    volts = np.array([2.0, 3.0, -2.0, 1.0, 1.0, 0.0])
    a, b = Plant("table", seed=4), Plant("table", seed=4)
    for _ in range(50):
        a.step(volts, 10e-3)
        for _ in range(10):
            b.step(volts, 1e-3)
    np.testing.assert_allclose(a.joint_angles_rad(), b.joint_angles_rad(), rtol=0, atol=1e-12)
    assert a.encoder_counts() == b.encoder_counts()
    assert abs(a.time_s - 0.5) < 1e-12 and abs(b.time_s - 0.5) < 1e-12


def test_voltages_are_read_at_every_step() -> None:
    """An array changed in place, new tuples, one tuple passed again: the same physics each way."""
    script = [(round(3 * math.sin(0.01 * i), 1), 2.0, -1.0, 1.0 if i < 300 else 0.0, -1.0, 0.5) for i in range(600)]
    arr_plant, tup_plant, held_plant = Plant("table", seed=8), Plant("table", seed=8), Plant("table", seed=8)
    arr = np.zeros(6)
    held: tuple[float, ...] = ()
    for volts in script:
        arr[:] = volts  # the same ndarray object every step
        arr_plant.step(arr, 1e-3)
        tup_plant.step(tuple(volts), 1e-3)
        if held != volts:
            held = volts  # one tuple object for as long as the voltages stay the same
        held_plant.step(held, 1e-3)
    a, b, c = (p.joint_angles_rad() + p.encoder_counts() + p.cell_raw() for p in (arr_plant, tup_plant, held_plant))
    assert a == b == c
    with pytest.raises(ValueError, match="finite"):
        held_plant.step((math.nan, 0.0, 0.0, 0.0, 0.0, 0.0), 1e-3)
