"""Shared helpers for the controller-core tests: an ideal joint plant discretised exactly."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from rhino_hil.control import defaults as td


class IdealPlant:
    """Six independent joints ``theta' = w``, ``tau w' = g u - w`` (DESIGN §1: g = 0.1 rad/(V s), tau = 0.1 s).

    Exact zero-order-hold discretisation at ``period_s`` (the voltage is held over a period, as the
    device does), plus an optional constant input disturbance in volts (friction-like, thesis Fig. 4-3).
    """

    def __init__(self, theta0: np.ndarray, period_s: float = td.LOOP_PERIOD_S, disturbance_v: float = 0.0) -> None:
        g, tau = td.PLANT_GAIN_RAD_PER_VS, td.MOTOR_TIME_CONSTANT_S
        aug = np.zeros((3, 3))
        aug[0, 1] = 1.0
        aug[1, 1] = -1.0 / tau
        aug[1, 2] = g / tau
        e = scipy.linalg.expm(aug * period_s)
        self._c = (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]), float(e[0, 2]), float(e[1, 2]))
        self._theta = [float(v) for v in theta0]
        self._omega = [0.0] * len(self._theta)
        self.disturbance_v = disturbance_v

    @property
    def theta(self) -> np.ndarray:
        """Joint angles in radians."""
        return np.array(self._theta)

    def step(self, volts: np.ndarray) -> np.ndarray:
        """Apply ``volts`` for one period (plain floats: the tests run many thousands); return the angles."""
        a00, a01, a10, a11, b0, b1 = self._c
        d = self.disturbance_v
        th, w = self._theta, self._omega
        for j, u in enumerate(np.asarray(volts, dtype=float).tolist()):
            u += d
            th[j], w[j] = a00 * th[j] + a01 * w[j] + b0 * u, a10 * th[j] + a11 * w[j] + b1 * u
        return np.array(th)


@pytest.fixture
def plant_factory() -> type[IdealPlant]:
    """The :class:`IdealPlant` class."""
    return IdealPlant
