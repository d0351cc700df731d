"""The thesis's controller arithmetic (§4.5): 16-bit integers with scaled variables and a 1-degree sine table.

"All of the computation was done in 16 bit integer arithmetic, which was possible due to proper
scaling of variables.  Sines and cosines were found by table look-up in a sine table tabulated by
degree increments." (thesis §4.5).  The thesis gives neither the scalings nor the rounding, so
the ones here are **assumed**, chosen as a careful 1983 programmer would: each variable a signed
16-bit integer in a fixed binary scale that covers its range with the most resolution, results
rounded to nearest and saturated at the int16 limits, and the sine table in Q15 looked up at the
nearest whole degree (no interpolation).

Scales (value = integer * LSB):

==============  ==================  =========================================
variable        LSB                 range
==============  ==================  =========================================
task position   2^-16 m (15.3 um)   +-0.5 m (the arm reaches 0.46 m)
task error      2^-16 m             +-0.5 m
psi, angles     2^-14 rad           +-2 rad (errors); table index in degrees
joint error     2^-14 rad (61 urad) +-2 rad
P gain          2^-8                0 .. 128
sin, cos        2^-15 (Q15)         +-1
volts           2^-11 V (0.49 mV)   +-16 V (the drive is +-12 V)
==============  ==================  =========================================

:func:`enable_thesis_arithmetic` switches an :class:`~rhino_hil.control.impedance.ImpedanceController` to
it (the task error of eq. 3-1 and the PI of eq. 4-6); the reference model and the force pipeline
keep their own (they run before the arithmetic the thesis describes, and the stiffness-only model
is one multiply, ``x_d = r + f / K``, which is quantised here as the task position it feeds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from rhino_hil.control import kinematics as kin
from rhino_hil.control.regulator import PIRegulator

if TYPE_CHECKING:
    from rhino_hil.control.impedance import ImpedanceController

__all__ = [
    "ANGLE_LSB_RAD",
    "INT16_MAX",
    "POSITION_LSB_M",
    "P_LSB",
    "SINE_TABLE_Q15",
    "VOLT_LSB_V",
    "Int16PIRegulator",
    "enable_thesis_arithmetic",
    "q16",
    "resolve_task_error_int16",
    "table_cos",
    "table_sin",
]

INT16_MAX = 32767
INT16_MIN = -32768
POSITION_LSB_M = 2.0**-16
"""Task positions and errors (assumed scale: +-0.5 m range)."""
ANGLE_LSB_RAD = 2.0**-14
"""Joint errors and psi (assumed scale: +-2 rad range)."""
P_LSB = 2.0**-8
"""Workspace gain P (assumed Q8)."""
VOLT_LSB_V = 2.0**-11
"""Motor voltages and the PI integral (assumed scale: +-16 V range)."""
SINE_TABLE_Q15: tuple[int, ...] = tuple(min(INT16_MAX, round(32768.0 * math.sin(math.radians(d)))) for d in range(360))
"""sin of every whole degree 0..359 in Q15 (thesis §4.5: "tabulated by degree increments")."""


def q16(value: float, lsb: float) -> int:
    """``value`` as a saturated int16 count of ``lsb`` (rounded to nearest)."""
    n = round(value / lsb)
    return INT16_MAX if n > INT16_MAX else (INT16_MIN if n < INT16_MIN else int(n))


def _degree(angle_rad: float) -> int:
    return round(math.degrees(angle_rad)) % 360


def table_sin(angle_rad: float) -> int:
    """sin from the table at the nearest whole degree, Q15."""
    return SINE_TABLE_Q15[_degree(angle_rad)]


def table_cos(angle_rad: float) -> int:
    """cos = sin(90 deg - angle) from the same table, Q15."""
    return SINE_TABLE_Q15[(90 - _degree(angle_rad)) % 360]


def _mul_q15(a: int, b_q15: int) -> int:
    """``a * b`` with ``b`` in Q15, rounded, as a 32-bit product shifted back (the 8086's IMUL)."""
    return (a * b_q15 + (1 << 14)) >> 15


def _sat(n: int) -> int:
    return INT16_MAX if n > INT16_MAX else (INT16_MIN if n < INT16_MIN else n)


def resolve_task_error_int16(
    theta: Sequence[float],
    x_d: Sequence[float],
    p_gain: Sequence[float],
    frame: str = "cylindrical",
    geometry: kin.ArmGeometry = kin.XR1_NOMINAL,
) -> tuple[list[float], list[float], list[float], float]:
    """:func:`rhino_hil.control.kinematics.resolve_task_error` in the thesis's arithmetic (cylindrical frame).

    ``x = T(theta)`` from table sines, ``e_x = x_d - x`` and ``P e_x`` in int16 positions,
    ``e_theta = J^-1 P e_x`` with the table's ``J`` and a 32-bit intermediate for the
    determinant division (what IDIV allows), each result saturated to int16.  cond(J) (for the
    supervisor only, not part of the control law) is computed in floating point.

    Returns
    -------
    x, e_x, e_theta, cond
        As the float version, in SI units, with the quantisation applied.
    """
    if frame != "cylindrical":
        raise kin.KinematicsError("the thesis's arithmetic works in the cylindrical frame only (§4.5)")
    phi2, phi1, psi = float(theta[0]), float(theta[1]), float(theta[2])
    s1, c1, s2, c2 = table_sin(phi1), table_cos(phi1), table_sin(phi2), table_cos(phi2)
    d_i = q16(geometry.link_m, POSITION_LSB_M)
    h_i = q16(geometry.shoulder_height_m - geometry.tool_offset_m, POSITION_LSB_M)
    r_i = _sat(_mul_q15(d_i, s1) + _mul_q15(d_i, s2))
    z_i = _sat(h_i + _mul_q15(d_i, c1) + _mul_q15(d_i, c2))
    psi_i = q16(psi, ANGLE_LSB_RAD)
    xd_r, xd_z = q16(float(x_d[0]), POSITION_LSB_M), q16(float(x_d[1]), POSITION_LSB_M)
    xd_psi = q16(float(x_d[2]), ANGLE_LSB_RAD)
    ex_r, ex_z, ex_psi = _sat(xd_r - r_i), _sat(xd_z - z_i), _sat(xd_psi - psi_i)
    p_r, p_z, p_psi = (q16(float(p), P_LSB) for p in p_gain[:3])
    er = _sat((ex_r * p_r + (1 << 7)) >> 8)
    ez = _sat((ex_z * p_z + (1 << 7)) >> 8)
    epsi = _sat((ex_psi * p_psi + (1 << 7)) >> 8)
    # J = d [[c2, c1], [-s2, -s1]] (columns elbow, shoulder); det/d^2 = c1 s2 - c2 s1 (Q30 -> Q15)
    det_q15 = (c1 * s2 - c2 * s1 + (1 << 14)) >> 15
    if det_q15 == 0:
        raise kin.KinematicsError("arm Jacobian singular in the sine table's resolution")
    # e_theta [rad] = (-s1 e_r - c1 e_z) / (d det), (c2 e_z + s2 e_r) / (d det); positions / d are
    # dimensionless: scale to ANGLE_LSB: num [POS_LSB * Q15] / (d [POS_LSB] * det [Q15]) rad
    scale = round(1.0 / ANGLE_LSB_RAD)  # 2^14
    num_elbow = -s1 * er - c1 * ez
    num_shoulder = c2 * ez + s2 * er
    den = d_i * det_q15
    e_elbow = _sat(_div_round(num_elbow * scale, den))
    e_shoulder = _sat(_div_round(num_shoulder * scale, den))
    e_theta = [e_elbow * ANGLE_LSB_RAD, e_shoulder * ANGLE_LSB_RAD, epsi * ANGLE_LSB_RAD]
    x = [r_i * POSITION_LSB_M, z_i * POSITION_LSB_M, psi_i * ANGLE_LSB_RAD]
    e_x = [ex_r * POSITION_LSB_M, ex_z * POSITION_LSB_M, ex_psi * ANGLE_LSB_RAD]
    cf = abs(math.cos(phi1 - phi2))
    cond = math.inf if cf >= 1.0 else math.sqrt((1.0 + cf) / (1.0 - cf))
    return x, e_x, e_theta, cond


def _div_round(num: int, den: int) -> int:
    """Integer division rounded to nearest (symmetric)."""
    q, r = divmod(abs(num), abs(den))
    if 2 * r >= abs(den):
        q += 1
    return q if (num >= 0) == (den >= 0) else -q


class Int16PIRegulator(PIRegulator):
    """:class:`~rhino_hil.control.regulator.PIRegulator` with the error, the integral and the output in int16 scales.

    The error arrives in :data:`ANGLE_LSB_RAD` counts, the integral is kept and the output
    rounded in :data:`VOLT_LSB_V` counts (saturated), exactly the float law otherwise (the same
    anti-windup).
    """

    def step_values(self, e: list[float]) -> list[float]:
        """One period in the int16 scales (see the class docstring); :meth:`step` comes through here too."""
        eq = [q16(float(v), ANGLE_LSB_RAD) * ANGLE_LSB_RAD for v in e]
        out = super().step_values(eq)
        self._integral = [q16(v, VOLT_LSB_V) * VOLT_LSB_V for v in self._integral]
        q = [q16(float(v), VOLT_LSB_V) * VOLT_LSB_V for v in out]
        self._last_output = list(q)
        return q


def enable_thesis_arithmetic(ctrl: ImpedanceController) -> None:
    """Switch ``ctrl`` to the thesis's arithmetic (:meth:`ImpedanceController.set_arithmetic` ``"thesis"``)."""
    ctrl.set_arithmetic("thesis")


def thesis_regulator(reg: PIRegulator) -> Int16PIRegulator:
    """An :class:`Int16PIRegulator` with ``reg``'s gains, limits and state (bumpless)."""
    new = Int16PIRegulator(reg.n, reg.period_s, reg.kp_v_per_rad, reg.ki_v_per_rad_s, reg.voltage_limit_v,
                           reg.anti_windup)
    new._integral = list(reg.integral_v.tolist())
    new._last_error = list(reg.last_error_rad.tolist())
    new._last_output = list(reg.last_output_v.tolist())
    return new
