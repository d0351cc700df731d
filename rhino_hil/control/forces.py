"""Load cells to tool force: raw counts -> grams per cell -> tool force (gripper frame) -> task frame.

Conventions (DESIGN §1): two 3-axis cells, channels ``Lz Lx Ly Rz Rx Ry``; every channel reports
the force the environment exerts on its jaw along the common gripper frame ``z_g`` up, ``x_g``
radial outward, ``y_g`` tangential (the grip axis), for the wrist pointing down.  The tool force
is ``L + R`` per axis; a grip squeeze is equal and opposite in ``Ly`` and ``Ry`` and cancels.
Scales come from the device's INFO (:class:`~rhino_hil.device.DeviceDescription`).

Nulling (§4.3: "the sensors must be nulled every time an object is picked up ... in software"):
:meth:`ForceSensor.request_tare` averages the next ``N`` samples per channel and then subtracts
them; with ``auto_tare`` a change of grip (the squeeze ``|Ly - Ry| / 2`` crossing
:data:`~rhino_hil.control.defaults.GRIP_DETECT_G`, with hysteresis, for
:data:`~rhino_hil.control.defaults.GRIP_SETTLE_CYCLES` cycles) requests one.  Everything counts
cycles, never the clock, so it is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import sub, truediv
from typing import NamedTuple

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.control.regulator import GainError
from rhino_hil.device import DeviceDescription
from rhino_hil.vocabulary import G_TO_N

__all__ = ["ForceReading", "ForceSensor", "task_force", "task_force_values"]


class ForceReading(NamedTuple):
    """One cycle's forces (immutable; a named tuple because the loop builds one every cycle).

    The ``*_values`` fields are plain floats for the cycle's arithmetic; the array properties
    (``cell_g``, ``tared_g``, ``tool_g``, ``tool_n``) build arrays for views and tests.

    Attributes
    ----------
    cell_g_values
        Per channel in grams-force, not tared (what loads the cell; the supervisor checks this).
    tared_g_values
        Per channel minus the tare offsets.
    tool_g_values
        Tool force in the gripper frame ``(x_g radial, y_g tangential, z_g up)``, ``L + R``, tared, grams.
    squeeze_g
        Grip squeeze ``|Ly - Ry| / 2`` (not tared), grams.
    saturated
        Indices of channels at or beyond saturation (110 % of range).
    """

    cell_g_values: Sequence[float]
    tared_g_values: Sequence[float]
    tool_g_values: tuple[float, float, float]
    squeeze_g: float
    saturated: tuple[int, ...]

    @property
    def cell_g(self) -> np.ndarray:
        """Per channel in grams-force, not tared."""
        return np.array(self.cell_g_values)

    @property
    def tared_g(self) -> np.ndarray:
        """Per channel minus the tare offsets, grams."""
        return np.array(self.tared_g_values)

    @property
    def tool_g(self) -> np.ndarray:
        """Tool force in the gripper frame, tared, grams."""
        return np.array(self.tool_g_values)

    @property
    def tool_n(self) -> np.ndarray:
        """Tool force in the gripper frame in newtons."""
        return np.array(self.tool_n_values)

    @property
    def tool_n_values(self) -> tuple[float, float, float]:
        """Tool force in the gripper frame in newtons, as floats."""
        t = self.tool_g_values
        return (t[0] * G_TO_N, t[1] * G_TO_N, t[2] * G_TO_N)


_new_reading = tuple.__new__
"""Builds a :class:`ForceReading` from its five fields in order without the Python-level ``__new__``."""


def task_force(
    tool_gripper: Sequence[float] | np.ndarray,
    theta_rad: Sequence[float] | np.ndarray,
    frame: str = "cylindrical",
    geometry: kin.ArmGeometry = kin.XR1_NOMINAL,
    wristrot_rad: float = 0.0,
) -> np.ndarray:
    """Gripper-frame tool force -> task frame (linear: grams in give grams out, newtons give newtons).

    Parameters
    ----------
    tool_gripper
        ``(F_xg, F_yg, F_zg)``: radial, tangential, vertical for wrist rotation 0.
    theta_rad
        Joint angles (motor order); the tool radius and waist angle come from them.
    frame
        ``"cylindrical"`` -> ``(f_r, f_z, tau_psi = f_t r)`` (tau in force x metres);
        ``"cartesian"`` -> ``(f_x, f_y, f_z)``.
    wristrot_rad
        Rotation of the gripper frame about the vertical, counter-clockwise seen from above
        (``x_g`` toward ``e_psi``).  0 in the thesis's use; the sign convention is ours.
    """
    return np.array(task_force_values(tool_gripper, theta_rad, frame, geometry, wristrot_rad))


def task_force_values(
    tool_gripper: Sequence[float] | np.ndarray,
    theta_rad: Sequence[float] | np.ndarray,
    frame: str = "cylindrical",
    geometry: kin.ArmGeometry = kin.XR1_NOMINAL,
    wristrot_rad: float = 0.0,
) -> tuple[float, float, float]:
    """:func:`task_force` as a tuple of floats (the loop's path: no array)."""
    fx, fy, fz = float(tool_gripper[0]), float(tool_gripper[1]), float(tool_gripper[2])
    if wristrot_rad != 0.0:
        c, s = math.cos(wristrot_rad), math.sin(wristrot_rad)
        fx, fy = c * fx - s * fy, s * fx + c * fy
    if frame == "cylindrical":
        phi2, phi1 = float(theta_rad[0]), float(theta_rad[1])
        r = geometry.link_m * (math.sin(phi1) + math.sin(phi2))
        return (fx, fz, fy * r)
    if frame == "cartesian":
        psi = float(theta_rad[2])
        cp, sp = math.cos(psi), math.sin(psi)
        return (fx * cp - fy * sp, fx * sp + fy * cp, fz)
    raise kin.KinematicsError(f"unknown task frame {frame!r}")


class ForceSensor:
    """Scales, tare and saturation detection for the gripper's two 3-axis load cells.

    Parameters
    ----------
    counts_per_gram
        ADC counts per gram-force per channel (INFO).
    range_g
        Rated range per channel (INFO).
    cell_names
        Channel names; must contain ``Lz Lx Ly Rz Rx Ry`` in any order.
    saturation_fraction
        Readings saturate at this fraction of the range (DESIGN §1: 1.10).
    tare_cycles
        Samples averaged per tare.
    auto_tare
        Tare when an object is gripped or released.
    """

    def __init__(
        self,
        counts_per_gram: Sequence[float] | np.ndarray = td.CELL_COUNTS_PER_G,
        range_g: Sequence[float] | np.ndarray = td.CELL_RANGE_G,
        cell_names: Sequence[str] = td.CELL_NAMES,
        saturation_fraction: float = td.CELL_SATURATION_FRACTION,
        tare_cycles: int = td.TARE_CYCLES,
        auto_tare: bool = True,
        grip_detect_g: float = td.GRIP_DETECT_G,
        grip_settle_cycles: int = td.GRIP_SETTLE_CYCLES,
    ) -> None:
        self.cell_names = tuple(cell_names)
        self.counts_per_gram = np.array(counts_per_gram, dtype=float)
        self.range_g = np.array(range_g, dtype=float)
        n = len(self.cell_names)
        if self.counts_per_gram.shape != (n,) or self.range_g.shape != (n,):
            raise GainError(f"{n} cell names but {self.counts_per_gram.shape} scales and {self.range_g.shape} ranges")
        if np.any(self.counts_per_gram <= 0.0):
            raise GainError(f"counts_per_gram must be > 0, got {self.counts_per_gram.tolist()}")
        try:
            self._idx = {name: self.cell_names.index(name) for name in td.CELL_NAMES}
        except ValueError as exc:
            raise GainError(f"cell names {self.cell_names} lack one of {td.CELL_NAMES}") from exc
        if tare_cycles < 1:
            raise GainError(f"tare_cycles must be >= 1, got {tare_cycles}")
        sat_counts = np.floor(saturation_fraction * self.range_g * self.counts_per_gram)
        self.saturation_counts = np.minimum(sat_counts, 32767.0)
        """|raw| at or above which a channel counts as saturated (capped at the i16 limit)."""
        self.tare_cycles = int(tare_cycles)
        self.auto_tare = auto_tare
        self.grip_detect_g = float(grip_detect_g)
        self.grip_settle_cycles = int(grip_settle_cycles)
        self.offsets_g = np.zeros(n)
        """Tare offsets per channel in grams (read-only; set by a tare)."""
        self._offsets = [0.0] * n
        self._cpg = self.counts_per_gram.tolist()
        self._sat = self.saturation_counts.tolist()
        self._sat_min = min(self._sat)
        self._order = tuple(self._idx[name] for name in ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry"))
        self.tare_count = 0
        """Completed tares."""
        self.gripped = False
        self._tare_remaining = 0
        self._tare_n = self.tare_cycles
        self._tare_sum = np.zeros(n)
        self._grip_counter = 0

    @classmethod
    def from_device(
        cls, device: DeviceDescription, tare_cycles: int = td.TARE_CYCLES, auto_tare: bool = True
    ) -> ForceSensor:
        """Build from the scales, ranges and channel names in the device's INFO."""
        return cls(
            device.counts_per_gram, device.cell_range_g, device.cell_names, tare_cycles=tare_cycles, auto_tare=auto_tare
        )

    # ---------------------------------------------------------------- tare

    @property
    def tare_pending(self) -> bool:
        """Whether a tare is averaging."""
        return self._tare_remaining > 0

    def request_tare(self, n_cycles: int | None = None) -> None:
        """Average the next ``n_cycles`` samples (default ``tare_cycles``) and use them as the zero."""
        n = self.tare_cycles if n_cycles is None else int(n_cycles)
        if n < 1:
            raise GainError(f"tare needs at least one sample, got {n}")
        self._tare_remaining = n
        self._tare_n = n
        self._tare_sum = np.zeros(len(self.cell_names))

    def clear_tare(self) -> None:
        """Forget the offsets (and any tare in progress)."""
        self.offsets_g = np.zeros(len(self.cell_names))
        self._offsets = [0.0] * len(self.cell_names)
        self._tare_remaining = 0

    # ---------------------------------------------------------------- cycle

    def counts_to_g(self, raw: Sequence[int] | np.ndarray) -> np.ndarray:
        """Raw ADC counts -> grams-force per channel (not tared)."""
        return np.asarray(raw, dtype=float) / self.counts_per_gram

    def update(self, raw: Sequence[int] | np.ndarray) -> ForceReading:
        """Process one cycle's raw counts: scale, grip detection, tare, tool force.

        Returns
        -------
        ForceReading
            Forces of this cycle (a tare completing this cycle applies from this reading on).
        """
        rl = raw.tolist() if isinstance(raw, np.ndarray) else raw
        cpg = self._cpg
        g = list(map(truediv, rl, cpg)) if len(rl) == len(cpg) else [v / c for v, c in zip(rl, cpg, strict=True)]
        lz, lx, ly, rz, rx, ry = self._order
        squeeze = 0.5 * abs(g[ly] - g[ry])
        if self.auto_tare:
            threshold = 0.5 * self.grip_detect_g if self.gripped else self.grip_detect_g
            if (squeeze > threshold) != self.gripped:
                self._grip_counter += 1
                if self._grip_counter >= self.grip_settle_cycles:
                    self.gripped = not self.gripped
                    self._grip_counter = 0
                    self.request_tare()
            else:
                self._grip_counter = 0
        if self._tare_remaining > 0:
            self._tare_sum += np.array(g)
            self._tare_remaining -= 1
            if self._tare_remaining == 0:
                self.offsets_g = self._tare_sum / self._tare_n
                self._offsets = self.offsets_g.tolist()
                self.tare_count += 1
        tared = list(map(sub, g, self._offsets))  # (both one value per channel)
        tool = (tared[lx] + tared[rx], tared[ly] + tared[ry], tared[lz] + tared[rz])
        low = self._sat_min  # no channel can saturate when every reading is inside the smallest limit
        if max(rl) < low and min(rl) > -low:
            sat: tuple[int, ...] = ()
        else:
            sat = tuple(i for i, (v, lim) in enumerate(zip(rl, self._sat, strict=True)) if abs(v) >= lim)
        return _new_reading(ForceReading, (g, tared, tool, squeeze, sat))
