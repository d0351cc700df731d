"""The impedance controller of thesis Fig. 4-2: reference model, task error, J^-1 P, joint PI -> volts.

Structure (one :meth:`ImpedanceController.step` per 1 ms period): the measured force ``f`` (the
force the environment exerts on the tool, in the task frame) drives the reference model
``M x_d'' + B x_d' + K (x_d - r) = f`` (eq. 2-29), which in the stiffness-only case is
``x_d = r + K^-1 f`` (eq. 4-2, so that ``e_x = 0`` means ``K (x - r) = f``, eq. 4-3) and with
impedance off is plain position control ``x_d = r``
(:mod:`rhino_hil.control.reference_model`).  The task error ``e_x = x_d - T(theta)`` is scaled per axis by
the diagonal workspace gain matrix ``P`` of Fig. 4-2 (§4.5: small ``P`` in a direction of
high environmental stiffness raises curve A of Fig. 4-10, large ``P`` elsewhere sharpens
tracking) and mapped to joint space through the Jacobian, ``e_theta = J(theta)^-1 P e_x``: eq. 3-1,
the first-order replacement for ``T^-1(x_d) - theta``, computed by solving ``J e_theta = P e_x``
in closed form (:func:`rhino_hil.control.kinematics.resolve_task_error`); no inverse kinematics is ever
evaluated.  Each joint then has the tracking regulator ``k(s) = (k s + P)/s`` (eq. 4-6, where this
``P`` is the integral gain, not the workspace matrix; §4.4 defaults ``40 (s + 1)/s`` V/rad),
discretised with anti-windup (:mod:`rhino_hil.control.regulator`); its
closed loop ``H(s)`` should be near ``lambda(s) I`` with one dominant pole (§3.5) so that the
coordinate transformation does not destabilise the loop (eqs. 3-14, 3-37).  The wrist, wrist
rotation and gripper are held by the same PI on their joint targets.  A *joint* mode runs
the PI on joint targets for all six motors (for jogging and for leaving the singular home
pose).  Every gain is settable per axis while running; the reference model keeps ``x_d``
continuous and the regulator's integral absorbs any change of ``e_theta`` (bumpless transfer).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import sub
from typing import Any, overload

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.control.defaults import AxisImpedance
from rhino_hil.control.reference_model import ReferenceModel
from rhino_hil.control.regulator import GainError, PIRegulator
from rhino_hil.errors import SafetyTrip

__all__ = ["MODES", "ImpedanceController"]

MODES: tuple[str, ...] = ("joint", "task")
"""``joint``: PI on joint targets for every motor.  ``task``: Fig. 4-2 for the arm, joint PI for the rest."""


class _Floats:
    """An array attribute kept as floats in ``<name>_values``: the cycle works on floats, readers get an array.

    Reading returns a new array (writing into it changes nothing); assigning stores the values.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self._store = f"{name}_values"

    @overload
    def __get__(self, obj: None, objtype: type | None = None) -> _Floats: ...
    @overload
    def __get__(self, obj: object, objtype: type | None = None) -> np.ndarray: ...
    def __get__(self, obj: object | None, objtype: type | None = None) -> np.ndarray | _Floats:
        if obj is None:
            return self
        return np.array(getattr(obj, self._store), dtype=float)

    def __set__(self, obj: object, value: Sequence[float] | np.ndarray) -> None:
        setattr(obj, self._store, value.tolist() if isinstance(value, np.ndarray) else [float(v) for v in value])


class ImpedanceController:
    """Fig. 4-2 for the XR-1's arm plus joint PI for the wrist, wrist rotation and gripper.

    Parameters
    ----------
    frame
        Task frame, ``"cylindrical"`` (the thesis demo) or ``"cartesian"``.
    preset
        Initial gains (:data:`~rhino_hil.control.defaults.PRESETS` name) for both frames.
    impedance
        Impedance on; off is stiff position control (``x_d = r``).
    mode
        ``"joint"`` (default: safe at the singular home pose) or ``"task"``.
    geometry
        Nominal arm dimensions.
    period_s
        Loop period.
    kp_v_per_rad, ki_v_per_rad_s
        Joint PI gains (scalar or per motor), default ``40 (s + 1)/s`` (§4.4).
    voltage_limit_v
        Output clamp and anti-windup limit (use the device's INFO value).
    """

    theta_rad = _Floats()
    """Measured joint angles of the last step (motor order)."""
    f_task = _Floats()
    """Task-frame force of the last step."""
    x = _Floats()
    """Measured pose T(theta) in the active frame."""
    x_d = _Floats()
    """Reference-model output x_d (frame units)."""
    e_x = _Floats()
    """Task error x_d - T(theta) (zero in joint mode)."""
    e_theta_rad = _Floats()
    """Joint errors fed to the PI."""
    volts = _Floats()
    """Voltages of the last step (before the supervisor)."""

    theta_rad_values: list[float]
    f_task_values: Sequence[float]
    x_values: list[float]
    x_d_values: list[float]
    e_x_values: list[float]
    e_theta_rad_values: list[float]
    volts_values: list[float]

    def __init__(
        self,
        frame: str = "cylindrical",
        preset: str = "stiff",
        impedance: bool = True,
        mode: str = "joint",
        geometry: kin.ArmGeometry = kin.XR1_NOMINAL,
        period_s: float = td.LOOP_PERIOD_S,
        kp_v_per_rad: float | Sequence[float] | np.ndarray = td.PI_KP_V_PER_RAD,
        ki_v_per_rad_s: float | Sequence[float] | np.ndarray = td.PI_KI_V_PER_RAD_S,
        voltage_limit_v: float | Sequence[float] | np.ndarray = td.VOLTAGE_LIMIT_V,
    ) -> None:
        self._frame: kin.Frame = kin.check_frame(frame)
        if preset not in td.PRESETS:
            raise GainError(f"unknown preset {preset!r}; expected one of {', '.join(td.PRESET_NAMES)}")
        if mode not in MODES:
            raise GainError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
        self.geometry = geometry
        self.period_s = float(period_s)
        self._frame_gains: dict[str, list[AxisImpedance]] = {f: list(td.PRESETS[preset][f]) for f in kin.TASK_FRAMES}
        self.reference_model = ReferenceModel(self._frame_gains[self._frame], self.period_s, impedance)
        self.regulator = PIRegulator(td.N_JOINTS, self.period_s, kp_v_per_rad, ki_v_per_rad_s, voltage_limit_v)
        self._mode = mode
        self._p_list = [g.p_gain for g in self._frame_gains[self._frame]]
        n = td.N_JOINTS
        self.r = np.zeros(3)
        """Task reference r (frame units)."""
        self.joint_targets_rad = np.zeros(n)
        """Joint targets: all motors in joint mode, motors 3-5 in task mode."""
        self.theta_rad = np.zeros(n)
        self.f_task = np.zeros(3)
        self.x = np.zeros(3)
        self.x_d = np.zeros(3)
        self.e_x = np.zeros(3)
        self.e_theta_rad = np.zeros(n)
        self.volts = np.zeros(n)
        self.arithmetic = "float"
        """``float``, or ``thesis`` (§4.5: 16-bit integers, 1-degree sine table; :meth:`set_arithmetic`)."""
        self._resolve = kin.resolve_task_error
        self.cond = 1.0
        """cond(J) at the last step's pose in the active frame (:func:`rhino_hil.control.kinematics.task_condition`);
        the supervisor's limit applies in task mode only."""

    # --------------------------------------------------------------- properties

    @property
    def frame(self) -> kin.Frame:
        """The active task frame."""
        return self._frame

    @property
    def mode(self) -> str:
        """``joint`` or ``task``."""
        return self._mode

    @property
    def impedance(self) -> bool:
        """Impedance on (off: stiff position control)."""
        return self.reference_model.enabled

    @property
    def gains(self) -> tuple[AxisImpedance, ...]:
        """Per-axis gains of the active frame, in frame order."""
        return self.reference_model.gains

    @property
    def axis_names(self) -> tuple[str, str, str]:
        """Task-axis names of the active frame."""
        return kin.AXIS_NAMES[self._frame]

    # --------------------------------------------------------------- errors

    def set_arithmetic(self, name: str) -> None:
        """``float`` (default) or ``thesis``: task error and PI in :mod:`rhino_hil.control.thesis_arith`, bumpless."""
        from rhino_hil.control import thesis_arith

        if name not in ("float", "thesis"):
            raise GainError(f"unknown arithmetic {name!r}; expected float or thesis")
        self._resolve = thesis_arith.resolve_task_error_int16 if name == "thesis" else kin.resolve_task_error
        if name == "thesis" and not isinstance(self.regulator, thesis_arith.Int16PIRegulator):
            self.regulator = thesis_arith.thesis_regulator(self.regulator)
        self.arithmetic = name
        self._retune()

    def _joint_error(self, theta: np.ndarray, x_d: np.ndarray) -> np.ndarray:
        """e_theta for the current mode at ``theta`` (no state change)."""
        e = self.joint_targets_rad - theta
        if self._mode == "task":
            try:
                _, _, e_arm, _ = self._resolve(
                    theta.tolist(), x_d.tolist(), self._p_list, self._frame, self.geometry
                )
            except kin.KinematicsError as exc:
                raise SafetyTrip("singular_jacobian", str(exc)) from exc
            e[:3] = e_arm
        return e

    def _retune(self) -> None:
        """Bumpless transfer after a change of how e_theta is computed."""
        after = self._joint_error(self.theta_rad, self.x_d)
        self.regulator.bumpless_transfer(self.e_theta_rad, after)
        self.e_theta_rad = after

    # --------------------------------------------------------------- lifecycle

    def reset(
        self, theta_rad: Sequence[float] | np.ndarray, f_task: Sequence[float] | np.ndarray | None = None
    ) -> None:
        """Start from the measured pose (call on enable): hold it, integrators cleared.

        Parameters
        ----------
        theta_rad
            Measured joint angles (motor order, 6 values).
        f_task
            Measured task-frame force at that moment (default zero), so an enable in contact
            does not jump (:meth:`ReferenceModel.reset`).
        """
        theta = np.array(theta_rad, dtype=float)
        self.theta_rad = theta
        self.joint_targets_rad = theta.copy()
        self.x = kin.forward(theta, self._frame, self.geometry)
        self.r = self.x.copy()
        self.f_task = np.zeros(3) if f_task is None else np.array(f_task, dtype=float)
        self.reference_model.reset(self.x, self.r, self.f_task)
        self.x_d = self.x.copy()
        self.e_x = np.zeros(3)
        self.e_theta_rad = np.zeros(td.N_JOINTS)
        self.regulator.reset()
        self.volts = np.zeros(td.N_JOINTS)

    # --------------------------------------------------------------- setpoints

    def set_reference(self, r_task: Sequence[float] | np.ndarray) -> None:
        """Set the task reference r (frame units: m, m, rad cylindrical; m Cartesian)."""
        if type(r_task) is tuple and len(r_task) == 3:  # the cycle's path (motion, playback): floats, checked here
            a, b, c = r_task
            if isinstance(a, float) and isinstance(b, float) and isinstance(c, float):
                if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
                    raise GainError(f"task reference must be 3 finite values, got {r_task!r}")
                self.r = np.array(r_task)
                return
        r = np.array(r_task, dtype=float)
        if r.shape != (3,) or not np.isfinite(r).all():
            raise GainError(f"task reference must be 3 finite values, got {r_task!r}")
        self.r = r

    def set_joint_targets(self, targets_rad: Sequence[float] | np.ndarray, joints: Sequence[int] | None = None) -> None:
        """Set joint targets in radians, for all motors or for the listed ones."""
        values = np.array(targets_rad, dtype=float).reshape(-1)
        idx = list(range(td.N_JOINTS)) if joints is None else list(joints)
        if len(values) != len(idx) or not np.all(np.isfinite(values)):
            raise GainError(f"joint targets: {len(idx)} finite values needed, got {targets_rad!r}")
        self.joint_targets_rad[idx] = values

    def set_mode(self, mode: str) -> None:
        """Switch between joint and task mode without a jump in the voltages.

        Entering task mode holds the current pose (``r = x_d = T(theta)``); entering joint mode
        holds the current joint angles.
        """
        if mode not in MODES:
            raise GainError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
        if mode == self._mode:
            return
        theta = self.theta_rad
        if mode == "task":
            self.x = kin.forward(theta, self._frame, self.geometry)
            self.r = self.x.copy()
            self.reference_model.reset(self.x, self.r, self.f_task)
            self.x_d = self.x.copy()
        else:
            self.joint_targets_rad[:3] = theta[:3]
        self._mode = mode
        self._retune()

    def set_impedance(self, on: bool) -> None:
        """Impedance on, or off (stiff position control); ``x_d`` stays continuous."""
        self.reference_model.set_enabled(on)

    def set_axis_gains(
        self,
        axis: int | str,
        stiffness: float | None = None,
        damping: float | None = None,
        mass: float | None = None,
        p_gain: float | None = None,
    ) -> None:
        """Change one task axis's K, B, M or workspace gain P while running (bumpless).

        Parameters
        ----------
        axis
            Index in frame order or name (``r z psi`` / ``x y z``).
        stiffness, damping, mass
            SI units of the axis (N/m, N s/m, kg; N m/rad ... on psi); ``stiffness=inf`` is rigid.
        p_gain
            Workspace gain of Fig. 4-2 (dimensionless).
        """
        i = self._axis_index(axis)
        self.reference_model.set_axis(i, stiffness, damping, mass, p_gain)
        self._frame_gains[self._frame][i] = self.reference_model.gains[i]
        if p_gain is not None:
            self._p_list[i] = float(p_gain)
            self._retune()

    def apply_preset(self, name: str) -> None:
        """Load a preset (``stiff``, ``writing``, ``free``) for both frames; bumpless."""
        if name not in td.PRESETS:
            raise GainError(f"unknown preset {name!r}; expected one of {', '.join(td.PRESET_NAMES)}")
        self._frame_gains = {f: list(td.PRESETS[name][f]) for f in kin.TASK_FRAMES}
        self._set_frame_gains()

    def set_regulator_gains(
        self,
        kp_v_per_rad: float | Sequence[float] | np.ndarray | None = None,
        ki_v_per_rad_s: float | Sequence[float] | np.ndarray | None = None,
        joint: int | None = None,
    ) -> None:
        """Change the joint PI gains k, P of eq. 4-6 (bumpless; see :meth:`PIRegulator.set_gains`)."""
        self.regulator.set_gains(kp_v_per_rad, ki_v_per_rad_s, joint)

    def set_frame(self, frame: str) -> None:
        """Switch the task frame while running: r and x_d are converted, that frame's gains loaded."""
        new = kin.check_frame(frame)
        if new == self._frame:
            return
        psi = float(self.theta_rad[2])
        r = kin.convert_task(self.r, self._frame, new, psi)
        x_d = kin.convert_task(self.x_d, self._frame, new, psi)
        tool_r = float(kin.forward(self.theta_rad, "cylindrical", self.geometry)[0])
        try:
            f = kin.convert_task_force(self.f_task, self._frame, new, tool_r, psi)
        except kin.KinematicsError:
            f = np.zeros(3)  # on the waist axis: no torque arm; the reference model blends in
        self._frame = new
        self.r = r
        self.x = kin.forward(self.theta_rad, new, self.geometry)
        self.f_task = f
        self.reference_model.set_gains(self._frame_gains[new])
        self.reference_model.reset(x_d, r, self.f_task)
        self.x_d = x_d
        self._p_list = [g.p_gain for g in self._frame_gains[new]]
        if self._mode == "task":
            self._retune()

    def _set_frame_gains(self) -> None:
        self.reference_model.set_gains(self._frame_gains[self._frame])
        self._p_list = [g.p_gain for g in self._frame_gains[self._frame]]
        self._retune()

    def _axis_index(self, axis: int | str) -> int:
        if isinstance(axis, str):
            names = kin.AXIS_NAMES[self._frame]
            if axis not in names:
                raise GainError(f"unknown axis {axis!r} in the {self._frame} frame; expected one of {', '.join(names)}")
            return names.index(axis)
        if not 0 <= int(axis) < 3:
            raise GainError(f"task axis {axis} out of range 0..2")
        return int(axis)

    # --------------------------------------------------------------- the cycle

    def step(self, theta_rad: Sequence[float] | np.ndarray, f_task: Sequence[float] | np.ndarray) -> np.ndarray:
        """One period of Fig. 4-2: measured joints and task force -> motor voltages.

        Parameters
        ----------
        theta_rad
            Measured joint angles in radians (motor order, 6 values).
        f_task
            Force the environment exerts on the tool in the active frame: ``(f_r, f_z, tau_psi)``
            in N, N, N m (cylindrical) or ``(f_x, f_y, f_z)`` in N (Cartesian); see
            :func:`rhino_hil.control.forces.task_force`.

        Returns
        -------
        numpy.ndarray
            Six voltages in volts, clamped to the voltage limit.

        Raises
        ------
        SafetyTrip
            ``singular_jacobian`` if ``J`` is exactly singular in task mode.
        """
        th = theta_rad.tolist() if isinstance(theta_rad, np.ndarray) else [float(v) for v in theta_rad]
        f = f_task.tolist() if isinstance(f_task, np.ndarray) else [float(v) for v in f_task]
        return np.array(self.step_values(th, f))

    def step_values(self, theta_rad: list[float], f_task: Sequence[float]) -> list[float]:
        """:meth:`step` on floats, for the loop: six joint angles and three force components in, volts out.

        The arguments are kept as :attr:`theta_rad` and :attr:`f_task` (not copied, do not modify
        them); the result is a new list.
        """
        th, f = theta_rad, f_task
        self.theta_rad_values = th
        self.f_task_values = f
        jt = self.joint_targets_rad.tolist()
        e = list(map(sub, jt, th)) if len(jt) == len(th) else [t - q for t, q in zip(jt, th, strict=True)]
        if self._mode == "task":
            x_d = self.reference_model.advance(self.r.tolist(), f)
            try:
                x, e_x, e_arm, self.cond = self._resolve(th, x_d, self._p_list, self._frame, self.geometry)
            except kin.KinematicsError as exc:
                raise SafetyTrip("singular_jacobian", str(exc)) from exc
            e[0], e[1], e[2] = e_arm
            self.x_values, self.x_d_values, self.e_x_values = x, x_d[:], e_x
        else:
            x = kin.forward_values(th, self._frame, self.geometry)
            self.x_values = x
            self.x_d_values = x
            self.e_x_values = [0.0, 0.0, 0.0]
            self.cond = kin.task_condition(th, self._frame, self.geometry)
        self.e_theta_rad_values = e
        volts = self.regulator.step_values(e)
        self.volts_values = volts
        return volts

    def snapshot(self) -> dict[str, Any]:
        """A picklable, JSON-ready view of the controller state (for logs and clients).

        A rigid axis (``stiffness = inf``) shows ``"stiffness": None``.
        """
        return {
            "frame": self._frame,
            "mode": self._mode,
            "impedance": self.impedance,
            "axes": list(self.axis_names),
            "r": self.r.tolist(),
            "x": self.x.tolist(),
            "x_d": self.x_d.tolist(),
            "e_x": self.e_x.tolist(),
            "f_task": self.f_task.tolist(),
            "e_theta_rad": self.e_theta_rad.tolist(),
            "joint_targets_rad": self.joint_targets_rad.tolist(),
            "volts": self.volts.tolist(),
            "integral_v": self.regulator.integral_v.tolist(),
            "cond": self.cond,
            "gains": [
                {
                    "stiffness": None if math.isinf(g.stiffness) else g.stiffness,
                    "damping": g.damping,
                    "mass": g.mass,
                    "p_gain": g.p_gain,
                }
                for g in self.gains
            ],
            "kinds": list(self.reference_model.kinds),
        }
