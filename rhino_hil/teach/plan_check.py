"""Plan-time limits: a program is checked against the arm before it moves (issue 19, item 2).

A waypoint can be geometrically reachable and still need a joint beyond its soft limit
(``r = 0`` puts the elbow at 4.61 rad, its limit is 2.93), or lie beyond the waist's range
(``psi = 3.0`` rad, limit 2.48); a straight line between two good waypoints can pass through
a singular set.  The supervisor would stop such a motion half-way, or hold the joint at its
limit while the segment "ends"; this module refuses the program when it is loaded instead,
naming the file, the line, the field and the limit.

Every waypoint is solved with the planning inverse kinematics
(:func:`rhino_hil.control.kinematics.inverse`, elbow up, as the arm is homed) and every
task-space segment between consecutive waypoints is sampled every :data:`SAMPLE_STEP_M`.
Each pose must be reachable with :data:`SINGULAR_MARGIN_M` to every singular set, have
cond(J) at most :data:`COND_PLAN_FRACTION` of the supervisor's limit, and keep the elbow,
shoulder and waist inside their soft limits less :data:`JOINT_PLAN_MARGIN_RAD`.  The joint-space
approach to the first waypoint starts wherever the arm is, so only its end is checked here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.errors import KinematicsError
from rhino_hil.vocabulary import JOINT_NAMES

__all__ = [
    "COND_PLAN_FRACTION",
    "JOINT_PLAN_MARGIN_RAD",
    "SAMPLE_STEP_M",
    "SINGULAR_MARGIN_M",
    "PlanProblem",
    "check_plan",
]

SAMPLE_STEP_M = 0.005
"""Spacing of the checked poses along a straight segment (design choice: 5 mm, a tenth of a letter)."""
SINGULAR_MARGIN_M = 0.01
"""Least distance of the wrist from the workspace's singular sets (full stretch, folded, on the axis)."""
COND_PLAN_FRACTION = 0.8
"""A planned pose may use at most this fraction of the supervisor's cond(J) limit (room for tracking error)."""
JOINT_PLAN_MARGIN_RAD = 0.0
"""A planned pose keeps this far inside the soft joint limits: the soft limits themselves (the supervisor
holds a joint there and trips :data:`~rhino_hil.control.defaults.JOINT_LIMIT_TRIP_MARGIN_RAD` beyond)."""


@dataclass(frozen=True, slots=True)
class PlanProblem:
    """The first pose of a program the arm cannot take.

    Attributes
    ----------
    waypoint
        Index of the waypoint (or of the segment's end waypoint).
    field
        The program field to blame (``waypoints[3].psi_rad``, ``waypoints[3]`` for a segment).
    problem
        What is wrong and which limit it breaks.
    """

    waypoint: int
    field: str
    problem: str


def _pose_problem(
    pose: tuple[float, float, float], frame: str, cond_limit: float, contact: bool = False
) -> tuple[str, str] | None:
    """(axis field, problem) for one task pose, or None if the arm can take it.

    A contact waypoint's height is a force setting below the surface (the pen stops on the paper
    above it), not a pose the arm takes: its joints may reach to where the supervisor would trip.
    """
    if not kin.reachable(pose, frame, margin_m=SINGULAR_MARGIN_M):
        return "", (f"outside the workspace, or within {SINGULAR_MARGIN_M * 1000:.0f} mm of a singular set "
                    "(full stretch, folded, or on the waist axis)")  # fmt: skip
    try:
        theta = kin.inverse(pose, frame)
    except KinematicsError as exc:
        return "", str(exc)
    keys = ("r_m", "z_m", "psi_rad") if frame == "cylindrical" else ("x_m", "y_m", "z_m")
    allowance = td.JOINT_LIMIT_TRIP_MARGIN_RAD if contact else -JOINT_PLAN_MARGIN_RAD
    for j in range(3):
        lo = td.JOINT_SOFT_LOWER_RAD[j] - allowance
        hi = td.JOINT_SOFT_UPPER_RAD[j] + allowance
        q = float(theta[j])
        if not lo <= q <= hi:
            axis = keys[2] if j == 2 and frame == "cylindrical" else ""
            return axis, (f"needs the {JOINT_NAMES[j]} at {q:.2f} rad, beyond its soft limits "
                          f"[{td.JOINT_SOFT_LOWER_RAD[j]:.2f}, {td.JOINT_SOFT_UPPER_RAD[j]:.2f}] rad")  # fmt: skip
    full = np.array([float(theta[0]), float(theta[1]), float(theta[2]), 0.0, 0.0, 0.0])
    c = kin.task_condition(full, frame)
    if not c <= COND_PLAN_FRACTION * cond_limit:
        return "", (f"cond(J) = {c:.1f} there, beyond {COND_PLAN_FRACTION:.0%} of the supervisor's limit "
                    f"{cond_limit:.0f} (too near a singularity)")  # fmt: skip
    return None


def _interpolate(a: tuple[float, float, float], b: tuple[float, float, float], frame: str) -> list[tuple[float, ...]]:
    """Poses every SAMPLE_STEP_M along the straight task-frame line from ``a`` to ``b`` (ends excluded)."""
    if frame == "cylindrical":  # the controller's straight lines are straight in (r, z, psi)
        r_mid = max(abs(a[0]), abs(b[0]))
        length = math.hypot(b[0] - a[0], b[1] - a[1], r_mid * (b[2] - a[2]))
    else:
        length = math.dist(a, b)
    n = max(1, math.ceil(length / SAMPLE_STEP_M))
    return [tuple(a[i] + (b[i] - a[i]) * k / n for i in range(3)) for k in range(1, n)]


def check_plan(
    poses: list[tuple[float, float, float]],
    frame: str,
    fail: Callable[[str, str], Exception],
    cond_limit: float = td.COND_J_LIMIT,
    contact: list[bool] | None = None,
) -> None:
    """Raise ``fail(field, problem)`` for the first waypoint or segment the arm cannot follow.

    Parameters
    ----------
    poses
        Waypoint poses in the program's frame, in order.
    frame
        ``cylindrical`` or ``cartesian``.
    fail
        Builds the exception (the program checker's, which adds file and line).
    cond_limit
        The supervisor's cond(J) limit.
    contact
        Per waypoint: whether its segment is meant to touch (its height is then a force setting).
    """
    touch = contact or [False] * len(poses)
    # A contact waypoint's height is a force setting below the surface (depth = f / K, 10 cm at K = 10 N/m):
    # the pen stops on the surface, above it. It is checked at the height the pen comes down from (the last
    # free waypoint's), where its joints really are at most; its lateral position is checked as given.
    z_axis = 1 if frame == "cylindrical" else 2
    checked: list[tuple[float, float, float]] = []
    free_z: float | None = None
    for pose, touching in zip(poses, touch, strict=True):
        if touching and free_z is not None and pose[z_axis] < free_z:
            q = list(pose)
            q[z_axis] = free_z
            checked.append((q[0], q[1], q[2]))
        else:
            checked.append(pose)
            if not touching:
                free_z = pose[z_axis]
    poses = checked
    for i, pose in enumerate(poses):
        found = _pose_problem(pose, frame, cond_limit, touch[i])
        if found is not None:
            axis, problem = found
            raise fail(f"waypoints[{i}]" + (f".{axis}" if axis else ""), f"waypoint {i}: {problem}")
    for i in range(1, len(poses)):
        for sample in _interpolate(poses[i - 1], poses[i], frame):
            found = _pose_problem((sample[0], sample[1], sample[2]), frame, cond_limit, touch[i])
            if found is not None:
                where = ", ".join(f"{v:.3f}" for v in sample)
                raise fail(f"waypoints[{i}]", f"the straight line from waypoint {i - 1} to {i} passes ({where}): "
                           f"{found[1]}")  # fmt: skip
