"""Helpers for the physics tests: scene files, inverse kinematics, a joint-space position servo."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from virtual_rhino.physics import Plant
from virtual_rhino.physics.constants import LINK_M, MOTORS, SHOULDER_HEIGHT_M, TOOL_LENGTH_M
from virtual_rhino.scene import Scene, load_scene, override_scene

NO_TOOL_ZERO_G = """
version = 1
name = "zero_g"
[arm]
gravity_m_s2 = 0.0
"""


def write_scene(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    """Write scene TOML text to a file and return its path."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def scene_from_text(tmp_path: Path, text: str, ideal: bool = True) -> Scene:
    """Load a scene from TOML text through a real file; ``ideal``: every non-ideality of issue 13 off.

    The tests of the base laws (motor, arm, contact, cells) use ideal physics; the tests of
    each non-ideality turn on just the one they test.
    """
    scene = load_scene(write_scene(tmp_path, text))
    return override_scene(scene, {"ideal": True}) if ideal else scene


def ideal_scene(name: str, **sets: object) -> Scene:
    """A built-in scene with every non-ideality off, then ``sets`` (``--scene-set`` keys, dots as ``__``)."""
    scene = override_scene(load_scene(name), {"ideal": True})
    return override_scene(scene, {k.replace("__", "."): v for k, v in sets.items()})


def ik(r_m: float, z_m: float) -> tuple[float, float]:
    """Elbow-up inverse kinematics of DESIGN §1: (phi1 shoulder, phi2 elbow) for a tool point."""
    zw = z_m + TOOL_LENGTH_M - SHOULDER_HEIGHT_M
    reach = math.hypot(r_m, zw)
    half = math.acos(reach / (2 * LINK_M))
    mid = math.atan2(r_m, zw)
    return mid - half, mid + half


def run(plant: Plant, volts: Callable[[Plant], np.ndarray] | np.ndarray, seconds: float, dt_s: float = 1e-3) -> None:
    """Step a plant for ``seconds`` with fixed or state-dependent voltages."""
    for _ in range(round(seconds / dt_s)):
        v = volts(plant) if callable(volts) else volts
        plant.step(v, dt_s)


def servo(target_rad: dict[int, float], kp_v_per_rad: float = 60.0) -> Callable[[Plant], np.ndarray]:
    """Joint-space P servo on the encoder readings (what a host could do), other motors at 0 V."""

    def volts(plant: Plant) -> np.ndarray:
        counts = plant.encoder_counts()
        out = np.zeros(6)
        for j, q in target_rad.items():
            out[j] = kp_v_per_rad * (q - counts[j] / MOTORS[j].counts_per_rad)
        return out

    return volts
