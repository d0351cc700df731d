"""Programs are checked against joint limits and singular sets when they are loaded (issue 19, item 2)."""

from __future__ import annotations

import pytest

from rhino_hil.errors import ProgramError
from rhino_hil.teach.program import load_program, loads_program, program_from_dict

HEAD = 'version = 1\nname = "t"\nframe = "{frame}"\n'
WP = '\n[[waypoints]]\nname = "{name}"\n{pose}\n'


def _text(frame: str, *poses: str) -> str:
    return HEAD.format(frame=frame) + "".join(WP.format(name=f"p{i}", pose=p) for i, p in enumerate(poses))


def test_a_waist_angle_beyond_its_limit_is_refused_with_line_and_field() -> None:
    text = _text("cylindrical", "r_m = 0.30\nz_m = 0.08\npsi_rad = 3.0")
    with pytest.raises(ProgramError) as exc:
        loads_program(text, "prog.toml")
    err = exc.value
    assert (err.line, err.field) == (9, "waypoints[0].psi_rad")
    assert "waist at 3.00 rad" in str(err) and "[-2.48, 2.48]" in str(err)


def test_a_reachable_point_that_needs_the_elbow_beyond_its_limit_is_refused() -> None:
    text = _text("cylindrical", "r_m = 0.0\nz_m = 0.08\npsi_rad = 0.0")
    with pytest.raises(ProgramError, match=r"elbow at 4\.61 rad, beyond its soft limits"):
        loads_program(text, "prog.toml")


def test_a_segment_through_the_waist_axis_is_refused_although_both_ends_are_fine() -> None:
    text = _text("cartesian", "x_m = 0.12\ny_m = 0.22\nz_m = 0.10", "x_m = -0.12\ny_m = -0.22\nz_m = 0.10")
    with pytest.raises(ProgramError) as exc:
        loads_program(text, "prog.toml")
    assert exc.value.field == "waypoints[1]"
    assert "straight line from waypoint 0 to 1" in str(exc.value)


def test_out_of_reach_is_refused() -> None:
    with pytest.raises(ProgramError, match="outside the workspace"):
        loads_program(_text("cylindrical", "r_m = 0.48\nz_m = 0.2\npsi_rad = 0.0"), "prog.toml")


def test_a_pendant_program_is_checked_too() -> None:
    doc = {"version": 1, "name": "x", "frame": "cylindrical",
           "waypoints": [{"name": "a", "r_m": 0.3, "z_m": 0.08, "psi_rad": -2.9}]}  # fmt: skip
    with pytest.raises(ProgramError, match="waist"):
        program_from_dict(doc, "<pendant>")


def test_the_shipped_program_passes() -> None:
    from pathlib import Path

    prog = load_program(Path(__file__).resolve().parents[3] / "rhino_hil" / "programs" / "letters.toml")
    assert len(prog) == 7
