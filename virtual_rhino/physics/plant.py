"""The virtual Rhino XR-1's physics: motors, arm, contact and sensors, stepped by the caller.

:class:`Plant` is pure (no I/O, no clock): ``step(volts, dt_s)`` advances it, the sensor
methods read it (DESIGN §2).  One substep of length ``h`` (at most :data:`MAX_SUBSTEP_S`):

1. **Free motion.**  ``M(theta) theta'' = K_u u - B theta' - C - G + tau_ext`` with the
   arm inertia, Coriolis/centripetal and gravity of :mod:`.arm` (thesis eq. 2-24) evaluated
   at the start of the step and the motor damping ``B`` (back-EMF + viscous, the largest and
   stiffest linear term) treated by the trapezoidal rule: ``(M + h/2 B) dv = h (K_u u - B v - C - G)``.
   The trapezoidal rule is A-stable and adds no numerical damping; its pole
   ``(1 - h/2tau)/(1 + h/2tau)`` matches ``exp(-h/tau)`` to 1e-7 at h = 1 ms (the time constant to 1e-5).
2. **Normal contact** at the tool point, for each surface: spring-damper ``f = k delta + c delta'``
   (``f >= 0``), again trapezoidal and solved implicitly along the normal through the
   effective mobility ``W = J_n (M + h/2 B)^-1 J_n^T``: stable at any stiffness, and a
   surface stiffer than about 2e5 N/m gets substeps so that ``omega h <= 0.2`` (accuracy).
   For the stiffest surface in the scenes (1e5 N/m) the contact mode has ``omega h <= 0.13``
   and the trapezoidal frequency error is ``(omega h)^2 / 12 < 0.15 %`` with zero amplitude
   error: an oscillation seen in closed loop is physical.  The force enters as joint
   torque ``J^T f`` (the thesis neglected it).
3. **Coulomb friction** along the surface (``|f_t| <= mu f_n``), as a set-valued law: a
   tangential impulse that stops the slip if it is within the friction cone (stick),
   otherwise ``mu f_n h`` against it (slip).  No regularisation, no chatter.
4. **Joint Coulomb friction** (thesis Fig. 4-3), the same set-valued law per joint.
5. **Positions** by the trapezoidal rule; inelastic hard end stops.

Non-idealities (issue 13; each set in the scene, docs/PHYSICS_INTERFACE.md, and all off with
``ideal``, which runs the issue-3 plant above: bit-identical for elbow and shoulder, the waist within the
last bit of N^2 Jm, whose N changed with the XR-1 gear ratios):

* **Drive** (``[drive]``): with ``rigid = false`` each arm joint is two bodies, the motor side
  (reflected rotor, back-EMF damping, drive torque, gear friction; what the encoder counts,
  thesis §4.2) and the link side (the Lagrangian arm, the joint's viscous bearing friction,
  the contact), joined by a spring-damper with a dead zone (backlash), solved implicitly
  (:func:`_gear`; elbow and shoulder together through D12).  ``_substep_drive``.
* **Friction** (``[friction]``): breakaway from rest at ``static_ratio`` times the sliding level,
  and a sliding level that grows by ``load_coefficient`` times the torque through the gears.
* **Pen** (``[pen]``): the tip's spring and damper in series with every surface (massless node,
  trapezoidal; ``Surface.pen_x`` holds the tip's compression).
* **Cells** (``[cell]``): the sensed force is the contact force minus the held mass's ``m_E a``
  (eq. 2-2) through the cells' flexure mode (:meth:`_sense`, exact per step).
* **Device** (``[device]``): a new voltage set reaches motor i ``compute_delay + i mux_slot``
  after the step starts (:meth:`_delayed_volts`; inside a substep the time average).

Simplifications, stated: armature inductance is neglected (L/R ~ 1 ms against tau = 0.1 s);
the wrist holds the tool vertical whatever the wrist motor does (DESIGN §1), so wrist, wrist
rotate and gripper are geared motors only, with equal static and sliding friction (wrist rotate
turns the load cells' frame, the gripper squeezes the held object); the tool and the cells'
deflection (< 0.1 mm) do not enter the contact geometry; contact and friction impulses are
resolved in one sequential pass per substep (joint friction uses each joint's own inertia, the
shoulder-elbow coupling D12 being 1.5 % of it); only absolute end stops exist, on the link (the
forearm could be driven through the upper arm: no real program does that).
Zero volts is the H-bridge shorting the winding (sign-magnitude drive at zero duty): back-EMF
braking, through which gravity slowly back-drives a stretched arm.

Everything in the loop is plain ``float`` and :mod:`math`; numpy appears only in the load
cells' block work (noise refills, and counts computed ahead while their inputs do not change).
The only randomness is seeded: the same seed and the same calls give bit-identical outputs.

Speed (issue 3): the free-space substep skips the Jacobian and the contact code, the
h-dependent inertia and friction terms are computed once per step length, a voltage tuple
passed again (the board holds one) is not re-validated, and a geared joint held by its
friction is not stepped.  Each shortcut performs the same floating-point operations in the
same order as the full path, so the outputs are bit-identical to it (a zero's sign aside).
"""

from __future__ import annotations

import cmath
import math
import random
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from protocol import CellInfo, MotorInfo

from .arm import ArmModel
from .constants import (
    ARM_MASS,
    CELL_CHANNELS,
    CELL_COUNTS_PER_G,
    CELL_RANGE_G,
    ELBOW,
    GRIP_DAMPING_N_S_M,
    GRIP_STIFFNESS_N_M,
    GRIPPER,
    JAW_GAP_MAX_M,
    JAW_LEAD_M_PER_RAD,
    LIMIT_SWITCH_MARGIN_RAD,
    LINK_M,
    MOTORS,
    N_MOTORS,
    SHOULDER,
    SHOULDER_HEIGHT_M,
    TOOL_LENGTH_M,
    VOLTAGE_LIMIT_V,
    WAIST,
    WRIST,
    WRISTROT,
)
from .contact import Crank, Surface
from .loadcell import LoadCells
from .motor import GearMotor

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["MAX_SUBSTEP_S", "Plant"]

MAX_SUBSTEP_S = 1.0e-3
"""Longest internal step; a caller's dt is split into equal substeps no longer than this."""
OMEGA_H_MAX = 0.2
"""Largest contact-mode phase advance per substep: trapezoidal frequency error (omega h)^2/12 < 0.4 %."""
_NO_FORCE = (0.0, 0.0, 0.0)


def delayed_volts_general(
    applied: list[float], pend: list[tuple[float, list[float]]], d: float, slot: float, ta: float, h: float
) -> list[float]:
    """Per-motor time averages over ``[ta, ta + h]`` of the applied voltages with pending sets taking effect.

    Set ``k`` of ``pend`` (its start time, its voltages) reaches motor ``i`` at ``t_set + d + i * slot``;
    ``applied`` (updated in place) is what each motor had before.  The general case of
    :meth:`Plant._delayed_volts`, whose one-set fast path must equal it bit for bit (a test).
    """
    tb = ta + h
    out = [0.0] * len(applied)
    for i in range(len(applied)):
        cur = applied[i]
        t = ta
        acc = 0.0
        for t_set, cmd in pend:
            ts = t_set + d + i * slot
            if ts >= tb:
                break
            if ts > t:
                acc += cur * (ts - t)
                t = ts
            cur = cmd[i]
        out[i] = (acc + cur * (tb - t)) / h if t > ta else cur
        applied[i] = cur
    return out


def _gear(dq: float, dw0: float, dwp: float, gap: float, k: float, c: float, h: float, mob: float) -> float:
    """Mean gear torque over a substep: a spring-damper engaged beyond half the backlash on either side.

    Parameters
    ----------
    dq
        Motor minus link angle at the start, rad (joint units).
    dw0, dwp
        Their speed difference at the start and predicted at the end without the gear torque, rad/s.
    gap
        Total backlash, rad.
    k, c
        Gear stiffness (N m/rad) and damping (N m s/rad).
    h
        Substep, s.
    mob
        Mobility of the relative coordinate, ``1/J_motor + (M^-1)_ii``, 1/(kg m^2).

    Returns
    -------
    float
        The torque the motor passes to the link, N m (trapezoidal, implicit; a flank only pushes).
    """
    half = 0.5 * gap
    end = dq + 0.5 * h * (dw0 + dwp)
    if dq > half or end > half:
        side, pen = 1.0, dq - half
    elif dq < -half or end < -half:
        side, pen = -1.0, dq + half
    else:
        return 0.0  # inside the play at both ends of the step
    a = 0.25 * k * h + 0.5 * c
    tau = (k * pen + a * (dw0 + dwp)) / (1.0 + a * h * mob)
    if gap > 0.0 and side * tau <= 0.0:
        return 0.0  # the flank separates
    return tau


def _oscillator_zoh(w_rad_s: float, zeta: float, dt_s: float) -> tuple[float, float, float, float]:
    """Exact step of ``y''/w^2 + 2 zeta y'/w + y = f`` with ``f`` held: ``(p11, p12, p21, p22)`` such that
    ``y1 = f + p11 (y0 - f) + p12 y0'`` and ``y1' = p21 (y0 - f) + p22 y0'``."""
    z = zeta if abs(zeta - 1.0) > 1e-9 else 1.0 + 1e-9
    wd = w_rad_s * cmath.sqrt(1.0 - z * z)
    e = math.exp(-z * w_rad_s * dt_s)
    c, s = cmath.cos(wd * dt_s), cmath.sin(wd * dt_s)
    sw = s / wd
    p11 = e * (c + z * w_rad_s * sw)
    p12 = e * sw
    p21 = -w_rad_s * w_rad_s * e * sw
    p22 = e * (c - z * w_rad_s * sw)
    return p11.real, p12.real, p21.real, p22.real


class Plant:
    """Physics of the virtual XR-1 in one scene (DESIGN §2).

    Parameters
    ----------
    scene
        A :class:`~virtual_rhino.scene.Scene`, or a built-in scene name / file path.
    seed
        Seed of every random draw (surface offsets, crank radius, load-cell bias and noise).
    max_substep_s
        Longest internal step, s (keyword only; smaller values give reference solutions in tests).

    Attributes
    ----------
    time_s
        Simulated time since power-up, s.
    scene
        The scene in use.
    """

    def __init__(self, scene: Scene | str, seed: int = 0, *, max_substep_s: float = MAX_SUBSTEP_S) -> None:
        if isinstance(scene, str):
            from ..scene import load_scene  # the scene module imports the constants: lazy

            scene = load_scene(scene)
        self.scene = scene
        self.seed = int(seed)
        if not 0.0 < max_substep_s <= 0.01:
            raise ValueError(f"max_substep_s must lie in (0, 0.01] s, got {max_substep_s}")
        self.max_substep_s = max_substep_s
        rng = random.Random(self.seed)
        self.time_s = 0.0
        self._t = 0.0
        self._steps = 0
        self.arm = ArmModel(ARM_MASS, scene.arm.gravity_m_s2)
        init = scene.arm.initial_rad
        self._q = [float(x) for x in init[:3]]
        self._v = [0.0, 0.0, 0.0]
        m = MOTORS
        # arm joints in motor order 0 elbow, 1 shoulder, 2 waist; rotor inertia reflected through N
        self._jr = [m[i].gear_ratio ** 2 * m[i].rotor_inertia_kg_m2 for i in (ELBOW, SHOULDER, WAIST)]
        self._ku = [m[i].torque_per_volt_nm for i in (ELBOW, SHOULDER, WAIST)]
        self._b = [m[i].damping_nm_s for i in (ELBOW, SHOULDER, WAIST)]
        self._fc = [m[i].coulomb_nm for i in (ELBOW, SHOULDER, WAIST)]
        self._lo = [m[i].lower_rad for i in (ELBOW, SHOULDER, WAIST)]
        self._hi = [m[i].upper_rad for i in (ELBOW, SHOULDER, WAIST)]
        # simple geared joints; the gripper's travel follows from the jaw gap
        tool = scene.tool
        self._width = tool.width_m
        self._weight_g = tool.mass_g
        gap0 = tool.width_m - tool.preload_n / GRIP_STIFFNESS_N_M if tool.width_m > 0.0 else 0.5 * JAW_GAP_MAX_M
        self._gap0 = gap0
        self.wrist = GearMotor(m[WRIST], init[WRIST])
        self.wristrot = GearMotor(m[WRISTROT], init[WRISTROT])
        self.gripper = GearMotor(
            m[GRIPPER], init[GRIPPER], (gap0 - JAW_GAP_MAX_M) / JAW_LEAD_M_PER_RAD, gap0 / JAW_LEAD_M_PER_RAD
        )
        self._simple = (self.wrist, self.wristrot, self.gripper)
        # the world, with its seeded truths
        self.surfaces = tuple(Surface(p, rng.uniform(-p.offset_range_m, p.offset_range_m)) for p in scene.planes)
        self.crank: Crank | None = None
        if scene.crank is not None:
            lo, hi = scene.crank.radius_range_m
            self.crank = Crank(scene.crank, rng.uniform(lo, hi))
        # the non-idealities of issue 13 (scene [pen] [drive] [friction] [cell] [device])
        ph = scene.physics
        self._pen: tuple[float, float] | None = None if ph.pen.rigid else (ph.pen.stiffness_n_m, ph.pen.damping_n_s_m)
        self._rigid = ph.drive.rigid
        self._gap = ph.drive.backlash_rad
        self._kg = ph.drive.stiffness_nm_per_rad
        self._cg = ph.drive.damping_nm_s_per_rad
        self._static = ph.friction.static_ratio
        if ph.friction.sliding_scale != 1.0:
            self._fc = [fc * ph.friction.sliding_scale for fc in self._fc]
        self._load = ph.friction.load_coefficient
        self._plain_friction = self._static == 1.0 and self._load == 0.0
        self._fch = (0.0, 0.0, 0.0)
        self._jm: tuple[float, ...] = (0.0, 0.0, 0.0)
        # a compliant drive puts the joint's viscous friction on the link (bearings), the rest on the motor
        self._bv = [m[i].viscous_nm_s for i in (ELBOW, SHOULDER, WAIST)]
        self._bm = [m[i].damping_nm_s - m[i].viscous_nm_s for i in (ELBOW, SHOULDER, WAIST)]
        # motor side (joint units) of a compliant drive: at rest, holding the link against gravity
        self._qm = list(self._q)
        self._wm = [0.0, 0.0, 0.0]
        if not self._rigid:
            s1, c1, s2, c2 = math.sin(self._q[1]), math.cos(self._q[1]), math.sin(self._q[0]), math.cos(self._q[0])
            _, _, _, _, h1, h2, _ = self.arm.terms(s1, c1, s2, c2, 0.0, 0.0, 0.0)
            for j, tau in ((ELBOW, h2), (SHOULDER, h1)):
                if tau != 0.0:
                    self._qm[j] = self._q[j] + tau / self._kg[j] + math.copysign(0.5 * self._gap[j], tau)
        self._delay_s = ph.device.compute_delay_us * 1e-6
        self._slot_s = ph.device.mux_slot_us * 1e-6
        self._pending: list[tuple[float, list[float]]] = []
        self._applied: list[float] = [0.0] * N_MOTORS
        cell = ph.cell
        self._cell_ideal = cell.ideal
        self._m_e_kg = (scene.tool.mass_g + cell.outboard_mass_g) * 1e-3 if cell.inertia else 0.0
        self._cell_live = not cell.ideal or self._m_e_kg > 0.0
        self._cell_w = 2.0 * math.pi * cell.natural_hz
        self._cell_zeta = cell.damping_ratio
        self._cell_phi = (0.0, 0.0, 0.0, 0.0)
        self._cell_state = [0.0] * 6
        self._tool_v = (0.0, 0.0, 0.0)
        self._sensed = (0.0, 0.0, 0.0)
        self._h_max = min(self.max_substep_s, self._stable_substep_s())
        self._dt_cached, self._n_h = math.nan, (1, 0.0)
        self._res = tuple(mc.counts_per_rad for mc in MOTORS)
        self._switch_lo = tuple(self.stops_rad(i)[0] + LIMIT_SWITCH_MARGIN_RAD for i in range(N_MOTORS))
        self._switch_hi = tuple(self.stops_rad(i)[1] - LIMIT_SWITCH_MARGIN_RAD for i in range(N_MOTORS))
        self.cells = LoadCells(rng.getrandbits(63))
        self._grip_n = 0.0
        self._grip_q = math.nan
        self._gripping = False
        self._update_grip(0.0)
        self._force = (0.0, 0.0, 0.0)
        self._cell_cache: tuple[int, ...] | None = None
        self._u: list[float] = [0.0] * N_MOTORS
        self._u_src: object = None
        self._held = (False, False)
        self._free = self.crank is None and not self.surfaces
        self._hk = (0.0,) * 7

    # --- stepping -----------------------------------------------------------------------
    def step(self, volts: Sequence[float] | Any, dt_s: float) -> None:
        """Advance the physics by ``dt_s`` with the motor voltages held (zero-order hold).

        A voltage set that differs from the previous one reaches motor i only
        ``compute_delay + i * mux_slot`` after the step starts (scene ``[device]``); until then
        the previous set drives it.

        Parameters
        ----------
        volts
            Six drive voltages in motor order (ndarray or sequence), V; clipped at +-12 V.
        dt_s
            Time to advance, s (> 0); split into equal substeps of at most ``max_substep_s``.

        Raises
        ------
        ValueError
            If ``volts`` is not six numbers, or one is NaN (+-inf clips like any overvoltage).
        """
        if dt_s <= 0.0:
            return
        if volts is not self._u_src:  # a tuple passed again (the board holds one) is checked once
            self._set_volts(volts)
        if dt_s != self._dt_cached:
            self._set_dt(dt_s)
        n, h = self._n_h
        t0 = self.time_s
        sub = self._substep if self._rigid else self._substep_drive
        if self._pending:
            for i in range(n):
                self._t = t0 + i * h
                sub(self._delayed_volts(self._t, h), h)
        else:
            u = self._u
            for i in range(n):
                self._t = t0 + i * h
                sub(u, h)
        self._steps += 1
        self.time_s = t0 + dt_s
        self._cell_cache = None
        if self.surfaces:
            self._contact_force_at_end()
        if self._cell_live:
            self._sense(dt_s)

    def _set_volts(self, volts: Sequence[float] | Any) -> None:
        """Clip and check a new set of voltages; remember a tuple so that it is not checked again."""
        u = list(volts) if type(volts) is tuple else volts.tolist() if hasattr(volts, "tolist") else list(volts)
        if len(u) != N_MOTORS:
            raise ValueError(f"step needs {N_MOTORS} voltages, got {u!r}")
        lim = VOLTAGE_LIMIT_V
        if not (max(u) <= lim and min(u) >= -lim):  # (max and min skip a NaN that is not first: it passes the clip)
            u = [lim if x > lim else (-lim if x < -lim else x) for x in u]  # +-inf clip; NaN passes both tests
        total = sum(u)
        if total != total:
            raise ValueError(f"step needs finite voltages, got {u!r}")
        self._u_src = volts if type(volts) is tuple else None  # immutable: safe to recognise by identity
        if self._delay_s > 0.0 or self._slot_s > 0.0:
            if u == self._u:
                return
            self._pending.append((self.time_s, u))  # reaches the motors later (_delayed_volts)
        self._u = u
        # a geared joint at rest whose drive is inside its friction band stays at rest (GearMotor.step)
        w, r = self.wrist, self.wristrot
        self._held = (w.fc >= abs(w.ku * u[WRIST]), r.fc >= abs(r.ku * u[WRISTROT]))

    def _delayed_volts(self, ta: float, h: float) -> list[float]:
        """Voltages over the substep ``[ta, ta + h]``: each motor's time average under the compute delay.

        Motor i switches to a pending set at ``t_set + delay + i * slot``; the average is exact for the
        velocity impulse of the substep.  Sets every motor has reached are dropped from the queue.
        """
        tb = ta + h
        applied = self._applied
        pend = self._pending
        d, slot = self._delay_s, self._slot_s
        if slot == 0.0 and len(pend) == 1:
            # The common case (one new set, every motor switching together): the loop below for it,
            # written per case with the same operations in the same order.
            t_set, cmd = pend[0]
            ts = t_set + d + 0 * slot
            if ts >= tb:
                out = applied[:]  # not reached in this substep
            elif ts > ta:
                a, b = ts - ta, tb - ts
                c0, c1, c2, c3, c4, c5 = applied  # N_MOTORS, written out
                n0, n1, n2, n3, n4, n5 = cmd
                out = [
                    (0.0 + c0 * a + n0 * b) / h, (0.0 + c1 * a + n1 * b) / h, (0.0 + c2 * a + n2 * b) / h,
                    (0.0 + c3 * a + n3 * b) / h, (0.0 + c4 * a + n4 * b) / h, (0.0 + c5 * a + n5 * b) / h,
                ]
                applied[:] = cmd
            else:
                out = list(cmd)
                applied[:] = cmd
            if t_set + (d + (N_MOTORS - 1) * slot) < tb:
                pend.pop(0)
            self._held = (False, False)
            return out
        out = delayed_volts_general(applied, pend, d, slot, ta, h)
        last = d + (N_MOTORS - 1) * slot
        while pend and pend[0][0] + last < tb:
            pend.pop(0)
        self._held = (False, False)  # voltages change inside this step: no shortcut for the geared joints
        return out

    def _set_dt(self, dt_s: float) -> None:
        """Substep count and length for a caller step, and the substep constants that depend on them."""
        n = max(1, math.ceil(dt_s / self._h_max - 1e-9))
        h = dt_s / n
        self._dt_cached, self._n_h = dt_s, (n, h)
        jr, b, fc = self._jr, self._b, self._fc
        hb = 0.5 * h
        arm = self.arm
        # (M + h/2 B) of step 1: the shoulder and elbow diagonal are constant in absolute angles
        self._hk = (
            hb,
            arm.a1 + jr[1] + hb * b[1],
            arm.a2 + jr[0] + hb * b[0],
            hb * b[2],
            fc[0] * h,
            fc[1] * h,
            fc[2] * h,
        )
        # motor side of a compliant drive: rotor plus half-step damping, and its friction impulse
        self._jm = tuple(jr[i] + hb * self._bm[i] for i in range(3))
        self._fch = (fc[0] * h, fc[1] * h, fc[2] * h)
        if self._cell_live:
            self._cell_phi = _oscillator_zoh(self._cell_w, self._cell_zeta, dt_s)

    def _friction(self, w1: float, w0: float, inertia: float, level_h: float) -> float:
        """Gear-train friction on an end-of-step speed: breakaway from rest above the static level."""
        if w0 == 0.0:
            lim = level_h * self._static
            if -lim <= inertia * w1 <= lim:
                return 0.0
        if -level_h <= inertia * w1 <= level_h:
            return 0.0
        return w1 - math.copysign(level_h, w1) / inertia

    def _substep(self, u: list[float], h: float) -> None:
        q, v = self._q, self._v
        qe, qs, qw = q
        ve, vs, vw = v
        sin, cos = math.sin, math.cos
        s1, c1, s2, c2 = sin(qs), cos(qs), sin(qe), cos(qe)
        sp, cp = sin(qw), cos(qw)
        _, d12, _, iz, h1, h2, hp = self.arm.terms(s1, c1, s2, c2, vs, ve, vw)
        jr, b, ku = self._jr, self._b, self._ku
        hb, m11, m22, hbw, ie, is_, iw = self._hk  # m11 shoulder (phi1), m22 elbow (phi2)
        mp = iz + jr[2] + hbw
        det = m11 * m22 - d12 * d12
        t1 = ku[1] * u[SHOULDER] - b[1] * vs - h1  # drive - damping - (C + G), N m
        t2 = ku[0] * u[ELBOW] - b[0] * ve - h2
        tp = ku[2] * u[WAIST] - b[2] * vw - hp
        text = (0.0, 0.0, 0.0)
        if self._free:  # no crank, no surface: no external force, no Jacobian needed
            ns = vs + h * (m22 * t1 - d12 * t2) / det
            ne = ve + h * (m11 * t2 - d12 * t1) / det
            nw = vw + h * tp / mp
            self._force = _NO_FORCE
        else:
            ns, ne, nw, text = self._world(s1, c1, s2, c2, sp, cp, vs, ve, vw, t1, t2, tp, m11, m22, d12, det, mp, h)
        if self._plain_friction:
            # joint Coulomb friction: motor.coulomb_step written out (stick inside the impulse band, else slip)
            if -ie <= m22 * ne <= ie:
                ne = 0.0
            else:
                ne -= math.copysign(ie, ne) / m22
            if -is_ <= m11 * ns <= is_:
                ns = 0.0
            else:
                ns -= math.copysign(is_, ns) / m11
            if -iw <= mp * nw <= iw:
                nw = 0.0
            else:
                nw -= math.copysign(iw, nw) / mp
        else:  # the joint's load through the gears: gravity, Coriolis and the contact torque
            ld = self._load * h
            ne = self._friction(ne, ve, m22, ie + ld * abs(h2 - text[1]))
            ns = self._friction(ns, vs, m11, is_ + ld * abs(h1 - text[0]))
            nw = self._friction(nw, vw, mp, iw + ld * abs(hp - text[2]))
        self._finish_arm(qe, qs, qw, ve + ne, vs + ns, vw + nw, ne, ns, nw, hb, u, h)

    def _substep_drive(self, u: list[float], h: float) -> None:
        """One substep with a compliant, backlashed drive: motor side and link side apart.

        Motor side (joint units): ``N^2 Jm w' = K_u u - B w - tau_g - friction``; link side:
        ``M(q) q'' = tau_g - C - G + J^T f``; ``tau_g`` the gear torque (two-sided unilateral spring
        with gap = backlash, trapezoidal and implicit per joint through ``1/Jm + (M^-1)_ii``).
        """
        q, v, qm, wm = self._q, self._v, self._qm, self._wm
        qe, qs, qw = q
        ve, vs, vw = v
        sin, cos = math.sin, math.cos
        s1, c1, s2, c2 = sin(qs), cos(qs), sin(qe), cos(qe)
        sp, cp = sin(qw), cos(qw)
        m11, d12, m22, iz, h1, h2, hp = self.arm.terms(s1, c1, s2, c2, vs, ve, vw)
        b, bv, ku = self._bm, self._bv, self._ku
        hb = 0.5 * h
        jme, jms, jmw = self._jm
        # link side: the joint's viscous (bearing) friction, trapezoidal like the motor's damping
        m11 += hb * bv[1]
        m22 += hb * bv[0]
        mp = iz + hb * bv[2]
        det = m11 * m22 - d12 * d12
        wme, wms, wmw = wm
        # motor speeds and link speeds without the gear torque
        pe = wme + h * (ku[0] * u[ELBOW] - b[0] * wme) / jme
        ps = wms + h * (ku[1] * u[SHOULDER] - b[1] * wms) / jms
        pw = wmw + h * (ku[2] * u[WAIST] - b[2] * wmw) / jmw
        t1, t2, tp = -h1 - bv[1] * vs, -h2 - bv[0] * ve, -hp - bv[2] * vw
        ls = vs + h * (m22 * t1 - d12 * t2) / det
        le = ve + h * (m11 * t2 - d12 * t1) / det
        lw = vw + h * tp / mp
        gap, kg, cg = self._gap, self._kg, self._cg
        ge_mob, gs_mob = 1.0 / jme + m11 / det, 1.0 / jms + m22 / det
        ge = _gear(qm[0] - qe, wme - ve, pe - le, gap[0], kg[0], cg[0], h, ge_mob)
        gs = _gear(qm[1] - qs, wms - vs, ps - ls, gap[1], kg[1], cg[1], h, gs_mob)
        if ge != 0.0 and gs != 0.0:  # both meshes engaged: solve them together through the coupling D12
            # _gear_pair written out: (I + A h G) tau = r with G the 2x2 mobility, A = diag(k h/4 + c/2)
            ae = 0.25 * kg[0] * h + 0.5 * cg[0]
            as_ = 0.25 * kg[1] * h + 0.5 * cg[1]
            he, hs = 0.5 * gap[0], 0.5 * gap[1]
            re = kg[0] * (qm[0] - qe - (he if ge > 0.0 else -he)) + ae * (wme - ve + pe - le)
            rs = kg[1] * (qm[1] - qs - (hs if gs > 0.0 else -hs)) + as_ * (wms - vs + ps - ls)
            g12 = -d12 / det
            a11, a12 = 1.0 + ae * h * ge_mob, ae * h * g12
            a21, a22 = as_ * h * g12, 1.0 + as_ * h * gs_mob
            dd = a11 * a22 - a12 * a21
            xe = (a22 * re - a12 * rs) / dd
            xs = (a11 * rs - a21 * re) / dd
            if not ((he > 0.0 and xe * ge <= 0.0) or (hs > 0.0 and xs * gs <= 0.0)):
                ge, gs = xe, xs  # else a flank separates: keep the one-at-a-time answer
        gw = _gear(qm[2] - qw, wmw - vw, pw - lw, gap[2], kg[2], cg[2], h, 1.0 / jmw + 1.0 / mp)
        pe -= h * ge / jme
        ps -= h * gs / jms
        pw -= h * gw / jmw
        ns = ls + h * (m22 * gs - d12 * ge) / det
        ne = le + h * (m11 * ge - d12 * gs) / det
        nw = lw + h * gw / mp
        if self._free:
            self._force = _NO_FORCE
        else:
            ns, ne, nw, _ = self._world(
                s1, c1, s2, c2, sp, cp, vs, ve, vw, 0.0, 0.0, 0.0, m11, m22, d12, det, mp, h, (ns, ne, nw)
            )
        # gear-train friction on the motor side, growing with the torque the gears carry
        fh, ld, st = self._fch, self._load * h, self._static
        lim = fh[0] + ld * (ge if ge > 0.0 else -ge)  # _friction written out, per joint
        p = jme * pe
        if ((-lim * st <= p <= lim * st) if wme == 0.0 else (-lim <= p <= lim)) or -lim <= p <= lim:
            pe = 0.0
        else:
            pe -= (lim if pe > 0.0 else -lim) / jme
        lim = fh[1] + ld * (gs if gs > 0.0 else -gs)
        p = jms * ps
        if ((-lim * st <= p <= lim * st) if wms == 0.0 else (-lim <= p <= lim)) or -lim <= p <= lim:
            ps = 0.0
        else:
            ps -= (lim if ps > 0.0 else -lim) / jms
        lim = fh[2] + ld * (gw if gw > 0.0 else -gw)
        p = jmw * pw
        if ((-lim * st <= p <= lim * st) if wmw == 0.0 else (-lim <= p <= lim)) or -lim <= p <= lim:
            pw = 0.0
        else:
            pw -= (lim if pw > 0.0 else -lim) / jmw
        qm[0] += hb * (wme + pe)
        qm[1] += hb * (wms + ps)
        qm[2] += hb * (wmw + pw)
        wm[0], wm[1], wm[2] = pe, ps, pw
        self._finish_arm(qe, qs, qw, ve + ne, vs + ns, vw + nw, ne, ns, nw, hb, u, h)

    def _finish_arm(
        self, qe: float, qs: float, qw: float, de: float, ds: float, dw: float,
        ne: float, ns: float, nw: float, hb: float, u: list[float], h: float,
    ) -> None:
        """End of an arm substep (both drives): trapezoidal position update with the velocity sums
        ``d = v_old + v_new``, the hard travel stops (position clamped, velocity into the stop zeroed),
        the state stored, then the simple geared joints."""
        qe += hb * de
        qs += hb * ds
        qw += hb * dw
        lo, hi = self._lo, self._hi
        if qe > hi[0]:
            qe, ne = hi[0], min(ne, 0.0)
        elif qe < lo[0]:
            qe, ne = lo[0], max(ne, 0.0)
        if qs > hi[1]:
            qs, ns = hi[1], min(ns, 0.0)
        elif qs < lo[1]:
            qs, ns = lo[1], max(ns, 0.0)
        if qw > hi[2]:
            qw, nw = hi[2], min(nw, 0.0)
        elif qw < lo[2]:
            qw, nw = lo[2], max(nw, 0.0)
        q, v = self._q, self._v
        q[0], q[1], q[2] = qe, qs, qw
        v[0], v[1], v[2] = ne, ns, nw
        self._simple_joints(u, h)

    def _simple_joints(self, u: list[float], h: float) -> None:
        # the simple geared joints; one at rest inside its friction band is skipped (GearMotor.step's own test)
        held_w, held_r = self._held
        if not held_w or self.wrist.v != 0.0:
            self.wrist.step(u[WRIST], 0.0, h)
        if not held_r or self.wristrot.v != 0.0:
            self.wristrot.step(u[WRISTROT], 0.0, h)
        g = self.gripper
        if self._width > 0.0:
            g.step(u[GRIPPER], -self._grip_n * JAW_LEAD_M_PER_RAD, h)
            if g.v != 0.0 or g.q != self._grip_q:
                self._update_grip(h)
        else:
            g.step(u[GRIPPER], 0.0, h)

    def _world(
        self,
        s1: float,
        c1: float,
        s2: float,
        c2: float,
        sp: float,
        cp: float,
        vs: float,
        ve: float,
        vw: float,
        t1: float,
        t2: float,
        tp: float,
        m11: float,
        m22: float,
        d12: float,
        det: float,
        mp: float,
        h: float,
        pred: tuple[float, float, float] | None = None,
    ) -> tuple[float, float, float, tuple[float, float, float]]:
        """Steps 1 to 3 with the world in it: crank, then contact and surface friction.

        Returns the end-of-step speeds (shoulder, elbow, waist) and the external joint torque
        ``J^T f`` (shoulder, elbow, waist) of the forces found.  ``pred`` are speeds already
        advanced without the world (compliant drive); otherwise ``t1 t2 tp`` are the joint torques
        to advance with.
        """  # fmt: skip
        d = LINK_M
        r = d * (s1 + s2)
        hb = 0.5 * h
        # Jacobian columns of the tool point: shoulder, elbow, waist
        j1x, j1y, j1z = d * c1 * cp, d * c1 * sp, -d * s1
        j2x, j2y, j2z = d * c2 * cp, d * c2 * sp, -d * s2
        jwx, jwy = -r * sp, r * cp
        # explicit external forces: the crank (moderately stiff, stable explicitly)
        fx = fy = fz = 0.0
        crank, surfaces = self.crank, self.surfaces
        if crank is not None:
            px, py, pz = r * cp, r * sp, SHOULDER_HEIGHT_M + d * (c1 + c2) - TOOL_LENGTH_M
            tvx = j1x * vs + j2x * ve + jwx * vw
            tvy = j1y * vs + j2y * ve + jwy * vw
            fx, fy = crank.step(px, py, pz, tvx, tvy, h)
            t1 = t1 + j1x * fx + j1y * fy  # J^T f, summed in this order (no regrouping)
            t2 = t2 + j2x * fx + j2y * fy
            tp = tp + jwx * fx + jwy * fy
        if pred is None:
            ns = vs + h * (m22 * t1 - d12 * t2) / det
            ne = ve + h * (m11 * t2 - d12 * t1) / det
            nw = vw + h * tp / mp
        else:
            ns = pred[0] + h * (m22 * t1 - d12 * t2) / det
            ne = pred[1] + h * (m11 * t2 - d12 * t1) / det
            nw = pred[2] + h * tp / mp
        if surfaces:
            px, py, pz = r * cp, r * sp, SHOULDER_HEIGHT_M + d * (c1 + c2) - TOOL_LENGTH_M
            t = self._t
            pen = self._pen
            for surf in surfaces:
                pr = surf.probe(px, py, pz, t)
                if pr is None:
                    surf.pen_x = 0.0
                    continue
                nx, ny, nz, dist, svx, svy, svz = pr
                jn1 = nx * j1x + ny * j1y + nz * j1z
                jn2 = nx * j2x + ny * j2y + nz * j2z
                jnw = nx * jwx + ny * jwy
                sv = nx * svx + ny * svy + nz * svz
                s0 = jn1 * vs + jn2 * ve + jnw * vw - sv
                sst = jn1 * ns + jn2 * ne + jnw * nw - sv
                if dist > 0.0 and dist + hb * (s0 + sst) > 0.0:
                    surf.pen_x = 0.0
                    continue  # apart at both ends of the step
                w1 = (m22 * jn1 - d12 * jn2) / det
                w2 = (m11 * jn2 - d12 * jn1) / det
                ww = jnw / mp
                wn = jn1 * w1 + jn2 * w2 + jnw * ww
                k = surf.stiffness
                a = 0.25 * k * h + 0.5 * surf.damping
                if pen is None:
                    fn = (-k * dist - a * (s0 + sst)) / (1.0 + a * h * wn)
                else:  # pen tip (kp, cp) in series with the surface (k, c): trapezoidal, massless node
                    kp, cpen = pen
                    x0 = surf.pen_x
                    stiff = kp + k
                    qq = stiff * hb + cpen + surf.damping
                    rr = kp * hb + cpen
                    a1 = rr * a / qq
                    a0 = kp * x0 + rr * (-k * dist - a * s0 - stiff * x0) / qq
                    fn = (a0 - a1 * sst) / (1.0 + a1 * h * wn)
                    if fn > 0.0:
                        w_end = -sst - h * wn * fn  # penetration rate at the end of the step
                        surf.pen_x = x0 + h * (-k * dist + a * (-s0 + w_end) - stiff * x0) / qq
                    else:
                        surf.pen_x = 0.0
                if fn <= 0.0:
                    continue
                ns += h * fn * w1
                ne += h * fn * w2
                nw += h * fn * ww
                fx += fn * nx
                fy += fn * ny
                fz += fn * nz
                mu = surf.friction
                if mu > 0.0:
                    ux = j1x * ns + j2x * ne + jwx * nw - svx
                    uy = j1y * ns + j2y * ne + jwy * nw - svy
                    uz = j1z * ns + j2z * ne - svz
                    un = ux * nx + uy * ny + uz * nz
                    ux, uy, uz = ux - un * nx, uy - un * ny, uz - un * nz
                    speed = math.sqrt(ux * ux + uy * uy + uz * uz)
                    if speed > 1e-12:
                        tx, ty, tz = ux / speed, uy / speed, uz / speed
                        jt1 = tx * j1x + ty * j1y + tz * j1z
                        jt2 = tx * j2x + ty * j2y + tz * j2z
                        jtw = tx * jwx + ty * jwy
                        v1 = (m22 * jt1 - d12 * jt2) / det
                        v2 = (m11 * jt2 - d12 * jt1) / det
                        vw_ = jtw / mp
                        wt = jt1 * v1 + jt2 * v2 + jtw * vw_
                        lam = speed / wt if wt > 0.0 else 0.0
                        cap = mu * fn * h
                        if lam > cap:
                            lam = cap
                        ns -= lam * v1
                        ne -= lam * v2
                        nw -= lam * vw_
                        ft = lam / h
                        fx -= ft * tx
                        fy -= ft * ty
                        fz -= ft * tz
        self._force = (fx, fy, fz)
        if self._plain_friction:
            return ns, ne, nw, _NO_FORCE
        return ns, ne, nw, (j1x * fx + j1y * fy + j1z * fz, j2x * fx + j2y * fy + j2z * fz, jwx * fx + jwy * fy)

    def _tool_state(self) -> tuple[float, float, float, float, float, float]:
        """Tool point (m) and its velocity (m/s), base frame, at the current state: ``(x, y, z, vx, vy, vz)``."""
        qe, qs, qw = self._q
        ve, vs, vw = self._v
        d = LINK_M
        s1, c1, s2, c2 = math.sin(qs), math.cos(qs), math.sin(qe), math.cos(qe)
        sp, cp = math.sin(qw), math.cos(qw)
        r = d * (s1 + s2)
        vr = d * (c1 * vs + c2 * ve)
        return (r * cp, r * sp, SHOULDER_HEIGHT_M + d * (c1 + c2) - TOOL_LENGTH_M,
                vr * cp - r * sp * vw, vr * sp + r * cp * vw, -d * (s1 * vs + s2 * ve))

    def _contact_force_at_end(self) -> None:
        """The surfaces' normal force at the end of the step: what a cell sampled at that instant reads.

        A substep's contact force is its trapezoidal mean (the impulse over ``h``): right for the
        dynamics, but as a reading it is the force of the substep's middle, half a substep before the
        sample, a ``h / 2`` delay in the force channel of the loop (at h = 1 ms it moved the
        stiff-surface boundary from the exact analysis's mu = 450 at no latency to ~300, its 0.5 ms
        value).  Each touching surface's normal component is replaced by the spring-damper force of
        the end state (the pen tip's massless node included); its tangential friction is scaled
        with it (Coulomb: proportional to the normal force when sliding).  Exact for one surface at
        a time, the case of every shipped scene.  The crank's force (explicit, start of the
        substep) is left as it is.
        """
        px, py, pz, tvx, tvy, tvz = self._tool_state()
        fx, fy, fz = self._force
        pen = self._pen
        for surf in self.surfaces:
            pr = surf.probe(px, py, pz, self.time_s)
            if pr is None:
                continue
            nx, ny, nz, dist, svx, svy, svz = pr
            rate = nx * (tvx - svx) + ny * (tvy - svy) + nz * (tvz - svz)  # d(dist)/dt
            k, c = surf.stiffness, surf.damping
            if pen is None:
                fn = -k * dist - c * rate if dist < 0.0 else 0.0
            else:
                kp, cpen = pen
                x1 = surf.pen_x
                if x1 == 0.0 and dist >= 0.0:
                    fn = 0.0
                elif cpen + c > 0.0:
                    fn = kp * x1 + cpen * (-k * dist - c * rate - (kp + k) * x1) / (cpen + c)
                else:
                    fn = -kp * k / (kp + k) * dist
            fn = max(fn, 0.0)
            mid = fx * nx + fy * ny + fz * nz
            if mid <= 0.0 and fn == 0.0:
                continue
            scale = fn / mid if mid > 0.0 else 0.0
            tx, ty, tz = fx - mid * nx, fy - mid * ny, fz - mid * nz
            fx, fy, fz = fn * nx + scale * tx, fn * ny + scale * ty, fn * nz + scale * tz
        self._force = (fx, fy, fz)

    def _sense(self, dt_s: float) -> None:
        """The force the cells sense: contact force minus the held mass's ``m_E a`` (eq. 2-2), through
        the cells' flexure mode (exact discretisation over the step; input held over the step)."""
        vt = self._tool_state()[3:]
        pv = self._tool_v
        self._tool_v = vt
        fx, fy, fz = self._force
        m = self._m_e_kg
        if m > 0.0:
            inv = m / dt_s
            fx -= inv * (vt[0] - pv[0])
            fy -= inv * (vt[1] - pv[1])
            fz -= inv * (vt[2] - pv[2])
        if self._cell_ideal:
            self._sensed = (fx, fy, fz)
            return
        p11, p12, p21, p22 = self._cell_phi
        st = self._cell_state
        y0, d0, y1, d1, y2, d2 = st
        if d0 != 0.0 or y0 != fx:
            e = y0 - fx
            y0, d0 = fx + p11 * e + p12 * d0, p21 * e + p22 * d0
            if -1e-9 < y0 - fx < 1e-9 and -1e-6 < d0 < 1e-6:
                y0, d0 = fx, 0.0  # settled: exactly the input, so a steady reading stays steady
        if d1 != 0.0 or y1 != fy:
            e = y1 - fy
            y1, d1 = fy + p11 * e + p12 * d1, p21 * e + p22 * d1
            if -1e-9 < y1 - fy < 1e-9 and -1e-6 < d1 < 1e-6:
                y1, d1 = fy, 0.0
        if d2 != 0.0 or y2 != fz:
            e = y2 - fz
            y2, d2 = fz + p11 * e + p12 * d2, p21 * e + p22 * d2
            if -1e-9 < y2 - fz < 1e-9 and -1e-6 < d2 < 1e-6:
                y2, d2 = fz, 0.0
        self._cell_state = [y0, d0, y1, d1, y2, d2]
        self._sensed = (y0, y1, y2)

    def _stable_substep_s(self) -> float:
        """Substep that keeps the stiffest contact mode at ``omega h <= OMEGA_H_MAX``.

        The lightest the arm can appear at the tool is its smallest joint inertia over the
        largest squared lever arm (2 d: arm stretched): the reflected rotor with a rigid drive,
        the link alone with a compliant one.  The contact mode of a spring ``k`` (the surface in
        series with the pen tip, if the pen is not rigid) against it has ``omega = sqrt(k / m)``.
        For a rigid drive and the scenes' 1e5 N/m that allows 1.5 ms, so a 1 ms caller step is
        one substep; stiffer user scenes get more.
        """
        ks = [s.stiffness for s in self.surfaces]
        if self._pen is not None:
            kp = self._pen[0]
            ks = [kp * k / (kp + k) for k in ks]
        k = max([*ks, self.scene.crank.stiffness_n_m if self.scene.crank else 0.0])
        if k <= 0.0:
            return self.max_substep_s
        if self._rigid:
            m_min = min(self._jr[i] for i in range(3)) / (2.0 * LINK_M) ** 2
        else:
            m_min = min(self.arm.a1, self.arm.a2) / (2.0 * LINK_M) ** 2
        return OMEGA_H_MAX / math.sqrt(k / m_min)

    def _update_grip(self, h: float) -> None:
        """Squeeze force of the gripped object from the jaw gap; a new grip redraws the misalignment."""
        if self._width <= 0.0:
            return
        g = self.gripper
        self._grip_q = g.q
        squeeze = self._width - (self._gap0 - JAW_LEAD_M_PER_RAD * g.q)
        force = GRIP_STIFFNESS_N_M * squeeze + GRIP_DAMPING_N_S_M * JAW_LEAD_M_PER_RAD * g.v if squeeze > 0.0 else 0.0
        force = max(force, 0.0)
        if force > 0.0 and not self._gripping:
            self.cells.new_grip()
        self._gripping = force > 0.0
        self._grip_n = force

    # --- sensors --------------------------------------------------------------------------
    def joint_angles_rad(self) -> tuple[float, ...]:
        """True joint angles in motor order (elbow phi2, shoulder phi1, waist psi, wrist, wristrot, gripper)."""
        return (self._q[0], self._q[1], self._q[2], self.wrist.q, self.wristrot.q, self.gripper.q)

    def motor_angles_rad(self) -> tuple[float, ...]:
        """Motor-side angles in joint units (what the encoders count), motor order; the link's with a rigid drive."""
        m = self._qm if not self._rigid else self._q
        return (m[0], m[1], m[2], self.wrist.q, self.wristrot.q, self.gripper.q)

    def sensed_force_xyz_n(self) -> tuple[float, float, float]:
        """The tool force the load cells sense, base frame, N: the contact force through the cells' mode,
        minus the held mass's inertia (eq. 2-2); the contact force itself with ideal cells."""
        return self._sensed if self._cell_live else self._force

    def joint_speeds_rad_s(self) -> tuple[float, ...]:
        """True joint speeds in motor order, rad/s."""
        return (self._v[0], self._v[1], self._v[2], self.wrist.v, self.wristrot.v, self.gripper.v)

    def encoder_counts(self) -> tuple[int, ...]:
        """Integer quadrature counts per motor (count 0 = angle 0), DESIGN §1.

        Each count is :func:`~.motor.encoder_count` of the true angle (nearest integer),
        written out here because the device reads it every period.
        """
        q, r, fl = self._qm if not self._rigid else self._q, self._res, math.floor
        return (
            fl(q[0] * r[0] + 0.5), fl(q[1] * r[1] + 0.5), fl(q[2] * r[2] + 0.5),
            fl(self.wrist.q * r[3] + 0.5), fl(self.wristrot.q * r[4] + 0.5), fl(self.gripper.q * r[5] + 0.5),
        )  # fmt: skip

    def limit_bits(self) -> int:
        """Limit switches: bit ``2i`` = motor i at its lower limit, ``2i+1`` at its upper.

        A switch closes :data:`~.constants.LIMIT_SWITCH_MARGIN_RAD` before its hard end stop.
        """
        lo, hi = self._switch_lo, self._switch_hi
        q = self._q
        w, wr, g = self.wrist.q, self.wristrot.q, self.gripper.q
        if (
            lo[0] < q[0] < hi[0]
            and lo[1] < q[1] < hi[1]
            and lo[2] < q[2] < hi[2]
            and lo[3] < w < hi[3]
            and lo[4] < wr < hi[4]
            and lo[5] < g < hi[5]
        ):
            return 0  # the common case: no switch closed
        bits = 0
        for i, angle in enumerate((q[0], q[1], q[2], w, wr, g)):
            if angle <= lo[i]:
                bits |= 1 << (2 * i)
            elif angle >= hi[i]:
                bits |= 2 << (2 * i)
        return bits

    def stops_rad(self, motor: int) -> tuple[float, float]:
        """Hard end stops of one motor (the gripper's follow from the jaw gap and the gripped object).

        Parameters
        ----------
        motor
            Motor index, DESIGN §1 order.

        Returns
        -------
        tuple of float
            ``(lower_rad, upper_rad)``.
        """
        if motor < 3:
            return self._lo[motor], self._hi[motor]
        j = self._simple[motor - 3]
        return j.lo, j.hi

    def tool_point_m(self) -> tuple[float, float, float]:
        """True tool point (pen tip) ``(x, y, z)``, m."""
        qe, qs, qw = self._q
        r = LINK_M * (math.sin(qs) + math.sin(qe))
        z = SHOULDER_HEIGHT_M + LINK_M * (math.cos(qs) + math.cos(qe)) - TOOL_LENGTH_M
        return r * math.cos(qw), r * math.sin(qw), z

    def tool_force_xyz_n(self) -> tuple[float, float, float]:
        """True contact force the environment exerts on the tool, base frame, N (last substep)."""
        return self._force

    def tool_force_n(self) -> tuple[float, float, float]:
        """True contact force in the task frame, for records (DESIGN §1 sign convention).

        Returns
        -------
        tuple of float
            ``(f_r_n, f_z_n, tau_psi_nm)``: radial and vertical force in N, and the torque
            about the waist axis ``f_t r`` in N m.
        """
        fx, fy, fz = self._force
        qe, qs, qw = self._q
        cp, sp = math.cos(qw), math.sin(qw)
        r = LINK_M * (math.sin(qs) + math.sin(qe))
        return fx * cp + fy * sp, fz, (-fx * sp + fy * cp) * r

    def grip_force_n(self) -> float:
        """Squeeze of the gripped object, N."""
        return self._grip_n

    def cell_raw(self) -> tuple[int, ...]:
        """Raw i16 load-cell counts ``Lz Lx Ly Rz Rx Ry`` (one noise sample per step, cached)."""
        if self._cell_cache is None:
            fx, fy, fz = self._sensed if self._cell_live else self._force
            a = self._q[2] + self.wristrot.q  # gripper x axis direction in the xy plane
            ca, sa = math.cos(a), math.sin(a)
            self._cell_cache = self.cells.raw(fz, fx * ca + fy * sa, -fx * sa + fy * ca, self._grip_n, self._weight_g)
        return self._cell_cache

    def cell_saturated_bits(self) -> int:
        """Bit i set where channel i clipped in the latest :meth:`cell_raw` sample."""
        return self.cells.saturated_bits

    def motor_table(self) -> tuple[MotorInfo, ...]:
        """Motors as INFO reports them: name and counts per radian (milli)."""
        return tuple(MotorInfo(m.name, round(m.counts_per_rad * 1000)) for m in MOTORS)

    def cell_table(self) -> tuple[CellInfo, ...]:
        """Load-cell channels as INFO reports them: name, counts per gram (milli), range in g."""
        return tuple(
            CellInfo(n, round(c * 1000), round(r))
            for n, c, r in zip(CELL_CHANNELS, CELL_COUNTS_PER_G, CELL_RANGE_G, strict=True)
        )

    def truth(self) -> dict[str, Any]:
        """The seeded hidden facts of this run (surface offsets, crank radius), for records and tests."""
        out: dict[str, Any] = {"seed": self.seed}
        for s in self.surfaces:
            out[f"{s.name}.point_m"] = s.q0
        if self.crank is not None:
            out["crank.radius_m"] = self.crank.radius
        return out
