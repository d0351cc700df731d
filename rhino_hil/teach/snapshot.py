"""What the impedance app shows a pendant: :class:`AppSnapshot` and its nested records.

:meth:`rhino_hil.teach.application.ImpedanceApp.snapshot` builds one at UI rate; the loop
ships it beside its own :class:`~rhino_hil.loop.contract.LoopView` in a
:class:`~rhino_hil.loop.contract.Snapshot`.  The measured telemetry (joint angles, counts,
applied volts, untared cells, device state) is the loop view's and is not repeated here:
this record holds what the app derives (pose, tared forces, reference, supervisor,
playback, jog, gains).  Everything is frozen, slotted and picklable, tuples not arrays;
``to_dict()`` gives the JSON form (a rigid axis's infinite stiffness stays ``inf``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rhino_hil.loop.records import Record
from rhino_hil.vocabulary import G_TO_N

__all__ = [
    "AppSnapshot",
    "AxisGains",
    "Forces",
    "JogStep",
    "JogView",
    "PlaybackView",
    "Pose",
    "ReferenceView",
    "SupervisorView",
]


@dataclass(frozen=True, slots=True)
class Pose(Record):
    """Tool pose T(theta): cylindrical ``r z psi`` and Cartesian ``x y`` (DESIGN section 1)."""

    r_m: float
    z_m: float
    psi_rad: float
    x_m: float
    y_m: float

    @classmethod
    def cylindrical(cls, r_m: float, z_m: float, psi_rad: float) -> Pose:
        """The pose from its cylindrical coordinates (``x = r cos psi``, ``y = r sin psi``)."""
        return cls(r_m, z_m, psi_rad, r_m * math.cos(psi_rad), r_m * math.sin(psi_rad))


@dataclass(frozen=True, slots=True)
class Forces(Record):
    """The load cells and the tool force as the app computes them (DESIGN section 1, force sign).

    Attributes
    ----------
    cell_g
        Per channel after tare, grams-force (the untared reading is the loop view's ``cell_g``).
    cell_untared_g
        Per channel before tare, grams-force (what the supervisor checks).
    cell_saturated
        Indices of channels at or beyond saturation.
    tare_pending
        A tare is being averaged.
    tool_g
        Tool force in the gripper frame ``(x_g, y_g, z_g)``, tared, grams-force.
    tool_gripper_n
        The same in newtons.
    tool_task_n
        Tool force in the active task frame, ``(f_r, f_z, tau_psi)`` or ``(f_x, f_y, f_z)``, N (N m).
    magnitude_n
        ``|tool_gripper_n|``, the norm of the tool force, N.
    magnitude_g
        The same in grams-force.
    """

    cell_g: tuple[float, ...]
    cell_untared_g: tuple[float, ...]
    cell_saturated: tuple[int, ...]
    tare_pending: bool
    tool_g: tuple[float, ...]
    tool_gripper_n: tuple[float, ...]
    tool_task_n: tuple[float, ...]
    magnitude_n: float
    magnitude_g: float

    @property
    def cell_n(self) -> tuple[float, ...]:
        """Per channel after tare, newtons."""
        return tuple(g * G_TO_N for g in self.cell_g)


@dataclass(frozen=True, slots=True)
class AxisGains(Record):
    """One task axis's reference model and workspace gain (thesis §4.3).

    ``stiffness`` is ``inf`` on a rigid axis; units are the axis's (N/m, N s/m, kg on linear
    axes; N m/rad, N m s/rad, kg m^2 on ``psi``); ``p_gain`` is dimensionless.
    """

    axis: str
    stiffness: float
    damping: float
    mass: float
    p_gain: float

    @property
    def rigid(self) -> bool:
        """Whether the axis is rigid (infinite stiffness)."""
        return math.isinf(self.stiffness)


@dataclass(frozen=True, slots=True)
class ReferenceView(Record):
    """The controller's reference in the active frame (m, m, rad cylindrical; m Cartesian).

    Attributes
    ----------
    r
        The commanded reference point.
    x_d
        The reference model's output (where the tool should be given the force).
    joint_targets_rad
        Joint targets, radians (joint mode, and the wrist joints in task mode).
    """

    r: tuple[float, ...]
    x_d: tuple[float, ...]
    joint_targets_rad: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class SupervisorView(Record):
    """The supervisor's clamps, limits and latched trip (:mod:`rhino_hil.control.supervisor`).

    Attributes
    ----------
    tripped
        A trip is latched (until ``clear``).
    trip
        Its reason (``tool_force`` ...), or "".
    trip_detail
        Its text, or "".
    trip_count
        Trips since start.
    cond, cond_limit
        Condition number of J now, and the limit it trips at.
    clamped, held
        Per motor: voltage clamped this cycle; held at a travel limit.
    force_limit_g, force_limit_n
        Tool-force limit, grams-force and newtons.
    """

    tripped: bool
    trip: str
    trip_detail: str
    trip_count: int
    cond: float
    cond_limit: float
    clamped: tuple[bool, ...]
    held: tuple[bool, ...]
    force_limit_g: float
    force_limit_n: float


@dataclass(frozen=True, slots=True)
class JogStep(Record):
    """One fixed jog increment: tool-tip metres on linear axes, radians on joints and ``psi``."""

    name: str
    linear_m: float
    angular_rad: float


@dataclass(frozen=True, slots=True)
class JogView(Record):
    """The host's jog state (:mod:`rhino_hil.teach.motion`).

    Attributes
    ----------
    space
        ``joint``, ``cylindrical`` or ``cartesian`` of the last jog, or None before one.
    axis
        Axis index of the last jog, or None.
    mode, step
        ``continuous``/``step`` and ``small``/``medium``/``large``.
    active
        A jog moves the reference now.
    speed_mm_s, joint_speed_rad_s
        Jog speed with the override, linear (capped) and joint.
    manual_speed_cap_mm_s
        The manual-mode speed cap.
    release_timeout_s
        A continuous jog stops when no repeat arrives within this.
    steps
        The increments, by name.
    """

    space: str | None
    axis: int | None
    mode: str
    step: str
    active: bool
    speed_mm_s: float
    joint_speed_rad_s: float
    manual_speed_cap_mm_s: float
    release_timeout_s: float
    steps: tuple[JogStep, ...]

    def step_size(self, name: str) -> JogStep | None:
        """The increment called ``name``, or None if the host has none by that name."""
        return next((s for s in self.steps if s.name == name), None)


@dataclass(frozen=True, slots=True)
class PlaybackView(Record):
    """Program playback progress.

    Attributes
    ----------
    state
        ``idle``, ``goto``, ``running``, ``pausing``, ``paused``, ``held``, ``done``, ``aborted`` ...
    program
        Name of the program loaded, or None.
    waypoints
        Its number of waypoints.
    next_index
        The waypoint a ``step_next`` starts from.
    index, segment, segments, fraction, override, waypoint
        While playing: waypoint index, segment index and count, fraction of the segment done,
        speed override (fraction), waypoint name; None otherwise.
    """

    state: str
    program: str | None
    waypoints: int
    next_index: int
    index: int | None = None
    segment: int | None = None
    segments: int | None = None
    fraction: float | None = None
    override: float | None = None
    waypoint: str | None = None


@dataclass(frozen=True, slots=True)
class AppSnapshot(Record):
    """Everything :class:`~rhino_hil.teach.application.ImpedanceApp` shows a pendant.

    Attributes
    ----------
    frame, mode
        Active task frame (``cylindrical``/``cartesian``) and controller mode (``task``/``joint``).
    impedance
        Impedance control on (off: stiff position control).
    preset
        Preset last applied ("" after a manual change).
    gains
        Per task axis of the frame, in its order.
    compliant_axes
        Axes on which the reference model is compliant (none with impedance off).
    speed_override_pct
        Speed override, percent.
    motion
        What owns the reference: ``hold``, ``jog``, ``goto`` or ``run``.
    jog, supervisor, playback, reference
        The nested records.
    command_v
        The voltages the app commanded on its last cycle, volts.
    log_path
        The CSV log being written, or None (also once writing it failed: the run then trips
        ``log_write_failed``).
    pose, forces
        Tool pose and forces of the last cycle; None before the first.
    """

    frame: str
    mode: str
    impedance: bool
    preset: str
    gains: tuple[AxisGains, ...]
    compliant_axes: tuple[str, ...]
    speed_override_pct: float
    motion: str
    jog: JogView
    supervisor: SupervisorView
    playback: PlaybackView
    reference: ReferenceView
    command_v: tuple[float, ...]
    log_path: str | None
    pose: Pose | None
    forces: Forces | None

    def gains_of(self, axis: str) -> AxisGains:
        """The gains of ``axis``.

        Raises
        ------
        KeyError
            When the active frame has no such axis.
        """
        for g in self.gains:
            if g.axis == axis:
                return g
        raise KeyError(f"no axis {axis!r} in the {self.frame} frame")

    def force_warning(self, fraction: float) -> bool:
        """Whether the tool force is at least ``fraction`` of the supervisor's force limit."""
        limit = self.supervisor.force_limit_n
        if self.forces is None or not (math.isfinite(limit) and limit > 0):
            return False
        mag = self.forces.magnitude_n
        return math.isfinite(mag) and mag >= fraction * limit
