"""Scenes: what the virtual Rhino's tool can touch, as TOML files.

The built-in scenes live in ``virtual_rhino/scenes/`` (``free table pad frame wall crank plate``);
any other file is loaded by path.  Files are data only (:mod:`tomllib`); every problem raises
:class:`protocol.errors.FileFormatError` naming the file, the line and the field.

Schema (version 1; all lengths in metres, angles in radians unless the key says otherwise)::

    version = 1                       # required
    name = "table"                    # required, [A-Za-z0-9_-]
    description = "..."               # optional

    [nominal]                         # optional: the facts a user knows before running
    table_height_m = 0.05             # any keys; numbers, strings, booleans or number lists
    height_uncertainty_m = 0.0254

    [arm]                             # optional
    initial_rad = [2.5, 0.35, 0, 0, 0, 0]   # motor order elbow shoulder waist wrist wristrot gripper;
                                      # within the end stops; the gripper's must be 0 (homed there)
    gravity_m_s2 = 9.80665

    [tool]                            # optional: the object held in the gripper
    mass_g = 10.0                     # weighs on the load cells
    width_m = 0.010                   # object width between the jaws; 0 = nothing gripped
    preload_n = 8.0                   # grip force at power-up (the jaws closed on it before homing)

    [[plane]]                         # any number of planar surfaces
    name = "table"
    point_m = [0.0, 0.0, 0.05]        # nominal point on the surface
    normal = [0.0, 0.0, 1.0]          # outward (towards the tool); normalised on load
    offset_range_m = 0.0254           # true surface = nominal + U(-a, a) along the normal (seeded)
    stiffness_n_m = 2.0e4             # normal spring, 1 .. 1e7
    damping_n_s_m = 0.0               # normal damper B_E (0 in every built-in scene: the pen damps)
    friction = 0.3                    # Coulomb coefficient along the surface
    half_size_m = [0.15, 0.10]        # optional: a bounded sheet (half extents in its plane)
    depth_m = 0.03                    # optional: no contact beyond this penetration (thin sheets)

    [[plane.steps]]                   # optional: the surface rises by rise_m at at_s (a pad slipped in)
    at_s = 20.0
    rise_m = 0.0127
    ramp_s = 0.2

    [plane.motion]                    # optional: a moving frame
    heave_amplitude_m = 0.02          # vertical motion A sin(2 pi (t - start_s) / heave_period_s)
    heave_period_s = 8.0
    tilt_amplitude_rad = 0.15         # tilt about a horizontal axis through point_m
    tilt_period_s = 12.0
    tilt_axis_rad = 0.0               # direction of that axis in the xy plane
    start_s = 5.0

    [pen]                             # optional (issue 13; defaults and sources: physics/constants.py)
    stiffness_n_m = 3000.0            # tip spring, in series with every surface
    damping_n_s_m = 5.0
    rigid = false                     # true: f = K_E delta + B_E delta' exactly

    [drive]                           # optional: motor (encoder) to link of elbow, shoulder, waist
    backlash_rad = [0.004, 0.004, 0.004]
    stiffness_nm_per_rad = [2000.0, 2000.0, 2000.0]
    damping_nm_s_per_rad = [4.6, 6.0, 6.0]
    rigid = false

    [friction]                        # optional: the arm joints' gear trains
    static_ratio = 1.3                # breakaway / sliding
    load_coefficient = 0.1            # sliding grows by this fraction of the gear torque
    sliding_scale = 1.0               # times the sliding (Coulomb) level; 0 = no gear friction

    [cell]                            # optional: the load cells
    natural_hz = 200.0                # flexure mode with jaw and object
    damping_ratio = 0.03
    inertia = true                    # eq. 2-2: m_E a in the sensed force
    outboard_mass_g = 5.0
    ideal = false                     # true: no flexure mode

    [device]                          # optional: when new voltages reach the motors
    compute_delay_us = 100.0
    mux_slot_us = 0.0                 # multiplexed output: motor i is i slots later

    Any field can be overridden per run: :func:`override_scene` (``--scene-set KEY=VALUE``).

    [crank]                           # optional: a crank with a vertical axis the tool can turn
    center_m = [0.25, 0.0, 0.02]      # axis position; z = bottom of the handle socket
    radius_range_m = [0.04, 0.08]     # the true radius is drawn from this range (seeded)
    handle_height_m = 0.03            # socket depth: engaged while the tip is inside it
    capture_m = 0.01                  # socket radius: engaged within this of the handle
    inertia_kg_m2 = 0.004
    damping_nm_s = 0.02
    friction_nm = 0.02
    stiffness_n_m = 5000.0            # pen-in-socket spring
    coupling_damping_n_s_m = 20.0
    initial_angle_rad = 3.14159       # handle position at power-up (angle from +x)
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from protocol.errors import FileFormatError, line_of, read_user_file

from .physics import constants as pc
from .physics.constants import GRAVITY_M_S2, GRIPPER, MOTORS, N_MOTORS, NOMINAL_POSE_RAD

__all__ = [
    "BUILTIN_SCENES",
    "FORMAT_VERSION",
    "ArmSpec",
    "CellSpec",
    "CrankSpec",
    "DeviceSpec",
    "DriveSpec",
    "FrictionSpec",
    "MotionSpec",
    "PenSpec",
    "PhysicsSpec",
    "PlaneSpec",
    "Scene",
    "StepSpec",
    "ToolSpec",
    "load_scene",
    "loads_scene",
    "override_scene",
    "parse_scene_sets",
    "scene_from_dict",
]

FORMAT_VERSION = 1
# _ORDER: listing order of the first scenes; any others follow
_ORDER = ("free", "table", "pad", "frame", "wall", "crank", "plate")


def _builtin_scenes() -> tuple[str, ...]:
    """The scenes shipped in ``virtual_rhino/scenes/``: adding a scene is adding a file."""
    names = {entry.name[:-5] for entry in (resources.files("virtual_rhino") / "scenes").iterdir()
             if entry.name.endswith(".toml")}  # fmt: skip
    return tuple(sorted(names, key=lambda n: (_ORDER.index(n) if n in _ORDER else len(_ORDER), n)))


BUILTIN_SCENES: tuple[str, ...] = _builtin_scenes()
"""Names of the shipped scenes, found from the files (free, table, pad, frame, wall, crank, ...)."""
MAX_FILE_BYTES = 1 << 20
_NAME_RE = re.compile(r"^[A-Za-z0-9_\-]{1,40}$")
DEFAULT_INITIAL_RAD: tuple[float, ...] = (*NOMINAL_POSE_RAD, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class StepSpec:
    """A rise of the surface along its normal at a given time (the 0.5 in pad of thesis §4.5)."""

    at_s: float
    rise_m: float
    ramp_s: float = 0.2


@dataclass(frozen=True)
class MotionSpec:
    """Sinusoidal heave and tilt of a surface (the space frame of thesis §4.5)."""

    heave_amplitude_m: float = 0.0
    heave_period_s: float = 10.0
    tilt_amplitude_rad: float = 0.0
    tilt_period_s: float = 10.0
    tilt_axis_rad: float = 0.0
    start_s: float = 0.0


@dataclass(frozen=True)
class PlaneSpec:
    """A planar surface: spring-damper normal force and Coulomb friction (see the module schema)."""

    name: str
    point_m: tuple[float, float, float]
    normal: tuple[float, float, float]
    stiffness_n_m: float
    damping_n_s_m: float = 0.0
    friction: float = 0.0
    offset_range_m: float = 0.0
    half_size_m: tuple[float, float] | None = None
    depth_m: float | None = None
    steps: tuple[StepSpec, ...] = ()
    motion: MotionSpec | None = None


@dataclass(frozen=True)
class CrankSpec:
    """A crank of uncertain radius on a vertical axis, turned by the tool tip in its handle socket."""

    center_m: tuple[float, float, float]
    radius_range_m: tuple[float, float]
    handle_height_m: float = 0.03
    capture_m: float = 0.01
    inertia_kg_m2: float = 0.004
    damping_nm_s: float = 0.02
    friction_nm: float = 0.02
    stiffness_n_m: float = 5000.0
    coupling_damping_n_s_m: float = 20.0
    initial_angle_rad: float = 0.0


@dataclass(frozen=True)
class ArmSpec:
    """Initial joint angles (motor order, rad) and gravity."""

    initial_rad: tuple[float, ...] = DEFAULT_INITIAL_RAD
    gravity_m_s2: float = GRAVITY_M_S2


@dataclass(frozen=True)
class ToolSpec:
    """The object in the gripper: its weight and width, and the grip force at power-up."""

    mass_g: float = 0.0
    width_m: float = 0.0
    preload_n: float = 0.0


@dataclass(frozen=True)
class PenSpec:
    """The held pen's tip: a spring and damper in series with every surface (issue 13).

    ``rigid`` makes the tip rigid: the contact force is then exactly ``K_E delta + B_E delta'``.
    """

    stiffness_n_m: float = pc.PEN_STIFFNESS_N_M
    damping_n_s_m: float = pc.PEN_DAMPING_N_S_M
    rigid: bool = False


@dataclass(frozen=True)
class DriveSpec:
    """Transmission between motor (encoder) and link of elbow, shoulder, waist; ``rigid``: one body."""

    backlash_rad: tuple[float, float, float] = pc.DRIVE_BACKLASH_RAD
    stiffness_nm_per_rad: tuple[float, float, float] = pc.DRIVE_STIFFNESS_NM_PER_RAD
    damping_nm_s_per_rad: tuple[float, float, float] = pc.DRIVE_DAMPING_NM_S_PER_RAD
    rigid: bool = False


@dataclass(frozen=True)
class FrictionSpec:
    """Gear-train friction of the arm joints: breakaway above sliding, sliding growing with load."""

    static_ratio: float = pc.FRICTION_STATIC_RATIO
    load_coefficient: float = pc.FRICTION_LOAD_COEFFICIENT
    sliding_scale: float = 1.0
    """Multiplies the joints' sliding (Coulomb) level, the thesis's ``d_f`` (Fig. 4-3): 0 takes the gear-train
    friction out entirely, leaving the linear drive of eq. 4-4 (a diagnostic and the stiff-surface experiment's
    linear loop; no real arm has it).  ``ideal`` keeps 1: the deadband is part of the plant of issue 3."""


@dataclass(frozen=True)
class CellSpec:
    """Load-cell flexure mode and the held mass's inertia in the sensed force (eq. 2-2)."""

    natural_hz: float = pc.CELL_NATURAL_HZ
    damping_ratio: float = pc.CELL_DAMPING_RATIO
    inertia: bool = True
    outboard_mass_g: float = pc.CELL_OUTBOARD_MASS_G
    ideal: bool = False


@dataclass(frozen=True)
class DeviceSpec:
    """When new voltages reach the motors: a compute delay and a multiplexed output's per-motor slot."""

    compute_delay_us: float = float(pc.DEVICE_COMPUTE_DELAY_US)
    mux_slot_us: float = float(pc.DEVICE_MUX_SLOT_US)


@dataclass(frozen=True)
class PhysicsSpec:
    """Every non-ideality of the device; ``PhysicsSpec.ideal()`` has each at its ideal value."""

    pen: PenSpec = PenSpec()
    drive: DriveSpec = DriveSpec()
    friction: FrictionSpec = FrictionSpec()
    cell: CellSpec = CellSpec()
    device: DeviceSpec = DeviceSpec()

    @staticmethod
    def ideal() -> PhysicsSpec:
        """Rigid pen and drive, equal static and sliding friction independent of load, cells without
        dynamics or inertia, no compute delay: the plant of issue 3."""
        return PhysicsSpec(
            pen=PenSpec(rigid=True),
            drive=DriveSpec(backlash_rad=(0.0, 0.0, 0.0), rigid=True),
            friction=FrictionSpec(static_ratio=1.0, load_coefficient=0.0),
            cell=CellSpec(inertia=False, ideal=True),
            device=DeviceSpec(compute_delay_us=0.0, mux_slot_us=0.0),
        )


@dataclass(frozen=True)
class Scene:
    """A loaded, validated scene; the seeded truths (offsets, radius) are drawn by the plant."""

    name: str
    source: str
    description: str = ""
    nominal: dict[str, Any] = field(default_factory=dict)
    arm: ArmSpec = ArmSpec()
    tool: ToolSpec = ToolSpec()
    planes: tuple[PlaneSpec, ...] = ()
    crank: CrankSpec | None = None
    physics: PhysicsSpec = PhysicsSpec()


# --- line numbers ----------------------------------------------------------------------
_HEADER_RE = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"]+)\s*\]\]?")
_KEY_RE = re.compile(r"^\s*([A-Za-z0-9_\-]+)\s*=")


def _line_index(text: str) -> dict[str, int]:
    """Map dotted fields (``plane[1].motion.start_s``) to 1-based lines, best effort."""
    where: dict[str, int] = {}
    counts: dict[str, int] = {}
    prefix = ""
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0]
        m = _HEADER_RE.match(line)
        if m:
            parts = m.group(2).replace('"', "").split(".")
            built = ""
            for i, part in enumerate(parts):
                key = f"{built}.{part}" if built else part
                is_last = i == len(parts) - 1
                if is_last and m.group(1) == "[[":
                    counts[key] = counts.get(key, -1) + 1
                    key = f"{key}[{counts[key]}]"
                elif key in counts:
                    key = f"{key}[{counts[key]}]"
                built = key
            prefix = built
            where.setdefault(prefix, lineno)
            continue
        k = _KEY_RE.match(line)
        if k:
            where.setdefault(f"{prefix}.{k.group(1)}" if prefix else k.group(1), lineno)
    return where


class _Checker:
    """Field-by-field validation raising :class:`FileFormatError` with the line."""

    def __init__(self, source: str, lines: dict[str, int]) -> None:
        self.source = source
        self.lines = lines

    def error(self, fld: str, problem: str) -> FileFormatError:
        return FileFormatError(self.source, line_of(self.lines, fld), fld, problem)

    def table(self, data: Any, fld: str, allowed: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.error(fld, "must be a table")
        for key in data:
            if key not in allowed:
                raise self.error(f"{fld}.{key}" if fld else key, f"unknown field (allowed: {', '.join(allowed)})")
        return data

    def number(self, data: dict[str, Any], fld: str, key: str, lo: float, hi: float, default: float | None) -> float:
        name = f"{fld}.{key}" if fld else key
        if key not in data:
            if default is None:
                raise self.error(name, "required field is missing")
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"must be a number, got {type(value).__name__}")
        v = float(value)
        if not math.isfinite(v) or not lo <= v <= hi:
            raise self.error(name, f"{v!r} is outside [{lo:g}, {hi:g}]")
        return v

    def vector(self, data: dict[str, Any], fld: str, key: str, n: int, lo: float, hi: float) -> tuple[float, ...]:
        name = f"{fld}.{key}" if fld else key
        value = data.get(key)
        if not isinstance(value, list) or len(value) != n:
            raise self.error(name, f"must be a list of {n} numbers")
        out = []
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise self.error(f"{name}[{i}]", "must be a number")
            v = float(item)
            if not math.isfinite(v) or not lo <= v <= hi:
                raise self.error(f"{name}[{i}]", f"{v!r} is outside [{lo:g}, {hi:g}]")
            out.append(v)
        return tuple(out)


# The non-ideality tables: field -> (kind, lo, hi); kind "num", "vec3" (elbow shoulder waist) or "bool".
_PHYSICS_FIELDS: dict[str, dict[str, tuple[str, float, float]]] = {
    "pen": {"stiffness_n_m": ("num", 1.0, 1e7), "damping_n_s_m": ("num", 0.0, 1e5), "rigid": ("bool", 0, 1)},
    "drive": {
        "backlash_rad": ("vec3", 0.0, 0.1),
        "stiffness_nm_per_rad": ("vec3", 1.0, 1e6),
        "damping_nm_s_per_rad": ("vec3", 0.0, 1e3),
        "rigid": ("bool", 0, 1),
    },
    "friction": {
        "static_ratio": ("num", 1.0, 5.0), "load_coefficient": ("num", 0.0, 1.0), "sliding_scale": ("num", 0.0, 5.0),
    },
    "cell": {
        "natural_hz": ("num", 1.0, 1e4),
        "damping_ratio": ("num", 0.0, 10.0),
        "inertia": ("bool", 0, 1),
        "outboard_mass_g": ("num", 0.0, 500.0),
        "ideal": ("bool", 0, 1),
    },
    "device": {"compute_delay_us": ("num", 0.0, 1e4), "mux_slot_us": ("num", 0.0, 1e3)},
}
_PHYSICS_TABLES = tuple(_PHYSICS_FIELDS)
_PHYSICS_CLASSES: dict[str, type] = {
    "pen": PenSpec,
    "drive": DriveSpec,
    "friction": FrictionSpec,
    "cell": CellSpec,
    "device": DeviceSpec,
}


def _check_value(err: Any, name: str, kind: str, lo: float, hi: float, value: Any) -> Any:
    """Validate one physics value (``err(field, problem)`` builds the exception)."""
    if kind == "bool":
        if not isinstance(value, bool):
            raise err(name, f"must be true or false, got {value!r}")
        return value
    if kind == "vec3":
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise err(name, "must be a list of 3 numbers (elbow, shoulder, waist)")
        return tuple(_check_value(err, f"{name}[{i}]", "num", lo, hi, v) for i, v in enumerate(value))
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise err(name, f"must be a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v) or not lo <= v <= hi:
        raise err(name, f"{v!r} is outside [{lo:g}, {hi:g}]")
    return v


def _physics(chk: _Checker, d: dict[str, Any]) -> PhysicsSpec:
    parts: dict[str, Any] = {}
    for table, fields in _PHYSICS_FIELDS.items():
        if table not in d:
            continue
        td = chk.table(d[table], table, tuple(fields))
        values = {key: _check_value(chk.error, f"{table}.{key}", *fields[key], raw) for key, raw in td.items()}
        parts[table] = _PHYSICS_CLASSES[table](**values)
    return PhysicsSpec(**parts)


_TOP = ("version", "name", "description", "nominal", "arm", "tool", "plane", "crank", *_PHYSICS_TABLES)
_PLANE = (
    "name",
    "point_m",
    "normal",
    "offset_range_m",
    "stiffness_n_m",
    "damping_n_s_m",
    "friction",
    "half_size_m",
    "depth_m",
    "steps",
    "motion",
)
_MOTION = ("heave_amplitude_m", "heave_period_s", "tilt_amplitude_rad", "tilt_period_s", "tilt_axis_rad", "start_s")
_CRANK = (
    "center_m",
    "radius_range_m",
    "handle_height_m",
    "capture_m",
    "inertia_kg_m2",
    "damping_nm_s",
    "friction_nm",
    "stiffness_n_m",
    "coupling_damping_n_s_m",
    "initial_angle_rad",
)
_BIG = 1e9


def _plane(chk: _Checker, raw: Any, fld: str) -> PlaneSpec:
    d = chk.table(raw, fld, _PLANE)
    name = d.get("name", fld)
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise chk.error(f"{fld}.name", "must be a short name of letters, digits, '_' or '-'")
    point = chk.vector(d, fld, "point_m", 3, -10.0, 10.0)
    normal = chk.vector(d, fld, "normal", 3, -1e3, 1e3)
    norm = math.sqrt(sum(c * c for c in normal))
    if norm < 1e-9:
        raise chk.error(f"{fld}.normal", "must not be the zero vector")
    unit = (normal[0] / norm, normal[1] / norm, normal[2] / norm)
    half: tuple[float, float] | None = None
    if "half_size_m" in d:
        h = chk.vector(d, fld, "half_size_m", 2, 1e-3, 10.0)
        half = (h[0], h[1])
    depth = chk.number(d, fld, "depth_m", 1e-4, 10.0, 0.0) if "depth_m" in d else None
    steps_raw = d.get("steps", [])
    if not isinstance(steps_raw, list):
        raise chk.error(f"{fld}.steps", "must be an array of tables ([[plane.steps]])")
    steps = []
    for j, s in enumerate(steps_raw):
        sf = f"{fld}.steps[{j}]"
        sd = chk.table(s, sf, ("at_s", "rise_m", "ramp_s"))
        steps.append(
            StepSpec(
                at_s=chk.number(sd, sf, "at_s", 0.0, _BIG, None),
                rise_m=chk.number(sd, sf, "rise_m", -0.5, 0.5, None),
                ramp_s=chk.number(sd, sf, "ramp_s", 0.0, 60.0, 0.2),
            )
        )
    motion = None
    if "motion" in d:
        mf = f"{fld}.motion"
        md = chk.table(d["motion"], mf, _MOTION)
        motion = MotionSpec(
            heave_amplitude_m=chk.number(md, mf, "heave_amplitude_m", 0.0, 0.5, 0.0),
            heave_period_s=chk.number(md, mf, "heave_period_s", 0.1, 1e4, 10.0),
            tilt_amplitude_rad=chk.number(md, mf, "tilt_amplitude_rad", 0.0, 1.0, 0.0),
            tilt_period_s=chk.number(md, mf, "tilt_period_s", 0.1, 1e4, 10.0),
            tilt_axis_rad=chk.number(md, mf, "tilt_axis_rad", -2 * math.pi, 2 * math.pi, 0.0),
            start_s=chk.number(md, mf, "start_s", 0.0, _BIG, 0.0),
        )
    return PlaneSpec(
        name=name,
        point_m=(point[0], point[1], point[2]),
        normal=unit,
        stiffness_n_m=chk.number(d, fld, "stiffness_n_m", 1.0, 1e7, None),
        damping_n_s_m=chk.number(d, fld, "damping_n_s_m", 0.0, 1e5, 0.0),
        friction=chk.number(d, fld, "friction", 0.0, 2.0, 0.0),
        offset_range_m=chk.number(d, fld, "offset_range_m", 0.0, 0.5, 0.0),
        half_size_m=half,
        depth_m=depth,
        steps=tuple(steps),
        motion=motion,
    )


def _crank(chk: _Checker, raw: Any) -> CrankSpec:
    fld = "crank"
    d = chk.table(raw, fld, _CRANK)
    c = chk.vector(d, fld, "center_m", 3, -10.0, 10.0)
    rr = chk.vector(d, fld, "radius_range_m", 2, 0.005, 1.0)
    if rr[0] > rr[1]:
        raise chk.error(f"{fld}.radius_range_m", f"lower bound {rr[0]} exceeds upper bound {rr[1]}")
    return CrankSpec(
        center_m=(c[0], c[1], c[2]),
        radius_range_m=(rr[0], rr[1]),
        handle_height_m=chk.number(d, fld, "handle_height_m", 1e-3, 0.5, 0.03),
        capture_m=chk.number(d, fld, "capture_m", 1e-3, 0.1, 0.01),
        inertia_kg_m2=chk.number(d, fld, "inertia_kg_m2", 1e-5, 10.0, 0.004),
        damping_nm_s=chk.number(d, fld, "damping_nm_s", 0.0, 100.0, 0.02),
        friction_nm=chk.number(d, fld, "friction_nm", 0.0, 100.0, 0.02),
        stiffness_n_m=chk.number(d, fld, "stiffness_n_m", 1.0, 1e6, 5000.0),
        coupling_damping_n_s_m=chk.number(d, fld, "coupling_damping_n_s_m", 0.0, 1e4, 20.0),
        initial_angle_rad=chk.number(d, fld, "initial_angle_rad", -2 * math.pi, 2 * math.pi, 0.0),
    )


def scene_from_dict(data: Any, source: str = "<scene>", lines: dict[str, int] | None = None) -> Scene:
    """Validate parsed TOML data and build a :class:`Scene`.

    Parameters
    ----------
    data
        The parsed document.
    source
        Name used in error messages (the file path).
    lines
        Field-to-line map from :func:`_line_index`, if the text is known.

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    FileFormatError
        Naming the file, line and field of the first problem found.
    """
    chk = _Checker(source, lines or {})
    d = chk.table(data, "", _TOP)
    if "version" not in d:
        raise chk.error("version", "required field is missing (version = 1)")
    if d["version"] != FORMAT_VERSION or isinstance(d["version"], bool):
        raise chk.error("version", f"unsupported scene format version {d['version']!r} (this reader: 1)")
    name = d.get("name")
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise chk.error("name", "required: a short name of letters, digits, '_' or '-'")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise chk.error("description", "must be a string")
    nominal = d.get("nominal", {})
    if not isinstance(nominal, dict):
        raise chk.error("nominal", "must be a table")
    for key, value in nominal.items():
        ok = isinstance(value, int | float | str | bool) or (
            isinstance(value, list) and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        )
        if not ok:
            raise chk.error(f"nominal.{key}", "must be a number, string, boolean or list of numbers")
    arm = ArmSpec()
    if "arm" in d:
        ad = chk.table(d["arm"], "arm", ("initial_rad", "gravity_m_s2"))
        init = chk.vector(ad, "arm", "initial_rad", N_MOTORS, -10.0, 10.0) if "initial_rad" in ad else arm.initial_rad
        for i, (angle, motor) in enumerate(zip(init, MOTORS, strict=True)):
            if i == GRIPPER:
                if angle != 0.0:
                    raise chk.error(f"arm.initial_rad[{i}]", "the gripper is homed where it powers up: use 0")
            elif not motor.lower_rad <= angle <= motor.upper_rad:
                raise chk.error(
                    f"arm.initial_rad[{i}]",
                    f"{motor.name} {angle!r} rad is beyond its end stops [{motor.lower_rad}, {motor.upper_rad}]",
                )
        arm = ArmSpec(initial_rad=init, gravity_m_s2=chk.number(ad, "arm", "gravity_m_s2", 0.0, 30.0, GRAVITY_M_S2))
    tool = ToolSpec()
    if "tool" in d:
        td = chk.table(d["tool"], "tool", ("mass_g", "width_m", "preload_n"))
        tool = ToolSpec(
            mass_g=chk.number(td, "tool", "mass_g", 0.0, 500.0, 0.0),
            width_m=chk.number(td, "tool", "width_m", 0.0, 0.06, 0.0),
            preload_n=chk.number(td, "tool", "preload_n", 0.0, 50.0, 0.0),
        )
        if tool.preload_n > 0.0 and tool.width_m <= 0.0:
            raise chk.error("tool.preload_n", "a grip preload needs an object: set tool.width_m > 0")
    planes_raw = d.get("plane", [])
    if not isinstance(planes_raw, list):
        raise chk.error("plane", "must be an array of tables ([[plane]])")
    planes = tuple(_plane(chk, p, f"plane[{i}]") for i, p in enumerate(planes_raw))
    crank = _crank(chk, d["crank"]) if "crank" in d else None
    physics = _physics(chk, d)
    return Scene(
        name=name,
        source=source,
        description=desc,
        nominal=dict(nominal),
        arm=arm,
        tool=tool,
        planes=planes,
        crank=crank,
        physics=physics,
    )


_TOML_POS_RE = re.compile(r"\(at line (\d+), column (\d+)\)")


def loads_scene(text: str, source: str = "<scene>") -> Scene:
    """Parse and validate scene TOML text.

    Parameters
    ----------
    text
        The TOML document.
    source
        Name for error messages.

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    FileFormatError
        On a TOML syntax error (with its line) or any invalid field.
    """
    try:
        data = tomllib.loads(text)
    except RecursionError as exc:  # arrays or inline tables nested hundreds deep
        raise FileFormatError(source, 0, "", "TOML nested too deeply to be a scene") from exc
    except tomllib.TOMLDecodeError as exc:
        m = _TOML_POS_RE.search(str(exc))
        line = int(m.group(1)) if m else 0
        raise FileFormatError(source, line, "", f"TOML syntax: {exc}") from exc
    return scene_from_dict(data, source, _line_index(text))


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a built-in scene by name or any scene file by path.

    Parameters
    ----------
    name_or_path
        One of :data:`BUILTIN_SCENES`, or a path to a ``.toml`` file.

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    FileFormatError
        If the file is missing, unreadable, too large, not UTF-8 or invalid.
    """
    text_name = str(name_or_path)
    if text_name in BUILTIN_SCENES:
        ref = resources.files("virtual_rhino") / "scenes" / f"{text_name}.toml"
        return loads_scene(ref.read_text(encoding="utf-8"), f"<builtin>/{text_name}.toml")
    path = Path(name_or_path)
    try:  # regular files only, size checked before reading (a FIFO or /dev/zero must not hang the device)
        blob = read_user_file(str(path), MAX_FILE_BYTES, "scene file")
    except FileFormatError as exc:
        known = ", ".join(BUILTIN_SCENES)
        raise FileFormatError(str(path), 0, "", f"{exc.problem}; built-in scenes: {known}") from exc
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = blob[: exc.start].count(b"\n") + 1
        raise FileFormatError(str(path), line, "", f"not UTF-8 text (byte 0x{blob[exc.start]:02x})") from exc
    return loads_scene(text, str(path))


# --- per-run overrides (--scene-set; docs/PHYSICS_INTERFACE.md) --------------------------
OVERRIDE_SOURCE = "--scene-set"
_TRUE_WORDS = ("true", "1", "yes", "on")
_FALSE_WORDS = ("false", "0", "no", "off")
_PLANE_FIELDS: dict[str, tuple[str, float, float]] = {
    "stiffness_n_m": ("num", 1.0, 1e7),
    "damping_n_s_m": ("num", 0.0, 1e5),
    "friction": ("num", 0.0, 2.0),
    "offset_range_m": ("num", 0.0, 0.5),
}
_WORLD_FIELDS: dict[str, tuple[str, float, float]] = {
    "tool.mass_g": ("num", 0.0, 500.0),
    "arm.gravity_m_s2": ("num", 0.0, 30.0),
}
_ELEMENT_RE = re.compile(r"^(?P<name>[a-z_]+)\[(?P<index>[0-2])\]$")


def _override_error(key: str, problem: str) -> FileFormatError:
    return FileFormatError(OVERRIDE_SOURCE, 0, key, problem)


def parse_scene_sets(text: str) -> dict[str, str]:
    """Parse ``KEY=VALUE[,KEY=VALUE...]`` (the ``--scene-set`` option) into an ordered dict.

    Parameters
    ----------
    text
        The option's value; empty items are ignored.

    Returns
    -------
    dict
        Keys to value strings, in the order given (a key given twice keeps its last value).

    Raises
    ------
    FileFormatError
        For an item without ``=`` or with an empty key.
    """
    out: dict[str, str] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise _override_error(item, "expected KEY=VALUE")
        out.pop(key, None)
        out[key] = value.strip()
    return out


def _coerce(key: str, kind: str, lo: float, hi: float, raw: object) -> Any:
    """A value from the command line (string) or Python (number/bool), checked like the file's."""
    value: Any = raw
    if isinstance(raw, str):
        word = raw.strip().lower()
        if kind == "bool":
            if word not in _TRUE_WORDS + _FALSE_WORDS:
                raise _override_error(key, f"must be true or false, got {raw!r}")
            value = word in _TRUE_WORDS
        else:
            try:
                value = float(word)
            except ValueError:
                raise _override_error(key, f"must be a number, got {raw!r}") from None
    elif kind == "bool" and isinstance(raw, int | float) and not isinstance(raw, bool) and raw in (0, 1):
        value = bool(raw)
    if kind == "vec3" and not isinstance(value, list | tuple):
        value = [value] * 3
    return _check_value(_override_error, key, kind, lo, hi, value)


def override_scene(scene: Scene, sets: Mapping[str, object]) -> Scene:
    """A copy of a scene with fields replaced (``--scene-set``; keys in docs/PHYSICS_INTERFACE.md).

    Parameters
    ----------
    scene
        The loaded scene.
    sets
        Keys such as ``plane.table.damping_n_s_m``, ``plane.*.stiffness_n_m``, ``pen.rigid``,
        ``drive.backlash_rad`` (a scalar sets all three joints) or ``drive.backlash_rad[2]``,
        ``friction.static_ratio``, ``cell.natural_hz``, ``device.compute_delay_us``,
        ``tool.mass_g``, ``arm.gravity_m_s2`` and ``ideal`` (every non-ideality off; applied
        first).  Values are strings (parsed) or numbers/booleans.

    Returns
    -------
    Scene
        The new scene (the argument is not changed).

    Raises
    ------
    FileFormatError
        With ``--scene-set`` as the file and the key as the field, for an unknown key, a value
        of the wrong kind or one outside the field's range.
    """
    items = list(sets.items())
    for key, raw in items:
        if key == "ideal" and _coerce(key, "bool", 0, 1, raw):
            scene = replace(scene, physics=PhysicsSpec.ideal())
    for key, raw in items:
        if key == "ideal":
            continue
        head, _, rest = key.partition(".")
        if head in _PHYSICS_FIELDS:
            m = _ELEMENT_RE.match(rest)
            fname = m.group("name") if m else rest
            fields = _PHYSICS_FIELDS[head]
            if fname not in fields:
                raise _override_error(key, f"unknown field (allowed: {', '.join(fields)})")
            kind, lo, hi = fields[fname]
            part = getattr(scene.physics, head)
            if m is not None:
                if kind != "vec3":
                    raise _override_error(key, "only list fields take an index")
                elems = list(getattr(part, fname))
                elems[int(m.group("index"))] = _coerce(key, "num", lo, hi, raw)
                value: Any = tuple(elems)
            else:
                value = _coerce(key, kind, lo, hi, raw)
            scene = replace(scene, physics=replace(scene.physics, **{head: replace(part, **{fname: value})}))
        elif head == "plane":
            pname, _, fname = rest.partition(".")
            if fname not in _PLANE_FIELDS:
                raise _override_error(key, f"unknown plane field (allowed: {', '.join(_PLANE_FIELDS)})")
            names = [p.name for p in scene.planes]
            if pname != "*" and pname not in names:
                raise _override_error(key, f"scene {scene.name!r} has no plane {pname!r} (planes: {names or 'none'})")
            value = _coerce(key, *_PLANE_FIELDS[fname], raw)
            planes = tuple(replace(p, **{fname: value}) if pname in ("*", p.name) else p for p in scene.planes)
            scene = replace(scene, planes=planes)
        elif key in _WORLD_FIELDS:
            value = _coerce(key, *_WORLD_FIELDS[key], raw)
            if key == "tool.mass_g":
                scene = replace(scene, tool=replace(scene.tool, mass_g=value))
            else:
                scene = replace(scene, arm=replace(scene.arm, gravity_m_s2=value))
        else:
            known = ", ".join(("ideal", *(f"{t}.*" for t in _PHYSICS_FIELDS), "plane.NAME.*", *_WORLD_FIELDS))
            raise _override_error(key, f"unknown key (known: {known})")
    return scene
