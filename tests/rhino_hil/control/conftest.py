"""Shared helpers for the controller-core tests: an ideal joint plant discretised exactly."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from rhino_hil import thesis_defaults as td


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
        self._ad = e[:2, :2]
        self._bd = e[:2, 2]
        self.theta = np.array(theta0, dtype=float)
        self.omega = np.zeros_like(self.theta)
        self.disturbance_v = disturbance_v

    def step(self, volts: np.ndarray) -> np.ndarray:
        """Apply ``volts`` for one period; return the new joint angles."""
        u = np.asarray(volts, dtype=float) + self.disturbance_v
        th, w = self.theta, self.omega
        self.theta = self._ad[0, 0] * th + self._ad[0, 1] * w + self._bd[0] * u
        self.omega = self._ad[1, 0] * th + self._ad[1, 1] * w + self._bd[1] * u
        return self.theta.copy()


@pytest.fixture
def plant_factory() -> type[IdealPlant]:
    """The :class:`IdealPlant` class."""
    return IdealPlant
