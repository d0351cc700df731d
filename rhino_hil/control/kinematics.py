"""Kinematics of the Rhino XR-1: forward map, analytic Jacobians, condition numbers, limits.

Conventions are those of ``docs/DESIGN.md`` section 1 exactly.  Joint vectors are in motor
order ``(elbow, shoulder, waist, ...)``; only the first three entries are used.  The angles
are the thesis's absolute link angles from the vertical (Fig. 2-2): ``phi1`` = shoulder
(upper arm) = joint 1, ``phi2`` = forearm = joint 0, ``psi`` = waist = joint 2.  Task
frames are cylindrical ``(r, z, psi)`` (the thesis demonstration's knobs, §4.5) and
Cartesian ``(x, y, z)``; Jacobian columns follow motor order (d x / d theta_0 first).

The functions take plain floats through :mod:`math` and build one small array per call, so
a forward map plus Jacobian costs a few microseconds: the loop calls them every 1 ms.
:func:`solve_jacobian` solves ``J dtheta = e`` in closed form (Cramer's rule on the 2x2 arm
block, eq. 2-9), which is what eq. 3-1 needs; nothing here is used by the controller to
invert the kinematics.  :func:`inverse` exists only for planning a start pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.errors import KinematicsError
from rhino_hil.vocabulary import AXIS_NAMES, TASK_FRAMES, Frame

__all__ = [
    "AXIS_NAMES",
    "TASK_FRAMES",
    "XR1_NOMINAL",
    "ArmGeometry",
    "Frame",
    "KinematicsError",
    "SingularityMargins",
    "cartesian_to_cylindrical",
    "check_frame",
    "condition_number",
    "convert_task",
    "convert_task_force",
    "cylindrical_to_cartesian",
    "forward",
    "forward_jacobian",
    "forward_values",
    "inverse",
    "jacobian",
    "jacobian_det",
    "planar_condition",
    "planar_det",
    "planar_forward",
    "planar_jacobian",
    "planar_singular_values",
    "reachable",
    "resolve_task_error",
    "singularity_margins",
    "solve_jacobian",
    "task_condition",
]



@dataclass(frozen=True, slots=True)
class ArmGeometry:
    """The arm's nominal dimensions in metres (DESIGN §1).

    Attributes
    ----------
    link_m
        Length d of both links (thesis §4.2: nine inches).
    shoulder_height_m
        Shoulder axis above the base plane.
    tool_offset_m
        Tool point below the wrist point (the wrist holds the tool vertical).
    """

    link_m: float = td.LINK_LENGTH_M
    shoulder_height_m: float = td.SHOULDER_HEIGHT_M
    tool_offset_m: float = td.TOOL_OFFSET_M


XR1_NOMINAL = ArmGeometry()
"""The XR-1 as the host models it."""


def check_frame(frame: str) -> Frame:
    """Return ``frame`` as a :data:`Frame`, or raise :class:`KinematicsError` if it is unknown."""
    if frame not in TASK_FRAMES:
        raise KinematicsError(f"unknown task frame {frame!r}; expected one of {', '.join(TASK_FRAMES)}")
    return Frame(frame)


# ------------------------------------------------------------ the thesis's planar arm


def planar_forward(phi1_rad: float, phi2_rad: float, d_m: float = 1.0) -> np.ndarray:
    """Planar two-link forward map, thesis eq. 2-8: ``d (sin phi1 + sin phi2, cos phi1 + cos phi2)``.

    Parameters
    ----------
    phi1_rad, phi2_rad
        Absolute link angles from the vertical (Fig. 2-2).
    d_m
        Link length (both links equal).

    Returns
    -------
    numpy.ndarray
        ``(x, y)`` of the end point relative to the shoulder, in units of ``d_m``.
    """
    return np.array([d_m * (math.sin(phi1_rad) + math.sin(phi2_rad)), d_m * (math.cos(phi1_rad) + math.cos(phi2_rad))])


def planar_jacobian(phi1_rad: float, phi2_rad: float, d_m: float = 1.0) -> np.ndarray:
    """Jacobian of :func:`planar_forward`, thesis eq. 2-9, columns ``(phi1, phi2)``.

    Returns
    -------
    numpy.ndarray
        ``d [[cos phi1, cos phi2], [-sin phi1, -sin phi2]]`` (2x2).
    """
    c1, s1, c2, s2 = math.cos(phi1_rad), math.sin(phi1_rad), math.cos(phi2_rad), math.sin(phi2_rad)
    return np.array([[d_m * c1, d_m * c2], [-d_m * s1, -d_m * s2]])


def planar_det(phi1_rad: float, phi2_rad: float, d_m: float = 1.0) -> float:
    """Determinant of eq. 2-9: ``d^2 sin(phi1 - phi2)``.

    Eq. 2-10 prints ``d sin(phi1 - phi2)``; expanding eq. 2-9 gives
    ``d^2 (sin phi1 cos phi2 - cos phi1 sin phi2) = d^2 sin(phi1 - phi2)``.  The two agree for
    d = 1, the thesis's normalisation in §3.4; the zeros (phi2 = phi1 or phi1 + 180 deg) are
    the same.
    """
    return d_m * d_m * math.sin(phi1_rad - phi2_rad)


def planar_singular_values(phi1_rad: float, phi2_rad: float, d_m: float = 1.0) -> tuple[float, float]:
    """Singular values ``(sigma_max, sigma_min)`` of eq. 2-9.

    ``J^T J = [[1, c], [c, 1]] d^2`` with ``c = cos(phi1 - phi2)`` (eq. 3-19, which is right), so the
    singular values are ``d sqrt(1 +- |c|)``.  Eqs. 3-20/3-21 print ``sqrt((2 +- sqrt(3 + c^2))/2)``,
    which are not the eigenvalues of eq. 3-19 (at phi1 - phi2 = 90 deg they give 1.366 and 0.366
    instead of 1 and 1); Table 3-1 was computed from the printed formula.
    """
    c = abs(math.cos(phi1_rad - phi2_rad))
    return abs(d_m) * math.sqrt(1.0 + c), abs(d_m) * math.sqrt(max(0.0, 1.0 - c))


def planar_condition(phi1_rad: float, phi2_rad: float) -> float:
    """Condition number of eq. 2-9 (2-norm): ``sqrt((1 + |c|) / (1 - |c|))``, ``c = cos(phi1 - phi2)``.

    It depends only on the elbow deflection ``alpha = phi1 - phi2`` and equals ``|cot(alpha/2)|``
    for ``|alpha| <= 90 deg``.  Table 3-1 of the thesis lists about twice this near the
    singularities (229.2 at alpha = 1 deg where this gives 114.6) and 3.73 at 90 deg where this
    gives 1, because it used eqs. 3-20/3-21 (see :func:`planar_singular_values`).
    Returns ``inf`` at a singularity.
    """
    c = abs(math.cos(phi1_rad - phi2_rad))
    if c >= 1.0:
        return math.inf
    return math.sqrt((1.0 + c) / (1.0 - c))


# ------------------------------------------------------------------ the XR-1 in 3-D


def forward(
    theta: Sequence[float] | np.ndarray, frame: str = "cylindrical", geometry: ArmGeometry = XR1_NOMINAL
) -> np.ndarray:
    """Tool point T(theta) in a task frame (DESIGN §1).

    Parameters
    ----------
    theta
        Joint angles in radians, motor order (elbow, shoulder, waist, ...).
    frame
        ``"cylindrical"`` -> ``(r_m, z_m, psi_rad)``; ``"cartesian"`` -> ``(x_m, y_m, z_m)``.
    geometry
        Arm dimensions.
    """
    return np.array(forward_values(theta, frame, geometry))


def forward_values(
    theta: Sequence[float] | np.ndarray, frame: str = "cylindrical", geometry: ArmGeometry = XR1_NOMINAL
) -> list[float]:
    """:func:`forward` as a list of floats (the loop's path: no array)."""
    phi2, phi1, psi = float(theta[0]), float(theta[1]), float(theta[2])
    d = geometry.link_m
    r = d * (math.sin(phi1) + math.sin(phi2))
    z = geometry.shoulder_height_m + d * (math.cos(phi1) + math.cos(phi2)) - geometry.tool_offset_m
    if frame == "cylindrical":
        return [r, z, psi]
    if frame == "cartesian":
        return [r * math.cos(psi), r * math.sin(psi), z]
    raise KinematicsError(f"unknown task frame {frame!r}")


def forward_jacobian(
    theta: Sequence[float] | np.ndarray, frame: str = "cylindrical", geometry: ArmGeometry = XR1_NOMINAL
) -> tuple[np.ndarray, np.ndarray]:
    """Tool point and analytic Jacobian together (one set of sines and cosines).

    Returns
    -------
    x : numpy.ndarray
        As :func:`forward`.
    J : numpy.ndarray
        3x3, ``J[i, j] = d x_i / d theta_j`` with j in motor order; rows in frame order.
    """
    phi2, phi1, psi = float(theta[0]), float(theta[1]), float(theta[2])
    d = geometry.link_m
    s1, c1, s2, c2 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
    r = d * (s1 + s2)
    z = geometry.shoulder_height_m + d * (c1 + c2) - geometry.tool_offset_m
    if frame == "cylindrical":
        x = np.array([r, z, psi])
        jac = np.array([[d * c2, d * c1, 0.0], [-d * s2, -d * s1, 0.0], [0.0, 0.0, 1.0]])
        return x, jac
    if frame == "cartesian":
        cp, sp = math.cos(psi), math.sin(psi)
        x = np.array([r * cp, r * sp, z])
        jac = np.array(
            [
                [d * c2 * cp, d * c1 * cp, -r * sp],
                [d * c2 * sp, d * c1 * sp, r * cp],
                [-d * s2, -d * s1, 0.0],
            ]
        )
        return x, jac
    raise KinematicsError(f"unknown task frame {frame!r}")


def jacobian(
    theta: Sequence[float] | np.ndarray, frame: str = "cylindrical", geometry: ArmGeometry = XR1_NOMINAL
) -> np.ndarray:
    """Analytic Jacobian ``d T / d theta`` (3x3, columns in motor order); see :func:`forward_jacobian`."""
    return forward_jacobian(theta, frame, geometry)[1]


def jacobian_det(
    theta: Sequence[float] | np.ndarray, frame: str = "cylindrical", geometry: ArmGeometry = XR1_NOMINAL
) -> float:
    """Determinant of :func:`jacobian` in closed form.

    Cylindrical: ``d^2 sin(phi2 - phi1)`` (eq. 2-10 with the columns in motor order, elbow first,
    hence the sign).  Cartesian: ``r d^2 sin(phi1 - phi2)``: also singular on the waist axis ``r = 0``.
    """
    phi2, phi1 = float(theta[0]), float(theta[1])
    d = geometry.link_m
    det_cyl = d * d * math.sin(phi2 - phi1)
    if frame == "cylindrical":
        return det_cyl
    if frame == "cartesian":
        r = d * (math.sin(phi1) + math.sin(phi2))
        return -r * det_cyl
    raise KinematicsError(f"unknown task frame {frame!r}")


def solve_jacobian(
    theta: Sequence[float] | np.ndarray,
    e_task: Sequence[float] | np.ndarray,
    frame: str = "cylindrical",
    geometry: ArmGeometry = XR1_NOMINAL,
) -> np.ndarray:
    """Solve ``J(theta) dtheta = e_task`` for the arm joints (eq. 3-1), without forming ``J^-1``.

    ``J_cart`` is ``R_z(psi)`` times the cylindrical Jacobian with its psi row scaled by ``r``, so a
    Cartesian error is first rotated into ``(e_r, e_t, e_z)``; then Cramer's rule on the 2x2 arm
    block of eq. 2-9 gives the elbow and shoulder, and the waist takes ``e_psi`` (or ``e_t / r``).

    Returns
    -------
    numpy.ndarray
        ``dtheta`` (3,) in motor order, radians per unit of task error.

    Raises
    ------
    KinematicsError
        If the Jacobian is exactly singular (the supervisor's cond(J) limit trips long before).
    """
    phi2, phi1 = float(theta[0]), float(theta[1])
    d = geometry.link_m
    s1, c1, s2, c2 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
    if frame == "cylindrical":
        e_r, e_z, d_psi = float(e_task[0]), float(e_task[1]), float(e_task[2])
    elif frame == "cartesian":
        psi = float(theta[2])
        cp, sp = math.cos(psi), math.sin(psi)
        ex, ey = float(e_task[0]), float(e_task[1])
        e_r = cp * ex + sp * ey
        e_t = -sp * ex + cp * ey
        e_z = float(e_task[2])
        r = d * (s1 + s2)
        if r == 0.0:
            raise KinematicsError("Cartesian Jacobian singular: tool on the waist axis (r = 0)")
        d_psi = e_t / r
    else:
        raise KinematicsError(f"unknown task frame {frame!r}")
    # [[d c2, d c1], [-d s2, -d s1]] [dphi2, dphi1] = [e_r, e_z]
    det = d * d * (c1 * s2 - c2 * s1)
    if det == 0.0:
        raise KinematicsError("arm Jacobian singular (elbow straight or folded)")
    d_phi2 = (-d * s1 * e_r - d * c1 * e_z) / det
    d_phi1 = (d * c2 * e_z + d * s2 * e_r) / det
    return np.array([d_phi2, d_phi1, d_psi])


def resolve_task_error(
    theta: Sequence[float],
    x_d: Sequence[float],
    p_gain: Sequence[float],
    frame: str = "cylindrical",
    geometry: ArmGeometry = XR1_NOMINAL,
) -> tuple[list[float], list[float], list[float], float]:
    """One pass of eq. 3-1 for the loop: ``x = T(theta)``, ``e_x = x_d - x``, ``J e_theta = P e_x``, cond(J).

    The same arithmetic as :func:`forward`, :func:`solve_jacobian` and :func:`task_condition`
    with one set of sines and cosines and plain floats (the tests check the agreement).

    Parameters
    ----------
    theta
        Joint angles (motor order; the first three are used), as floats.
    x_d
        Desired task position (frame units).
    p_gain
        Diagonal of the workspace gain matrix P (Fig. 4-2).

    Returns
    -------
    x, e_x, e_theta, cond
        Tool position, task error, arm joint error (motor order, rad) and cond(J).

    Raises
    ------
    KinematicsError
        If the Jacobian is exactly singular or the frame is unknown.
    """
    phi2, phi1, psi = float(theta[0]), float(theta[1]), float(theta[2])
    d = geometry.link_m
    s1, c1, s2, c2 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
    r = d * (s1 + s2)
    z = geometry.shoulder_height_m + d * (c1 + c2) - geometry.tool_offset_m
    c = abs(c1 * c2 + s1 * s2)  # |cos(phi1 - phi2)|
    arm_cond = math.inf if c >= 1.0 else math.sqrt((1.0 + c) / (1.0 - c))
    if frame == "cylindrical":
        x = [r, z, psi]
        e_x = [float(x_d[0]) - r, float(x_d[1]) - z, float(x_d[2]) - psi]
        e_r, e_z = e_x[0] * float(p_gain[0]), e_x[1] * float(p_gain[1])
        d_psi = e_x[2] * float(p_gain[2])
        cond = arm_cond
    elif frame == "cartesian":
        cp, sp = math.cos(psi), math.sin(psi)
        x = [r * cp, r * sp, z]
        e_x = [float(x_d[0]) - x[0], float(x_d[1]) - x[1], float(x_d[2]) - z]
        ex, ey = e_x[0] * float(p_gain[0]), e_x[1] * float(p_gain[1])
        e_z = e_x[2] * float(p_gain[2])
        e_r = cp * ex + sp * ey
        if r == 0.0:
            raise KinematicsError("Cartesian Jacobian singular: tool on the waist axis (r = 0)")
        d_psi = (-sp * ex + cp * ey) / r
        smax, smin = d * math.sqrt(1.0 + c), d * math.sqrt(max(0.0, 1.0 - c))
        ar = abs(r)
        lo, hi = min(smin, ar), max(smax, ar)
        cond = math.inf if lo == 0.0 else hi / lo
    else:
        raise KinematicsError(f"unknown task frame {frame!r}")
    det = d * d * (c1 * s2 - c2 * s1)
    if det == 0.0:
        raise KinematicsError("arm Jacobian singular (elbow straight or folded)")
    e_theta = [(-d * s1 * e_r - d * c1 * e_z) / det, (d * c2 * e_z + d * s2 * e_r) / det, d_psi]
    return x, e_x, e_theta, cond


def condition_number(matrix: np.ndarray) -> float:
    """2-norm condition number ``sigma_max / sigma_min`` of any matrix (eq. 3-17); ``inf`` if singular."""
    sv = np.linalg.svd(np.asarray(matrix, dtype=float), compute_uv=False)
    return math.inf if sv[-1] == 0.0 else float(sv[0] / sv[-1])


def task_condition(
    theta: Sequence[float] | np.ndarray, frame: str = "cylindrical", geometry: ArmGeometry = XR1_NOMINAL
) -> float:
    """cond(J) that matters for eq. 3-14 in ``frame``, in closed form.

    Cylindrical: the waist is decoupled (``J = blockdiag(J_arm, 1)``), so ``J (H - I) J^-1`` is
    bounded by the arm block's condition, :func:`planar_condition`; mixing rad and m in one
    norm would make the full 3x3 figure depend on units.  Cartesian: all rows are metres, all
    columns radians; ``J_cart = R_z(psi) [J_arm rows, (0, 0, r)]``, so its singular values are
    ``d sqrt(1 +- |cos(phi1 - phi2)|)`` and ``r``, which also makes the waist axis singular.
    """
    phi2, phi1 = float(theta[0]), float(theta[1])
    if frame == "cylindrical":
        return planar_condition(phi1, phi2)
    if frame == "cartesian":
        smax, smin = planar_singular_values(phi1, phi2, geometry.link_m)
        r = abs(geometry.link_m * (math.sin(phi1) + math.sin(phi2)))
        lo, hi = min(smin, r), max(smax, r)
        return math.inf if lo == 0.0 else hi / lo
    raise KinematicsError(f"unknown task frame {frame!r}")


@dataclass(frozen=True, slots=True)
class SingularityMargins:
    """Distances of a pose from the singular sets (metres), and the elbow deflection.

    Attributes
    ----------
    reach_m
        ``2d - rho``: wrist point inside the outer singular circle (arm straight, eq. 2-10).
    fold_m
        ``rho``: wrist point away from the shoulder (arm folded, the inner singular point).
    axis_m
        ``|r|``: tool away from the waist axis (singular for the Cartesian frame only).
    elbow_rad
        ``phi1 - phi2``; singular at 0 and +-pi.
    """

    reach_m: float
    fold_m: float
    axis_m: float
    elbow_rad: float

    @property
    def nearest_m(self) -> float:
        """Smallest of the arm's two margins (``reach_m``, ``fold_m``)."""
        return min(self.reach_m, self.fold_m)


def singularity_margins(theta: Sequence[float] | np.ndarray, geometry: ArmGeometry = XR1_NOMINAL) -> SingularityMargins:
    """How far ``theta`` is from the singular circles of eq. 2-10 and from the waist axis."""
    phi2, phi1 = float(theta[0]), float(theta[1])
    d = geometry.link_m
    rho = 2.0 * d * abs(math.cos(0.5 * (phi1 - phi2)))
    r = d * (math.sin(phi1) + math.sin(phi2))
    return SingularityMargins(reach_m=2.0 * d - rho, fold_m=rho, axis_m=abs(r), elbow_rad=phi1 - phi2)


# ------------------------------------------------------------ frames and workspace


def cylindrical_to_cartesian(x_cyl: Sequence[float] | np.ndarray) -> np.ndarray:
    """``(r, z, psi) -> (r cos psi, r sin psi, z)``."""
    r, z, psi = float(x_cyl[0]), float(x_cyl[1]), float(x_cyl[2])
    return np.array([r * math.cos(psi), r * math.sin(psi), z])


def cartesian_to_cylindrical(x_cart: Sequence[float] | np.ndarray, psi_near_rad: float = 0.0) -> np.ndarray:
    """``(x, y, z) -> (r, z, psi)`` with ``r >= 0`` and psi unwrapped to lie within pi of ``psi_near_rad``."""
    x, y, z = float(x_cart[0]), float(x_cart[1]), float(x_cart[2])
    psi = math.atan2(y, x)
    psi += 2.0 * math.pi * round((psi_near_rad - psi) / (2.0 * math.pi))
    return np.array([math.hypot(x, y), z, psi])


def convert_task(
    x: Sequence[float] | np.ndarray, from_frame: str, to_frame: str, psi_near_rad: float = 0.0
) -> np.ndarray:
    """Convert a task point between frames (a no-op copy when they are the same)."""
    check_frame(from_frame)
    check_frame(to_frame)
    if from_frame == to_frame:
        return np.array(x, dtype=float)
    if from_frame == "cylindrical":
        return cylindrical_to_cartesian(x)
    return cartesian_to_cylindrical(x, psi_near_rad)


def convert_task_force(
    f: Sequence[float] | np.ndarray, from_frame: str, to_frame: str, r_m: float, psi_rad: float
) -> np.ndarray:
    """Convert a task-frame force between frames at a tool pose.

    Cylindrical ``(f_r, f_z, tau_psi)`` with ``tau_psi = f_t r`` (N, N, N m); Cartesian
    ``(f_x, f_y, f_z)`` (N).  ``r_m`` and ``psi_rad`` locate the tool (``r_m`` must be non-zero
    to produce ``f_t`` from ``tau_psi``, and is only needed in that direction).
    """
    check_frame(from_frame)
    check_frame(to_frame)
    vals = [float(v) for v in f]
    if from_frame == to_frame:
        return np.array(vals)
    cp, sp = math.cos(psi_rad), math.sin(psi_rad)
    if from_frame == "cylindrical":
        if r_m == 0.0:
            raise KinematicsError("cannot turn tau_psi into a tangential force on the waist axis (r = 0)")
        f_r, f_z, f_t = vals[0], vals[1], vals[2] / r_m
        return np.array([f_r * cp - f_t * sp, f_r * sp + f_t * cp, f_z])
    fx, fy, fz = vals
    return np.array([fx * cp + fy * sp, fz, (-fx * sp + fy * cp) * r_m])


def _wrist_relative(
    x_task: Sequence[float] | np.ndarray, frame: str, geometry: ArmGeometry
) -> tuple[float, float, float]:
    """(r_w, z_w - h_s, psi) for a task point: the wrist relative to the shoulder."""
    check_frame(frame)
    cyl = np.asarray(x_task, dtype=float) if frame == "cylindrical" else cartesian_to_cylindrical(x_task)
    r, z, psi = float(cyl[0]), float(cyl[1]), float(cyl[2])
    return r, z + geometry.tool_offset_m - geometry.shoulder_height_m, psi


def reachable(
    x_task: Sequence[float] | np.ndarray,
    frame: str = "cylindrical",
    geometry: ArmGeometry = XR1_NOMINAL,
    margin_m: float = 0.0,
) -> bool:
    """Whether a task point is inside the workspace with ``margin_m`` to every singular set.

    The wrist point must lie between ``margin_m`` and ``2d - margin_m`` from the shoulder; in the
    Cartesian frame the tool must also be ``margin_m`` off the waist axis.  Joint soft limits are
    the supervisor's concern (:mod:`rhino_hil.control.supervisor`).
    """
    a, b, _ = _wrist_relative(x_task, frame, geometry)
    rho = math.hypot(a, b)
    ok = margin_m <= rho <= 2.0 * geometry.link_m - margin_m
    if frame == "cartesian":
        ok = ok and abs(a) >= margin_m
    return ok


def inverse(
    x_task: Sequence[float] | np.ndarray,
    frame: str = "cylindrical",
    geometry: ArmGeometry = XR1_NOMINAL,
    elbow_up: bool = True,
) -> np.ndarray:
    """Joint angles (elbow, shoulder, waist) that put the tool at ``x_task``: for planning only.

    The controller never calls this (eq. 3-1 replaces it); it serves to choose a start pose for a
    joint-space move.  ``elbow_up`` picks ``phi1 < phi2`` (upper arm nearer the vertical when
    reaching forward and down).

    Raises
    ------
    KinematicsError
        If the point is out of reach.
    """
    a, b, psi = _wrist_relative(x_task, frame, geometry)
    d = geometry.link_m
    rho = math.hypot(a, b)
    if rho > 2.0 * d or rho == 0.0:
        raise KinematicsError(f"task point out of reach (wrist {rho:.4f} m from the shoulder, reach {2 * d:.4f} m)")
    beta = math.atan2(a, b)
    gamma = math.acos(rho / (2.0 * d))
    phi1, phi2 = (beta - gamma, beta + gamma) if elbow_up else (beta + gamma, beta - gamma)
    return np.array([phi2, phi1, psi])
