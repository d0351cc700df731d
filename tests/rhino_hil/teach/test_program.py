"""Program files: round trip, atomic save, and a clear ProgramError for every kind of bad file."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rhino_hil.errors import ProgramError
from rhino_hil.teach.program import (
    Program,
    Waypoint,
    dumps_program,
    load_program,
    loads_program,
    program_from_dict,
    save_program,
)

GOOD = """\
version = 1
name = "letters"
frame = "cylindrical"

[defaults]
speed_mm_s = 25.0
impedance = true
preset = "writing"

[[waypoints]]
name = "above"
r_m = 0.30
z_m = 0.08
psi_rad = 0.0
impedance = false

[[waypoints]]
name = "down"
r_m = 0.30
z_m = 0.02
psi_rad = 0.0
speed_mm_s = 10.0
contact = true
stiffness = [2000.0, 20.0, 50.0]
"""


def test_good_file_parses_with_defaults_inherited() -> None:
    prog = loads_program(GOOD, "good.toml")
    assert prog.name == "letters" and prog.frame == "cylindrical"
    assert [wp.name for wp in prog.waypoints] == ["above", "down"]
    above, down = prog.waypoints
    assert above.speed_mm_s == 25.0 and above.impedance is False and above.preset == "writing"
    assert down.speed_mm_s == 10.0 and down.contact and down.stiffness == (2000.0, 20.0, 50.0)
    assert down.pose == (0.30, 0.02, 0.0)
    assert prog.index_of("down") == 1


def test_round_trip_through_text_and_dict() -> None:
    prog = loads_program(GOOD)
    assert loads_program(dumps_program(prog)) == prog
    assert program_from_dict(prog.to_dict()) == prog


def _err(text: str) -> ProgramError:
    with pytest.raises(ProgramError) as info:
        loads_program(text, "bad.toml")
    return info.value


@pytest.mark.parametrize(
    ("edit", "line", "field", "words"),
    [
        (("speed_mm_s = 10.0", 'speed_mm_s = "fast"'), 22, "waypoints[1].speed_mm_s", "expected a number"),
        (("speed_mm_s = 10.0", "speed_mm_s = 1e9"), 22, "waypoints[1].speed_mm_s", "outside the sensible range"),
        (("speed_mm_s = 10.0", "speed_mm_s = nan"), 22, "waypoints[1].speed_mm_s", "finite"),
        (("contact = true", "colour = 3"), 23, "waypoints[1].colour", "unknown key"),
        (("impedance = false", "impedance = 1"), 15, "waypoints[0].impedance", "true or false"),
        (('preset = "writing"', 'preset = "soft"'), 8, "defaults.preset", "one of stiff, writing, free"),
        (("version = 1", "version = 7"), 1, "version", "not supported"),
        (('frame = "cylindrical"', 'frame = "polar"'), 3, "frame", "expected one of"),
        (('name = "down"', 'name = "above"'), 18, "waypoints[1].name", "duplicate"),
        (("stiffness = [2000.0, 20.0, 50.0]", "stiffness = [1.0, 2.0]"), 24, "waypoints[1].stiffness", "3 numbers"),
        (("z_m = 0.02\n", ""), 17, "waypoints[1].z_m", "missing"),
    ],
)
def test_bad_values_name_line_and_field(edit: tuple[str, str], line: int, field: str, words: str) -> None:
    old, new = edit
    assert old in GOOD
    err = _err(GOOD.replace(old, new, 1) if old != "z_m = 0.02\n" else GOOD.replace("z_m = 0.02\n", ""))
    assert err.field == field
    assert err.line == line
    assert words in err.problem
    assert str(err).startswith(f"bad.toml:{line}: {field}:")


def test_truncated_file_is_a_syntax_error_with_a_line() -> None:
    cut = GOOD[: GOOD.index('name = "down"') + 9]
    err = _err(cut)
    assert "TOML syntax" in err.problem and err.line == cut.count("\n") + 1


def test_missing_version_and_waypoints() -> None:
    assert _err('name = "x"\n').field == "version"
    assert _err("version = 1\n").field == "waypoints"
    assert _err("version = 1\nwaypoints = 3\n").field == "waypoints"


def test_binary_garbage_and_unreadable_files(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.toml"
    garbage.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ProgramError, match=r"not UTF-8|NUL"):
        load_program(garbage)
    nul = tmp_path / "nul.toml"
    nul.write_bytes(b"version = 1\x00\n")
    with pytest.raises(ProgramError, match="NUL"):
        load_program(nul)
    with pytest.raises(ProgramError, match="cannot read"):
        load_program(tmp_path / "absent.toml")
    huge = tmp_path / "huge.toml"
    huge.write_bytes(b"#" * (2 << 20))
    with pytest.raises(ProgramError, match="larger than"):
        load_program(huge)


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=300))
def test_any_bytes_give_a_program_or_a_program_error(blob: bytes) -> None:
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError:
        return
    try:
        prog = loads_program(text, "fuzz.toml")
    except ProgramError as exc:  # anything else would be a traceback for the user
        assert exc.problem and str(exc).startswith("fuzz.toml")
    else:
        assert prog.version == 1 and prog.waypoints


@settings(max_examples=100, deadline=None)
@given(st.integers(min_value=0, max_value=len(GOOD)))
def test_every_truncation_is_handled(n: int) -> None:
    try:
        prog = loads_program(GOOD[:n])
    except ProgramError as exc:
        assert exc.problem
    else:
        assert isinstance(prog, Program)


def test_atomic_save_replaces_and_respects_umask(tmp_path: Path) -> None:
    prog = loads_program(GOOD)
    target = tmp_path / "p.toml"
    old = os.umask(0o027)
    try:
        save_program(prog, target)
    finally:
        os.umask(old)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert load_program(target) == prog
    os.chmod(target, 0o600)
    wp = Waypoint(name="extra", pose=(0.25, 0.1, 0.5))
    save_program(prog.with_waypoint(wp), target)
    assert stat.S_IMODE(target.stat().st_mode) == 0o600
    assert load_program(target).waypoints[-1] == wp
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


def test_save_into_missing_directory_is_a_program_error(tmp_path: Path) -> None:
    with pytest.raises(ProgramError, match="cannot save"):
        save_program(loads_program(GOOD), tmp_path / "no" / "p.toml")


def test_cartesian_programs_use_xyz_keys() -> None:
    text = 'version = 1\nframe = "cartesian"\n[[waypoints]]\nx_m = 0.2\ny_m = -0.1\nz_m = 0.08\n'
    prog = loads_program(text)
    assert prog.waypoints[0].pose == (0.2, -0.1, 0.08) and prog.waypoints[0].name == "p1"
    with pytest.raises(ProgramError) as info:
        loads_program(text.replace("x_m", "r_m"))
    assert info.value.field == "waypoints[0].r_m" and info.value.line == 4
