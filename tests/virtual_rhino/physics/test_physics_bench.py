"""Benchmark (``pytest -m bench``): median wall time of ``Plant.step(dt = 1 ms)`` per scene.

Target (issue 3): <= 20 us median, so that the device with its protocol work runs >= 20x real
time at 1 kHz.  The baseline, taken in the same run, is one ``ArmModel.terms`` call plus the
six sin/cos a substep needs: the irreducible arithmetic of the arm, so the ratio says how much
the rest (motors, contact, friction, stops, bookkeeping) costs on this machine today.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import pytest
from plantkit import ik, run, servo

from virtual_rhino.physics import Plant
from virtual_rhino.physics.arm import ArmModel
from virtual_rhino.physics.constants import ELBOW, SHOULDER, WAIST

TARGET_US = 20.0


def _median_us(fn: Callable[[], object], n: int = 5000) -> float:
    samples = []
    clock = time.perf_counter_ns
    for _ in range(n):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return float(np.median(samples)) / 1e3


def _baseline_us() -> float:
    arm = ArmModel()

    def work() -> None:
        s1, c1, s2, c2 = math.sin(0.3), math.cos(0.3), math.sin(2.5), math.cos(2.5)
        math.sin(0.1)
        math.cos(0.1)
        arm.terms(s1, c1, s2, c2, 0.1, 0.2, 0.3)

    return _median_us(work)


def _in_contact(scene: str, r_m: float, z_m: float, psi: float = 0.0) -> tuple[Plant, np.ndarray]:
    plant = Plant(scene, seed=1)
    phi1, phi2 = ik(r_m, z_m)
    ctl = servo({ELBOW: phi2, SHOULDER: phi1, WAIST: psi})
    run(plant, ctl, 1.5)
    return plant, ctl(plant)


@pytest.mark.bench
def test_plant_step_median_time() -> None:
    base = _baseline_us()
    cases: dict[str, tuple[Plant, np.ndarray]] = {
        "free, moving": (Plant("free", seed=1), np.array([2.0, 2.0, 2.0, 1.0, 1.0, 0.0])),
        "table, pressing": _in_contact("table", 0.25, 0.02),
        "wall 1e5, pressing": _in_contact("wall", 0.31, 0.10),
        "frame, moving sheet": _in_contact("frame", 0.25, 0.045),
    }
    print(f"\nbaseline (arm terms + 6 trig): {base:.2f} us median")
    worst = 0.0
    for name, (plant, volts) in cases.items():

        def step(p: Plant = plant, v: np.ndarray = volts) -> None:
            p.step(v, 1e-3)

        def period(p: Plant = plant, v: np.ndarray = volts) -> None:
            p.step(v, 1e-3)
            p.encoder_counts()
            p.limit_bits()
            p.cell_raw()

        med = _median_us(step)
        sensors = _median_us(period)
        worst = max(worst, med)
        print(f"{name:22s} step {med:6.2f} us median ({med / base:4.1f}x baseline); with sensors {sensors:6.2f} us")
    print(f"target {TARGET_US} us: {'met' if worst <= TARGET_US else 'MISSED'} (worst {worst:.2f} us)")
    assert worst < 5 * TARGET_US  # generous: a shared machine; the printed numbers are the result
