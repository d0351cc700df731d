"""Physical truth of the simulated Rhino XR-1: every number the plant uses, with its source.

This is the one place for the virtual arm's physics (docs/DESIGN.md §1).  The host's
nominal model (``rhino_hil/thesis_defaults.py``) agrees with it by construction: both
start from the same three facts,

* the thesis motor model ``g(s) = k / (s (0.1 s + 1))`` (Grunberg 1983, eq. 4-4: "a
  mechanical time constant of 0.10 sec was measured"),
* the plant gain fixed by DESIGN §1: joint speed per volt ``k = 0.1 rad/(V s)``: **our choice**
  (assumed, because eq. 4-4 leaves ``k`` free: "the actual value of k here is unimportant as it
  depends on where the input signal is defined"; 0.1 rad/(V s) makes 12 V a free joint speed of
  1.2 rad/s, about a revolution in 5 s, which is how fast a 1980s XR-1 moves),
* the XR-1 encoder resolutions of ``shared/reference/field-notes.md`` (the 1983 demo software)
  and the thesis's 6 pulses per motor revolution (§4.2), which together fix the gear ratios
  (:data:`ENCODER_COUNTS_PER_MOTOR_REV`).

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
"""Free joint speed per volt (the k of eq. 4-4 in rad/(V s)), DESIGN §1: assumed, because eq. 4-4
leaves k free ("the actual value of k here is unimportant", §4.4); 12 V then turns a free joint at
1.2 rad/s."""

ENCODER_COUNTS_PER_MOTOR_REV = 6
"""Encoder counts per motor revolution: "one revolution of the motor (and chopper plate) causes 6
pulses of position information" (thesis §4.2); the demo software's 500.4 counts/rad for the 524:1
elbow and shoulder (field notes) is exactly 6 counts per motor revolution, so one count per pulse."""


def gear_ratio_from_counts(counts_per_rad: float) -> float:
    """Motor-to-joint reduction implied by a joint's encoder scale at 6 counts per motor revolution.

    Parameters
    ----------
    counts_per_rad
        Encoder counts per joint radian (field notes, XR-1 demo software).

    Returns
    -------
    float
        ``N = 2 pi counts_per_rad / 6``: 524.0 for elbow and shoulder (500.4 counts/rad), 436.3 for
        the waist (416.67), 758.8 for the wrist (724.6), 240.0 for wrist rotate (4 counts/deg).
    """
    return 2.0 * math.pi * counts_per_rad / ENCODER_COUNTS_PER_MOTOR_REV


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

# Gear ratios: from the XR-1's encoder scales at 6 counts per motor revolution
# (:func:`gear_ratio_from_counts`).  The field notes' 524:1 / 262:1 / 384:1 are the later XR-3/XR-4's
# totals (rhinorobotics.com); the XR-1 demo software's scales agree with 524:1 for elbow and shoulder
# but imply 436.3:1 for the waist, 758.8:1 for the wrist and 240:1 for wrist rotate, and the thesis's
# arm is an XR-1, so the XR-1 figures are used.  (Only Kt and Jm depend on N: k, tau, the reflected
# rotor inertia N^2 Jm and therefore the dynamics are fixed by eq. 4-4 whatever N is.)
# Armature resistance 8 ohm (assumed: a small 12 V PM motor, 1.5 A stall) for every joint.
# Viscous friction b = 0.3 N m s/rad at the joint (assumed; 2.5 % of the back-EMF damping).
# Deadbands 0.8 V on the arm joints (high-ratio spur trains are stiff to back-drive) and
# 0.5 V on wrist, wrist rotate and gripper (assumed): the *sliding* level; breakaway is
# FRICTION_STATIC_RATIO times more and the sliding level grows with the gear load.  Printed by
# describe_motors(); k and tau are exact by construction, the rest follows:
#   joint     N      Kt [V s/rad]  K_u [N m/V]  B [N m s]  J_tot [kg m^2]  Jm [kg m^2]  D_nom    f_c [N m]
#   elbow     524.0  0.01861       1.219        12.19      1.219           4.33e-06     0.0296   0.975
#   shoulder  524.0  0.01861       1.219        12.19      1.219           4.26e-06     0.0505   0.975
#   waist     436.3  0.02235       1.219        12.19      1.219           6.14e-06     0.0500   0.975
#   wrist     758.8  0.01285       1.219        12.19      1.219           2.12e-06     0.0002   0.610
#   wristrot  240.0  0.04064       1.219        12.19      1.219           2.12e-05     0.0001   0.610
#   gripper   524.0  0.01861       1.219        12.19      1.219           4.44e-06     0.0000   0.610
# Check against a real motor: no-load speed at 12 V is 12 / Kt = 300..930 rad/s = 2800..8900 rpm
# at the shaft, stall torque Kt * 12 / R = 19..61 mN m, rotor inertia 2e-6..2e-5 kg m^2: typical
# 30 mm 12 V can motors.  The reflected rotor (N^2 Jm ~ 1.17 kg m^2) is 20-40x the link inertia,
# which is why the thesis found "any coupling between joints insignificant" (§4.4).
# Gravity against friction: shoulder torque is b1 g sin(phi1) = 2.36 sin(phi1) N m, so with the
# motors off (0 V: the H-bridge shorts the winding, back-EMF braking) the arm holds below
# phi1 = 24 deg and sinks slowly (at (G - f_c) / B, ~0.1 rad/s) when stretched further out.
_WAIST_COUNTS_PER_RAD = 416.67
_WRIST_COUNTS_PER_RAD = 724.6
_ARM_COUNTS_PER_RAD = 500.4
_WRISTROT_COUNTS_PER_RAD = COUNTS_PER_DEG_WRISTROT * 180.0 / math.pi
MOTORS: tuple[MotorConstants, ...] = (
    derive_motor("elbow", gear_ratio_from_counts(_ARM_COUNTS_PER_RAD), _ARM_COUNTS_PER_RAD, 8.0, 0.3, 0.8,
                 _D_ELBOW, -0.30, 3.05),
    derive_motor("shoulder", gear_ratio_from_counts(_ARM_COUNTS_PER_RAD), _ARM_COUNTS_PER_RAD, 8.0, 0.3, 0.8,
                 _D_SHOULDER, -0.60, 1.90),
    derive_motor("waist", gear_ratio_from_counts(_WAIST_COUNTS_PER_RAD), _WAIST_COUNTS_PER_RAD, 8.0, 0.3, 0.8,
                 _D_WAIST, -2.60, 2.60),
    derive_motor("wrist", gear_ratio_from_counts(_WRIST_COUNTS_PER_RAD), _WRIST_COUNTS_PER_RAD, 8.0, 0.3, 0.5,
                 2.0e-4, -1.60, 1.60),
    derive_motor("wristrot", gear_ratio_from_counts(_WRISTROT_COUNTS_PER_RAD), _WRISTROT_COUNTS_PER_RAD, 8.0, 0.3,
                 0.5, 5.0e-5, -3.10, 3.10),
    # Gripper: assumed the same 524:1 motor and 6-count disc as elbow/shoulder (500.4 counts/rad);
    # angle 0 is the power-up jaw position, positive closes.  Travel limits come from the jaw gap.
    derive_motor("gripper", gear_ratio_from_counts(_ARM_COUNTS_PER_RAD), _ARM_COUNTS_PER_RAD, 8.0, 0.3, 0.5,
                 1.0e-5, -10.0, 10.0),
)  # fmt: skip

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

# --- non-idealities (issue 13): each has its scene table and can be switched off (``ideal``) --------
# The pen (thesis §4.5: "a plotter pen").
PEN_STIFFNESS_N_M = 3000.0
"""Tip stiffness of the held pen along the contact normal (assumed, because no figure is published:
a fibre-tip plotter pen's nib and its seat in the pen body give about 0.3 mm under a 1 N writing
force, the middle of the 0.5-2 N people write with).  In series with the surface's K_E."""
PEN_DAMPING_N_S_M = 5.0
"""Tip damping (assumed, because a felted-fibre nib is a viscoelastic polymer: a loss factor of
about 0.2 at the 20 Hz where a contact loop crosses over, ``c = 0.2 k / (2 pi 20 Hz)``)."""

# The drive between the motor (where the encoder is, §4.2) and the link: gears and the steel chain
# that replaced the belt (§4.2).  Motor order elbow, shoulder, waist.
DRIVE_BACKLASH_RAD: tuple[float, float, float] = (0.004, 0.004, 0.004)
"""Total play at each arm joint (assumed, because no figure is published: the motor gearhead's
~1 deg of play divided by a final reduction of ~5.5, plus the final spur stage or chain slack:
about 0.25 deg, 2 encoder counts, 1 mm at the pen)."""
DRIVE_STIFFNESS_NM_PER_RAD: tuple[float, float, float] = (2000.0, 2000.0, 2000.0)
"""Torsional stiffness of the transmission at the joint (assumed, because no XR-1 figure is published:
2000 N m/rad is 2.7e4 N/m at the pen per joint (a 5 N push moves it 0.2 mm), typical of small geared
arms; the shoulder sags 0.4 mrad (0.1 mm at the pen) under gravity.  Measured: at 500 N m/rad
(7e3 N/m at the pen, what one strand of #25 chain on a 20 mm sprocket would give alone) the
writing demo's contact oscillates at 13.5 Hz: the encoder on the motor makes the force loop
non-collocated across the link mode)."""
DRIVE_DAMPING_NM_S_PER_RAD: tuple[float, float, float] = (4.6, 6.0, 6.0)
"""Damping of the transmission (assumed, because a tooth or roller hitting its flank in a lubricated
gear mesh or chain is strongly inelastic, restitution ~0.3-0.4: 30 % of critical against the link
inertia, ``2 0.3 sqrt(k D)``; with a few percent the link rattles in its play for seconds)."""

FRICTION_STATIC_RATIO = 1.3
"""Breakaway over sliding friction of the arm joints' gear trains (assumed, because lubricated
steel-on-brass/plastic spur gears have static coefficients 20-50 % above sliding)."""
FRICTION_LOAD_COEFFICIENT = 0.10
"""Sliding friction grows by this fraction of the torque transmitted through the gears (assumed,
because a multi-stage spur train of ~90 % efficiency loses ~10 % of the torque it carries)."""

CELL_NATURAL_HZ = 200.0
"""Flexure mode of a load cell with its jaw and the held object (assumed, because no figure is
published: a 500 g cell deflecting ~0.1 mm at full scale is ~5e4 N/m; ~30 g on it rings at ~200 Hz)."""
CELL_DAMPING_RATIO = 0.03
"""Damping ratio of that mode (assumed, because a metal strain-gauge flexure has little damping: 1-5 %)."""
CELL_OUTBOARD_MASS_G = 5.0
"""Jaw parts outboard of the cells, added to the held object for eq. 2-2 (assumed)."""

DEVICE_COMPUTE_DELAY_US = 100
"""New voltages reach the motors this long after the period starts (assumed, because the
replacement board parses the SET_VOLTAGES frame and loads its PWM registers, which take effect at
the next PWM period: tens of microseconds each).  The thesis's device is :data:`THESIS_DEVICE`."""
DEVICE_MUX_SLOT_US = 0
"""Per-motor skew of the voltage update: 0 for a board with one PWM per motor."""
THESIS_DEVICE: dict[str, float] = {"device.compute_delay_us": 1000.0, "device.mux_slot_us": 20.0}
"""The thesis's device as scene overrides (thesis §4.5): "a background procedure ran every 1.0
millisecond and updated the positions of the motors and output the desired voltages via a
multiplexed analog line", so a voltage computed from the positions of one tick goes out at the next
tick (1000 us; inferred: the foreground computed, the background only did I/O, Fig. 4-8), one motor
after the other on the multiplexed line (20 us per channel: assumed, an 8086 OUT plus the
sample-and-hold's acquisition).  Only for a host that does not itself add the thesis's period delay."""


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
