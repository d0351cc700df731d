"""Scene files: the shipped scenes load and state their nominal facts; bad files name file, line, field."""

from __future__ import annotations

from pathlib import Path

import pytest
from plantkit import write_scene

from protocol.errors import FileFormatError
from virtual_rhino.physics import Plant
from virtual_rhino.scene import BUILTIN_SCENES, load_scene


@pytest.mark.parametrize("name", BUILTIN_SCENES)
def test_builtin_scene_loads_and_builds_a_plant(name: str) -> None:
    scene = load_scene(name)
    assert scene.name == name
    assert scene.description
    assert scene.nominal  # the facts a scenario program is written from
    Plant(scene, seed=0).step([0.0] * 6, 1e-3)


def test_nominal_facts_of_the_writing_scenes() -> None:
    for name in ("table", "pad"):
        nominal = load_scene(name).nominal
        assert nominal["table_height_m"] == pytest.approx(0.05)
        assert nominal["height_uncertainty_m"] == pytest.approx(0.0254)
    assert load_scene("pad").nominal["pad_thickness_m"] == pytest.approx(0.0127)
    assert load_scene("wall").planes[0].stiffness_n_m == pytest.approx(1e5)


def test_user_file_by_path_and_plant_by_name(tmp_path: Path) -> None:
    path = write_scene(tmp_path, 'version = 1\nname = "mine"\n[nominal]\nnote = "empty room"\n')
    assert load_scene(path).nominal == {"note": "empty room"}
    assert load_scene(str(path)).name == "mine"
    assert Plant("wall", seed=0).scene.name == "wall"


GOOD_PLANE = """version = 1
name = "bad"

[[plane]]
name = "a"
point_m = [0.0, 0.0, 0.05]
normal = [0.0, 0.0, 1.0]
stiffness_n_m = 2.0e4
"""


@pytest.mark.parametrize(
    ("text", "line", "field", "words"),
    [
        ('name = "x"\n', 0, "version", "missing"),
        ('version = 2\nname = "x"\n', 1, "version", "unsupported"),
        ('version = 1\nname = "x"\ncolour = "red"\n', 3, "colour", "unknown field"),
        ('version = 1\nname = "x"\n[arm]\ngravity_m_s2 = "down"\n', 4, "arm.gravity_m_s2", "number"),
        ('version = 1\nname = "x"\n[arm]\ninitial_rad = [0, 1]\n', 4, "arm.initial_rad", "list of 6"),
        ('version = 1\nname = "x"\n[arm]\ninitial_rad = [3.3, 0, 0, 0, 0, 0]\n', 4, "arm.initial_rad[0]", "end stops"),
        ('version = 1\nname = "x"\n[arm]\ninitial_rad = [2, 0, 0, 0, 0, 0.5]\n', 4, "arm.initial_rad[5]", "homed"),
        ('version = 1\nname = "x"\n[tool]\npreload_n = 5.0\n', 4, "tool.preload_n", "width_m"),
        (
            GOOD_PLANE + '\n[[plane]]\nname = "b"\npoint_m = [0, 0, 0]\nnormal = [0, 0, 1]\nstiffness_n_m = -5.0\n',
            14,
            "plane[1].stiffness_n_m",
            "outside",
        ),
        (
            GOOD_PLANE + "friction = 0.3\n[plane.motion]\nheave_period_s = 0.0\n",
            11,
            "plane[0].motion.heave_period_s",
            "outside",
        ),
        (GOOD_PLANE + "[[plane.steps]]\nat_s = 3.0\n", 9, "plane[0].steps[0].rise_m", "missing"),
        (GOOD_PLANE.replace("[0.0, 0.0, 1.0]", "[0.0, 0.0, 0.0]"), 7, "plane[0].normal", "zero"),
        (
            'version = 1\nname = "x"\n[crank]\ncenter_m = [0.2, 0, 0]\nradius_range_m = [0.08, 0.04]\n',
            5,
            "crank.radius_range_m",
            "exceeds",
        ),
        ('version = 1\nname = "x"\n[nominal]\nthing = {a = 1}\n', 4, "nominal.thing", "number, string"),
        ('version = 1\nname = "x"\n[[plane]\n', 3, "", "TOML syntax"),
    ],
)
def test_bad_scene_names_file_line_and_field(tmp_path: Path, text: str, line: int, field: str, words: str) -> None:
    path = write_scene(tmp_path, text, "bad.toml")
    with pytest.raises(FileFormatError) as info:
        load_scene(path)
    err = info.value
    assert err.path == str(path)
    assert err.line == line
    assert err.field == field
    assert words in err.problem
    assert str(path) in str(err)


def test_unreadable_and_non_utf8_files(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match="cannot read scene") as info:
        load_scene(tmp_path / "nope.toml")
    assert "table" in info.value.problem  # lists the built-in names
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'version = 1\nname = "caf\xe9"\n')
    with pytest.raises(FileFormatError, match="UTF-8") as info:
        load_scene(path)
    assert info.value.line == 2
