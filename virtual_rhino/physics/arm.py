"""Lagrangian dynamics and kinematics of the XR-1 shoulder-elbow-waist arm (thesis §2.4, Fig. 2-2).

Coordinates are the thesis's absolute link angles from the vertical: ``phi1`` the upper arm
(shoulder, motor 1), ``phi2`` the forearm (elbow, motor 0), and the waist rotation ``psi``
(motor 2).  The XR-1 drives its forearm through a chain from a body-mounted motor, which is
why the thesis measures ``phi2`` from the vertical and why the generalised forces of these
coordinates are the motor torques themselves.

Kinetic and potential energy (thesis eq. 2-11; masses distributed, :class:`ArmMass`)::

    T = 1/2 [A1 phi1'^2 + 2 A3 cos(phi1 - phi2) phi1' phi2' + A2 phi2'^2] + 1/2 Iz(phi1, phi2) psi'^2
    V = g [B1 cos(phi1) + B2 cos(phi2)]

    A1 = m_u c_u^2 + I_u + (m_f + m_h) d^2      (D11 of eq. 2-12, constant in absolute angles)
    A2 = m_f c_f^2 + I_f + m_h d^2              (D22, constant)
    A3 = (m_f c_f + m_h d) d                    (D12 = A3 cos(phi1 - phi2), the coupling inertia)
    B1 = m_u c_u + (m_f + m_h) d,   B2 = m_f c_f + m_h d
    Iz = I_0 + m_u (c_u s1)^2 + I_u s1^2 + m_f (d s1 + c_f s2)^2 + I_f s2^2 + m_h r^2

Lagrange's equations give ``tau = D(theta) theta'' + C(theta, theta') + G(theta)`` (eq. 2-24) with::

    C1 = A3 sin(phi1 - phi2) phi2'^2 - 1/2 dIz/dphi1 psi'^2
    C2 = -A3 sin(phi1 - phi2) phi1'^2 - 1/2 dIz/dphi2 psi'^2
    Cpsi = (dIz/dphi1 phi1' + dIz/dphi2 phi2') psi'
    G1 = -g B1 sin(phi1),  G2 = -g B2 sin(phi2),  Gpsi = 0

The thesis writes the same equations in relative angles (its eq. 2-12 to 2-23, for point
masses); the absolute form is the same Lagrangian after the change of variables.  Everything
here is plain ``float`` and :mod:`math`: the plant calls it once per substep.
"""

from __future__ import annotations

import math

from .constants import ARM_MASS, LINK_M, SHOULDER_HEIGHT_M, TOOL_LENGTH_M, ArmMass

__all__ = ["ArmModel", "tool_jacobian", "tool_point_m"]


class ArmModel:
    """Inertia, Coriolis/centripetal and gravity terms of the three-joint arm.

    Parameters
    ----------
    mass
        Mass distribution (assumed values in :mod:`.constants`).
    gravity_m_s2
        Gravity; 0 for a weightless arm.
    """

    __slots__ = ("a1", "a2", "a3", "b1g", "b2g", "cf", "cu", "d", "i0", "if_", "iu", "mf", "mh", "mu")

    def __init__(self, mass: ArmMass = ARM_MASS, gravity_m_s2: float = 9.80665) -> None:
        d = LINK_M
        self.d = d
        self.mu, self.mf, self.mh = mass.upper_kg, mass.fore_kg, mass.hand_kg
        self.cu, self.cf = mass.upper_com_m, mass.fore_com_m
        self.iu, self.if_ = mass.upper_icm_kg_m2, mass.fore_icm_kg_m2
        self.i0 = mass.waist_inertia_kg_m2
        self.a1 = self.mu * self.cu**2 + self.iu + (self.mf + self.mh) * d * d
        self.a2 = self.mf * self.cf**2 + self.if_ + self.mh * d * d
        self.a3 = (self.mf * self.cf + self.mh * d) * d
        self.b1g = gravity_m_s2 * (self.mu * self.cu + (self.mf + self.mh) * d)
        self.b2g = gravity_m_s2 * (self.mf * self.cf + self.mh * d)

    def terms(
        self, s1: float, c1: float, s2: float, c2: float, w1: float, w2: float, wpsi: float
    ) -> tuple[float, float, float, float, float, float, float]:
        """Inertia matrix entries and the bias torques C + G at one state.

        Parameters
        ----------
        s1, c1, s2, c2
            sin and cos of phi1 (shoulder) and phi2 (elbow).
        w1, w2, wpsi
            Joint speeds of shoulder, elbow and waist, rad/s.

        Returns
        -------
        tuple
            ``(D11, D12, D22, Iz, h1, h2, hpsi)``: inertias in kg m^2 and bias torques
            ``C + G`` in N m (so that ``D theta'' = tau - h``).
        """
        d, cu, cf = self.d, self.cu, self.cf
        s12 = s1 * c2 - c1 * s2
        c12 = c1 * c2 + s1 * s2
        ru = cu * s1
        rf = d * s1 + cf * s2
        r = d * (s1 + s2)
        iz = self.i0 + self.mu * ru * ru + self.iu * s1 * s1 + self.mf * rf * rf + self.if_ * s2 * s2 + self.mh * r * r
        diz1 = 2.0 * c1 * (self.mu * ru * cu + self.iu * s1 + self.mf * rf * d + self.mh * r * d)
        diz2 = 2.0 * c2 * (self.mf * rf * cf + self.if_ * s2 + self.mh * r * d)
        a3s = self.a3 * s12
        wp2 = 0.5 * wpsi * wpsi
        h1 = a3s * w2 * w2 - diz1 * wp2 - self.b1g * s1
        h2 = -a3s * w1 * w1 - diz2 * wp2 - self.b2g * s2
        hpsi = (diz1 * w1 + diz2 * w2) * wpsi
        return self.a1, self.a3 * c12, self.a2, iz, h1, h2, hpsi

    def energy_j(self, phi1: float, phi2: float, w1: float, w2: float, wpsi: float) -> float:
        """Kinetic plus potential energy of the links (no rotors), for conservation checks.

        Parameters
        ----------
        phi1, phi2
            Shoulder and elbow angles, rad.
        w1, w2, wpsi
            Joint speeds, rad/s.

        Returns
        -------
        float
            ``T + V`` in joules, V = 0 with both links horizontal.
        """
        s1, c1, s2, c2 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
        d11, d12, d22, iz, *_ = self.terms(s1, c1, s2, c2, 0.0, 0.0, 0.0)
        t = 0.5 * (d11 * w1 * w1 + 2.0 * d12 * w1 * w2 + d22 * w2 * w2 + iz * wpsi * wpsi)
        return t + self.b1g * c1 + self.b2g * c2


def tool_point_m(phi1: float, phi2: float, psi: float) -> tuple[float, float, float]:
    """Cartesian tool point (pen tip), DESIGN §1.

    Parameters
    ----------
    phi1, phi2, psi
        Shoulder, elbow (absolute, from vertical) and waist angles, rad.

    Returns
    -------
    tuple of float
        ``(x, y, z)`` in metres, base frame, z = 0 on the base plane.
    """
    r = LINK_M * (math.sin(phi1) + math.sin(phi2))
    z = SHOULDER_HEIGHT_M + LINK_M * (math.cos(phi1) + math.cos(phi2)) - TOOL_LENGTH_M
    return r * math.cos(psi), r * math.sin(psi), z


def tool_jacobian(phi1: float, phi2: float, psi: float) -> tuple[tuple[float, float, float], ...]:
    """Jacobian of :func:`tool_point_m`: rows x, y, z; columns phi1 (shoulder), phi2 (elbow), psi.

    Parameters
    ----------
    phi1, phi2, psi
        Joint angles, rad.

    Returns
    -------
    tuple of tuples
        d(x, y, z)/d(phi1, phi2, psi) in m/rad.
    """
    d = LINK_M
    s1, c1, s2, c2 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
    sp, cp = math.sin(psi), math.cos(psi)
    r = d * (s1 + s2)
    return (
        (d * c1 * cp, d * c2 * cp, -r * sp),
        (d * c1 * sp, d * c2 * sp, r * cp),
        (-d * s1, -d * s2, 0.0),
    )
