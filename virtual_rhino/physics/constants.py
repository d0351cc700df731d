"""Physical truth of the simulated Rhino XR-1: every number the plant uses, with its source.

This is the one place for the virtual arm's physics (docs/DESIGN.md §1).  The host's
nominal model (``rhino_hil/thesis_defaults.py``) agrees with it by construction: both
start from the same three facts,

* the thesis motor model ``g(s) = k / (s (0.1 s + 1))`` (Grunberg 1983, eq. 4-4: "a
  mechanical time constant of 0.10 sec was measured"),
* the plant gain fixed by DESIGN §1: joint speed per volt ``k = 0.1 rad/(V s)``,
* the XR-1 gear reductions and encoder resolutions of ``shared/reference/field-notes.md``.

Where a number is not in any source it is marked **assumed** and chosen to be realistic
for a 1980s educational arm driven by 12 V permanent-magnet gear motors.

Motor derivation (one joint, armature inductance neglected: L/R ~ 1 ms << 0.1 s)
---------------------------------------------------------------------------------
Voltage drive, back-EMF, gear reduction ``N``, torque constant ``Kt`` equal to the
back-EMF constant ``Ke`` (SI units), armature resistance ``R``, viscous friction ``b``
at the joint, rotor inertia ``Jm``, link inertia ``D`` at the joint::

    (N^2 Jm + D) theta'' = (N Kt / R) u - (N^2 Kt Ke / R + b) theta' - f_c sgn(theta') + tau_ext

so with ``K_u = N Kt / R`` (stall torque per volt at the joint) and
``B = N^2 Kt^2 / R + b`` (total damping) the voltage-to-angle transfer function is::

    theta/u = (K_u / B) / (s ((J_tot / B) s + 1)),   J_tot = N^2 Jm + D

Matching eq. 4-4 with ``k = K_u / B = 0.1`` and ``J_tot / B = 0.10 s``:

1. ``k (N^2 Kt^2 / R + b) = N Kt / R`` is a quadratic in ``Kt``:
   ``k N^2 Kt^2 - N Kt + k b R = 0``, so
   ``Kt = (1 + sqrt(1 - 4 k^2 b R)) / (2 k N)`` (the back-EMF dominated root; the
   other root would make friction, not the motor, set the speed).
2. ``B = N Kt / (k R)``; ``J_tot = tau_m B``; ``Jm = (J_tot - D_nom) / N^2`` where
   ``D_nom`` is the link inertia the joint sees at :data:`NOMINAL_POSE_RAD`.

Coulomb friction ``f_c`` enters before the free integrator, exactly where thesis Fig. 4-3
puts its frictional disturbance ``d_f``; its size is stated as an equivalent deadband
voltage ``f_c / K_u``.  :func:`describe_motors` prints the derived table (the numbers quoted
in the comment above :data:`MOTORS` were printed by it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "ELBOW",
    "GRAVITY_M_S2",
    "GRIPPER",
    "JOINT_NAMES",
    "LINK_M",
    "MOTORS",
    "NOMINAL_POSE_RAD",
    "N_MOTORS",
    "PLANT_GAIN_RAD_PER_V_S",
    "SHOULDER",
    "SHOULDER_HEIGHT_M",
    "TAU_MECH_S",
    "TOOL_LENGTH_M",
    "VOLTAGE_LIMIT_V",
    "WAIST",
    "WRIST",
    "WRISTROT",
    "ArmMass",
    "MotorConstants",
    "derive_motor",
    "describe_motors",
]

# --- joint numbering (thesis §4.2; DESIGN §1 motor order) ---------------------------
ELBOW, SHOULDER, WAIST, WRIST, WRISTROT, GRIPPER = range(6)
N_MOTORS = 6
JOINT_NAMES: tuple[str, ...] = ("elbow", "shoulder", "waist", "wrist", "wristrot", "gripper")

# --- geometry (thesis §4.2 and Fig. 2-2; DESIGN §1) ------------------------------------
LINK_M = 9 * 0.0254
"""Length d of each arm link: 9 in = 0.2286 m (thesis §4.2)."""
SHOULDER_HEIGHT_M = 0.2286
"""Shoulder axis above the base plane (world z = 0), DESIGN §1."""
TOOL_LENGTH_M = 0.10
"""Pen tip below the wrist point, the wrist holding the tool vertical (DESIGN §1)."""

GRAVITY_M_S2 = 9.80665
"""Standard gravity (CGPM 1901); a scene may override it (e.g. 0 for tests of the motor alone)."""

# --- the plant the thesis measured (eq. 4-4) and the gain DESIGN §1 makes physical ---------
TAU_MECH_S = 0.10
"""Mechanical time constant, thesis §4.4 / eq. 4-4."""
PLANT_GAIN_RAD_PER_V_S = 0.1
"""Free joint speed per volt (the k of eq. 4-4 in rad/(V s)), DESIGN §1."""
VOLTAGE_LIMIT_V = 12.0
"""Drive saturation: 12 V DC gear motors (field notes, XR-1)."""


@dataclass(frozen=True)
class ArmMass:
    """Mass distribution of the XR-1 arm (**assumed**: a realistic guess, no published figure).

    Attributes
    ----------
    upper_kg, fore_kg
        Link masses (aluminium channel, bearings, drive chain), centre of mass at mid-link.
    hand_kg
        Wrist, gripper, load cells and pen, lumped at the wrist point.
    waist_inertia_kg_m2
        Turntable and body about the vertical axis, excluding the links.
    """

    upper_kg: float = 0.50
    fore_kg: float = 0.35
    hand_kg: float = 0.45
    waist_inertia_kg_m2: float = 0.020

    @property
    def upper_com_m(self) -> float:
        """Shoulder to upper-arm centre of mass (mid-link)."""
        return LINK_M / 2

    @property
    def fore_com_m(self) -> float:
        """Elbow to forearm centre of mass (mid-link)."""
        return LINK_M / 2

    @property
    def upper_icm_kg_m2(self) -> float:
        """Upper arm about its own centre of mass (slender rod, m d^2 / 12)."""
        return self.upper_kg * LINK_M**2 / 12

    @property
    def fore_icm_kg_m2(self) -> float:
        """Forearm about its own centre of mass (slender rod)."""
        return self.fore_kg * LINK_M**2 / 12


ARM_MASS = ArmMass()

NOMINAL_POSE_RAD: tuple[float, float, float] = (2.5, 0.35, 0.0)
"""(phi2 elbow, phi1 shoulder, psi waist) at which eq. 4-4 holds exactly.

The writing pose above the table: tool at r = 0.215 m, z = 0.160 m.  Only the waist's link
inertia depends on the pose (the absolute angles of Fig. 2-2 make D11 and D22 constant);
the shoulder-elbow coupling D12 = A3 cos(phi1 - phi2) is 1.5 % of the diagonal here.  Over the
workspace the waist's time constant ranges from 0.0975 s (arm upright) to 0.1095 s (arm
horizontal at full reach): the reflected rotor dominates, as the thesis found (§4.4).
"""


@dataclass(frozen=True)
class MotorConstants:
    """One joint's gear motor, as derived by :func:`derive_motor`.

    Attributes
    ----------
    name
        Joint name (DESIGN §1).
    gear_ratio
        Total reduction N, motor shaft to joint (field notes).
    counts_per_rad
        Encoder counts per joint radian (field notes; gripper assumed).
    r_ohm
        Armature resistance (assumed).
    kt_nm_per_a
        Torque constant = back-EMF constant in V s/rad (derived).
    viscous_nm_s
        Joint-side viscous friction b (assumed).
    coulomb_nm
        Joint-side Coulomb friction f_c (assumed, stated as a deadband voltage).
    link_inertia_kg_m2
        Link inertia the joint sees at the nominal pose (from :class:`ArmMass`).
    rotor_inertia_kg_m2
        Jm, derived so that J_tot / B = tau.
    torque_per_volt_nm
        K_u = N Kt / R (derived).
    damping_nm_s
        B = N^2 Kt^2 / R + b (derived).
    inertia_kg_m2
        J_tot = N^2 Jm + D_nom (derived).
    lower_rad, upper_rad
        Hard end stops (assumed from the XR-1's reach); limit switches sit
        :data:`LIMIT_SWITCH_MARGIN_RAD` inside them.
    """

    name: str
    gear_ratio: float
    counts_per_rad: float
    r_ohm: float
    kt_nm_per_a: float
    viscous_nm_s: float
    coulomb_nm: float
    link_inertia_kg_m2: float
    rotor_inertia_kg_m2: float
    torque_per_volt_nm: float
    damping_nm_s: float
    inertia_kg_m2: float
    lower_rad: float
    upper_rad: float

    @property
    def deadband_v(self) -> float:
        """Voltage that just balances Coulomb friction at stall (f_c / K_u)."""
        return self.coulomb_nm / self.torque_per_volt_nm

    @property
    def gain_rad_per_v_s(self) -> float:
        """Free speed per volt K_u / B (should equal :data:`PLANT_GAIN_RAD_PER_V_S`)."""
        return self.torque_per_volt_nm / self.damping_nm_s

    @property
    def tau_s(self) -> float:
        """Mechanical time constant J_tot / B at the nominal pose."""
        return self.inertia_kg_m2 / self.damping_nm_s


def derive_motor(
    name: str,
    gear_ratio: float,
    counts_per_rad: float,
    r_ohm: float,
    viscous_nm_s: float,
    deadband_v: float,
    link_inertia_kg_m2: float,
    lower_rad: float,
    upper_rad: float,
    gain_rad_per_v_s: float = PLANT_GAIN_RAD_PER_V_S,
    tau_s: float = TAU_MECH_S,
) -> MotorConstants:
    """Derive a joint's motor constants from eq. 4-4 (see the module docstring, steps 1-2).

    Parameters
    ----------
    name, gear_ratio, counts_per_rad, r_ohm, viscous_nm_s
        As in :class:`MotorConstants`.
    deadband_v
        Coulomb friction expressed as the stall voltage that balances it.
    link_inertia_kg_m2
        Link inertia seen by the joint at the nominal pose.
    lower_rad, upper_rad
        Hard end stops.
    gain_rad_per_v_s, tau_s
        The k and time constant of eq. 4-4 to match.

    Returns
    -------
    MotorConstants
        The joint, with ``gain_rad_per_v_s`` and ``tau_s`` matching the request exactly.
    """
    k, n = gain_rad_per_v_s, gear_ratio
    disc = 1.0 - 4.0 * k * k * viscous_nm_s * r_ohm
    if disc <= 0.0:
        raise ValueError(f"{name}: viscous friction {viscous_nm_s} N m s too large for gain {k} with R={r_ohm}")
    kt = (1.0 + math.sqrt(disc)) / (2.0 * k * n)
    k_u = n * kt / r_ohm
    damping = n * n * kt * kt / r_ohm + viscous_nm_s
    inertia = tau_s * damping
    rotor = (inertia - link_inertia_kg_m2) / (n * n)
    if rotor <= 0.0:
        raise ValueError(f"{name}: link inertia {link_inertia_kg_m2} exceeds tau*B = {inertia}")
    return MotorConstants(
        name=name,
        gear_ratio=n,
        counts_per_rad=counts_per_rad,
        r_ohm=r_ohm,
        kt_nm_per_a=kt,
        viscous_nm_s=viscous_nm_s,
        coulomb_nm=deadband_v * k_u,
        link_inertia_kg_m2=link_inertia_kg_m2,
        rotor_inertia_kg_m2=rotor,
        torque_per_volt_nm=k_u,
        damping_nm_s=damping,
        inertia_kg_m2=inertia,
        lower_rad=lower_rad,
        upper_rad=upper_rad,
    )


def _link_inertias(m: ArmMass) -> tuple[float, float, float]:
    """(D22 elbow, D11 shoulder, Iz waist) of the Lagrangian at :data:`NOMINAL_POSE_RAD`."""
    d = LINK_M
    a1 = m.upper_kg * m.upper_com_m**2 + m.upper_icm_kg_m2 + (m.fore_kg + m.hand_kg) * d * d
    a2 = m.fore_kg * m.fore_com_m**2 + m.fore_icm_kg_m2 + m.hand_kg * d * d
    phi2, phi1, _ = NOMINAL_POSE_RAD
    s1, s2 = math.sin(phi1), math.sin(phi2)
    iz = (
        m.waist_inertia_kg_m2
        + m.upper_kg * (m.upper_com_m * s1) ** 2
        + m.upper_icm_kg_m2 * s1 * s1
        + m.fore_kg * (d * s1 + m.fore_com_m * s2) ** 2
        + m.fore_icm_kg_m2 * s2 * s2
        + m.hand_kg * (d * (s1 + s2)) ** 2
    )
    return a2, a1, iz


COUNTS_PER_DEG_WRISTROT = 4.0
"""Wrist rotate encoder: 4 counts/deg (field notes, demo-bas.txt)."""

LIMIT_SWITCH_MARGIN_RAD = 0.05
"""Limit switches trip this far inside each hard end stop (assumed, about 3 deg)."""

_D_ELBOW, _D_SHOULDER, _D_WAIST = _link_inertias(ARM_MASS)

# Armature resistance 8 ohm (assumed: a small 12 V PM motor, 1.5 A stall) for every joint.
# Viscous friction b = 0.3 N m s/rad at the joint (assumed; 2.5 % of the back-EMF damping).
# Deadbands 0.8 V on the arm joints (524:1 and 262:1 spur trains are stiff to back-drive) and
# 0.5 V on wrist, wrist rotate and gripper (assumed).  Printed by describe_motors(); k and tau
# are exact by construction, the rest follows:
#   joint     N    Kt [V s/rad]  K_u [N m/V]  B [N m s]  J_tot [kg m^2]  Jm [kg m^2]  D_nom    f_c [N m]
#   elbow     524  0.01861       1.219        12.19      1.219           4.33e-06     0.0296   0.975
#   shoulder  524  0.01861       1.219        12.19      1.219           4.26e-06     0.0505   0.975
#   waist     262  0.03723       1.219        12.19      1.219           1.70e-05     0.0500   0.975
#   wrist     524  0.01861       1.219        12.19      1.219           4.44e-06     0.0002   0.610
#   wristrot  384  0.02540       1.219        12.19      1.219           8.27e-06     0.0001   0.610
#   gripper   524  0.01861       1.219        12.19      1.219           4.44e-06     0.0000   0.610
# Check against a real motor: no-load speed at 12 V is 12 / Kt = 645 rad/s = 6200 rpm at the
# shaft, stall torque Kt * 12 / R = 28 mN m, rotor inertia ~4e-6 kg m^2: a typical 30 mm
# 12 V can motor.  The reflected rotor (N^2 Jm ~ 1.17 kg m^2) is 20-40x the link inertia,
# which is why the thesis found "any coupling between joints insignificant" (§4.4).
# Gravity against friction: shoulder torque is b1 g sin(phi1) = 2.36 sin(phi1) N m, so with the
# motors off (0 V: the H-bridge shorts the winding, back-EMF braking) the arm holds below
# phi1 = 24 deg and sinks slowly (at (G - f_c) / B, ~0.1 rad/s) when stretched further out.
MOTORS: tuple[MotorConstants, ...] = (
    derive_motor("elbow", 524, 500.4, 8.0, 0.3, 0.8, _D_ELBOW, -0.30, 3.05),
    derive_motor("shoulder", 524, 500.4, 8.0, 0.3, 0.8, _D_SHOULDER, -0.60, 1.90),
    derive_motor("waist", 262, 416.67, 8.0, 0.3, 0.8, _D_WAIST, -2.60, 2.60),
    derive_motor("wrist", 524, 724.6, 8.0, 0.3, 0.5, 2.0e-4, -1.60, 1.60),
    derive_motor("wristrot", 384, COUNTS_PER_DEG_WRISTROT * 180.0 / math.pi, 8.0, 0.3, 0.5, 5.0e-5, -3.10, 3.10),
    # Gripper: assumed the same 524:1 motor and 6-count disc as elbow/shoulder (500.4 counts/rad);
    # angle 0 is the power-up jaw position, positive closes.  Travel limits come from the jaw gap.
    derive_motor("gripper", 524, 500.4, 8.0, 0.3, 0.5, 1.0e-5, -10.0, 10.0),
)

# --- gripper and load cells ---------------------------------------------------------------
JAW_LEAD_M_PER_RAD = 0.05
"""Jaw gap change per gripper-shaft radian (assumed: 0..60 mm over 1.2 rad, 0.1 mm per count; 12 N of
squeeze per volt above the deadband at stall, and the gear friction holds 12 N with the motor off)."""
JAW_GAP_MAX_M = 0.060
"""Widest jaw opening (assumed)."""
GRIP_STIFFNESS_N_M = 2.0e4
"""Jaws + load cells + gripped object in series (assumed)."""
GRIP_DAMPING_N_S_M = 40.0
"""Squeeze damping (assumed)."""

CELL_CHANNELS: tuple[str, ...] = ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry")
"""Load-cell channels, left jaw then right jaw (DESIGN §1)."""
CELL_COUNTS_PER_G: tuple[float, ...] = (40.0, 40.0, 10.0, 40.0, 40.0, 10.0)
"""Raw ADC counts per gram-force per channel (DESIGN §1)."""
CELL_RANGE_G: tuple[float, ...] = (500.0, 500.0, 2000.0, 500.0, 500.0, 2000.0)
"""Rated range per channel: z and x 0-500 g, y 0-2000 g (thesis §4.3)."""
CELL_SATURATION = 1.10
"""Readings clip at 110 % of range (DESIGN §1)."""
CELL_NONLINEARITY = 0.01
"""Compressive nonlinearity: -1 % of reading at full scale (thesis §4.3: 'better than 1 %')."""
CELL_NOISE_G = 0.5
"""Noise per channel, g rms (thesis §4.3: forces under 1 g resolved in z)."""
CELL_BIAS_G = 15.0
"""Power-up zero offset per channel, g rms (assumed; the host tares it)."""
GRIP_OFFSET_PER_N = 0.02
"""Misalignment coupling: rms fraction of the grip force that leaks into each channel per grip
(thesis §4.3: jaws not parallel, object not square; a new draw every time an object is gripped)."""

GRAMS_PER_N = 1000.0 / GRAVITY_M_S2


def describe_motors() -> str:
    """The derived motor constants of every joint, one line each (for docs and reports)."""
    rows = []
    for m in MOTORS:
        rows.append(
            f"{m.name:9s} N={m.gear_ratio:4.0f} Kt={m.kt_nm_per_a:.5f} V s/rad K_u={m.torque_per_volt_nm:.3f} N m/V "
            f"B={m.damping_nm_s:.2f} N m s J_tot={m.inertia_kg_m2:.3f} kg m^2 Jm={m.rotor_inertia_kg_m2:.3g} "
            f"D_nom={m.link_inertia_kg_m2:.4f} fc={m.coulomb_nm:.3f} N m deadband={m.deadband_v:.2f} V "
            f"k={m.gain_rad_per_v_s:.4f} tau={m.tau_s:.4f} s"
        )
    return "\n".join(rows)
