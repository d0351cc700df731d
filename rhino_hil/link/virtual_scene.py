"""The host's one gateway to the virtual device's scene files.

A scenario run against a spawned virtual Rhino is judged against what its scene says
(the nominal table height and its tolerance, where the pad is, when it slips in), and a
pendant on a virtual device may draw the scene's surfaces.  Those facts are read here and
only here: by the layer rules of DESIGN.md the host reaches ``virtual_rhino`` through the
in-process test transport, the process it spawns, and this module, nowhere else.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["builtin_scenes", "scene_nominal", "scene_text", "validate_scene_file", "virtual_plant"]


def builtin_scenes() -> tuple[str, ...]:
    """Names of the scenes the virtual device ships (found from its files)."""
    from virtual_rhino.scene import BUILTIN_SCENES

    return BUILTIN_SCENES


def scene_text(scene: str) -> str:
    """The TOML text of a built-in scene name or a scene file path."""
    if scene in builtin_scenes():
        return (resources.files("virtual_rhino") / "scenes" / f"{scene}.toml").read_text(encoding="utf-8")
    return Path(scene).read_text(encoding="utf-8")


def scene_nominal(scene: str) -> dict[str, Any]:
    """The scene's ``[nominal]`` facts (what a user is told about it), validated by the device's loader."""
    from virtual_rhino.scene import load_scene

    return dict(load_scene(scene).nominal)


def validate_scene_file(path: str) -> list[float]:
    """Load a scene file as the device would; return the times (s) of its plane steps."""
    from virtual_rhino.scene import load_scene

    return [st.at_s for plane in load_scene(path).planes for st in plane.steps]


def virtual_plant(text: str, name: str, seed: int) -> Any:
    """The virtual device's own physics for a scene text and seed, offline (a run report draws the true
    surfaces under the pen from it); a ``virtual_rhino.physics.Plant``."""
    from virtual_rhino.physics import Plant
    from virtual_rhino.scene import loads_scene

    return Plant(loads_scene(text, name), seed)
