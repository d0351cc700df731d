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

Simplifications, stated: armature inductance is neglected (L/R ~ 1 ms against tau = 0.1 s);
static and sliding friction are equal; the wrist holds the tool vertical whatever the wrist
motor does (DESIGN §1), so wrist, wrist rotate and gripper are geared motors only (wrist rotate
turns the load cells' frame, the gripper squeezes the held object); the tool is rigid; contact
and friction impulses are resolved in one sequential pass per substep (joint friction uses each
joint's own inertia, the shoulder-elbow coupling D12 being 1.5 % of it); only absolute end
stops exist (the forearm could be driven through the upper arm: no real program does that).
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
        u = self._u
        for i in range(n):
            self._t = t0 + i * h
            self._substep(u, h)
        self._steps += 1
        self.time_s = t0 + dt_s
        self._cell_cache = None

    def _set_volts(self, volts: Sequence[float] | Any) -> None:
        """Clip and check a new set of voltages; remember a tuple so that it is not checked again."""
        u = volts.tolist() if hasattr(volts, "tolist") else list(volts)
        if len(u) != N_MOTORS:
            raise ValueError(f"step needs {N_MOTORS} voltages, got {u!r}")
        lim = VOLTAGE_LIMIT_V
        u = [lim if x > lim else (-lim if x < -lim else x) for x in u]  # +-inf clip; NaN passes both tests
        total = sum(u)
        if total != total:
            raise ValueError(f"step needs finite voltages, got {u!r}")
        self._u = u
        self._u_src = volts if type(volts) is tuple else None  # immutable: safe to recognise by identity
        # a geared joint at rest whose drive is inside its friction band stays at rest (GearMotor.step)
        w, r = self.wrist, self.wristrot
        self._held = (w.fc >= abs(w.ku * u[WRIST]), r.fc >= abs(r.ku * u[WRISTROT]))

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
        if self._free:  # no crank, no surface: no external force, no Jacobian needed
            ns = vs + h * (m22 * t1 - d12 * t2) / det
            ne = ve + h * (m11 * t2 - d12 * t1) / det
            nw = vw + h * tp / mp
            self._force = _NO_FORCE
        else:
            # steps 1 to 3 with the world in it: crank, then contact and surface friction
            d = LINK_M
            r = d * (s1 + s2)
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
            ns = vs + h * (m22 * t1 - d12 * t2) / det
            ne = ve + h * (m11 * t2 - d12 * t1) / det
            nw = vw + h * tp / mp
            if surfaces:
                px, py, pz = r * cp, r * sp, SHOULDER_HEIGHT_M + d * (c1 + c2) - TOOL_LENGTH_M
                t = self._t
                for surf in surfaces:
                    pr = surf.probe(px, py, pz, t)
                    if pr is None:
                        continue
                    nx, ny, nz, dist, svx, svy, svz = pr
                    jn1 = nx * j1x + ny * j1y + nz * j1z
                    jn2 = nx * j2x + ny * j2y + nz * j2z
                    jnw = nx * jwx + ny * jwy
                    sv = nx * svx + ny * svy + nz * svz
                    s0 = jn1 * vs + jn2 * ve + jnw * vw - sv
                    sst = jn1 * ns + jn2 * ne + jnw * nw - sv
                    if dist > 0.0 and dist + hb * (s0 + sst) > 0.0:
                        continue  # apart at both ends of the step
                    w1 = (m22 * jn1 - d12 * jn2) / det
                    w2 = (m11 * jn2 - d12 * jn1) / det
                    ww = jnw / mp
                    wn = jn1 * w1 + jn2 * w2 + jnw * ww
                    k = surf.stiffness
                    a = 0.25 * k * h + 0.5 * surf.damping
                    fn = (-k * dist - a * (s0 + sst)) / (1.0 + a * h * wn)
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
        qe += hb * (ve + ne)
        qs += hb * (vs + ns)
        qw += hb * (vw + nw)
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
        q[0], q[1], q[2] = qe, qs, qw
        v[0], v[1], v[2] = ne, ns, nw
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

    def _stable_substep_s(self) -> float:
        """Substep that keeps the stiffest contact mode at ``omega h <= OMEGA_H_MAX``.

        The lightest the arm can appear at the tool is its smallest joint inertia over the
        largest squared lever arm (2 d: arm stretched); the contact mode of a spring ``k``
        against it has ``omega = sqrt(k / m)``.  For the scenes' 1e5 N/m that allows 1.5 ms,
        so a 1 ms caller step is one substep; stiffer user scenes get more.
        """
        k = max([s.stiffness for s in self.surfaces] + [self.scene.crank.stiffness_n_m if self.scene.crank else 0.0])
        if k <= 0.0:
            return self.max_substep_s
        m_min = min(self._jr[i] for i in range(3)) / (2.0 * LINK_M) ** 2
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

    def joint_speeds_rad_s(self) -> tuple[float, ...]:
        """True joint speeds in motor order, rad/s."""
        return (self._v[0], self._v[1], self._v[2], self.wrist.v, self.wristrot.v, self.gripper.v)

    def encoder_counts(self) -> tuple[int, ...]:
        """Integer quadrature counts per motor (count 0 = angle 0), DESIGN §1.

        Each count is :func:`~.motor.encoder_count` of the true angle (nearest integer),
        written out here because the device reads it every period.
        """
        q, r, fl = self._q, self._res, math.floor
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
            fx, fy, fz = self._force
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
