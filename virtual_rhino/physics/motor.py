"""DC gear motors: drive saturation, Coulomb friction as a set-valued law, encoders.

The motor equation and the derivation of its constants are in :mod:`.constants`; this
module holds the pieces of it that are laws rather than numbers:

* :func:`saturate_v`: the +-12 V drive limit (an H-bridge cannot exceed its supply).
* :func:`coulomb_step`: Coulomb friction entering before the integrator (thesis Fig. 4-3),
  integrated as a set-valued force (Moreau's time stepping).  A joint whose net torque over
  a step is smaller than the friction level *sticks* exactly (velocity 0, no chatter), which
  is the deadband the thesis describes: "theta' can be zero with a non-zero torque".
* :func:`encoder_count`: an optical two-phase (quadrature) encoder read as an integer
  counter.
* :class:`GearMotor`: a joint that is only a geared motor (wrist, wrist rotate, gripper).
"""

from __future__ import annotations

import math

from .constants import VOLTAGE_LIMIT_V, MotorConstants

__all__ = ["GearMotor", "coulomb_step", "encoder_count", "saturate_v"]


def saturate_v(volts: float, limit_v: float = VOLTAGE_LIMIT_V) -> float:
    """Clip a drive voltage to the supply.

    Parameters
    ----------
    volts
        Commanded voltage, V.
    limit_v
        Supply limit, V.

    Returns
    -------
    float
        The voltage the H-bridge can apply, in [-limit_v, limit_v].
    """
    return limit_v if volts > limit_v else (-limit_v if volts < -limit_v else volts)


def coulomb_step(v_pred: float, inertia: float, impulse_max: float) -> float:
    """Apply Coulomb friction over one step to a predicted (friction-free) velocity.

    Parameters
    ----------
    v_pred
        Joint speed at the end of the step without friction, rad/s.
    inertia
        Effective inertia of the step's velocity update, kg m^2.
    impulse_max
        Friction level times step length, N m s (``f_c h``).

    Returns
    -------
    float
        The end-of-step speed: 0 if friction can stop the joint within the step (stick),
        otherwise ``v_pred`` reduced by the friction impulse (slip).
    """
    p = inertia * v_pred
    if -impulse_max <= p <= impulse_max:
        return 0.0
    return v_pred - math.copysign(impulse_max, v_pred) / inertia


def encoder_count(angle_rad: float, counts_per_rad: float) -> int:
    """Integer count of a quadrature encoder homed at angle 0.

    The decoder counts one per quadrature edge; edges sit half a count either side of
    each integer, so the count is the nearest integer to ``angle * resolution`` (ties
    towards +inf).  The result is a Python ``int``: no float reaches the wire.

    Parameters
    ----------
    angle_rad
        Joint angle, rad.
    counts_per_rad
        Resolution, counts per joint radian.

    Returns
    -------
    int
        The counter value.
    """
    return math.floor(angle_rad * counts_per_rad + 0.5)


class GearMotor:
    """A joint that is only a geared DC motor: inertia, damping, Coulomb friction, end stops.

    Parameters
    ----------
    motor
        The derived constants of the joint.
    angle_rad
        Initial angle.
    lower_rad, upper_rad
        Hard end stops (default: the motor's).
    """

    __slots__ = ("b", "fc", "hi", "j", "ku", "lo", "q", "v")

    def __init__(
        self,
        motor: MotorConstants,
        angle_rad: float = 0.0,
        lower_rad: float | None = None,
        upper_rad: float | None = None,
    ) -> None:
        self.j = motor.inertia_kg_m2
        self.b = motor.damping_nm_s
        self.ku = motor.torque_per_volt_nm
        self.fc = motor.coulomb_nm
        self.lo = motor.lower_rad if lower_rad is None else lower_rad
        self.hi = motor.upper_rad if upper_rad is None else upper_rad
        self.q = angle_rad
        self.v = 0.0

    def step(self, volts: float, tau_ext_nm: float, h_s: float) -> None:
        """Advance one substep: trapezoidal damping, Coulomb friction, inelastic end stops.

        Parameters
        ----------
        volts
            Drive voltage (saturated here), V.
        tau_ext_nm
            External torque at the joint, N m.
        h_s
            Step length, s.
        """
        u = VOLTAGE_LIMIT_V if volts > VOLTAGE_LIMIT_V else (-VOLTAGE_LIMIT_V if volts < -VOLTAGE_LIMIT_V else volts)
        v0 = self.v
        drive = self.ku * u + tau_ext_nm
        if v0 == 0.0 and -self.fc <= drive <= self.fc:
            return  # stuck, and the net torque is inside the friction band: nothing moves
        mh = self.j + 0.5 * h_s * self.b
        v1 = v0 + h_s * (drive - self.b * v0) / mh
        v1 = coulomb_step(v1, mh, self.fc * h_s)
        q = self.q + 0.5 * h_s * (v0 + v1)
        if q > self.hi:
            q = self.hi
            v1 = min(v1, 0.0)
        elif q < self.lo:
            q = self.lo
            v1 = max(v1, 0.0)
        self.q = q
        self.v = v1
