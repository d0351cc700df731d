"""Straight lines in the task frame with trapezoidal speed profiles, and their playback.

A segment runs from one task pose to the next along the straight line *in the
task coordinates of the program's frame* (thesis §4.5 taught reference points
in the cylindrical knobs radius, height and rotation; a Cartesian program moves
on true straight lines).  The speed along the line follows a trapezoid (or a
triangle for short moves) that respects a tool-tip speed and acceleration limit.

Path length is the tool-tip distance: Euclidean in Cartesian coordinates, and
``sqrt(dr^2 + dz^2 + (r_mean dpsi)^2)`` in cylindrical ones (rotation converted
to arc length at the mean radius, with a floor of 5 cm so pure rotations near
the axis keep a finite speed).

:class:`Playback` walks a list of segments with a *speed override*: time along
the trajectory advances at ``override`` times device time, and the override
itself ramps (it never steps), so changing it, pausing (override to 0) and
resuming are smooth.  Everything here is plain arithmetic on a few floats: it
runs inside the 1 kHz cycle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = [
    "MIN_ARC_RADIUS_M",
    "MIN_LENGTH_M",
    "OVERRIDE_RAMP_PER_S",
    "JogRamp",
    "Playback",
    "Segment",
    "Trapezoid",
    "path_length_m",
]

MIN_ARC_RADIUS_M = 0.05
"""Radius floor when converting a rotation to tool-tip arc length (m)."""

MIN_LENGTH_M = 1e-9
"""Moves shorter than this (1 nm) take no time."""

OVERRIDE_RAMP_PER_S = 4.0
"""How fast the effective speed override follows its target (fraction per second):
100 % to 0 % (a pause) takes 0.25 s of device time."""


def path_length_m(frame: str, start: Sequence[float] | np.ndarray, end: Sequence[float] | np.ndarray) -> float:
    """Tool-tip length of the straight task-frame line from ``start`` to ``end``, in metres.

    Parameters
    ----------
    frame
        ``"cylindrical"`` (``r_m, z_m, psi_rad``), ``"cartesian"`` (``x_m, y_m, z_m``), or
        ``"joint"`` (arm joint angles; the "length" is then in radians, speeds in rad/s).
    start, end
        Task poses in that frame.
    """
    if frame in ("cartesian", "joint"):
        return math.dist(start, end)
    if frame != "cylindrical":
        raise ValueError(f"unknown frame {frame!r}")
    r_mean = max(0.5 * (start[0] + end[0]), MIN_ARC_RADIUS_M)
    return math.sqrt((end[0] - start[0]) ** 2 + (end[1] - start[1]) ** 2 + (r_mean * (end[2] - start[2])) ** 2)


@dataclass(frozen=True)
class Trapezoid:
    """A rest-to-rest trapezoidal profile over ``length_m`` (triangular when too short to cruise).

    Attributes
    ----------
    length_m
        Distance to cover.
    v_max_m_s, a_max_m_s2
        Speed and acceleration limits (positive).
    """

    length_m: float
    v_max_m_s: float
    a_max_m_s2: float

    def __post_init__(self) -> None:
        if not (self.v_max_m_s > 0 and self.a_max_m_s2 > 0 and self.length_m >= 0):
            raise ValueError("a trapezoid needs positive limits and a non-negative length")

    @cached_property  # the profile is frozen: computed once (the cycle reads it several times)
    def v_peak_m_s(self) -> float:
        """Highest speed reached: ``v_max`` or, for a triangle, ``sqrt(L a)``."""
        return min(self.v_max_m_s, math.sqrt(self.length_m * self.a_max_m_s2))

    @cached_property
    def t_accel_s(self) -> float:
        """Duration of the acceleration (and of the deceleration) phase."""
        return self.v_peak_m_s / self.a_max_m_s2

    @cached_property
    def duration_s(self) -> float:
        """Total time from rest to rest."""
        if self.length_m < MIN_LENGTH_M:
            return 0.0
        v = self.v_peak_m_s
        return 2.0 * self.t_accel_s + max(self.length_m - v * v / self.a_max_m_s2, 0.0) / v

    def at(self, t_s: float) -> tuple[float, float]:
        """Distance travelled (m) and speed (m/s) at time ``t_s`` after the start (clamped to the ends)."""
        length, a = self.length_m, self.a_max_m_s2
        if length < MIN_LENGTH_M:
            return length, 0.0
        if t_s <= 0.0:
            return 0.0, 0.0
        v = self.v_peak_m_s
        ta = v / a
        total = self.duration_s
        if t_s >= total:
            return length, 0.0
        if t_s < ta:
            return 0.5 * a * t_s * t_s, a * t_s
        td = total - ta
        if t_s <= td:
            return 0.5 * a * ta * ta + v * (t_s - ta), v
        rem = total - t_s
        return length - 0.5 * a * rem * rem, a * rem


@dataclass(frozen=True)
class Segment:
    """A straight task-frame move from ``start`` to ``end`` followed by a dwell.

    Attributes
    ----------
    index
        Index of the target waypoint in its program (``-1`` for ad-hoc moves).
    start, end
        Task poses (3 coordinates of ``frame``).
    profile
        Speed profile along the line.
    dwell_s
        Hold time at ``end``.
    """

    index: int
    frame: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    profile: Trapezoid
    dwell_s: float = 0.0

    @classmethod
    def line(
        cls,
        frame: str,
        start: Sequence[float] | np.ndarray,
        end: Sequence[float] | np.ndarray,
        speed_m_s: float,
        accel_m_s2: float,
        *,
        dwell_s: float = 0.0,
        index: int = -1,
    ) -> Segment:
        """Build a segment with a trapezoid sized to the tool-tip path length."""
        s = (float(start[0]), float(start[1]), float(start[2]))
        e = (float(end[0]), float(end[1]), float(end[2]))
        prof = Trapezoid(path_length_m(frame, s, e), speed_m_s, accel_m_s2)
        return cls(index=index, frame=frame, start=s, end=e, profile=prof, dwell_s=dwell_s)

    @cached_property
    def duration_s(self) -> float:
        """Motion time plus dwell, at 100 % override."""
        return self.profile.duration_s + self.dwell_s

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Pose and task-coordinate velocity at ``t_s`` after the segment start (100 % override)."""
        pose, vel = self.sample_values(t_s)
        return np.array(pose), np.array(vel)

    def sample_values(self, t_s: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """:meth:`sample` as float tuples (the cycle's path: the same operations, element by element)."""
        dist, speed = self.profile.at(t_s)
        length = self.profile.length_m
        e0, e1, e2 = self.end
        if length < MIN_LENGTH_M:
            return (float(e0), float(e1), float(e2)), (0.0, 0.0, 0.0)
        s0, s1, s2 = self.start
        d0, d1, d2 = e0 - s0, e1 - s1, e2 - s2
        k, kv = dist / length, speed / length
        return (s0 + d0 * k, s1 + d1 * k, s2 + d2 * k), (d0 * kv, d1 * kv, d2 * kv)


class Playback:
    """Plays segments one after the other on device time, with a ramped speed override.

    Parameters
    ----------
    segments
        The moves, in order.
    override
        Initial speed override as a fraction (1.0 = 100 %).
    stop_after_each
        Step-through mode: hold at the end of every segment until :meth:`step_next` (consecutive
        segments with the same ``index``, such as an approach and its waypoint, count as one).
    """

    def __init__(self, segments: Sequence[Segment], override: float = 1.0, *, stop_after_each: bool = False) -> None:
        if not segments:
            raise ValueError("a playback needs at least one segment")
        self.segments = tuple(segments)
        self.index = 0
        self.t_in_segment_s = 0.0
        self.requested_override = min(max(override, 0.0), 1.0)
        self.override = self.requested_override
        self.paused = False
        self.stop_after_each = stop_after_each
        self.held = False
        self.done = False

    @property
    def segment(self) -> Segment:
        """The segment being played (the last one once done)."""
        return self.segments[self.index]

    @property
    def fraction(self) -> float:
        """Progress through the current segment, 0 to 1 (motion and dwell)."""
        dur = self.segment.duration_s
        return 1.0 if dur == 0.0 else min(self.t_in_segment_s / dur, 1.0)

    @property
    def target_override(self) -> float:
        """What the effective override ramps towards: 0 while paused."""
        return 0.0 if self.paused else self.requested_override

    @property
    def moving(self) -> bool:
        """Whether the reference is moving or still decelerating."""
        return not self.done and not self.held and self.override > 0.0

    def set_override(self, fraction: float) -> None:
        """Set the requested speed override (0 to 1); the effective value ramps towards it."""
        self.requested_override = min(max(fraction, 0.0), 1.0)

    def pause(self) -> None:
        """Decelerate to a stop along the path (the override ramps to zero)."""
        self.paused = True

    def resume(self) -> None:
        """Continue after :meth:`pause` or a step-through hold, leaving step-through mode."""
        self.paused = False
        self.stop_after_each = False
        self._release_hold()

    def step_next(self) -> bool:
        """Step-through: play on to the end of the current or next segment, then hold.

        Returns False when there is nothing left to play.
        """
        self.paused = False
        self.stop_after_each = True
        if self.held:
            return self._release_hold()
        return not self.done

    def _release_hold(self) -> bool:
        if not self.held:
            return not self.done
        if self.index + 1 >= len(self.segments):
            self.held = False
            self.done = True
            return False
        self.held = False
        self.index += 1
        self.t_in_segment_s = 0.0
        return True

    def advance(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Move ``dt_s`` of device time on; return the reference pose and its task velocity.

        The returned velocity includes the override factor, so it is the true
        rate of change of the returned pose.
        """
        pose, vel = self.advance_values(dt_s)
        return np.array(pose), np.array(vel)

    def advance_values(self, dt_s: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """:meth:`advance` as float tuples (the cycle's path)."""
        target = self.target_override
        step = OVERRIDE_RAMP_PER_S * dt_s
        if self.override < target:
            self.override = min(self.override + step, target)
        elif self.override > target:
            self.override = max(self.override - step, target)
        if not self.done and not self.held:
            self.t_in_segment_s += self.override * dt_s
            while self.t_in_segment_s >= self.segment.duration_s:
                if self.index + 1 >= len(self.segments):
                    self.t_in_segment_s = self.segment.duration_s
                    self.done = True
                    break
                if self.stop_after_each and self.segments[self.index + 1].index != self.segment.index:
                    self.t_in_segment_s = self.segment.duration_s
                    self.held = True
                    break
                self.t_in_segment_s -= self.segment.duration_s
                self.index += 1
        pose, vel = self.segment.sample_values(self.t_in_segment_s)
        if self.done or self.held:
            return pose, (0.0, 0.0, 0.0)
        o = self.override
        return pose, (vel[0] * o, vel[1] * o, vel[2] * o)


class JogRamp:
    """A manual-motion reference: continuous jogs at a speed, or fixed increments reached at that speed.

    Works on any vector of coordinates (task axes or joint angles).  A continuous
    jog moves one axis at ``speed`` until device time passes its deadline (the
    release timeout: a terminal sends no key-up, so the pendant re-sends the jog
    while the key is held); a step jog moves the goal by an increment and the
    position follows at ``speed``.  No acceleration phase: the regulator and the
    reference model filter the corners (jog speeds are low).

    Parameters
    ----------
    position
        Starting coordinates.
    """

    def __init__(self, position: Sequence[float] | np.ndarray) -> None:
        self.position = np.array(position, dtype=float)
        self.goal = self.position.copy()
        self.axis = -1
        self.velocity = 0.0
        self.deadline_s = -math.inf
        self.step_speed = 0.0

    @property
    def active(self) -> bool:
        """Whether the reference is still moving."""
        return self.velocity != 0.0 or bool(np.any(self.goal != self.position))

    def continuous(self, axis: int, velocity: float, deadline_s: float) -> None:
        """Move ``axis`` at ``velocity`` (units per second) until device time ``deadline_s``."""
        if axis != self.axis:
            self.goal = self.position.copy()
        self.axis, self.velocity, self.deadline_s = axis, float(velocity), float(deadline_s)

    def increment(self, axis: int, delta: float, speed: float) -> None:
        """Move the goal of ``axis`` by ``delta``; the position follows at ``speed`` (> 0)."""
        self.velocity = 0.0
        self.goal = self.position.copy() if axis != self.axis else self.goal
        self.axis = axis
        self.goal[axis] += delta
        self.step_speed = abs(float(speed))

    def stop(self) -> None:
        """Stop where the reference is now."""
        self.velocity = 0.0
        self.goal = self.position.copy()

    def advance(self, dt_s: float, t_s: float) -> np.ndarray:
        """Advance by ``dt_s`` at device time ``t_s``; return the reference (the live array)."""
        if self.velocity != 0.0:
            if t_s >= self.deadline_s:
                self.stop()
            else:
                self.position[self.axis] += self.velocity * dt_s
                self.goal[self.axis] = self.position[self.axis]
        elif self.axis >= 0:
            i = self.axis
            gap = self.goal[i] - self.position[i]
            if gap != 0.0:
                step = self.step_speed * dt_s
                self.position[i] = self.goal[i] if abs(gap) <= step else self.position[i] + math.copysign(step, gap)
        return self.position
