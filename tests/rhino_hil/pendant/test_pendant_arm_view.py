"""The arm view's rasteriser and geometry: pure, no terminal (rhino_hil.pendant.braille, arm_view)."""

from __future__ import annotations

import math

import pytest

from rhino_hil.control.kinematics import XR1_NOMINAL, forward
from rhino_hil.pendant.arm_view import (
    FORCE_ARROW_G_PER_M,
    TOOL_STYLE,
    Surface,
    arm_points,
    draw_side,
    draw_top,
    scene_surfaces,
    task_to_cylindrical,
)
from rhino_hil.pendant.braille import BRAILLE_BASE, BrailleCanvas, Viewport

POSES = [(0.0, 0.0, 0.0), (1.9, 0.6, 0.4), (2.3, 0.3, -1.0), (1.2, -0.2, 2.0)]
"""Joint angles (elbow phi2, shoulder phi1, waist psi), radians."""


def test_dot_bits_follow_the_unicode_braille_numbering() -> None:
    c = BrailleCanvas(1, 1)
    c.dot(0, 0)
    assert c.row_text(0).plain == chr(BRAILLE_BASE + 0x01)  # dot 1: top left
    c = BrailleCanvas(1, 1)
    c.dot(1, 3)
    assert c.row_text(0).plain == chr(BRAILLE_BASE + 0x80)  # dot 8: bottom right
    c.dot(99, 99)  # outside: ignored
    assert c.is_set(1, 3) and not c.is_set(0, 0)


def test_line_sets_both_ends_and_is_connected() -> None:
    c = BrailleCanvas(10, 5)
    c.line(1, 2, 17, 13)
    assert c.is_set(1, 2) and c.is_set(17, 13)
    set_px = [(x, y) for x in range(20) for y in range(20) if c.is_set(x, y)]
    assert len(set_px) == 17  # one pixel per step of the longer axis, no gaps
    assert c.row_text(0).plain != chr(BRAILLE_BASE) * 10


def test_viewport_round_trips_and_keeps_aspect() -> None:
    c = BrailleCanvas(40, 10)
    vp = Viewport.fit(c, (-0.1, 0.5), (0.0, 0.6))
    px, py = vp.px(0.2, 0.3)
    u, v = vp.world(px, py)
    assert u == pytest.approx(0.2) and v == pytest.approx(0.3)
    # both ranges fit
    assert vp.px(-0.1, 0.6)[0] >= -0.5 and vp.px(0.5, 0.0)[1] <= c.px_height - 0.5


@pytest.mark.parametrize("theta", POSES)
def test_arm_points_end_where_the_kinematics_put_the_tool(theta: tuple[float, float, float]) -> None:
    pts = arm_points(theta)
    r, z, _ = forward(theta)
    assert pts.tool == pytest.approx((r, z))
    assert math.dist(pts.shoulder, pts.elbow) == pytest.approx(XR1_NOMINAL.link_m)
    assert math.dist(pts.elbow, pts.wrist) == pytest.approx(XR1_NOMINAL.link_m)
    assert pts.wrist[1] - pts.tool[1] == pytest.approx(XR1_NOMINAL.tool_offset_m)


def _pen_pixels(c: BrailleCanvas) -> list[tuple[int, int]]:
    """Pixels of the cell painted in the pen's style."""
    return [
        (x, y)
        for x in range(c.px_width)
        for y in range(c.px_height)
        if c.is_set(x, y) and c._style[(y >> 2) * c.width + (x >> 1)] == TOOL_STYLE
    ]


@pytest.mark.parametrize("theta", POSES)
def test_pen_pixel_is_where_the_kinematics_say(theta: tuple[float, float, float]) -> None:
    side = BrailleCanvas(60, 20)
    vp = draw_side(side, theta)
    r, z, _ = forward(theta)
    x, y = vp.pixel(r, z)
    assert side.is_set(x, y)
    assert (x, y) in _pen_pixels(side)
    top = BrailleCanvas(30, 15)
    vpt = draw_top(top, theta)
    xc, yc, _ = forward(theta, "cartesian")
    xt, yt = vpt.pixel(xc, yc)
    assert top.is_set(xt, yt)
    # the top view's arm points along psi: the pixel half way to the tool is set
    xh, yh = vpt.pixel(0.5 * xc, 0.5 * yc)
    assert any(top.is_set(xh + dx, yh + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)) or r < 0.05


def test_force_arrow_is_scaled_in_grams() -> None:
    theta = (1.9, 0.6, 0.0)
    plain = BrailleCanvas(60, 20)
    draw_side(plain, theta)
    pushed = BrailleCanvas(60, 20)
    vp = draw_side(pushed, theta, force_g=(200.0, 0.0))  # 200 g outward: 10 cm at 2000 g/m
    r, z, _ = forward(theta)
    tip = vp.pixel(r + 200.0 / FORCE_ARROW_G_PER_M, z)
    assert pushed.is_set(*tip) and not plain.is_set(*tip)


def test_reference_cross_and_waypoints_are_drawn() -> None:
    theta = (1.9, 0.6, 0.0)
    c = BrailleCanvas(60, 20)
    wps = [(0.25, 0.10, 0.0), (0.30, 0.06, 0.0)]
    vp = draw_side(c, theta, x_d_cyl=(0.35, 0.30, 0.0), waypoints=wps)
    assert c.is_set(*vp.pixel(0.35, 0.30))
    for r, z, _ in wps:
        assert c.is_set(*vp.pixel(r, z))
    mid = vp.pixel(0.275, 0.08)  # the path joins them
    assert any(c.is_set(mid[0] + d, mid[1] + e) for d in (-1, 0, 1) for e in (-1, 0, 1))


def test_table_surface_is_a_horizontal_line_at_its_height() -> None:
    surfaces = scene_surfaces("table")
    assert [s.name for s in surfaces] == ["table"]
    c = BrailleCanvas(60, 20)
    vp = draw_side(c, (1.9, 0.6, 0.0), surfaces=surfaces)
    for r in (0.0, 0.2, 0.4):
        assert c.is_set(*vp.pixel(r, 0.05))


def test_wall_cuts_the_side_plane_at_its_radius_and_shows_from_above() -> None:
    wall = Surface("wall", (0.30, 0.0, 0.10), (-1.0, 0.0, 0.0))
    c = BrailleCanvas(60, 20)
    vp = draw_side(c, (1.9, 0.6, 0.0), surfaces=[wall])
    assert c.is_set(*vp.pixel(0.30, 0.2))
    top = BrailleCanvas(30, 15)
    vpt = draw_top(top, (1.9, 0.6, 0.0), surfaces=[wall])
    assert top.is_set(*vpt.pixel(0.30, 0.2))


def test_unknown_scene_has_no_surfaces() -> None:
    assert scene_surfaces("/nonexistent/scene.toml") == ()


def test_task_to_cylindrical_from_cartesian() -> None:
    r, z, psi = task_to_cylindrical((0.0, 0.3, 0.1), "cartesian")
    assert (r, z, psi) == pytest.approx((0.3, 0.1, math.pi / 2))
    assert task_to_cylindrical((0.2, 0.1, 0.5), "cylindrical") == pytest.approx((0.2, 0.1, 0.5))


def test_plot_has_axes_units_limit_line_and_the_data() -> None:
    from rhino_hil.pendant.plots import Series, render_plot

    pts = tuple((t * 0.1, 100.0 * math.sin(t * 0.1)) for t in range(101))  # 10 s of data
    text = render_plot(60, 10, "force [g]", [Series("f_z", pts, "cyan")], 10.0, hlines=[("limit", 120.0, "red")])
    lines = text.plain.split("\n")
    assert len(lines) == 10
    assert lines[0].startswith("force [g]") and "limit 120" in lines[0] and "f_z" in lines[0]
    assert lines[-1].strip().startswith("-10 s") and lines[-1].rstrip().endswith("0 s")
    # the y labels span the data and the limit
    top_label, bottom_label = float(lines[1].split("┤")[0]), float(lines[-2].split("┤")[0])
    assert top_label > 120.0 and bottom_label < -100.0
    # every canvas row has dots: the sine is drawn as a connected line, the limit line on top
    body = [line.split("┤" if "┤" in line else "│", 1)[1] for line in lines[1:-1]]
    assert all(any(ch != chr(BRAILLE_BASE) for ch in row) for row in body)


def test_plot_drops_samples_older_than_the_window() -> None:
    from rhino_hil.pendant.plots import Series, render_plot

    old = tuple((t * 0.1, 1000.0) for t in range(50))  # 0 .. 5 s at 1000
    new = tuple((5.0 + t * 0.1, 1.0) for t in range(100))  # 5 .. 15 s at 1
    text = render_plot(60, 10, "x", [Series("a", old + new, "white")], 15.0)
    top_label = float(text.plain.split("\n")[1].split("┤")[0])
    assert top_label < 10.0  # the 1000s are older than 10 s: not in the range
