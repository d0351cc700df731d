"""Every number the host takes from the thesis, and every controller default, in one place.

Each constant names its source: an equation or section of Grunberg (1983), "A linear
approach to impedance control" (``/work/shared/reference/grunberg-1983-impedance-control-thesis.txt``),
or ``docs/DESIGN.md`` section 1 (the project's robot conventions).  Constants marked
*design choice* are ours, not the thesis's; their docstrings say how they were chosen.
The virtual robot's physical truth lives in ``virtual_rhino/physics/constants.py``;
the two agree by construction (DESIGN section 1).

Units are SI (metres, radians, seconds, volts, newtons) unless the name says ``_g``
(grams-force) or ``_counts``.  Motor order is the thesis's joint numbering (§4.2):
``0 elbow, 1 shoulder, 2 waist, 3 wrist, 4 wristrot, 5 gripper``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rhino_hil.vocabulary import JOINT_NAMES

__all__ = [
    "CELL_COUNTS_PER_G",
    "CELL_NAMES",
    "CELL_RANGE_G",
    "CELL_SATURATION_FRACTION",
    "COND_J_LIMIT",
    "FORCE_LIMIT_FRACTION",
    "GRIP_DETECT_G",
    "GRIP_SETTLE_CYCLES",
    "JOINT_LIMIT_TRIP_MARGIN_RAD",
    "JOINT_NAMES",
    "JOINT_SOFT_LOWER_RAD",
    "JOINT_SOFT_UPPER_RAD",
    "LINK_LENGTH_M",
    "LOOP_PERIOD_S",
    "MOTOR_TIME_CONSTANT_S",
    "NORMALISED_PI_K",
    "NORMALISED_PI_ZERO_RAD_S",
    "NORMALISED_P_ONLY_K",
    "N_JOINTS",
    "PI_KI_V_PER_RAD_S",
    "PI_KP_V_PER_RAD",
    "PLANT_GAIN_RAD_PER_VS",
    "PRESETS",
    "PRESET_NAMES",
    "P_ONLY_KP_V_PER_RAD",
    "REFERENCE_BUMPLESS_TAU_S",
    "SHOULDER_HEIGHT_M",
    "TARE_CYCLES",
    "THESIS_PHASE_MARGIN_DEG_AS_PRINTED",
    "THESIS_PI_POLES_AS_PRINTED",
    "THESIS_P_ONLY_POLES_AS_PRINTED",
    "TOOL_FORCE_LIMIT_G",
    "TOOL_OFFSET_M",
    "VOLTAGE_LIMIT_V",
    "WRITING_RADIUS_M",
    "AxisImpedance",
]

# --------------------------------------------------------------------------- loop

LOOP_PERIOD_S = 1.0e-3
"""Control period: "a background procedure ran every 1.0 millisecond" (thesis §4.5)."""

N_JOINTS = 6
"""Motors of the XR-1: elbow, shoulder, waist, wrist, wrist rotation, gripper (thesis §4.2)."""


# ----------------------------------------------------------------------- geometry

LINK_LENGTH_M = 0.2286
"""Upper arm and forearm length d: "the 2 arm links are both nine inches long" (§4.2); 9 in = 0.2286 m."""

SHOULDER_HEIGHT_M = 0.2286
"""Shoulder axis above the base plane (world z = 0), DESIGN §1 (nominal XR-1 geometry)."""

TOOL_OFFSET_M = 0.10
"""Tool point (pen tip) below the wrist point, the wrist holding the tool vertical (DESIGN §1)."""

# -------------------------------------------------------------------------- plant

MOTOR_TIME_CONSTANT_S = 0.10
"""Mechanical time constant of the joint motors: "a mechanical time constant of 0.10 sec was
measured" (§4.4, eq. 4-4)."""

PLANT_GAIN_RAD_PER_VS = 0.1
"""Joint speed per volt, making eq. 4-4 physical: g(s) = 0.1 / (s (0.1 s + 1)) rad/V (DESIGN §1)."""

VOLTAGE_LIMIT_V = 12.0
"""Motor supply: the XR-1 is "driven by 12V DC electric motors" (§4.2). The device's INFO may lower it."""

# --------------------------------------------------------------- compensator k(s)

NORMALISED_PI_K = 4.0
"""Proportional gain k of k(s) = (k s + P)/s with the plant gain normalised to 1 (§4.4, eq. 4-6): "k = 4"."""

NORMALISED_PI_ZERO_RAD_S = 1.0
"""Compensator zero at s = -1 rad/s, i.e. P = k (§4.4: "the zero was placed at -1 (k = P)")."""

NORMALISED_P_ONLY_K = 2.0
"""P-only compensator k(s) = k = 2.0 (§4.4, root locus of Fig. 4-5)."""

PI_KP_V_PER_RAD = NORMALISED_PI_K / PLANT_GAIN_RAD_PER_VS
"""Physical proportional gain, 4 / 0.1 = 40 V/rad: the loop k(s) g(s) equals the thesis's normalised one (DESIGN §1)."""

PI_KI_V_PER_RAD_S = PI_KP_V_PER_RAD * NORMALISED_PI_ZERO_RAD_S
"""Physical integral gain P = k * 1 rad/s = 40 V/(rad s): k(s) = 40 (s + 1)/s V/rad (eq. 4-6, DESIGN §1)."""

P_ONLY_KP_V_PER_RAD = NORMALISED_P_ONLY_K / PLANT_GAIN_RAD_PER_VS
"""Physical P-only gain, 2 / 0.1 = 20 V/rad (§4.4, Fig. 4-5)."""

THESIS_PI_POLES_AS_PRINTED: tuple[complex, ...] = (-1.45 + 0j, -4.28 + 3.05j, -4.28 - 3.05j)
"""Closed-loop poles for k = P = 4 *as printed* in §4.4 (rad/s).  Recomputed in the tests as the roots
of 0.1 s^3 + s^2 + 4 s + 4 = 0 (they agree to the printed digits); do not use without that check."""

THESIS_P_ONLY_POLES_AS_PRINTED: tuple[float, ...] = (-2.8, -7.2)
"""Closed-loop poles for k = 2 *as printed* in §4.4 (rad/s); the roots of s^2 + 10 s + 20 are -5 +- sqrt(5)."""

THESIS_PHASE_MARGIN_DEG_AS_PRINTED = 54.0
"""Phase margin of k(s) g(s) for k = P = 4 *as printed* in §4.4 (Fig. 4-7).  Checked by the chapter-3 analysis."""

# ---------------------------------------------------------------------- load cells

CELL_NAMES: tuple[str, ...] = ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry")
"""Load-cell channels: left and right jaw, 3 axes each (§4.3, DESIGN §1)."""

CELL_RANGE_G: tuple[float, ...] = (500.0, 500.0, 2000.0, 500.0, 500.0, 2000.0)
"""Rated ranges: z and x 0-500 g, y ("into loadcell") 0-2000 g (§4.3 specifications)."""

CELL_COUNTS_PER_G: tuple[float, ...] = (40.0, 40.0, 10.0, 40.0, 40.0, 10.0)
"""ADC scale per channel (DESIGN §1).  The host uses the values INFO reports; these are the nominal ones."""

CELL_SATURATION_FRACTION = 1.10
"""Readings saturate at 110 % of the rated range (DESIGN §1)."""

FORCE_LIMIT_FRACTION = 0.90
"""Supervisor force limit as a fraction of each channel's rated range: trips below saturation (design choice)."""

TOOL_FORCE_LIMIT_G = FORCE_LIMIT_FRACTION * 500.0
"""Supervisor limit on each gripper-frame component of the tool force (L + R), 450 g: 90 % of the
500 g z/x range (§4.3), so a crushed pen trips before either the pen or a cell is overloaded (design choice)."""

TARE_CYCLES = 100
"""Samples averaged for a tare (nulling, §4.3): 0.1 s at the 1 kHz loop (design choice)."""

GRIP_DETECT_G = 50.0
"""Grip squeeze ``|Ly - Ry| / 2`` above which an object counts as gripped, and the sensors are nulled
again ("the sensors must be nulled every time an object is picked up", §4.3); release below half of it
(design choice: well above the 1 g resolution of §4.3, well below a firm grip)."""

GRIP_SETTLE_CYCLES = 200
"""Cycles a new grip (or release) must persist before the automatic tare starts averaging (design choice)."""

# ------------------------------------------------------------------ supervisor

COND_J_LIMIT = 20.0
"""Largest condition number of the arm Jacobian the supervisor accepts in task mode.  §3.5: "the
Jacobian ... whose condition number we may allow to go to 10 or 20"; we take the upper figure.
(The thesis's Table 3-1 overstates cond(J) near singularities by about 2x; see
:func:`rhino_hil.control.kinematics.planar_condition`.  With the correct value, 20 means the elbow is
within about 5.7 degrees of straight or folded.)"""

JOINT_SOFT_LOWER_RAD: tuple[float, ...] = (-0.18, -0.48, -2.48, -1.48, -2.98, -1.25)
"""Soft lower joint limits in motor order: 0.12 rad inside the XR-1's end stops as modelled in
``virtual_rhino/physics/constants.py`` (elbow -0.30, shoulder -0.60, waist -2.60, wrist -1.60,
wristrot -3.10), whose limit switches sit 0.05 rad inside the stops, so a soft-limit trip
(:data:`JOINT_LIMIT_TRIP_MARGIN_RAD` beyond) comes before the switch (design choice; a test checks the
agreement).  Gripper: +-1.25 rad, just beyond the 1.2 rad of full jaw travel (the closing limit is the
gripped object, not a stop)."""

JOINT_SOFT_UPPER_RAD: tuple[float, ...] = (2.93, 1.78, 2.48, 1.48, 2.98, 1.25)
"""Soft upper joint limits in motor order (end stops elbow 3.05, shoulder 1.90, waist 2.60, wrist 1.60,
wristrot 3.10; see :data:`JOINT_SOFT_LOWER_RAD`).  The elbow's 2.93 rad (forearm 168 deg from the
vertical) bounds the reach near the base: at tool height 0.05 m the smallest radius is about 0.23 m."""

JOINT_LIMIT_TRIP_MARGIN_RAD = 0.05
"""Beyond a soft limit commands pushing further are zeroed; beyond it by this margin the supervisor trips."""

# ------------------------------------------------------------------ impedance


@dataclass(frozen=True, slots=True)
class AxisImpedance:
    """Reference-model and workspace gains of one task axis (eq. 2-29 and Fig. 4-2).

    Attributes
    ----------
    stiffness
        K: N/m on a translational axis, N m/rad on psi.  ``math.inf`` means rigid (x_d = r).
    damping
        B: N s/m, or N m s/rad on psi.
    mass
        M: kg, or kg m^2 on psi.
    p_gain
        Diagonal entry of the workspace gain matrix P of Fig. 4-2 (dimensionless; 1 = the design value).
    """

    stiffness: float
    damping: float = 0.0
    mass: float = 0.0
    p_gain: float = 1.0


WRITING_RADIUS_M = 0.30
"""Radius at which rotational (psi) gains are made equal to translational ones: K_psi = K_t r^2,
B_psi = B_t r^2 (design choice: the middle of the writing area)."""

REFERENCE_BUMPLESS_TAU_S = 0.2
"""Time constant with which x_d blends into a new algebraic law (stiffness-only or rigid) after a
gain change or an impedance toggle, so that x_d stays continuous (design choice)."""

_K_LATERAL_N_PER_M = 2000.0
# Writing: lateral pen friction of ~0.6 N (mu ~ 0.3 at 200 g) moves the pen 0.3 mm (design choice).
_K_VERTICAL_N_PER_M = 20.0
# Writing: 2.04 g per mm of pen travel into the surface.  A reference 10 mm below the lowest
# expected table gives >= 20 g; 2 in of table uncertainty plus a 0.5 in pad (63.5 mm, §4.5) adds
# at most 130 g: 20-150 g stays inside the 10-200 g writing band (design choice).
_B_FREE_N_S_PER_M = 20.0
# Free (generalized damper, §2.2 Whitney): 1 N of push moves the tool at 5 cm/s (design choice).

PRESETS: dict[str, dict[str, tuple[AxisImpedance, AxisImpedance, AxisImpedance]]] = {
    # Stiff: position control on every axis, x_d = r; the same as impedance off.
    "stiff": {
        "cylindrical": (AxisImpedance(math.inf), AxisImpedance(math.inf), AxisImpedance(math.inf)),
        "cartesian": (AxisImpedance(math.inf), AxisImpedance(math.inf), AxisImpedance(math.inf)),
    },
    # Writing (§4.5): "compliance set low in the horizontal directions and high vertically"; stiffness
    # only (M = B = 0, eq. 4-2, the thesis's implementation); P "small" (the design value 1) in the
    # compliant direction, "large" (2, "seen from root locus") in the others.
    "writing": {
        "cylindrical": (
            AxisImpedance(_K_LATERAL_N_PER_M, p_gain=2.0),
            AxisImpedance(_K_VERTICAL_N_PER_M, p_gain=1.0),
            AxisImpedance(_K_LATERAL_N_PER_M * WRITING_RADIUS_M**2, p_gain=2.0),
        ),
        "cartesian": (
            AxisImpedance(_K_LATERAL_N_PER_M, p_gain=2.0),
            AxisImpedance(_K_LATERAL_N_PER_M, p_gain=2.0),
            AxisImpedance(_K_VERTICAL_N_PER_M, p_gain=1.0),
        ),
    },
    # Free: zero stiffness, pure damper on every axis (x_d' = f / B).
    "free": {
        "cylindrical": (
            AxisImpedance(0.0, damping=_B_FREE_N_S_PER_M),
            AxisImpedance(0.0, damping=_B_FREE_N_S_PER_M),
            AxisImpedance(0.0, damping=_B_FREE_N_S_PER_M * WRITING_RADIUS_M**2),
        ),
        "cartesian": (
            AxisImpedance(0.0, damping=_B_FREE_N_S_PER_M),
            AxisImpedance(0.0, damping=_B_FREE_N_S_PER_M),
            AxisImpedance(0.0, damping=_B_FREE_N_S_PER_M),
        ),
    },
}
"""Named gain sets per task frame, axes in frame order: cylindrical (r, z, psi), Cartesian (x, y, z)."""

PRESET_NAMES: tuple[str, ...] = tuple(PRESETS)
"""``stiff``, ``writing``, ``free`` (DESIGN §4 ``preset`` command)."""
