"""What moves the reference of the impedance app: hold, jog, go-to and program playback.

:class:`Motion` owns the one active motion source and feeds the controller's reference
(task pose ``r`` or joint targets) every cycle from :meth:`Motion.advance`:

``hold``  the reference stays where it is;
``jog``   manual, speed capped: continuous with a release timeout on device time (the pendant
          re-sends the jog while a key is held; terminals send no key-up) or fixed increments;
``goto``  manual: one straight line to a waypoint at the capped speed;
``run``   playback of the program (:class:`~rhino_hil.teach.trajectory.Playback`): each segment's
          impedance, preset and gains are applied as it starts (bumpless in the controller).

A task-space move that starts in joint mode or near a singularity (the XR-1 may power up
with the arm straight up, where cond(J) is infinite) first goes to the first waypoint in
joint space; the inverse kinematics plan that start pose only, never the control law.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.control.impedance import ImpedanceController
from rhino_hil.errors import CommandError
from rhino_hil.loop.contract import EventKind
from rhino_hil.teach.program import Program, Waypoint
from rhino_hil.teach.snapshot import JogStep, JogView, PlaybackView
from rhino_hil.teach.trajectory import JogRamp, Playback, Segment
from rhino_hil.vocabulary import JogMode, JogSpace, StepSize

__all__ = [
    "APPROACH_ACCEL_RAD_S2",
    "APPROACH_SPEED_RAD_S",
    "JOG_RELEASE_TIMEOUT_S",
    "JOG_SPEED_MM_S",
    "JOINT_JOG_SPEED_RAD_S",
    "MANUAL_SPEED_CAP_MM_S",
    "MOTIONS",
    "STEP_SIZES",
    "TASK_COND_MARGIN",
    "CommandError",
    "Motion",
]

JOG_SPEED_MM_S = 20.0
"""Task-space jog speed of the tool tip at 100 % override (design choice: a slow, precise teach speed)."""

MANUAL_SPEED_CAP_MM_S = 50.0
"""Manual-mode cap on the tool-tip speed of jogs and go-to moves, whatever the override or program says
(design choice, well under the 250 mm/s reduced speed of ISO 10218-1 for a 0.46 m arm)."""

JOINT_JOG_SPEED_RAD_S = 0.2
"""Joint jog speed at 100 % override; 0.2 rad/s moves the tool at most 0.2 * 0.46 m = 92 mm/s (design choice)."""

APPROACH_SPEED_RAD_S = 0.3
"""Joint-space approach to a program's first waypoint: speed limit at 100 % override (design choice)."""

APPROACH_ACCEL_RAD_S2 = 0.6
"""Joint-space approach: acceleration limit (design choice)."""

REACH_TOLERANCE_M = 0.015
"""A waypoint is reached when the measured tool is this close on each linear axis. Design choice, coarse
on purpose: the thesis PI's dominant pole at -1.45 rad/s and the joints' Coulomb friction leave 10 mm of
tracking error for a second after a 40 mm/s free-air move (measured on the virtual XR-1); what it must
catch is a tool nowhere near its target (a joint held at a limit, a blocked arm: tens of centimetres)."""
REACH_TOLERANCE_RAD = 0.05
"""... and this close in rotation psi (15 mm at a 0.3 m radius)."""
REACH_SETTLE_S = 1.0
"""The tool may come within the tolerance up to this long after the segment ended (the PI's tracking lag;
the program moves on meanwhile, and only the last waypoint is waited for)."""
COMPLIANT_AXIS_N_M = 200.0
"""An axis softer than this yields more than 5 mm to 100 g of contact: its target is a force setting."""

APPROACH_CLEARANCE_M = 0.02
"""Joint-space approach from above: it ends this far above the first waypoint and comes down in a straight
line, because the PI's tracking overshoot at the end of a fast joint move (measured 5-8 mm) would otherwise
reach below the waypoint, into a surface that may lie just under it (letters.toml, seed 2)."""
APPROACH_DESCENT_MM_S = 10.0
"""Speed of that straight descent at most (design choice: overshoot at its end stays under a millimetre)."""
APPROACH_LIFT_STEP_M = 0.005
"""Joint-space approach: how much higher above the waypoint each retry ends (design choice: 5 mm)."""
APPROACH_MAX_LIFTS = 30
"""Joint-space approach: at most this many retries (15 cm above the waypoint)."""
APPROACH_HEIGHT_TOLERANCE_M = 0.001
"""Joint-space approach: the tool may pass this far below the lower end height (one encoder count is ~0.5 mm)."""

JOG_RELEASE_TIMEOUT_S = 0.3
"""A continuous jog stops when no repeat arrived within this much device time (the dead-man)."""

STEP_SIZES: dict[str, dict[str, float]] = {
    StepSize.SMALL: {"linear_m": 0.001, "angular_rad": 0.005},
    StepSize.MEDIUM: {"linear_m": 0.005, "angular_rad": 0.02},
    StepSize.LARGE: {"linear_m": 0.020, "angular_rad": 0.1},
}
"""Fixed jog increments: tool-tip metres on linear axes, radians on joints and psi (design choice)."""

_JOG_MODES = frozenset(JogMode)
_JOG_STEPS = tuple(JogStep(str(name), size["linear_m"], size["angular_rad"]) for name, size in STEP_SIZES.items())

TASK_COND_MARGIN = 0.5
"""Task moves start only where cond(J) <= this fraction of the supervisor's limit (design choice)."""

MOTIONS = ("hold", "jog", "goto", "run")
"""Motion sources; their index is the ``motion`` column of the cycle log."""


class Motion:
    """The active motion source and its state.

    Parameters
    ----------
    ctrl
        The controller whose reference this moves.
    cond_limit
        The supervisor's cond(J) limit (task moves start well inside it).
    emit
        ``emit(level, source, text, kind=EventKind.HANDLER, **data)`` for progress events.
    """

    def __init__(self, ctrl: ImpedanceController, cond_limit: float, emit: Callable[..., None]) -> None:
        self.ctrl = ctrl
        self.cond_limit = cond_limit
        self.emit = emit
        self.kind = "hold"
        self.override = 1.0
        self.preset = ""
        self.jog: JogRamp | None = None
        self.jog_info: dict[str, Any] = {"space": None, "axis": None, "mode": "continuous", "step": "small"}
        self.playback: Playback | None = None
        self.state = "idle"
        self.next_index = 0
        self._segment = -1
        self._t = 0.0
        self._final_judged = False
        self._arrivals: list[tuple[int, float, Program]] = []
        """Waypoints whose segment ended with the tool not yet within tolerance: (index, deadline_s, program)."""

    @property
    def moving_program(self) -> bool:
        """Whether a go-to or a run owns the reference."""
        return self.kind in ("run", "goto")

    # ------------------------------------------------------------------ the cycle

    def advance(self, t: float, dt: float, program: Program | None) -> None:
        """Move the reference on by ``dt`` seconds of device time (called every cycle while driving)."""
        ctrl = self.ctrl
        self._t = t
        if self._arrivals:
            self._settle_arrivals(t)
        if self.kind == "jog" and self.jog is not None:
            pos = self.jog.advance(dt, t)
            if self.jog_info["space"] == "joint":
                ctrl.set_joint_targets(pos)
            else:
                ctrl.set_reference(pos)
            if not self.jog.active and self.jog_info["mode"] == "continuous":
                self.kind = "hold"
        elif self.playback is not None and self.moving_program:
            pb = self.playback
            pose, _ = pb.advance_values(dt)
            seg = pb.segment
            if pb.index != self._segment:
                self._enter_segment(pb.index, seg, program)
            if seg.frame == "joint":
                ctrl.joint_targets_rad[:3] = pose
            else:
                ctrl.set_reference(pose)
            self._update_state(program)

    def contact_expected(self, program: Program | None) -> tuple[int, bool]:
        """Index of the waypoint being played (``-1`` if none) and whether its segment should touch."""
        pb = self.playback
        if pb is None:
            return -1, False
        seg = pb.segment
        touching = (
            program is not None and self.kind == "run" and seg.frame != "joint" and 0 <= seg.index < len(program)
            and program.waypoints[seg.index].contact
        )
        return seg.index, bool(touching)

    def _enter_segment(self, k: int, seg: Segment, program: Program | None) -> None:
        self._segment = k
        ctrl = self.ctrl
        if seg.frame == "joint":
            ctrl.set_mode("joint")
            return
        if ctrl.mode != "task":
            ctrl.set_mode("task")
        if program is not None and 0 <= seg.index < len(program):
            self.apply_waypoint(program.waypoints[seg.index])
            prev = self.playback.segments[k - 1].index if self.playback is not None and k > 0 else -1
            if prev >= 0 and prev != seg.index:
                self._expect_arrival(program, prev)

    def _expect_arrival(self, program: Program, idx: int) -> None:
        """A segment ended at waypoint ``idx``: judge the arrival now, or within :data:`REACH_SETTLE_S`."""
        if self._arrival_error(program, idx) is None:
            self.emit("info", "program", f"reached waypoint {idx} ({program.waypoints[idx].name})", index=idx,
                      kind=EventKind.WAYPOINT_REACHED)
        else:
            self._arrivals.append((idx, self._t + REACH_SETTLE_S, program))

    def _settle_arrivals(self, t: float) -> None:
        keep: list[tuple[int, float, Program]] = []
        for idx, deadline, program in self._arrivals:
            miss = self._arrival_error(program, idx)
            label = f"waypoint {idx} ({program.waypoints[idx].name})"
            if miss is None:
                self.emit("info", "program", f"reached {label}", index=idx, kind=EventKind.WAYPOINT_REACHED)
            elif t >= deadline:
                self.emit("warning", "program", f"missed {label}: {miss}", index=idx, kind=EventKind.WAYPOINT_MISSED)
            else:
                keep.append((idx, deadline, program))
        self._arrivals = keep

    def _arrival_error(self, program: Program, idx: int) -> str | None:
        """None if the tool is within the reach tolerance of waypoint ``idx``, else how far off it is.

        "Reached" means the measured tool pose, not the end of the segment: within
        :data:`REACH_TOLERANCE_M` on each linear axis and :data:`REACH_TOLERANCE_RAD` in rotation.
        A contact waypoint's height, and the target on any axis softer than
        :data:`COMPLIANT_AXIS_N_M` while impedance is on, is a force setting below the surface,
        so those axes are not compared.
        """
        wp = program.waypoints[idx]
        ctrl = self.ctrl
        x = kin.forward(ctrl.theta_rad, program.frame)
        axes = kin.AXIS_NAMES[program.frame]
        worst, worst_axis, ok = 0.0, "", True
        gains = ctrl.gains
        for i, name in enumerate(axes):
            if (wp.contact and name == "z") or (ctrl.impedance and gains[i].stiffness < COMPLIANT_AXIS_N_M):
                continue  # a force setting, not a place: the tool stops where the surface is
            err = abs(float(x[i]) - wp.pose[i])
            tol = REACH_TOLERANCE_RAD if name == "psi" else REACH_TOLERANCE_M
            if err > tol:
                ok = False
            if err / tol > worst:
                worst, worst_axis = err / tol, name
        if ok:
            return None
        err = abs(float(x[axes.index(worst_axis)]) - wp.pose[axes.index(worst_axis)])
        unit = "rad" if worst_axis == "psi" else "m"
        tol = REACH_TOLERANCE_RAD if unit == "rad" else REACH_TOLERANCE_M
        return f"{worst_axis} off by {err:.4f} {unit} {REACH_SETTLE_S} s after its segment ended (tolerance {tol})"

    def apply_waypoint(self, wp: Waypoint) -> None:
        """Apply a segment's preset, per-axis gains and impedance switch (bumpless in the controller)."""
        ctrl = self.ctrl
        if wp.preset is not None and wp.preset != self.preset:
            ctrl.apply_preset(wp.preset)
            self.preset = wp.preset
        if wp.stiffness is not None or wp.damping is not None or wp.p_gain is not None:
            for i in range(3):
                ctrl.set_axis_gains(
                    i,
                    stiffness=None if wp.stiffness is None else wp.stiffness[i],
                    damping=None if wp.damping is None else wp.damping[i],
                    p_gain=None if wp.p_gain is None else wp.p_gain[i],
                )
            self.preset = ""
        if wp.impedance != ctrl.impedance:
            ctrl.set_impedance(wp.impedance)

    def _update_state(self, program: Program | None) -> None:
        pb = self.playback
        if pb is None:
            return
        if pb.done:
            idx = pb.segment.index
            if program is not None and 0 <= idx < len(program) and not self._final_judged:
                self._expect_arrival(program, idx)
                self._final_judged = True  # the last arrival is being judged: hold the end pose until it is
            if self._arrivals:
                return
            if self.kind == "run":
                self.emit("info", "program", "program finished", index=idx)
                self.state, self.next_index = "done", 0
            else:
                self.emit("info", "program", f"at waypoint {idx}", index=idx)
                self.state = "idle"
                self.next_index = idx + 1 if program is not None and idx + 1 < len(program) else 0
            self.kind = "hold"
            self.playback = None
        elif pb.held:
            if self.state != "held":
                self.state, self.next_index = "held", pb.segment.index + 1
                self.emit("info", "program", f"step: holding at waypoint {pb.segment.index}", index=pb.segment.index)
        elif pb.paused:
            self.state = "paused" if pb.override == 0.0 else "pausing"
        else:
            self.state = "running" if self.kind == "run" else "goto"

    def halt(self, why: str) -> None:
        """Drop any motion and hold; a running program is aborted."""
        if self.moving_program:
            self.emit("warning", "program", f"program stopped: {why}")
            self.state = "aborted"
        self.kind = "hold"
        self.playback = None
        self._arrivals = []
        self.jog = None
        self.jog_info["active"] = False

    # ------------------------------------------------------------------ playback

    def task_pose(self, frame: str) -> np.ndarray:
        """Where a new task move starts: the reference in task mode, else T(theta)."""
        ctrl = self.ctrl
        if ctrl.mode == "task":
            return kin.convert_task(ctrl.r, ctrl.frame, frame, float(ctrl.theta_rad[2]))
        return kin.forward(ctrl.theta_rad, frame)

    def near_singularity(self) -> bool:
        """Whether cond(J) here is beyond :data:`TASK_COND_MARGIN` of the limit."""
        cond = kin.task_condition(self.ctrl.theta_rad, self.ctrl.frame)
        return not cond <= TASK_COND_MARGIN * self.cond_limit

    def _segments(self, program: Program, indices: list[int], manual: bool) -> list[Segment]:
        frame = program.frame
        if self.ctrl.frame != frame:
            self.ctrl.set_frame(frame)
        segs: list[Segment] = []
        first = program.waypoints[indices[0]]
        start = self.task_pose(frame)
        if self.ctrl.mode != "task" or self.near_singularity():
            q_start = np.array(self.ctrl.theta_rad[:3], dtype=float)
            try:
                via, q_via = self._approach_via(q_start, first.pose, frame)
            except kin.KinematicsError as exc:
                raise CommandError(f"waypoint {first.name!r} is out of reach: {exc}") from exc
            segs.append(Segment.line("joint", q_start, q_via, APPROACH_SPEED_RAD_S * self.override,
                                     APPROACH_ACCEL_RAD_S2, index=indices[0]))
            if via is not None:  # the joint move ends above the waypoint; come down to it in a straight line
                descent_m_s = min(first.speed_mm_s, APPROACH_DESCENT_MM_S) * 1e-3
                segs.append(Segment.line(frame, via, first.pose, descent_m_s, first.accel_mm_s2 * 1e-3,
                                         index=indices[0]))
            start = np.array(first.pose)
        for i in indices:
            wp = program.waypoints[i]
            speed = wp.speed_mm_s * 1e-3
            if manual:
                speed = min(speed, MANUAL_SPEED_CAP_MM_S * 1e-3)
            segs.append(Segment.line(frame, start, wp.pose, speed, wp.accel_mm_s2 * 1e-3,
                                     dwell_s=0.0 if manual else wp.dwell_s, index=i))
            start = np.array(wp.pose)
        return segs

    def _approach_via(
        self, q_start: np.ndarray, goal: tuple[float, float, float], frame: str
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """The joint-space approach's end: the waypoint itself, or a point above it.

        A straight line in joint space does not keep the tool's height: with the forearm
        pointing down it sags below both ends, and the PI overshoots where the move stops.  The
        approach must never pass below the lower of its start and end heights: coming from
        above, it ends :data:`APPROACH_CLEARANCE_M` above the waypoint (plus
        :data:`APPROACH_LIFT_STEP_M` steps until the sampled joint line keeps that floor) and a
        slow straight task-space descent follows.  Returns ``(via pose or None, joint target)``.
        """
        z_axis = 1 if frame == "cylindrical" else 2
        z_start = float(kin.forward(np.concatenate([q_start, np.zeros(3)]), frame)[z_axis])
        floor = min(z_start, goal[z_axis]) - APPROACH_HEIGHT_TOLERANCE_M
        clearance = min(APPROACH_CLEARANCE_M, max(0.0, z_start - goal[z_axis]))
        for k in range(APPROACH_MAX_LIFTS + 1):
            via = list(goal)
            via[z_axis] += clearance + k * APPROACH_LIFT_STEP_M
            if via[z_axis] == goal[z_axis]:
                via = list(goal)
            q_via = kin.inverse(via, frame)
            lowest = min(
                float(kin.forward(np.concatenate([q_start + (q_via - q_start) * s, np.zeros(3)]), frame)[z_axis])
                for s in np.linspace(0.0, 1.0, 41)
            )
            if lowest >= floor:
                return (np.array(via) if via[z_axis] != goal[z_axis] else None), q_via
        raise kin.KinematicsError(f"no joint-space approach keeps the tool above {floor:.3f} m")

    def start(self, program: Program, indices: list[int], *, manual: bool, step_mode: bool = False) -> dict[str, Any]:
        """Start playing ``indices`` of ``program`` (``manual``: a go-to at the capped speed)."""
        if not indices:
            raise CommandError("nothing to play")
        segs = self._segments(program, indices, manual)
        self.jog = None
        self.playback = Playback(segs, override=self.override, stop_after_each=step_mode)
        self._segment = -1
        self._final_judged = False
        self._arrivals = []
        self.kind = "goto" if manual else "run"
        self.state = "goto" if manual else "running"
        what = f"go to waypoint {indices[0]}" if manual else f"run from waypoint {indices[0]}"
        self.emit("info", "program", what, index=indices[0])
        return {"segments": len(segs), "duration_s": sum(s.duration_s for s in segs) / max(self.override, 1e-6)}

    def set_override(self, fraction: float) -> None:
        """Speed override for jogs and playback, 0.01 to 1."""
        self.override = min(max(fraction, 0.01), 1.0)
        if self.playback is not None:
            self.playback.set_override(self.override)

    # ------------------------------------------------------------------ jog

    def start_jog(
        self, space: str, axis: str | int, direction: float, mode: str, step: str, t: float
    ) -> dict[str, Any]:
        """Jog one axis of ``space`` (``joint``, ``cylindrical``, ``cartesian``) at device time ``t`` (s).

        ``mode`` is ``continuous`` (moves until :data:`JOG_RELEASE_TIMEOUT_S` after this call unless
        repeated) or ``step`` (one increment of size ``step``: ``small``, ``medium``, ``large``).
        """
        if self.moving_program:
            raise CommandError("a program is moving the robot: pause or abort it first")
        if mode not in _JOG_MODES or step not in STEP_SIZES:
            raise CommandError(f"jog mode {mode!r} / step {step!r} not understood")
        sign = 1.0 if float(direction) > 0 else -1.0
        ctrl = self.ctrl
        if space == JogSpace.JOINT:
            i = axis if isinstance(axis, int) else td.JOINT_NAMES.index(axis) if axis in td.JOINT_NAMES else -1
            if not 0 <= i < td.N_JOINTS:
                raise CommandError(f"unknown joint {axis!r}")
            if ctrl.mode != "joint":
                ctrl.set_mode("joint")
            speed = JOINT_JOG_SPEED_RAD_S * self.override
            delta = STEP_SIZES[step]["angular_rad"]
            start = ctrl.joint_targets_rad
        elif space in kin.TASK_FRAMES:
            names = kin.AXIS_NAMES[space]
            i = axis if isinstance(axis, int) else names.index(axis) if axis in names else -1
            if not 0 <= i < 3:
                raise CommandError(f"unknown axis {axis!r} in the {space} frame")
            if ctrl.frame != space:
                ctrl.set_frame(space)
            if ctrl.mode != "task":
                if self.near_singularity():
                    raise CommandError("too near a singularity for task jogging: jog joints or go to a waypoint first")
                ctrl.set_mode("task")
            speed = min(JOG_SPEED_MM_S * self.override, MANUAL_SPEED_CAP_MM_S) * 1e-3
            angular = space == "cylindrical" and i == 2
            if angular:  # the cap is on the tool tip: rotation converts at the radius
                speed /= max(float(kin.forward(ctrl.theta_rad, "cylindrical")[0]), 0.05)
            delta = STEP_SIZES[step]["angular_rad" if angular else "linear_m"]
            start = ctrl.r
        else:
            raise CommandError(f"unknown jog space {space!r}")
        if self.jog is None or self.kind != "jog" or self.jog_info["space"] != space:
            self.jog = JogRamp(start)
        deadline = t + JOG_RELEASE_TIMEOUT_S
        if mode == "continuous":
            self.jog.continuous(i, sign * speed, deadline)
        else:
            self.jog.increment(i, sign * delta, speed)
        self.kind = "jog"
        self.jog_info = {"space": space, "axis": i, "mode": mode, "step": step, "active": True}
        return {"speed": speed, "deadline_s": deadline if mode == "continuous" else None}

    def stop_jog(self) -> None:
        """Stop a jog where the reference is now."""
        if self.jog is not None:
            self.jog.stop()
        if self.kind == "jog":
            self.kind = "hold"
        self.jog_info["active"] = False

    # ------------------------------------------------------------------ views

    def jog_view(self) -> JogView:
        """The jog state a pendant shows."""
        info = self.jog_info
        return JogView(
            space=info["space"], axis=info["axis"], mode=str(info["mode"]), step=str(info["step"]),
            active=self.kind == "jog",
            speed_mm_s=min(JOG_SPEED_MM_S * self.override, MANUAL_SPEED_CAP_MM_S),
            joint_speed_rad_s=JOINT_JOG_SPEED_RAD_S * self.override,
            manual_speed_cap_mm_s=MANUAL_SPEED_CAP_MM_S,
            release_timeout_s=JOG_RELEASE_TIMEOUT_S,
            steps=_JOG_STEPS,
        )  # fmt: skip

    def playback_view(self, program: Program | None) -> PlaybackView:
        """Playback progress: state, waypoint index and name, segment fraction."""
        pb = self.playback
        head = (self.state, program.name if program else None, len(program) if program else 0, self.next_index)
        if pb is None:
            return PlaybackView(*head)
        seg = pb.segment
        return PlaybackView(
            *head, index=seg.index, segment=pb.index, segments=len(pb.segments), fraction=pb.fraction,
            override=pb.override,
            waypoint=program.waypoints[seg.index].name if program and seg.index >= 0 else None,
        )  # fmt: skip

