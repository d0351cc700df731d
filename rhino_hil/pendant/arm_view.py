"""The arm view: the XR-1 drawn to scale from the snapshot, side (r-z) and top (x-y) views.

Drawn with the project's own braille rasteriser (:mod:`rhino_hil.pendant.braille`): no
dependency, a frame is a few hundred line segments on a Rich Text, so it redraws at UI rate.
The side view is the vertical plane through the arm at its waist angle ``psi``: base, upper
arm, forearm, wrist and pen tip from :data:`rhino_hil.control.kinematics.XR1_NOMINAL` and the
measured joint angles (DESIGN section 1), the reference ``x_d`` as a cross, the tool force as
an arrow scaled in grams, the taught waypoints and the program's path, and for a virtual device
the nominal surfaces of its scene (read through :mod:`rhino_hil.link.virtual_scene`, the one
gateway the layer rules allow).  A real board tells nothing about its surroundings: none are drawn.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass

from rich.text import Text

from rhino_hil.control.kinematics import XR1_NOMINAL, ArmGeometry
from rhino_hil.pendant.braille import BrailleCanvas, Viewport
from rhino_hil.pendant.view import SnapshotView
from rhino_hil.pendant.widgets import LiveStatic
from rhino_hil.teach.program import Program

__all__ = [
    "FORCE_ARROW_G_PER_M",
    "ArmPoints",
    "ArmView",
    "Surface",
    "arm_points",
    "draw_side",
    "draw_top",
    "scene_surfaces",
    "task_to_cylindrical",
]

FORCE_ARROW_G_PER_M = 2000.0
"""Tool-force arrow scale: 2000 g per metre of drawing, so 100 g is 5 cm (assumed: the supervisor's
default force limit of a few hundred grams then spans about a link length, and a light touch of
20-50 g still shows as a few pixels)."""

FORCE_KEY_G = 5.0
"""Force change that redraws the view, grams-force (about one pixel of arrow at 2000 g/m on a
60-column view; the load cells' noise of a gram or two then redraws nothing)."""

SIDE_R_RANGE_M = (-0.12, 0.50)
"""Radius shown in the side view, metres (the base behind the shoulder to past full reach, 2 d = 0.457 m)."""

SIDE_Z_RANGE_M = (-0.02, 0.62)
"""Height shown in the side view, metres (below the base plane to above the arm pointing up, h_s + 2 d)."""

TOP_RANGE_M = 0.48
"""Half width of the top view, metres (full reach 2 d = 0.457 m and a margin)."""

BASE_HALF_WIDTH_M = 0.08
"""Half width of the drawn base, metres (assumed, for the picture only: the XR-1's base is about 16 cm)."""

ARM_STYLE = "bold white"
TOOL_STYLE = "bold magenta"
REF_STYLE = "yellow"
FORCE_STYLE = "bold red"
WAYPOINT_STYLE = "cyan"
PATH_STYLE = "blue"
SURFACE_STYLE = "green"
AXIS_STYLE = "grey42"


@dataclass(frozen=True, slots=True)
class ArmPoints:
    """The arm's joints in the side plane, ``(r_m, z_m)`` each (DESIGN section 1)."""

    shoulder: tuple[float, float]
    elbow: tuple[float, float]
    wrist: tuple[float, float]
    tool: tuple[float, float]


def arm_points(joint_rad: Sequence[float], geometry: ArmGeometry = XR1_NOMINAL) -> ArmPoints:
    """Shoulder, elbow, wrist and tool point of the arm at ``joint_rad`` (motor order).

    ``phi1`` (joint 1, shoulder) and ``phi2`` (joint 0, elbow) are absolute link angles from the
    vertical; the wrist holds the tool vertical, ``tool_offset_m`` below the wrist point.
    """
    phi2, phi1 = float(joint_rad[0]), float(joint_rad[1])
    d = geometry.link_m
    shoulder = (0.0, geometry.shoulder_height_m)
    elbow = (d * math.sin(phi1), shoulder[1] + d * math.cos(phi1))
    wrist = (elbow[0] + d * math.sin(phi2), elbow[1] + d * math.cos(phi2))
    tool = (wrist[0], wrist[1] - geometry.tool_offset_m)
    return ArmPoints(shoulder, elbow, wrist, tool)


def task_to_cylindrical(x: Sequence[float], frame: str) -> tuple[float, float, float]:
    """A task point as ``(r_m, z_m, psi_rad)`` from the cylindrical or Cartesian frame."""
    if frame == "cartesian":
        return math.hypot(x[0], x[1]), float(x[2]), math.atan2(x[1], x[0])
    return float(x[0]), float(x[1]), float(x[2])


@dataclass(frozen=True, slots=True)
class Surface:
    """A plane of the scene as it is nominally (the seeded true offset is the device's secret)."""

    name: str
    point_m: tuple[float, float, float]
    normal: tuple[float, float, float]


def scene_surfaces(scene: str) -> tuple[Surface, ...]:
    """The planes of a scene (built-in name or file), read through the host's scene gateway.

    Returns an empty tuple when the scene cannot be read (the view then draws none).
    """
    from rhino_hil.link.virtual_scene import scene_text

    try:
        data = tomllib.loads(scene_text(scene))
    except (OSError, tomllib.TOMLDecodeError):
        return ()
    out: list[Surface] = []
    for plane in data.get("plane", []):
        p = plane.get("point_m", [0.0, 0.0, 0.0])
        n = plane.get("normal", [0.0, 0.0, 1.0])
        norm = math.sqrt(sum(float(c) ** 2 for c in n)) or 1.0
        out.append(
            Surface(
                str(plane.get("name", "plane")),
                (float(p[0]), float(p[1]), float(p[2])),
                (float(n[0]) / norm, float(n[1]) / norm, float(n[2]) / norm),
            )
        )
    return tuple(out)


def _clip_line(
    canvas: BrailleCanvas, vp: Viewport, a: float, b: float, c: float, style: str
) -> tuple[float, float] | None:
    """Draw the world line ``a u + b v = c`` across the viewport; returns a point on it inside, or None."""
    u0, v_top = vp.world(0, 0)
    u1, v_bot = vp.world(canvas.px_width - 1, canvas.px_height - 1)
    if abs(b) >= abs(a):
        pts = [(u, (c - a * u) / b) for u in (u0, u1)]
    elif a != 0.0:
        pts = [((c - b * v) / a, v) for v in (v_bot, v_top)]
    else:
        return None
    (ua, va), (ub, vb) = pts
    # crude clip: sample and draw only the inside part
    inside: list[tuple[float, float]] = []
    for k in range(65):
        t = k / 64
        u, v = ua + (ub - ua) * t, va + (vb - va) * t
        if u0 <= u <= u1 and v_bot <= v <= v_top:
            inside.append((u, v))
    if len(inside) < 2:
        return None
    canvas.line(*vp.px(*inside[0]), *vp.px(*inside[-1]), style)
    return inside[0]


def _cross(canvas: BrailleCanvas, vp: Viewport, u: float, v: float, style: str, size_px: int = 2) -> None:
    x, y = vp.px(u, v)
    canvas.line(x - size_px, y, x + size_px, y, style)
    canvas.line(x, y - size_px, x, y + size_px, style)


def _arrow(canvas: BrailleCanvas, vp: Viewport, u: float, v: float, du_m: float, dv_m: float, style: str) -> None:
    """An arrow from ``(u, v)`` along ``(du, dv)`` metres, with a two-stroke head."""
    length = math.hypot(du_m, dv_m)
    if not math.isfinite(length) or length <= vp.m_per_px:
        return
    x0, y0 = vp.px(u, v)
    x1, y1 = vp.px(u + du_m, v + dv_m)
    canvas.line(x0, y0, x1, y1, style)
    ang = math.atan2(y1 - y0, x1 - x0)
    head = 3.0
    for side in (-0.5, 0.5):
        a = ang + math.pi + side
        canvas.line(x1, y1, x1 + head * math.cos(a), y1 + head * math.sin(a), style)


def _waypoints_cyl(program: Program | None) -> list[tuple[float, float, float]]:
    if program is None:
        return []
    return [task_to_cylindrical(wp.pose, program.frame) for wp in program.waypoints]


def draw_side(
    canvas: BrailleCanvas,
    joint_rad: Sequence[float],
    *,
    x_d_cyl: tuple[float, float, float] | None = None,
    force_g: tuple[float, float] | None = None,
    waypoints: Sequence[tuple[float, float, float]] = (),
    surfaces: Sequence[Surface] = (),
    geometry: ArmGeometry = XR1_NOMINAL,
) -> Viewport:
    """Draw the side view (the r-z plane at the arm's waist angle) and return its viewport.

    Parameters
    ----------
    joint_rad
        Measured joint angles, motor order.
    x_d_cyl
        The reference ``(r_m, z_m, psi_rad)``, drawn as a cross.
    force_g
        Tool force ``(radial, up)`` in grams-force, drawn from the pen tip at
        :data:`FORCE_ARROW_G_PER_M`.
    waypoints
        The program's waypoints as ``(r_m, z_m, psi_rad)``: dots joined by the path.
    surfaces
        Scene planes, cut by the side plane.
    """
    vp = Viewport.fit(canvas, SIDE_R_RANGE_M, SIDE_Z_RANGE_M)
    psi = float(joint_rad[2]) if len(joint_rad) > 2 else 0.0
    _clip_line(canvas, vp, 0.0, 1.0, 0.0, AXIS_STYLE)  # the base plane z = 0
    e = (math.cos(psi), math.sin(psi))
    for s in surfaces:
        n, p = s.normal, s.point_m
        a = e[0] * n[0] + e[1] * n[1]
        c = p[0] * n[0] + p[1] * n[1] + p[2] * n[2]
        at = _clip_line(canvas, vp, a, n[2], c, SURFACE_STYLE)
        if at is not None and abs(n[2]) > 0.9:
            x, y = vp.pixel(*at)
            canvas.text(x // 2 + 1, max(0, y // 4 - 1), s.name, SURFACE_STYLE)
    # base: a box from the base plane to the shoulder
    hs = geometry.shoulder_height_m
    for u0, v0, u1, v1 in (
        (-BASE_HALF_WIDTH_M, 0.0, -BASE_HALF_WIDTH_M, hs * 0.6),
        (BASE_HALF_WIDTH_M, 0.0, BASE_HALF_WIDTH_M, hs * 0.6),
        (-BASE_HALF_WIDTH_M, hs * 0.6, 0.0, hs),
        (BASE_HALF_WIDTH_M, hs * 0.6, 0.0, hs),
    ):
        canvas.line(*vp.px(u0, v0), *vp.px(u1, v1), AXIS_STYLE)
    prev: tuple[float, float] | None = None
    for r, z, _ in waypoints:
        if prev is not None:
            canvas.line(*vp.px(*prev), *vp.px(r, z), PATH_STYLE)
        prev = (r, z)
    for r, z, _ in waypoints:
        _cross(canvas, vp, r, z, WAYPOINT_STYLE, 1)
    pts = arm_points(joint_rad, geometry)
    canvas.line(*vp.px(*pts.shoulder), *vp.px(*pts.elbow), ARM_STYLE)
    canvas.line(*vp.px(*pts.elbow), *vp.px(*pts.wrist), ARM_STYLE)
    canvas.line(*vp.px(*pts.wrist), *vp.px(*pts.tool), TOOL_STYLE)
    if x_d_cyl is not None and all(math.isfinite(v) for v in x_d_cyl[:2]):
        _cross(canvas, vp, x_d_cyl[0], x_d_cyl[1], REF_STYLE, 2)
    if force_g is not None:
        _arrow(canvas, vp, *pts.tool, force_g[0] / FORCE_ARROW_G_PER_M, force_g[1] / FORCE_ARROW_G_PER_M, FORCE_STYLE)
    canvas.dot(*vp.pixel(*pts.tool), TOOL_STYLE)
    return vp


def draw_top(
    canvas: BrailleCanvas,
    joint_rad: Sequence[float],
    *,
    x_d_cyl: tuple[float, float, float] | None = None,
    force_g: tuple[float, float] | None = None,
    waypoints: Sequence[tuple[float, float, float]] = (),
    surfaces: Sequence[Surface] = (),
    geometry: ArmGeometry = XR1_NOMINAL,
) -> Viewport:
    """Draw the top view (x right, y up, the base at the origin) and return its viewport.

    ``force_g`` is ``(radial, tangential)`` grams-force; surfaces are drawn where they are
    steep enough to be seen from above (``|n_z| < 0.9``), cut at the pen's height.
    """
    vp = Viewport.fit(canvas, (-TOP_RANGE_M, TOP_RANGE_M), (-TOP_RANGE_M, TOP_RANGE_M))
    pts = arm_points(joint_rad, geometry)
    psi = float(joint_rad[2]) if len(joint_rad) > 2 else 0.0
    c, s = math.cos(psi), math.sin(psi)
    _clip_line(canvas, vp, 0.0, 1.0, 0.0, AXIS_STYLE)
    _clip_line(canvas, vp, 1.0, 0.0, 0.0, AXIS_STYLE)
    for surf in surfaces:
        n, p = surf.normal, surf.point_m
        if abs(n[2]) < 0.9:
            k = p[0] * n[0] + p[1] * n[1] + p[2] * n[2] - n[2] * pts.tool[1]
            _clip_line(canvas, vp, n[0], n[1], k, SURFACE_STYLE)
    prev: tuple[float, float] | None = None
    for r, _, w in waypoints:
        xy = (r * math.cos(w), r * math.sin(w))
        if prev is not None:
            canvas.line(*vp.px(*prev), *vp.px(*xy), PATH_STYLE)
        prev = xy
    for r, _, w in waypoints:
        _cross(canvas, vp, r * math.cos(w), r * math.sin(w), WAYPOINT_STYLE, 1)
    canvas.line(*vp.px(0.0, 0.0), *vp.px(pts.elbow[0] * c, pts.elbow[0] * s), ARM_STYLE)
    canvas.line(*vp.px(pts.elbow[0] * c, pts.elbow[0] * s), *vp.px(pts.tool[0] * c, pts.tool[0] * s), ARM_STYLE)
    if x_d_cyl is not None and all(math.isfinite(v) for v in x_d_cyl):
        r, _, w = x_d_cyl
        _cross(canvas, vp, r * math.cos(w), r * math.sin(w), REF_STYLE, 2)
    tool_xy = (pts.tool[0] * c, pts.tool[0] * s)
    if force_g is not None:
        fr, ft = force_g
        fx, fy = fr * c - ft * s, fr * s + ft * c
        _arrow(canvas, vp, *tool_xy, fx / FORCE_ARROW_G_PER_M, fy / FORCE_ARROW_G_PER_M, FORCE_STYLE)
    canvas.dot(*vp.pixel(*tool_xy), TOOL_STYLE)
    return vp


def render_arm(
    width: int,
    height: int,
    view: SnapshotView,
    program: Program | None,
    surfaces: Sequence[Surface],
    virtual: bool,
) -> Text:
    """The whole arm view (title, side and top canvases, legend) as ``height`` lines of ``width`` cells."""
    rows = max(4, height - 3)
    top_w = max(8, min(2 * rows, width // 3))  # 2 rows cells = 4 rows px: a square top view where it fits
    side_w = max(8, width - top_w - 2)
    side = BrailleCanvas(side_w, rows)
    top = BrailleCanvas(top_w, rows)
    joints = view.joint_rad(6)
    app = view.app
    x_d: tuple[float, float, float] | None = None
    force: tuple[float, float, float] | None = None
    if app is not None:
        if len(app.reference.x_d) >= 3:
            x_d = task_to_cylindrical(app.reference.x_d, app.frame)
        if app.forces is not None and len(app.forces.tool_g) >= 3:
            fx, fy, fz = app.forces.tool_g[:3]
            force = (fx, fy, fz)
    wps = _waypoints_cyl(program)
    have = view.loop is not None
    if have:
        draw_side(
            side,
            joints,
            x_d_cyl=x_d,
            force_g=(force[0], force[2]) if force else None,
            waypoints=wps,
            surfaces=surfaces,
        )
        draw_top(
            top, joints, x_d_cyl=x_d, force_g=(force[0], force[1]) if force else None, waypoints=wps, surfaces=surfaces
        )
    else:
        side.text(1, rows // 2, "no telemetry yet", "dim")
    pose = view.pose
    out = Text(no_wrap=True, overflow="crop")
    title = Text(f"side r-z at psi {math.degrees(joints[2]):+.0f}°".ljust(side_w + 2), style="bold")
    title.append("top x-y", style="bold")
    out.append_text(title)
    out.append("\n")
    for a, b in zip(side.rows(), top.rows(), strict=True):
        out.append_text(a)
        out.append("  ")
        out.append_text(b)
        out.append("\n")
    legend = Text(no_wrap=True, overflow="crop")
    legend.append("━ arm ", ARM_STYLE)
    legend.append("● pen ", TOOL_STYLE)
    legend.append("+ x_d ", REF_STYLE)
    legend.append(f"→ force 5cm={0.05 * FORCE_ARROW_G_PER_M:.0f}g ", FORCE_STYLE)
    legend.append("+ waypoint ", WAYPOINT_STYLE)
    legend.append("─ path", PATH_STYLE)
    legend.truncate(width)
    out.append_text(legend)
    out.append("\n")
    if virtual:
        names = ", ".join(sorted({s.name for s in surfaces})) or "none"
        scene = Text(f"scene surfaces (nominal): {names}", style=SURFACE_STYLE)
    else:
        scene = Text("real device: surroundings unknown, none drawn", style="dim")
    scene.append(f"   pen r {pose.r_m * 1000:5.0f} z {pose.z_m * 1000:5.0f} mm", style="")
    scene.truncate(width)
    out.append_text(scene)
    return out


class ArmView(LiveStatic):
    """The arm, drawn from each snapshot; redrawn only when what it shows changed."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__("", fixed_size=True, id=id)
        self._scene_key: tuple[str | None, bool] | None = None
        self.surfaces: tuple[Surface, ...] = ()
        self.renders = 0
        """Frames drawn (for tests and the bench)."""
        self.drawn_joint_rad: tuple[float, ...] = ()
        """The joint angles of the last frame drawn."""

    def set_scene(self, scene: str | None, virtual: bool) -> None:
        """Learn the surfaces of the virtual device's scene (``scene`` None or a real board: none)."""
        key = (scene, virtual)
        if key == self._scene_key:
            return
        self._scene_key = key
        self.surfaces = scene_surfaces(scene) if (virtual and scene) else ()

    @property
    def virtual(self) -> bool:
        """Whether the current device is virtual (as last told by :meth:`set_scene`)."""
        return bool(self._scene_key and self._scene_key[1])

    def show(self, view: SnapshotView, program: Program | None) -> None:
        """Redraw from ``view`` and the program loaded in the pendant (its waypoints and path)."""
        w, h = self.content_size.width, self.content_size.height
        if w <= 0 or h <= 0:
            return
        app = view.app
        key = (
            w,
            h,
            tuple(round(v, 3) for v in view.joint_rad(3)),
            tuple(round(v, 3) for v in app.reference.x_d) if app else None,
            tuple(round(v / FORCE_KEY_G) for v in app.forces.tool_g) if app and app.forces else None,
            program,
            self.surfaces,
            self.virtual,
        )
        if key == self._key:
            return
        text = render_arm(w, h, view, program, self.surfaces, self.virtual)
        self.renders += 1
        self.drawn_joint_rad = tuple(view.joint_rad(6))
        self.set(text, key)
