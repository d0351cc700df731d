"""The impedance-control application: the :class:`~rhino_hil.loop.contract.CycleHandler` the loop runs.

:class:`ImpedanceApp` is thesis Fig. 4-8's "system software" rebuilt: a 1 kHz
background cycle (load cells -> tool force -> reference model -> ``J^-1 P`` ->
joint PI -> supervisor -> volts, :mod:`rhino_hil.control.impedance`) under a top level
that jogs, teaches a series of reference points and plays them back with
impedance on or off (§4.5).  Commands arrive between cycles
(:meth:`ImpedanceApp.command`, names of DESIGN §4); :meth:`ImpedanceApp.snapshot`
gives a pendant everything it shows; events report faults and progress.

What moves the reference (hold, jog, go-to, run) lives in :mod:`rhino_hil.teach.motion`.
Every cycle is appended to a CSV log when a ``log_path`` is given
(:mod:`rhino_hil.teach.datalog`).  :meth:`ImpedanceApp.step` does only the cycle's
arithmetic and one formatted log row; everything else waits for commands or
snapshots.
"""

from __future__ import annotations

import atexit
import dataclasses
import math
import os
import weakref
from typing import Any

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.control.following import FollowingLimits, MotionWatch
from rhino_hil.control.forces import ForceReading, ForceSensor, task_force_values
from rhino_hil.control.impedance import ImpedanceController
from rhino_hil.control.regulator import GainError
from rhino_hil.control.supervisor import Supervisor, SupervisorLimits
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import HandshakeError, ProgramError, SafetyTrip
from rhino_hil.loop.contract import EventKind, LoopEvent, RobotState
from rhino_hil.teach.datalog import DEFAULT_FORMAT, CsvLog, GroupText, ValueTexts
from rhino_hil.teach.motion import MOTIONS, CommandError, Motion
from rhino_hil.teach.program import Program, Waypoint, load_program, program_from_dict
from rhino_hil.teach.snapshot import AppSnapshot, AxisGains, Forces, Pose, ReferenceView, SupervisorView
from rhino_hil.vocabulary import DEFAULT_ACCEL_MM_S2, DEFAULT_SPEED_MM_S, G_TO_N, JOINT_NAMES

__all__ = ["ENABLE_WAIT_CYCLES", "LOG_COLUMNS", "CommandError", "ImpedanceApp", "RunProgress"]

ENABLE_WAIT_CYCLES = 500
"""After ``enable``, motion commands are accepted for this many cycles before the device reports ENABLED."""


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

# The log row's text: groups of columns that often repeat from cycle to cycle (flags, joints at rest, the
# reference, the wrist motors) are formatted only when they change (datalog.GroupText, "%s" here), and
# the columns whose values recur (the cells' counts over a few grams, the tool force, the applied
# millivolts) take each value's remembered text (datalog.ValueTexts, "%s" too).
_G = DEFAULT_FORMAT
_ROW_GROUPS = (3, 6, 3, 3, 3, 3, 8)
"""Sizes of the cached groups in row order: status/state/limits, q, applied 3-5, cmd 3-5, r, x, the flags.
``telemetry_seq`` (a u32) is formatted with ``%d``, the same text as ``%.10g`` gives below 1e10."""
_ROW_SEGMENTS: tuple[tuple[str, int], ...] = (
    (_G, 1), ("%d", 1), ("%s", 3), ("%s", 6),  # t_s, telemetry_seq, status/state/limits, q
    ("%s", 6), ("%s", 3), ("%s", 3),  # cells (values), applied 0-2 (values), applied 3-5 (group)
    (_G, 1), (_G, 1), (_G, 1), ("%s", 3), ("%s", 3),  # cmd 0-2, cmd 3-5 (group), r (group)
    (_G, 1), (_G, 1), (_G, 1), ("%s", 3),  # x_d, x (group)
    ("%s", 3), ("%s", 3), ("%s", 8),  # f (values), tool_g (values), the flags (group)
)
"""The row's ``%`` fields and how many columns each covers."""
_ROW_FORMAT = ",".join(f for f, _ in _ROW_SEGMENTS) + "\n"
assert sum(n for _, n in _ROW_SEGMENTS) == len(LOG_COLUMNS)


@dataclasses.dataclass(frozen=True, slots=True)
class RunProgress:
    """What a batch runner polls between cycles: the values of the same names in :meth:`ImpedanceApp.snapshot`.

    Attributes
    ----------
    magnitude_g
        ``snapshot().forces.magnitude_g`` (None before the first cycle, when the snapshot has no forces).
    tare_pending
        ``snapshot().forces.tare_pending`` (None before the first cycle).
    playback_state
        ``snapshot().playback.state``.
    trip, trip_detail
        ``snapshot().supervisor.trip`` and ``trip_detail`` ("" when not tripped).
    """

    magnitude_g: float | None
    tare_pending: bool | None
    playback_state: str
    trip: str
    trip_detail: str


class ImpedanceApp:
    """Jog, teach, playback and logging around :class:`~rhino_hil.control.impedance.ImpedanceController`.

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
    following
        Overrides of :class:`~rhino_hil.control.following.FollowingLimits` (``stall_volts`` ...).
    supervisor
        Overrides of :class:`~rhino_hil.control.supervisor.SupervisorLimits`
        (``cond_limit``, ``tool_force_limit_g`` ...).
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
        following: dict[str, Any] | None = None,
    ) -> None:
        self._frame0, self._preset0, self._impedance0 = frame, preset, impedance
        self.program: Program | None = None
        if isinstance(program, str):
            self.program = load_program(program)
        elif program is not None:
            self.program = program_from_dict(program, "<handler_args>")
        self.log_path = log_path
        self._log_block_rows = log_block_rows
        self._auto_tare = auto_tare
        self._supervisor_overrides = dict(supervisor or {})
        self._following_overrides = dict(following or {})
        self.log: CsvLog | None = None
        self.device: DeviceDescription | None = None
        self.period_s = td.LOOP_PERIOD_S
        self._events: list[LoopEvent] = []
        self._build(td.VOLTAGE_LIMIT_V, SupervisorLimits(), ForceSensor(auto_tare=auto_tare))
        self._state: RobotState | None = None
        self._reading: ForceReading | None = None
        self._f_task: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._volts = np.zeros(td.N_JOINTS)
        self._driving = False
        self._enable_wait = 0
        self._t_prev: float | None = None
        self.trip: SafetyTrip | None = None
        self._row_groups = [GroupText(n) for n in _ROW_GROUPS]
        self._row_values = (ValueTexts(), ValueTexts(), ValueTexts(), ValueTexts())  # cells, applied, f, tool_g
        self._rows_after_send = False  # True once the loop calls after_send (the row then waits for it)
        self._row_args: tuple[RobotState, ForceReading, list[float], list[float]] | None = None
        self._atexit = False

    def _build(self, voltage_limit_v: float, limits: SupervisorLimits, forces: ForceSensor) -> None:
        self.ctrl = ImpedanceController(
            frame=self._frame0, preset=self._preset0, impedance=self._impedance0,
            period_s=self.period_s, voltage_limit_v=voltage_limit_v,
        )
        self.forces = forces
        self.supervisor = Supervisor(limits)
        self.watch = MotionWatch(FollowingLimits(**self._following_overrides))
        self.motion = Motion(self.ctrl, limits.cond_limit, self._emit)
        self.motion.preset = self._preset0

    # ------------------------------------------------------------------ lifecycle

    def start(self, device: DeviceDescription, period_s: float) -> None:
        """Adopt the device's scales and limits; open the log; tare during the first cycles.

        Raises
        ------
        HandshakeError
            The device is not an XR-1 as this controller drives it: six motors in the order of
            DESIGN.md 1 and six load-cell channels, every scale positive (refused here, at the
            handshake, not discovered as an ``IndexError`` or a wait after ENABLE).
        """
        problems = []
        if device.n_motors != td.N_JOINTS:
            problems.append(f"{device.n_motors} motors (it needs {td.N_JOINTS}: {', '.join(JOINT_NAMES)})")
        if device.n_cells != len(td.CELL_NAMES):
            problems.append(f"{device.n_cells} load-cell channels (it needs {len(td.CELL_NAMES)}: "
                            f"{', '.join(td.CELL_NAMES)})")
        if not (np.all(device.counts_per_rad > 0) and np.all(device.counts_per_gram > 0)):
            problems.append("a zero or negative encoder or load-cell scale")
        if problems:
            raise HandshakeError(f"device {device.serial} cannot be driven by ImpedanceApp: {'; '.join(problems)}")
        self.device = device
        self.period_s = float(period_s)
        forces = ForceSensor.from_device(device, auto_tare=self._auto_tare)
        if self._auto_tare:
            forces.request_tare()
        limits = SupervisorLimits.from_device(device, **self._supervisor_overrides)
        self._build(device.voltage_limit_mv * 1e-3, limits, forces)
        self.trip = None
        self._driving = False
        if self.log_path and self.log is None:
            self.open_log(self.log_path)

    def open_log(self, path: str) -> None:
        """Start (or restart) the per-cycle CSV log at ``path``."""
        self.close_log()
        meta = {
            "device": self.device.to_dict() if self.device else None,
            "period_s": self.period_s,
            "program": self.program.to_dict() if self.program else None,
            "columns": "see rhino_hil.teach.application.LOG_COLUMNS: task vectors in the active frame"
            " (frame_cartesian)",
        }
        self.log = CsvLog(path, LOG_COLUMNS, block_rows=self._log_block_rows, meta=meta)
        self.log_path = path
        if not self._atexit:  # the loop process may end without closing its handler: flush the tail then
            ref = weakref.WeakMethod(self.close_log)
            atexit.register(lambda: (m := ref()) is not None and m())
            self._atexit = True

    def close_log(self) -> None:
        """Flush and close the log (idempotent)."""
        log = self.log
        if log is not None:
            try:
                self._write_pending_row()  # the last cycle's row, if the loop had not sent it yet
            finally:
                self.log = None
                log.close()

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
        if self._row_args is not None:  # the caller stopped calling after_send: the last row first
            self._write_pending_row()
        self._state = state
        t = state.t_s
        dt = self.period_s if self._t_prev is None else min(max(t - self._t_prev, 0.0), 10.0 * self.period_s)
        self._t_prev = t
        th = state.joint_rad.tolist()
        reading = self.forces.update(state.cell_raw)
        self._reading = reading
        ctrl = self.ctrl
        f_task = task_force_values(reading.tool_n_values, th, ctrl.frame, wristrot_rad=th[4])
        self._f_task = f_task
        if not state.enabled or self.trip is not None:
            self._enable_wait -= 1
            if self._driving or (self.motion.kind != "hold" and self._enable_wait <= 0):
                self.motion.halt("device not enabled" if self.trip is None else "stopped")
            self._driving = False
            self.watch.reset()
            ctrl.reset(th, f_task)  # hold the measured pose, so that enabling is bumpless
            self._volts = np.zeros(len(th))
            self._row(state, reading, th, [0.0] * len(th))
            return self._volts
        if not self._driving:
            if self._enable_wait <= 0:  # enabled by someone else: start from the measured pose
                ctrl.reset(th, f_task)
            self._driving = True
            self._enable_wait = 0
        try:
            self.motion.advance(t, dt, self.program)
            volts = ctrl.step_values(th, f_task)
            task = ctrl.mode == "task"
            self.supervisor.check(th, reading.cell_g_values, reading.tool_g_values, ctrl.cond if task else None)
            out = self.supervisor.filter_values(volts, th)
            self.watch.check(t, ctrl.e_theta_rad_values, state.joint_counts, out)
        except SafetyTrip as exc:
            if self.trip is None:
                self.trip = exc
                self._emit("fault", "supervisor", f"safety trip: {exc}", reason=exc.reason, detail=exc.detail)
            self.motion.halt("safety trip")
            self._volts = np.zeros(len(th))
            self._row(state, reading, th, [0.0] * len(th))
            raise
        self._volts = volts_out = np.array(out)
        self._row(state, reading, th, out)
        return volts_out

    def after_send(self) -> None:
        """Write the cycle's log row, now that the loop has sent the cycle's command (CycleHandler).

        The row is bookkeeping the command need not wait for: once a caller has called this, each
        :meth:`step` leaves its row to the following call, so the loop sends SET_VOLTAGES first
        and the device's turnaround does not include the row's formatting.  A caller that never
        calls it gets each row written inside :meth:`step`, as before.

        Raises
        ------
        LogWriteError
            When writing the log fails (a :class:`SafetyTrip`: the loop stops the robot).
        """
        self._rows_after_send = True
        self._write_pending_row()

    def _row(self, st: RobotState, rd: ForceReading, q: list[float], cmd: list[float]) -> None:
        """The cycle's log row: kept for :meth:`after_send` once the loop calls it, else written now."""
        if self._rows_after_send:
            self._row_args = (st, rd, q, cmd)
        else:
            self._log_row(st, rd, q, cmd)

    def _write_pending_row(self) -> None:
        args, self._row_args = self._row_args, None
        if args is not None:
            self._log_row(*args)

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

    def _cmd_disable(self, reason: str = "disabled") -> None:
        # The loop forwards its own disables too (reason "link_lost"): halt either way.
        self.motion.halt(reason)

    def _cmd_stop(self) -> None:
        self.motion.halt("stop")

    def _cmd_clear(self) -> None:
        self.supervisor.reset()
        self.watch.reset()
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
        t = self._state.t_s if self._state else 0.0
        return self.motion.start_jog(space, axis, direction, mode, step, t)

    def _cmd_jog_stop(self) -> None:
        self.motion.stop_jog()

    def _cmd_speed_override(self, percent: float) -> float:
        pct = float(percent)
        if not math.isfinite(pct):
            raise CommandError("speed override must be a number of percent")
        self.motion.set_override(min(max(pct, 1.0), 100.0) / 100.0)
        return self.motion.override * 100.0

    def _cmd_impedance(self, on: bool) -> bool:
        self.ctrl.set_impedance(bool(on))
        self._emit("info", "control", f"impedance {'on' if on else 'off'}")
        return self.ctrl.impedance

    def _cmd_frame(self, name: str) -> str:
        if self.motion.moving_program:
            raise CommandError("cannot change the frame while a program moves the robot")
        self.motion.stop_jog()
        self.motion.jog = None
        self.ctrl.set_frame(name)
        return self.ctrl.frame

    def _cmd_gains(self, axis: str | int, stiffness: float | None = None, damping: float | None = None,
                   mass: float | None = None, p_gain: float | None = None) -> dict[str, Any]:
        self.ctrl.set_axis_gains(axis, stiffness, damping, mass, p_gain)
        self.motion.preset = ""
        return self._gains_dict()

    def _cmd_preset(self, name: str) -> str:
        self.ctrl.apply_preset(name)
        self.motion.preset = name
        self._emit("info", "control", f"preset {name}")
        return name

    def _cmd_compliant_axes(self, axes: list[str] | tuple[str, ...]) -> list[str]:
        frame = self.ctrl.frame
        names = kin.AXIS_NAMES[frame]
        unknown = [a for a in axes if a not in names]
        if unknown:
            raise CommandError(f"unknown axes {unknown} in the {frame} frame")
        soft = td.PRESETS["writing"][frame]
        for i, a in enumerate(names):
            if a not in axes:
                self.ctrl.set_axis_gains(i, stiffness=math.inf)
            elif not math.isfinite(self.ctrl.gains[i].stiffness):  # rigid now: the writing preset's softest
                k = min(g.stiffness for g in soft)
                self.ctrl.set_axis_gains(i, stiffness=k * td.WRITING_RADIUS_M**2 if (frame, i) == ("cylindrical", 2)
                                         else k)
        self.motion.preset = ""
        return self._compliant()

    def _cmd_tare(self) -> int:
        self.forces.request_tare()
        self._emit("info", "forces", f"tare over {self.forces.tare_cycles} cycles")
        return self.forces.tare_cycles

    def _cmd_teach(self, name: str | None = None) -> dict[str, Any]:
        prog = self.program or Program(name="taught", frame=self.ctrl.frame, waypoints=())
        pose = self.motion.task_pose(prog.frame)
        label = name or f"wp{len(prog.waypoints) + 1}"
        defaults = prog.defaults or {}
        wp = Waypoint(
            name=label,
            pose=(float(pose[0]), float(pose[1]), float(pose[2])),
            speed_mm_s=float(defaults.get("speed_mm_s", DEFAULT_SPEED_MM_S)),
            accel_mm_s2=float(defaults.get("accel_mm_s2", DEFAULT_ACCEL_MM_S2)),
            impedance=self.ctrl.impedance,
            preset=self.motion.preset or None,
        )
        try:
            checked = program_from_dict(prog.with_waypoint(wp).to_dict(), "<teach>")
        except ProgramError as exc:
            raise CommandError(f"teach: {exc.problem}") from exc
        self.program = checked
        index = checked.index_of(label)
        self._emit("info", "program", f"taught {label}", index=index)
        return dataclasses.asdict(checked.waypoints[index]) | {"index": index}

    def _cmd_program_set(self, program: dict[str, Any] | None) -> dict[str, Any] | None:
        if self.motion.moving_program:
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
        self.motion.next_index = 0
        self.motion.state = "idle"
        return {"name": prog.name, "waypoints": len(prog)}

    def _cmd_program_get(self) -> dict[str, Any] | None:
        return None if self.program is None else self.program.to_dict()

    def _cmd_goto(self, index: int) -> dict[str, Any]:
        prog = self._require_program()
        if not 0 <= int(index) < len(prog):
            raise CommandError(f"no waypoint {index} (the program has {len(prog)})")
        if self.motion.moving_program:
            raise CommandError("a program is moving the robot: abort it first")
        self._require_driving()
        return self.motion.start(prog, [int(index)], manual=True)

    def _cmd_run(self, start: int | None = None) -> dict[str, Any]:
        prog = self._require_program()
        if self.motion.moving_program:
            raise CommandError("already running")
        self._require_driving()
        first = int(start) if start is not None else 0
        return self.motion.start(prog, list(range(first, len(prog))), manual=False)

    def _cmd_pause(self) -> str:
        if self.motion.playback is None:
            raise CommandError("nothing to pause")
        self.motion.playback.pause()
        self._emit("info", "program", "pause")
        return "pausing"

    def _cmd_resume(self) -> str:
        if self.motion.playback is None:
            raise CommandError("nothing to resume")
        self._require_driving()
        self.motion.playback.resume()
        self._emit("info", "program", "resume")
        return "running"

    def _cmd_step_next(self) -> dict[str, Any]:
        prog = self._require_program()
        pb = self.motion.playback
        if pb is not None:
            if not pb.step_next():
                raise CommandError("no waypoint left")
            return {"index": pb.segment.index}
        self._require_driving()
        index = self.motion.next_index if self.motion.next_index < len(prog) else 0
        out = self.motion.start(prog, list(range(index, len(prog))), manual=False, step_mode=True)
        return out | {"index": index}

    def _cmd_abort(self) -> str:
        if self.motion.kind == "hold":
            return "idle"
        self.motion.halt("aborted")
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

    def snapshot(self) -> AppSnapshot:
        """Everything a pendant shows, as a frozen record (called at UI rate, never in the cycle).

        The measured telemetry (joint angles, counts, applied volts, device state) is not in it:
        the loop ships that once, in the snapshot's :class:`~rhino_hil.loop.contract.LoopView`.
        """
        st, rd, ctrl, mo = self._state, self._reading, self.ctrl, self.motion
        lim, sup, trip = self.supervisor.limits, self.supervisor, self.trip
        pose: Pose | None = None
        forces: Forces | None = None
        if st is not None and rd is not None:
            r, z, psi = (float(v) for v in kin.forward(st.joint_rad, "cylindrical"))
            pose = Pose.cylindrical(r, z, psi)
            forces = Forces(
                cell_g=tuple(rd.tared_g.tolist()), cell_untared_g=tuple(rd.cell_g.tolist()),
                cell_saturated=tuple(rd.saturated), tare_pending=self.forces.tare_pending,
                tool_g=tuple(rd.tool_g.tolist()), tool_gripper_n=tuple(rd.tool_n.tolist()),
                tool_task_n=tuple(float(v) for v in self._f_task),
                magnitude_n=float(np.linalg.norm(rd.tool_n)), magnitude_g=float(np.linalg.norm(rd.tool_g)),
            )  # fmt: skip
        return AppSnapshot(
            frame=ctrl.frame, mode=ctrl.mode, impedance=ctrl.impedance, preset=mo.preset,
            gains=tuple(AxisGains(a, g.stiffness, g.damping, g.mass, g.p_gain)
                        for a, g in zip(ctrl.axis_names, ctrl.gains, strict=True)),
            compliant_axes=tuple(self._compliant()), speed_override_pct=mo.override * 100.0, motion=mo.kind,
            jog=mo.jog_view(),
            supervisor=SupervisorView(
                tripped=trip is not None, trip=trip.reason if trip else "", trip_detail=trip.detail if trip else "",
                trip_count=sup.trip_count, cond=ctrl.cond, cond_limit=lim.cond_limit,
                clamped=tuple(sup.clamped.tolist()), held=tuple(sup.held.tolist()),
                force_limit_g=lim.tool_force_limit_g, force_limit_n=lim.tool_force_limit_g * G_TO_N,
            ),
            playback=mo.playback_view(self.program),
            reference=ReferenceView(tuple(ctrl.r.tolist()), tuple(ctrl.x_d.tolist()),
                                    tuple(ctrl.joint_targets_rad.tolist())),
            command_v=tuple(self._volts.tolist()), log_path=self.log_path if self.log and not self.log.error else None,
            pose=pose, forces=forces,
        )  # fmt: skip

    def progress(self) -> RunProgress:
        """The few snapshot values a batch runner polls, without building the whole snapshot (same values)."""
        trip, rd = self.trip, self._reading
        have = self._state is not None and rd is not None  # as the snapshot has forces
        return RunProgress(
            magnitude_g=float(np.linalg.norm(rd.tool_g)) if have and rd is not None else None,
            tare_pending=self.forces.tare_pending if have else None,
            playback_state=self.motion.state,
            trip=trip.reason if trip else "",
            trip_detail=trip.detail if trip else "",
        )

    def drain_events(self) -> list[LoopEvent]:
        """Events since the last call."""
        out, self._events = self._events, []
        return out

    def _emit(self, level: str, source: str, text: str, kind: EventKind = EventKind.HANDLER, **data: Any) -> None:
        t = self._state.t_s if self._state else 0.0
        self._events.append(LoopEvent(t_s=t, level=level, source=source, text=text, data=data, kind=kind))

    # ------------------------------------------------------------------ log

    def _log_row(self, st: RobotState, rd: ForceReading, q: list[float], cmd: list[float]) -> None:
        log = self.log
        if log is None:
            return
        ctrl = self.ctrl
        g0, g1, g2, g3, g4, g5, g6 = self._row_groups
        v_cells, v_applied, v_f, v_tool = self._row_values
        seg_index, contact = self.motion.contact_expected(self.program)
        cond = ctrl.cond
        applied = st.applied_v.tolist()
        join = ",".join
        log.append_text(_ROW_FORMAT % (
            st.t_s, st.telemetry_seq, g0.text((int(st.status), int(st.state), st.limits)),
            g1.text(tuple(q)),
            join(map(v_cells.__getitem__, rd.tared_g_values)), join(map(v_applied.__getitem__, applied[:3])),
            g2.text((applied[3], applied[4], applied[5])),
            cmd[0], cmd[1], cmd[2], g3.text((cmd[3], cmd[4], cmd[5])), g4.text(tuple(ctrl.r.tolist())),
            *ctrl.x_d_values, g5.text(tuple(ctrl.x_values)), join(map(v_f.__getitem__, self._f_task)),
            join(map(v_tool.__getitem__, rd.tool_g_values)),
            g6.text((ctrl.mode == "task", ctrl.impedance, ctrl.frame == "cartesian", MOTIONS.index(self.motion.kind),
                     seg_index, contact, cond if cond < math.inf else -1.0, self.trip is not None)),
        ))  # fmt: skip
