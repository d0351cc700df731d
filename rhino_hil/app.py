"""The impedance-control application: the :class:`~rhino_hil.state.CycleHandler` the loop runs.

:class:`ImpedanceApp` is thesis Fig. 4-8's "system software" rebuilt: a 1 kHz
background cycle (load cells -> tool force -> reference model -> ``J^-1 P`` ->
joint PI -> supervisor -> volts, :mod:`rhino_hil.impedance`) under a top level
that jogs, teaches a series of reference points and plays them back with
impedance on or off (§4.5).  Commands arrive between cycles
(:meth:`ImpedanceApp.command`, names of DESIGN §4); :meth:`ImpedanceApp.snapshot`
gives a pendant everything it shows; events report faults and progress.

Motion sources, one at a time: *hold* (the reference stays), *jog* (manual,
speed capped), *goto* (manual, one straight line to a waypoint) and *run*
(playback of the program, :class:`~rhino_hil.trajectory.Playback`).  A move
that must start in task space from a pose near a singularity (the XR-1 powers
up with its arm straight up, where cond(J) is infinite) first goes there in
joint space (the inverse kinematics are used only to plan that start pose,
never in the control law).  Every cycle is appended to a CSV log when a
``log_path`` is given (:mod:`rhino_hil.datalog`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import numpy as np

from protocol.errors import RhinoHilError

from . import kinematics as kin
from . import thesis_defaults as td
from .datalog import CsvLog
from .device import DeviceDescription
from .errors import ProgramError, SafetyTrip
from .forces import ForceReading, ForceSensor, task_force
from .impedance import ImpedanceController
from .program import Program, Waypoint, load_program, program_from_dict
from .regulator import GainError
from .state import G_TO_N, LoopEvent, RobotState
from .supervisor import Supervisor, SupervisorLimits
from .trajectory import JogRamp, Playback, Segment

__all__ = [
    "JOG_RELEASE_TIMEOUT_S",
    "JOG_SPEED_MM_S",
    "JOINT_JOG_SPEED_RAD_S",
    "LOG_COLUMNS",
    "MANUAL_SPEED_CAP_MM_S",
    "STEP_SIZES",
    "CommandError",
    "ImpedanceApp",
]

JOG_SPEED_MM_S = 20.0
"""Task-space jog speed of the tool tip at 100 % override (design choice: a slow, precise teach speed)."""

MANUAL_SPEED_CAP_MM_S = 50.0
"""Manual-mode cap on the tool-tip speed of jogs and go-to moves, whatever the override or program says
(design choice, well under the 250 mm/s reduced speed of ISO 10218-1 for a 0.46 m arm)."""

JOINT_JOG_SPEED_RAD_S = 0.2
"""Joint jog speed at 100 % override; 0.2 rad/s moves the tool at most 0.2 * 0.46 m = 92 mm/s (design choice)."""

APPROACH_SPEED_RAD_S = 0.3
APPROACH_ACCEL_RAD_S2 = 0.6
"""Joint-space approach to a program's first waypoint: speed and acceleration limits (design choice)."""

JOG_RELEASE_TIMEOUT_S = 0.3
"""A continuous jog stops when no repeat arrived within this much device time (the dead-man)."""

STEP_SIZES: dict[str, dict[str, float]] = {
    "small": {"linear_m": 0.001, "angular_rad": 0.005},
    "medium": {"linear_m": 0.005, "angular_rad": 0.02},
    "large": {"linear_m": 0.020, "angular_rad": 0.1},
}
"""Fixed jog increments: tool-tip metres on linear axes, radians on joints and psi (design choice)."""

ENABLE_WAIT_CYCLES = 500
"""After ``enable``, motion commands are accepted for this many cycles before the device reports ENABLED."""

TASK_COND_MARGIN = 0.5
"""Task moves start only where cond(J) <= this fraction of the supervisor's limit (design choice)."""

LOG_COLUMNS: tuple[str, ...] = (
    "t_s", "telemetry_seq", "status", "state", "limits",
    *(f"q{i}_rad" for i in range(6)),
    *(f"cell{i}_g" for i in range(6)),
    *(f"applied{i}_v" for i in range(6)),
    *(f"cmd{i}_v" for i in range(6)),
    "r0", "r1", "r2", "xd0", "xd1", "xd2", "x0", "x1", "x2", "f0_n", "f1_n", "f2_n",
    "tool_x_g", "tool_y_g", "tool_z_g", "mode_task", "impedance", "frame_cartesian", "motion",
    "segment", "contact_expected", "cond", "tripped",
)  # fmt: skip
"""Per-cycle log columns.  Task vectors are in the active frame (``frame_cartesian`` says which):
``r`` the reference, ``xd`` the reference-model output, ``x`` the measured pose T(theta), ``f`` the
tool force; ``cell*_g`` are tared; ``motion`` is 0 hold, 1 jog, 2 goto, 3 run."""

_MOTIONS = ("hold", "jog", "goto", "run")


class CommandError(RhinoHilError, ValueError):
    """A client command that cannot be carried out now (bad argument, wrong state)."""


def _tool_speed_limited(frame: str, axis: int, speed_m_s: float, r_m: float) -> float:
    """Axis speed in frame units per second for a tool-tip speed (psi converts at the radius)."""
    if frame == "cylindrical" and axis == 2:
        return speed_m_s / max(r_m, 0.05)
    return speed_m_s


class ImpedanceApp:
    """Jog, teach, playback and logging around :class:`~rhino_hil.impedance.ImpedanceController`.

    Parameters
    ----------
    frame
        Initial task frame (``cylindrical`` or ``cartesian``).
    preset
        Initial gains (``stiff``, ``writing``, ``free``).
    impedance
        Impedance on at start (off: stiff position control).
    program
        A program to load: a path to a TOML file or its dict form.
    log_path
        CSV log of every cycle, or None.
    log_block_rows
        Rows per log flush.
    auto_tare
        Null the load cells during the first cycles and when an object is gripped.
    supervisor
        Overrides of :class:`~rhino_hil.supervisor.SupervisorLimits` (``cond_limit``, ``tool_force_limit_g`` ...).
    """

    def __init__(
        self,
        frame: str = "cylindrical",
        preset: str = "stiff",
        impedance: bool = True,
        program: str | dict[str, Any] | None = None,
        log_path: str | None = None,
        log_block_rows: int = 250,
        auto_tare: bool = True,
        supervisor: dict[str, Any] | None = None,
    ) -> None:
        self._frame0, self._preset0, self._impedance0 = frame, preset, impedance
        self.ctrl = ImpedanceController(frame=frame, preset=preset, impedance=impedance)
        self.preset: str = preset
        self.program: Program | None = None
        if isinstance(program, str):
            self.program = load_program(program)
        elif program is not None:
            self.program = program_from_dict(program, "<handler_args>")
        self.log_path = log_path
        self._log_block_rows = log_block_rows
        self._auto_tare = auto_tare
        self._supervisor_overrides = dict(supervisor or {})
        self.log: CsvLog | None = None
        self.device: DeviceDescription | None = None
        self.period_s = td.LOOP_PERIOD_S
        self.forces = ForceSensor(auto_tare=auto_tare)
        self.supervisor = Supervisor()
        self._events: list[LoopEvent] = []
        self._state: RobotState | None = None
        self._reading: ForceReading | None = None
        self._f_task = np.zeros(3)
        self._volts = np.zeros(td.N_JOINTS)
        self._driving = False
        self._enable_wait = 0
        self._t_prev: float | None = None
        self.override = 1.0
        self.motion = "hold"
        self.jog: JogRamp | None = None
        self._jog_info: dict[str, Any] = {"space": None, "axis": None, "mode": "continuous", "step": "small"}
        self.playback: Playback | None = None
        self._pb_state = "idle"
        self._pb_segment = -1
        self._next_index = 0
        self.trip: SafetyTrip | None = None
        self._row = np.zeros(len(LOG_COLUMNS))

    # ------------------------------------------------------------------ lifecycle

    def start(self, device: DeviceDescription, period_s: float) -> None:
        """Adopt the device's scales and limits; open the log; tare during the first cycles."""
        self.device = device
        self.period_s = float(period_s)
        vlim = device.voltage_limit_mv * 1e-3
        self.ctrl = ImpedanceController(
            frame=self._frame0, preset=self._preset0, impedance=self._impedance0,
            period_s=self.period_s, voltage_limit_v=vlim,
        )
        self.preset = self._preset0
        self.forces = ForceSensor.from_device(device, auto_tare=self._auto_tare)
        if self._auto_tare:
            self.forces.request_tare()
        self.supervisor = Supervisor(SupervisorLimits.from_device(device, **self._supervisor_overrides))
        if self.log_path:
            self.open_log(self.log_path)

    def open_log(self, path: str) -> None:
        """Start (or restart) the per-cycle CSV log at ``path``."""
        self.close_log()
        meta = {
            "device": self.device.to_dict() if self.device else None,
            "period_s": self.period_s,
            "program": self.program.to_dict() if self.program else None,
            "columns": "see rhino_hil.app.LOG_COLUMNS: task vectors in the active frame (frame_cartesian)",
        }
        self.log = CsvLog(path, LOG_COLUMNS, block_rows=self._log_block_rows, meta=meta)
        self.log_path = path

    def close_log(self) -> None:
        """Flush and close the log (idempotent)."""
        if self.log is not None:
            self.log.close()
            self.log = None

    def close(self) -> None:
        """Release what the app owns (the log); safe to call more than once."""
        self.close_log()

    # ------------------------------------------------------------------ the cycle

    def step(self, state: RobotState) -> np.ndarray:
        """One 1 kHz cycle: measured state -> motor voltages (zeros unless the device is ENABLED).

        Raises
        ------
        SafetyTrip
            When the supervisor trips (latched until ``clear``).
        """
        self._state = state
        t = state.t_s
        dt = self.period_s if self._t_prev is None else min(max(t - self._t_prev, 0.0), 10.0 * self.period_s)
        self._t_prev = t
        theta = state.joint_rad
        reading = self.forces.update(state.cell_raw)
        self._reading = reading
        ctrl = self.ctrl
        f_task = task_force(reading.tool_n, theta, ctrl.frame, wristrot_rad=float(theta[4]))
        self._f_task = f_task
        if not state.enabled or self.trip is not None:
            self._enable_wait -= 1
            if self._driving or (self.motion != "hold" and self._enable_wait <= 0):
                self._halt_motion("device not enabled" if self.trip is None else "stopped")
            self._driving = False
            ctrl.reset(theta, f_task)  # hold the measured pose, so that enabling is bumpless
            self._volts = np.zeros(len(theta))
            self._log_row(state, reading)
            return self._volts
        if not self._driving:
            if self._enable_wait <= 0:  # enabled by someone else: start from the measured pose
                ctrl.reset(theta, f_task)
            self._driving = True
            self._enable_wait = 0
        try:
            self._advance_motion(t, dt, theta)
            volts = ctrl.step(theta, f_task)
            task = ctrl.mode == "task"
            self.supervisor.check(theta, reading.cell_g, reading.tool_g, ctrl.cond if task else None)
            out = self.supervisor.filter_volts(volts, theta)
        except SafetyTrip as exc:
            self._on_trip(t, exc)
            self._volts = np.zeros(len(theta))
            self._log_row(state, reading)
            raise
        self._volts = out
        self._log_row(state, reading)
        return out

    def _on_trip(self, t: float, exc: SafetyTrip) -> None:
        if self.trip is None:
            self.trip = exc
            self._emit("fault", "supervisor", f"safety trip: {exc}", reason=exc.reason, detail=exc.detail)
        self._halt_motion("safety trip")

    def _advance_motion(self, t: float, dt: float, theta: np.ndarray) -> None:
        ctrl = self.ctrl
        if self.motion == "jog" and self.jog is not None:
            pos = self.jog.advance(dt, t)
            if self._jog_info["space"] == "joint":
                ctrl.set_joint_targets(pos)
            else:
                ctrl.set_reference(pos)
            if not self.jog.active and self._jog_info["mode"] == "continuous":
                self.motion = "hold"
        elif self.motion in ("run", "goto") and self.playback is not None:
            pb = self.playback
            pose, _ = pb.advance(dt)
            seg = pb.segment
            if pb.index != self._pb_segment:
                self._enter_segment(pb.index, seg, t)
            if seg.frame == "joint":
                ctrl.joint_targets_rad[:3] = pose
            else:
                ctrl.set_reference(pose)
            self._update_playback_state(t)

    # ------------------------------------------------------------------ playback

    def _enter_segment(self, k: int, seg: Segment, t: float) -> None:
        """Apply the settings of the segment now starting (bumpless in the controller)."""
        self._pb_segment = k
        ctrl = self.ctrl
        if seg.frame == "joint":
            ctrl.set_mode("joint")
            return
        if ctrl.mode != "task":
            ctrl.set_mode("task")
        if self.program is not None and 0 <= seg.index < len(self.program.waypoints):
            wp = self.program.waypoints[seg.index]
            self._apply_waypoint_settings(wp)
            if k > 0:
                prev = self.playback.segments[k - 1].index if self.playback else -1
                if prev >= 0 and prev != seg.index:
                    self._emit("info", "program", f"reached waypoint {prev} ({self.program.waypoints[prev].name})",
                               index=prev)

    def _apply_waypoint_settings(self, wp: Waypoint) -> None:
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

    def _update_playback_state(self, t: float) -> None:
        pb = self.playback
        if pb is None:
            return
        if pb.done:
            idx = pb.segment.index
            if self.motion == "run":
                self._emit("info", "program", "program finished", index=idx)
                self._pb_state = "done"
                self._next_index = 0
            else:
                self._emit("info", "program", f"at waypoint {idx}", index=idx)
                self._pb_state = "idle"
                self._next_index = idx + 1 if self.program and idx + 1 < len(self.program) else 0
            self.motion = "hold"
            self.playback = None
        elif pb.held:
            if self._pb_state != "held":
                self._pb_state = "held"
                self._next_index = pb.segment.index + 1
                self._emit("info", "program", f"step: holding at waypoint {pb.segment.index}", index=pb.segment.index)
        elif pb.paused:
            self._pb_state = "paused" if pb.override == 0.0 else "pausing"
        else:
            self._pb_state = "running" if self.motion == "run" else "goto"

    def _halt_motion(self, why: str) -> None:
        """Drop any motion and hold; a running program is aborted."""
        if self.motion in ("run", "goto"):
            self._emit("warning", "program", f"program stopped: {why}")
            self._pb_state = "aborted"
        self.motion = "hold"
        self.playback = None
        self.jog = None
        self._jog_info["active"] = False

    def _current_task_pose(self, frame: str) -> np.ndarray:
        """Where a new task move starts: the reference in task mode, else T(theta)."""
        ctrl = self.ctrl
        if ctrl.mode == "task":
            return kin.convert_task(ctrl.r, ctrl.frame, frame, float(ctrl.theta_rad[2]))
        return kin.forward(ctrl.theta_rad, frame)

    def _needs_approach(self) -> bool:
        cond = kin.task_condition(self.ctrl.theta_rad, self.ctrl.frame)
        return self.ctrl.mode != "task" or not cond <= TASK_COND_MARGIN * self.supervisor.limits.cond_limit

    def _build_segments(self, indices: list[int], manual: bool) -> list[Segment]:
        prog = self._require_program()
        frame = prog.frame
        if self.ctrl.frame != frame:
            self.ctrl.set_frame(frame)
        segs: list[Segment] = []
        first = prog.waypoints[indices[0]]
        start = self._current_task_pose(frame)
        if self._needs_approach():
            try:
                q_goal = kin.inverse(first.pose, frame)
            except kin.KinematicsError as exc:
                raise CommandError(f"waypoint {first.name!r} is out of reach: {exc}") from exc
            segs.append(
                Segment.line("joint", self.ctrl.theta_rad[:3], q_goal, APPROACH_SPEED_RAD_S * self.override,
                             APPROACH_ACCEL_RAD_S2, index=indices[0])
            )
            start = np.array(first.pose)
        for i in indices:
            wp = prog.waypoints[i]
            speed = wp.speed_mm_s * 1e-3
            if manual:
                speed = min(speed, MANUAL_SPEED_CAP_MM_S * 1e-3)
            segs.append(Segment.line(frame, start, wp.pose, speed, wp.accel_mm_s2 * 1e-3,
                                     dwell_s=0.0 if manual else wp.dwell_s, index=i))
            start = np.array(wp.pose)
        return segs

    def _start_playback(self, indices: list[int], *, manual: bool, step_mode: bool = False) -> dict[str, Any]:
        self._require_driving()
        if not indices:
            raise CommandError("nothing to play")
        segs = self._build_segments(indices, manual)
        self.jog = None
        self.playback = Playback(segs, override=1.0, stop_after_each=step_mode)
        self.playback.set_override(self.override)
        self.playback.override = self.override
        self._pb_segment = -1
        self.motion = "goto" if manual else "run"
        self._pb_state = "goto" if manual else "running"
        what = f"go to waypoint {indices[0]}" if manual else f"run from waypoint {indices[0]}"
        self._emit("info", "program", what, index=indices[0])
        return {"segments": len(segs), "duration_s": sum(s.duration_s for s in segs) / max(self.override, 1e-6)}

    # ------------------------------------------------------------------ commands

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """Carry out a client command (DESIGN §4); returns a picklable result.

        Raises
        ------
        CommandError
            Unknown command, bad argument, or not possible in the current state.
        """
        handler = getattr(self, f"_cmd_{name}", None)
        if handler is None:
            raise CommandError(f"unknown command {name!r}")
        try:
            return handler(**args)
        except TypeError as exc:
            raise CommandError(f"{name}: {exc}") from exc
        except (GainError, kin.KinematicsError) as exc:
            raise CommandError(f"{name}: {exc}") from exc

    # device-level commands the loop forwards after sending them
    def _cmd_enable(self) -> None:
        # The device is being enabled: commands may start motion now; it begins with the first
        # ENABLED cycle, from the pose held meanwhile (or is dropped if ENABLED never comes).
        self._enable_wait = ENABLE_WAIT_CYCLES

    def _cmd_disable(self) -> None:
        self._halt_motion("disabled")

    def _cmd_stop(self) -> None:
        self._halt_motion("stop")

    def _cmd_clear(self) -> None:
        self.supervisor.reset()
        if self.trip is not None:
            self._emit("info", "supervisor", "trip cleared")
        self.trip = None
        self._driving = False

    def _require_driving(self) -> None:
        if self.trip is not None:
            raise CommandError(f"stopped by a safety trip ({self.trip.reason}): clear first")
        if not self._driving and self._enable_wait <= 0:
            raise CommandError("the robot is not enabled")

    def _require_program(self) -> Program:
        if self.program is None:
            raise CommandError("no program loaded")
        return self.program

    def _cmd_jog(self, space: str, axis: str | int, direction: float, mode: str = "continuous",
                 step: str = "small") -> dict[str, Any]:
        self._require_driving()
        if self.motion in ("run", "goto"):
            raise CommandError("a program is moving the robot: pause or abort it first")
        if mode not in ("continuous", "step") or step not in STEP_SIZES:
            raise CommandError(f"jog mode {mode!r} / step {step!r} not understood")
        sign = 1.0 if float(direction) > 0 else -1.0
        ctrl = self.ctrl
        t = self._state.t_s if self._state else 0.0
        if space == "joint":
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
                if self._needs_approach_at_pose():
                    raise CommandError("too near a singularity for task jogging: jog joints or go to a waypoint first")
                ctrl.set_mode("task")
            r_m = float(kin.forward(ctrl.theta_rad, "cylindrical")[0])
            speed = _tool_speed_limited(space, i, min(JOG_SPEED_MM_S * self.override, MANUAL_SPEED_CAP_MM_S) * 1e-3, r_m)
            angular = space == "cylindrical" and i == 2
            delta = STEP_SIZES[step]["angular_rad" if angular else "linear_m"]
            start = ctrl.r
        else:
            raise CommandError(f"unknown jog space {space!r}")
        if self.jog is None or self.motion != "jog" or self._jog_info["space"] != space:
            self.jog = JogRamp(start)
        if mode == "continuous":
            self.jog.continuous(i, sign * speed, t + JOG_RELEASE_TIMEOUT_S)
        else:
            self.jog.increment(i, sign * delta, speed)
        self.motion = "jog"
        self._jog_info = {"space": space, "axis": i, "mode": mode, "step": step, "active": True}
        return {"speed": speed, "deadline_s": t + JOG_RELEASE_TIMEOUT_S if mode == "continuous" else None}

    def _needs_approach_at_pose(self) -> bool:
        cond = kin.task_condition(self.ctrl.theta_rad, self.ctrl.frame)
        return not cond <= TASK_COND_MARGIN * self.supervisor.limits.cond_limit

    def _cmd_jog_stop(self) -> None:
        if self.jog is not None:
            self.jog.stop()
        if self.motion == "jog":
            self.motion = "hold"
        self._jog_info["active"] = False

    def _cmd_speed_override(self, percent: float) -> float:
        pct = float(percent)
        if not math.isfinite(pct):
            raise CommandError("speed override must be a number of percent")
        self.override = min(max(pct, 1.0), 100.0) / 100.0
        if self.playback is not None:
            self.playback.set_override(self.override)
        return self.override * 100.0

    def _cmd_impedance(self, on: bool) -> bool:
        self.ctrl.set_impedance(bool(on))
        self._emit("info", "control", f"impedance {'on' if on else 'off'}")
        return self.ctrl.impedance

    def _cmd_frame(self, name: str) -> str:
        if self.motion in ("run", "goto"):
            raise CommandError("cannot change the frame while a program moves the robot")
        self.jog = None
        self.motion = "hold" if self.motion == "jog" else self.motion
        self.ctrl.set_frame(name)
        return self.ctrl.frame

    def _cmd_gains(self, axis: str | int, stiffness: float | None = None, damping: float | None = None,
                   mass: float | None = None, p_gain: float | None = None) -> dict[str, Any]:
        self.ctrl.set_axis_gains(axis, stiffness, damping, mass, p_gain)
        self.preset = ""
        return self._gains_dict()

    def _cmd_preset(self, name: str) -> str:
        self.ctrl.apply_preset(name)
        self.preset = name
        self._emit("info", "control", f"preset {name}")
        return name

    def _cmd_compliant_axes(self, axes: list[str] | tuple[str, ...]) -> list[str]:
        names = kin.AXIS_NAMES[self.ctrl.frame]
        unknown = [a for a in axes if a not in names]
        if unknown:
            raise CommandError(f"unknown axes {unknown} in the {self.ctrl.frame} frame")
        soft = td.PRESETS["writing"][self.ctrl.frame]
        for i, a in enumerate(names):
            g = self.ctrl.gains[i]
            if a in axes:
                k = g.stiffness if math.isfinite(g.stiffness) else min(s.stiffness for s in soft if i < 3)
                if self.ctrl.frame == "cylindrical" and i == 2 and not math.isfinite(g.stiffness):
                    k *= td.WRITING_RADIUS_M**2
                self.ctrl.set_axis_gains(i, stiffness=k)
            else:
                self.ctrl.set_axis_gains(i, stiffness=math.inf)
        self.preset = ""
        return self._compliant()

    def _cmd_tare(self) -> int:
        self.forces.request_tare()
        self._emit("info", "forces", f"tare over {self.forces.tare_cycles} cycles")
        return self.forces.tare_cycles

    def _cmd_teach(self, name: str | None = None) -> dict[str, Any]:
        prog = self.program or Program(name="taught", frame=self.ctrl.frame, waypoints=())
        pose = self._current_task_pose(prog.frame)
        label = name or f"wp{len(prog.waypoints) + 1}"
        defaults = prog.defaults or {}
        wp = Waypoint(
            name=label,
            pose=(float(pose[0]), float(pose[1]), float(pose[2])),
            speed_mm_s=float(defaults.get("speed_mm_s", 20.0)),
            accel_mm_s2=float(defaults.get("accel_mm_s2", 200.0)),
            impedance=self.ctrl.impedance,
            preset=self.preset or None,
        )
        try:
            checked = program_from_dict(prog.with_waypoint(wp).to_dict(), "<teach>")
        except ProgramError as exc:
            raise CommandError(f"teach: {exc.problem}") from exc
        self.program = checked
        self._emit("info", "program", f"taught {label}", index=checked.index_of(label))
        return dataclasses.asdict(checked.waypoints[checked.index_of(label)]) | {"index": checked.index_of(label)}

    def _cmd_program_set(self, program: dict[str, Any] | None) -> dict[str, Any] | None:
        if self.motion in ("run", "goto"):
            raise CommandError("cannot replace the program while it runs: abort first")
        if program is None:
            self.program = None
            return None
        try:
            prog = program_from_dict(program, "<program_set>")
        except ProgramError as exc:
            raise CommandError(str(exc)) from exc
        for i, wp in enumerate(prog.waypoints):
            if not kin.reachable(wp.pose, prog.frame, margin_m=0.01):
                raise CommandError(f"waypoint {i} ({wp.name}) is outside the arm's workspace")
        self.program = prog
        self._next_index = 0
        self._pb_state = "idle"
        return {"name": prog.name, "waypoints": len(prog)}

    def _cmd_program_get(self) -> dict[str, Any] | None:
        return None if self.program is None else self.program.to_dict()

    def _cmd_goto(self, index: int) -> dict[str, Any]:
        prog = self._require_program()
        if not 0 <= int(index) < len(prog):
            raise CommandError(f"no waypoint {index} (the program has {len(prog)})")
        if self.motion in ("run", "goto"):
            raise CommandError("a program is moving the robot: abort it first")
        return self._start_playback([int(index)], manual=True)

    def _cmd_run(self, start: int | None = None) -> dict[str, Any]:
        prog = self._require_program()
        if self.motion in ("run", "goto"):
            raise CommandError("already running")
        first = int(start) if start is not None else 0
        return self._start_playback(list(range(first, len(prog))), manual=False)

    def _cmd_pause(self) -> str:
        if self.playback is None:
            raise CommandError("nothing to pause")
        self.playback.pause()
        self._emit("info", "program", "pause")
        return "pausing"

    def _cmd_resume(self) -> str:
        if self.playback is None:
            raise CommandError("nothing to resume")
        self._require_driving()
        self.playback.resume()
        self._emit("info", "program", "resume")
        return "running"

    def _cmd_step_next(self) -> dict[str, Any]:
        prog = self._require_program()
        if self.playback is not None:
            if not self.playback.step_next():
                raise CommandError("no waypoint left")
            return {"index": self.playback.segment.index}
        index = self._next_index if self._next_index < len(prog) else 0
        out = self._start_playback(list(range(index, len(prog))), manual=False, step_mode=True)
        return out | {"index": index}

    def _cmd_abort(self) -> str:
        if self.playback is None and self.motion != "jog":
            return "idle"
        self._halt_motion("aborted")
        return "aborted"

    def _cmd_log(self, path: str | None = None) -> str | None:
        if path is None:
            self.close_log()
            return None
        self.open_log(os.fspath(path))
        return self.log_path

    # ------------------------------------------------------------------ views

    def _gains_dict(self) -> dict[str, dict[str, float | None]]:
        return {
            a: {"stiffness": None if math.isinf(g.stiffness) else g.stiffness, "damping": g.damping,
                "mass": g.mass, "p_gain": g.p_gain}
            for a, g in zip(self.ctrl.axis_names, self.ctrl.gains, strict=True)
        }

    def _compliant(self) -> list[str]:
        if not self.ctrl.impedance:
            return []
        return [a for a, g in zip(self.ctrl.axis_names, self.ctrl.gains, strict=True) if math.isfinite(g.stiffness)]

    def snapshot(self) -> dict[str, Any]:
        """Everything a pendant shows, as plain data (called at UI rate, never in the cycle)."""
        st, rd, ctrl = self._state, self._reading, self.ctrl
        snap: dict[str, Any] = {
            "frame": ctrl.frame, "mode": ctrl.mode, "impedance": ctrl.impedance, "preset": self.preset,
            "gains": self._gains_dict(), "compliant_axes": self._compliant(),
            "speed_override": self.override * 100.0, "motion": self.motion,
            "jog": self._jog_info | {"active": self.motion == "jog",
                                     "speed_mm_s": min(JOG_SPEED_MM_S * self.override, MANUAL_SPEED_CAP_MM_S),
                                     "manual_speed_cap_mm_s": MANUAL_SPEED_CAP_MM_S,
                                     "release_timeout_s": JOG_RELEASE_TIMEOUT_S, "steps": STEP_SIZES},
            "trip": self.trip.reason if self.trip else "", "trip_detail": self.trip.detail if self.trip else "",
            "supervisor": {"tripped": self.trip is not None, "trip_count": self.supervisor.trip_count,
                           "cond": ctrl.cond, "cond_limit": self.supervisor.limits.cond_limit,
                           "clamped": self.supervisor.clamped.tolist(), "held": self.supervisor.held.tolist()},
            "force_limit_n": self.supervisor.limits.tool_force_limit_g * G_TO_N,
            "force_limit_g": self.supervisor.limits.tool_force_limit_g,
            "playback": self._playback_view(),
            "reference": {"r": ctrl.r.tolist(), "x_d": ctrl.x_d.tolist(), "joint_targets_rad":
                          ctrl.joint_targets_rad.tolist()},
            "command_v": self._volts.tolist(), "log_path": self.log_path if self.log else None,
        }
        if st is None or rd is None:
            return snap
        theta = st.joint_rad
        r, z, psi = (float(v) for v in kin.forward(theta, "cylindrical"))
        tool_n = rd.tool_n
        snap.update({
            "t_s": st.t_s, "telemetry_seq": st.telemetry_seq, "state": st.state.name.lower(),
            "status": int(st.status), "fault": st.fault, "limits": st.limits,
            "joint_rad": theta.tolist(), "joint_counts": list(st.joint_counts),
            "applied_v": st.applied_v.tolist(), "cell_raw": list(st.cell_raw),
            "cell_g": rd.tared_g.tolist(), "cell_n": (rd.tared_g * G_TO_N).tolist(),
            "cell_untared_g": rd.cell_g.tolist(), "cell_saturated": list(rd.saturated),
            "tare_pending": self.forces.tare_pending,
            "pose": {"r": r, "z": z, "psi": psi, "x": r * math.cos(psi), "y": r * math.sin(psi)},
            "tool_force_g": rd.tool_g.tolist(), "tool_force_gripper_n": tool_n.tolist(),
            "tool_force_n": self._f_task.tolist(),
            "force_magnitude_n": float(np.linalg.norm(tool_n)),
            "force_magnitude_g": float(np.linalg.norm(rd.tool_g)),
        })
        return snap

    def _playback_view(self) -> dict[str, Any]:
        pb, prog = self.playback, self.program
        view: dict[str, Any] = {"state": self._pb_state, "program": prog.name if prog else None,
                                "waypoints": len(prog) if prog else 0, "next_index": self._next_index}
        if pb is not None:
            seg = pb.segment
            view.update({"index": seg.index, "segment": pb.index, "segments": len(pb.segments),
                         "fraction": pb.fraction, "override": pb.override,
                         "waypoint": prog.waypoints[seg.index].name if prog and seg.index >= 0 else None})
        return view

    def drain_events(self) -> list[LoopEvent]:
        """Events since the last call."""
        out, self._events = self._events, []
        return out

    def _emit(self, level: str, source: str, text: str, **data: Any) -> None:
        t = self._state.t_s if self._state else 0.0
        self._events.append(LoopEvent(t_s=t, level=level, source=source, text=text, data=data))

    # ------------------------------------------------------------------ log

    def _log_row(self, st: RobotState, rd: ForceReading) -> None:
        log = self.log
        if log is None:
            return
        ctrl = self.ctrl
        row = self._row
        row[0], row[1], row[2], row[3], row[4] = st.t_s, st.telemetry_seq, int(st.status), int(st.state), st.limits
        row[5:11] = st.joint_rad
        row[11:17] = rd.tared_g
        row[17:23] = st.applied_v
        row[23:29] = self._volts
        row[29:32] = ctrl.r
        row[32:35] = ctrl.x_d
        row[35:38] = ctrl.x
        row[38:41] = self._f_task
        row[41:44] = rd.tool_g
        seg_index, contact = -1, 0.0
        pb = self.playback
        if pb is not None:
            seg = pb.segment
            seg_index = seg.index
            prog = self.program
            if prog is not None and self.motion == "run" and seg.frame != "joint" and seg_index >= 0:
                contact = float(prog.waypoints[seg_index].contact)
        cond = ctrl.cond
        row[44:] = (
            ctrl.mode == "task", ctrl.impedance, ctrl.frame == "cartesian", _MOTIONS.index(self.motion),
            seg_index, contact, cond if cond < math.inf else -1.0, self.trip is not None,
        )
        log.append(row.tolist())
