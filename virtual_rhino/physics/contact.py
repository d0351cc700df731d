"""Surfaces and mechanisms the tool point touches: planes (table, pad, frame, wall) and a crank.

A :class:`Surface` is a scene plane made concrete for one seed: the true position is the
nominal one plus a seeded offset along the normal, and its pose may change in time (a pad
slipped under the paper, a space frame that heaves and tilts).  :meth:`Surface.probe`
answers, for a tool point and a time, the outward normal, the signed distance and the
surface velocity at the contact; the plant turns that into a spring-damper normal force
and Coulomb friction (see :mod:`.plant` for the implicit treatment).

The :class:`Crank` is a one-degree-of-freedom mechanism: a handle on a vertical axis whose
socket holds the pen tip through a stiff spring-damper while the tip is inside it.  Its own
dynamics (inertia, viscous and Coulomb friction) are integrated here, one step per plant
substep; the coupling force goes back to the arm through ``J^T f``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from .motor import coulomb_step

if TYPE_CHECKING:  # the scene module imports the physics constants: no import cycle at run time
    from ..scene import CrankSpec, PlaneSpec

__all__ = ["Crank", "Probe", "Surface"]

Probe = tuple[float, float, float, float, float, float, float]
"""``(nx, ny, nz, dist_m, vx, vy, vz)``: outward unit normal, signed distance of the tool point
(negative = penetrating), surface velocity at the contact in m/s."""

_TWO_PI = 2.0 * math.pi


Vec = tuple[float, float, float]


def _rotate(v: Vec, a: Vec, c: float, s: float) -> Vec:
    """Rodrigues rotation of ``v`` about unit axis ``a`` by the angle with cosine c and sine s."""
    ax, ay, az = a
    vx, vy, vz = v
    dot = (ax * vx + ay * vy + az * vz) * (1.0 - c)
    cx, cy, cz = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx
    return (vx * c + cx * s + ax * dot, vy * c + cy * s + ay * dot, vz * c + cz * s + az * dot)


class Surface:
    """A planar surface with its seeded true position and its motion in time.

    Parameters
    ----------
    spec
        The scene's description.
    offset_m
        Seeded offset of the true surface along the normal from the nominal one.
    """

    __slots__ = (
        "behind",
        "c0",
        "damping",
        "depth",
        "e1",
        "e2",
        "friction",
        "gated",
        "half",
        "motion",
        "n0",
        "name",
        "pen_x",
        "q0",
        "static",
        "steps",
        "stiffness",
    )

    def __init__(self, spec: PlaneSpec, offset_m: float = 0.0) -> None:
        n = spec.normal
        self.name = spec.name
        self.n0 = n
        self.q0 = (
            spec.point_m[0] + offset_m * n[0],
            spec.point_m[1] + offset_m * n[1],
            spec.point_m[2] + offset_m * n[2],
        )
        self.c0 = n[0] * self.q0[0] + n[1] * self.q0[1] + n[2] * self.q0[2]
        self.stiffness = spec.stiffness_n_m
        self.damping = spec.damping_n_s_m
        self.friction = spec.friction
        self.half = spec.half_size_m
        self.depth = spec.depth_m
        self.steps = tuple((s.at_s, s.rise_m, max(s.ramp_s, 1e-9)) for s in spec.steps)
        self.motion = spec.motion
        self.static = not self.steps and (self.motion is None)
        self.gated = self.half is not None or self.depth is not None
        self.behind = False
        self.pen_x = 0.0
        """Compression of the held pen's tip against this surface, m (the plant's contact state)."""
        # in-plane axes for bounded sheets: e1 horizontal where possible
        ref = (0.0, 0.0, 1.0) if abs(n[2]) < 0.9 else (1.0, 0.0, 0.0)
        e2 = (n[1] * ref[2] - n[2] * ref[1], n[2] * ref[0] - n[0] * ref[2], n[0] * ref[1] - n[1] * ref[0])
        norm = math.sqrt(e2[0] ** 2 + e2[1] ** 2 + e2[2] ** 2)
        self.e2 = (e2[0] / norm, e2[1] / norm, e2[2] / norm)
        self.e1 = (
            self.e2[1] * n[2] - self.e2[2] * n[1],
            self.e2[2] * n[0] - self.e2[0] * n[2],
            self.e2[0] * n[1] - self.e2[1] * n[0],
        )

    def rise_m(self, t_s: float) -> tuple[float, float]:
        """Total rise of the surface along its normal from its steps, and its rate.

        Parameters
        ----------
        t_s
            Scene time, s.

        Returns
        -------
        tuple of float
            ``(rise_m, rate_m_s)``.
        """
        rise = rate = 0.0
        for at, size, ramp in self.steps:
            if t_s >= at + ramp:
                rise += size
            elif t_s > at:
                rise += size * (t_s - at) / ramp
                rate += size / ramp
        return rise, rate

    def probe(self, px: float, py: float, pz: float, t_s: float) -> Probe | None:
        """Contact geometry at a tool point.

        Parameters
        ----------
        px, py, pz
            Tool point, m (base frame).
        t_s
            Scene time, s.

        Returns
        -------
        Probe or None
            The normal, signed distance and surface velocity; None where the tool is off a
            bounded sheet or deeper than a thin sheet's ``depth_m`` (it went past it).
        """
        if self.static:
            nx, ny, nz = self.n0
            dist = nx * px + ny * py + nz * pz - self.c0
            if self.gated and not self._gate(
                dist, self._inside(px - self.q0[0], py - self.q0[1], pz - self.q0[2], self.e1, self.e2)
            ):
                return None
            return nx, ny, nz, dist, 0.0, 0.0, 0.0
        return self._probe_moving(px, py, pz, t_s)

    def _gate(self, dist: float, inside: bool) -> bool:
        """Whether a bounded or thin sheet can touch the tool: not from behind it.

        A tool that went past a thin sheet (deeper than ``depth_m``) or round its edge to the
        far side is *behind* it until it is back in front (``dist > 0``); a sheet touches only
        from the front.  The plant probes every substep, so the state follows the tool.
        """
        if self.behind:
            if dist <= 0.0:
                return False
            self.behind = False
        if not inside:
            self.behind = dist < 0.0
            return False
        if self.depth is not None and dist < -self.depth:
            self.behind = True
            return False
        return True

    def _inside(self, rx: float, ry: float, rz: float, e1: tuple[float, ...], e2: tuple[float, ...]) -> bool:
        if self.half is None:
            return True
        u = rx * e1[0] + ry * e1[1] + rz * e1[2]
        w = rx * e2[0] + ry * e2[1] + rz * e2[2]
        return abs(u) <= self.half[0] and abs(w) <= self.half[1]

    def _probe_moving(self, px: float, py: float, pz: float, t_s: float) -> Probe | None:
        n, e1, e2 = self.n0, self.e1, self.e2
        qx, qy, qz = self.q0
        vx = vy = vz = 0.0
        m = self.motion
        rx, ry, rz = px - qx, py - qy, pz - qz
        if m is not None and t_s > m.start_s:
            tau = t_s - m.start_s
            if m.heave_amplitude_m:
                ph = _TWO_PI * tau / m.heave_period_s
                rz -= m.heave_amplitude_m * math.sin(ph)
                vz = m.heave_amplitude_m * _TWO_PI / m.heave_period_s * math.cos(ph)
            if m.tilt_amplitude_rad:
                ph = _TWO_PI * tau / m.tilt_period_s
                theta = m.tilt_amplitude_rad * math.sin(ph)
                rate = m.tilt_amplitude_rad * _TWO_PI / m.tilt_period_s * math.cos(ph)
                a = (math.cos(m.tilt_axis_rad), math.sin(m.tilt_axis_rad), 0.0)
                c, s = math.cos(theta), math.sin(theta)
                n = _rotate(n, a, c, s)
                e1 = _rotate(e1, a, c, s)
                e2 = _rotate(e2, a, c, s)
                # velocity of the material point under the tool: omega x (p - pivot)
                vx += rate * (a[1] * rz - a[2] * ry)
                vy += rate * (a[2] * rx - a[0] * rz)
                vz += rate * (a[0] * ry - a[1] * rx)
        rise, rise_rate = self.rise_m(t_s)
        dist = n[0] * rx + n[1] * ry + n[2] * rz - rise
        if self.gated and not self._gate(dist, self._inside(rx, ry, rz, e1, e2)):
            return None
        return n[0], n[1], n[2], dist, vx + rise_rate * n[0], vy + rise_rate * n[1], vz + rise_rate * n[2]


class Crank:
    """A crank on a vertical axis, its handle socket holding the pen tip while engaged.

    Parameters
    ----------
    spec
        The scene's description.
    radius_m
        The seeded true radius.
    """

    __slots__ = ("alpha", "cx", "cy", "damp", "engaged", "omega", "radius", "spec", "zb", "zt")

    def __init__(self, spec: CrankSpec, radius_m: float) -> None:
        self.spec = spec
        self.radius = radius_m
        self.cx, self.cy, self.zb = spec.center_m
        self.zt = self.zb + spec.handle_height_m
        self.alpha = spec.initial_angle_rad
        self.omega = 0.0
        self.engaged = False
        self.damp = spec.coupling_damping_n_s_m

    def handle_m(self) -> tuple[float, float]:
        """Handle (socket) position in the xy plane, m."""
        return self.cx + self.radius * math.cos(self.alpha), self.cy + self.radius * math.sin(self.alpha)

    def step(self, px: float, py: float, pz: float, vx: float, vy: float, h_s: float) -> tuple[float, float]:
        """Advance the crank one substep and return the horizontal force on the tool.

        Parameters
        ----------
        px, py, pz
            Tool point, m.
        vx, vy
            Tool velocity in the xy plane, m/s.
        h_s
            Step length, s.

        Returns
        -------
        tuple of float
            ``(fx, fy)``: the force the handle exerts on the tool, N (0 when not engaged).
        """
        sp = self.spec
        if not self.engaged and self.omega == 0.0 and not self.zb <= pz <= self.zt:
            return 0.0, 0.0  # resting and the tip is not at the socket's height: nothing to do
        ca, sa = math.cos(self.alpha), math.sin(self.alpha)
        hx, hy = self.cx + self.radius * ca, self.cy + self.radius * sa
        dx, dy = px - hx, py - hy
        inside_z = self.zb <= pz <= self.zt
        dist2 = dx * dx + dy * dy
        if self.engaged:
            if not inside_z or dist2 > 4.0 * sp.capture_m * sp.capture_m:
                self.engaged = False
        elif inside_z and dist2 <= sp.capture_m * sp.capture_m:
            self.engaged = True
        fx = fy = 0.0
        if self.engaged:
            hvx, hvy = -self.radius * sa * self.omega, self.radius * ca * self.omega
            fx = -sp.stiffness_n_m * dx - self.damp * (vx - hvx)
            fy = -sp.stiffness_n_m * dy - self.damp * (vy - hvy)
        torque = self.radius * (-sa * -fx + ca * -fy)  # the tool pushes the handle with -f
        v_pred = self.omega + h_s * (torque - sp.damping_nm_s * self.omega) / sp.inertia_kg_m2
        self.omega = coulomb_step(v_pred, sp.inertia_kg_m2, sp.friction_nm * h_s)
        self.alpha += h_s * self.omega
        return fx, fy
