"""The safety supervisor: voltage clamp, joint soft limits, force limits, cond(J) limit, latching stop.

The supervisor sits between the controller and the wire.  :meth:`Supervisor.check` looks at the
measured state and raises :class:`~rhino_hil.errors.SafetyTrip` (with a ``reason``) when a limit is
exceeded; :meth:`Supervisor.filter_volts` clamps the command to the voltage limit, zeroes any
motor pushing further beyond its soft joint limit, and trips on a non-finite command.  A trip
latches: every later call raises the same :class:`SafetyTrip` until :meth:`Supervisor.reset`
(the deliberate reset a teach-pendant user expects).  The loop turns a :class:`SafetyTrip` into
a latching STOP on the device (``rhino_hil.loop.contract.CycleHandler``).

Trip reasons: ``joint_limit``, ``cell_force``, ``tool_force``, ``cond_limit``,
``nonfinite_command``, plus whatever :meth:`Supervisor.trip` is given (``singular_jacobian``
from the controller, ``stop`` from a user).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from operator import le, lt
from typing import Any, NoReturn

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import SafetyTrip

__all__ = ["TRIP_REASONS", "Supervisor", "SupervisorLimits"]

TRIP_REASONS: tuple[str, ...] = ("joint_limit", "cell_force", "tool_force", "cond_limit", "nonfinite_command")
"""Reasons the supervisor's own checks give."""


def _tuple(values: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class SupervisorLimits:
    """Every limit the supervisor enforces.

    Attributes
    ----------
    voltage_limit_v
        Command clamp per motor (V).
    joint_lower_rad, joint_upper_rad
        Soft joint limits per motor (rad).
    joint_trip_margin_rad
        Trip when a joint is this far beyond a soft limit.
    cell_limit_g
        Per-channel limit on the untared reading (g), below saturation.
    tool_force_limit_g
        Limit on each gripper-frame component of the tared tool force (g).
    cond_limit
        Largest cond(J) accepted in task mode.
    """

    voltage_limit_v: tuple[float, ...] = (td.VOLTAGE_LIMIT_V,) * td.N_JOINTS
    joint_lower_rad: tuple[float, ...] = td.JOINT_SOFT_LOWER_RAD
    joint_upper_rad: tuple[float, ...] = td.JOINT_SOFT_UPPER_RAD
    joint_trip_margin_rad: float = td.JOINT_LIMIT_TRIP_MARGIN_RAD
    cell_limit_g: tuple[float, ...] = field(
        default_factory=lambda: _tuple(td.FORCE_LIMIT_FRACTION * np.array(td.CELL_RANGE_G))
    )
    tool_force_limit_g: float = td.TOOL_FORCE_LIMIT_G
    cond_limit: float = td.COND_J_LIMIT

    @classmethod
    def from_device(cls, device: DeviceDescription, **overrides: Any) -> SupervisorLimits:
        """Defaults with the device's voltage limit and 90 % of its cells' ranges (INFO).

        Parameters
        ----------
        device
            The handshake's description.
        **overrides
            Scalar fields to replace (``cond_limit``, ``tool_force_limit_g``, ``joint_trip_margin_rad``).
        """
        limits = cls(
            voltage_limit_v=(device.voltage_limit_mv * 1e-3,) * device.n_motors,
            cell_limit_g=_tuple(td.FORCE_LIMIT_FRACTION * device.cell_range_g),
        )
        return dataclasses.replace(limits, **overrides) if overrides else limits


class Supervisor:
    """Checks, clamps and a latching trip.

    Parameters
    ----------
    limits
        The limits; :meth:`SupervisorLimits.from_device` adapts them to a device.
    """

    def __init__(self, limits: SupervisorLimits | None = None) -> None:
        self.limits = limits or SupervisorLimits()
        self._vlim = np.array(self.limits.voltage_limit_v, dtype=float)
        self._lower = np.array(self.limits.joint_lower_rad, dtype=float)
        self._upper = np.array(self.limits.joint_upper_rad, dtype=float)
        self._cell_limit = np.array(self.limits.cell_limit_g, dtype=float)
        self._lo, self._hi = self._lower.tolist(), self._upper.tolist()
        self._cell_lim = self._cell_limit.tolist()
        self._vl = self._vlim.tolist()
        # The cycle's fast checks: trip bounds per joint, the smallest voltage limit (every value inside
        # it passes without a per-element loop); the detailed loops run only when one may fail.
        margin = self.limits.joint_trip_margin_rad
        self._trip_lo = [lo - margin for lo in self._lo]
        self._trip_hi = [hi + margin for hi in self._hi]
        self._vl_min = min(self._vl) if self._vl else math.inf
        n = len(self._vl)
        self._no_flags: tuple[bool, ...] = (False,) * n
        self._clamped_key = self._held_key = self._no_flags
        self._trip: SafetyTrip | None = None
        self.trip_count = 0
        """Trips since construction."""
        self.clamped = np.zeros(len(self._vlim), dtype=bool)
        """Motors whose last command was clamped to the voltage limit."""
        self.held = np.zeros(len(self._vlim), dtype=bool)
        """Motors whose last command was zeroed at a soft joint limit."""

    # ---------------------------------------------------------------- latch

    @property
    def tripped(self) -> bool:
        """Whether the latch is set."""
        return self._trip is not None

    @property
    def reason(self) -> str | None:
        """Reason of the latched trip, or None."""
        return None if self._trip is None else self._trip.reason

    @property
    def detail(self) -> str | None:
        """Detail of the latched trip, or None."""
        return None if self._trip is None else self._trip.detail

    def trip(self, reason: str, detail: str) -> NoReturn:
        """Latch a trip and raise it (an already latched trip is re-raised unchanged)."""
        if self._trip is None:
            self._trip = SafetyTrip(reason, detail)
            self.trip_count += 1
        raise self._trip

    def reset(self) -> None:
        """Clear the latch (the deliberate reset); the next check starts afresh."""
        self._trip = None

    def _raise_if_tripped(self) -> None:
        if self._trip is not None:
            raise self._trip

    # ---------------------------------------------------------------- checks

    def check(
        self,
        theta_rad: Sequence[float] | np.ndarray,
        cell_g: Sequence[float] | np.ndarray | None = None,
        tool_g: Sequence[float] | np.ndarray | None = None,
        cond: float | None = None,
    ) -> None:
        """Check one cycle's measured state; raise :class:`SafetyTrip` on any violation.

        Parameters
        ----------
        theta_rad
            Joint angles (motor order).
        cell_g
            Untared per-channel readings in grams (:attr:`ForceReading.cell_g`).
        tool_g
            Tared tool force in the gripper frame in grams (:attr:`ForceReading.tool_g`).
        cond
            cond(J) in task mode (:attr:`ImpedanceController.cond`); ``None`` in joint mode.
        """
        self._raise_if_tripped()
        th = theta_rad.tolist() if isinstance(theta_rad, np.ndarray) else theta_rad
        # map() compares element by element in C; the detailed loop runs only if one may fail (a NaN
        # fails these comparisons too, and the detailed loop lets it pass as it always did).
        if not (all(map(le, self._trip_lo, th)) and all(map(le, th, self._trip_hi))):
            self._check_joints(th)
        if cell_g is not None:
            cells = cell_g.tolist() if isinstance(cell_g, np.ndarray) else cell_g
            if not all(map(le, map(abs, cells), self._cell_lim)):
                self._check_cells(cells)
        if tool_g is not None:
            tool_lim = self.limits.tool_force_limit_g
            tool = tool_g.tolist() if isinstance(tool_g, np.ndarray) else tool_g
            if not (max(tool) <= tool_lim and min(tool) >= -tool_lim):
                for a, g in enumerate(tool):
                    if abs(g) > tool_lim:
                        self.trip("tool_force", f"tool force {'xyz'[a]}_g {abs(g):.0f} g, limit {tool_lim:.0f} g")
        if cond is not None and not cond <= self.limits.cond_limit:
            self.trip("cond_limit", f"cond(J) = {cond:.1f} exceeds {self.limits.cond_limit:.1f} (near a singularity)")

    def _check_joints(self, th: Sequence[float]) -> None:
        margin = self.limits.joint_trip_margin_rad
        for j, (q, lo, hi) in enumerate(zip(th, self._lo, self._hi, strict=False)):
            if q < lo - margin or q > hi + margin:
                name = td.JOINT_NAMES[j] if j < len(td.JOINT_NAMES) else str(j)
                self.trip(
                    "joint_limit",
                    f"joint {name} at {q:.3f} rad, soft limits [{lo:.3f}, {hi:.3f}] +- {margin:.3f} rad",
                )

    def _check_cells(self, cells: Sequence[float]) -> None:
        for c, (g, lim) in enumerate(zip(cells, self._cell_lim, strict=False)):
            if abs(g) > lim:
                name = td.CELL_NAMES[c] if c < len(td.CELL_NAMES) else str(c)
                self.trip("cell_force", f"load cell {name} reads {abs(g):.0f} g, limit {lim:.0f} g")

    def filter_volts(self, volts: Sequence[float] | np.ndarray, theta_rad: Sequence[float] | np.ndarray) -> np.ndarray:
        """Make a command safe to send: soft-limit hold, then the voltage clamp.

        A motor beyond its soft limit gets 0 V if its command pushes further out (commands back
        toward the range pass).  A NaN or infinite command trips ``nonfinite_command``.

        Returns
        -------
        numpy.ndarray
            The voltages to send, in volts (a new array).
        """
        return np.array(self.filter_values(volts, theta_rad))

    def filter_values(
        self, volts: Sequence[float] | np.ndarray, theta_rad: Sequence[float] | np.ndarray
    ) -> list[float]:
        """:meth:`filter_volts` returning a new list of floats (the loop's path)."""
        self._raise_if_tripped()
        v = volts.tolist() if isinstance(volts, np.ndarray) else list(map(float, volts))
        th = theta_rad.tolist() if isinstance(theta_rad, np.ndarray) else theta_rad
        if not math.isfinite(sum(v)) and not all(math.isfinite(x) for x in v):  # a sum of finite values may overflow
            self.trip("nonfinite_command", f"controller produced {v}")
        n = len(v)
        held: list[bool] | None = None
        lo_l, hi_l = self._lo, self._hi
        inside = all(map(lt, lo_l, th)) and all(map(lt, th, hi_l))  # no joint at a soft limit: nothing to hold
        for j in range(0 if inside else min(n, len(th), len(lo_l))):
            q, x = th[j], v[j]
            if (q >= hi_l[j] and x > 0.0) or (q <= lo_l[j] and x < 0.0):
                v[j] = 0.0
                if held is None:
                    held = [False] * n
                held[j] = True
        clamped: list[bool] | None = None
        low = self._vl_min
        if not (max(v) <= low and min(v) >= -low):
            clamped = [False] * n
            for j in range(n):
                lim = self._vl[j]
                if v[j] > lim:
                    v[j], clamped[j] = lim, True
                elif v[j] < -lim:
                    v[j], clamped[j] = -lim, True
        if n == len(self._no_flags):  # the flag arrays are rebuilt only when they change (all False nearly always)
            key = self._no_flags if clamped is None else tuple(clamped)
            if key != self._clamped_key:
                self.clamped = np.array(key, dtype=bool)
                self._clamped_key = key
            key = self._no_flags if held is None else tuple(held)
            if key != self._held_key:
                self.held = np.array(key, dtype=bool)
                self._held_key = key
        else:
            self.clamped = np.array(clamped or [False] * n, dtype=bool)
            self.held = np.array(held or [False] * n, dtype=bool)
        return v
