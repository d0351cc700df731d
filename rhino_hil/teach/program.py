"""Teach-and-playback programs: named waypoints in task coordinates, saved as TOML.

A program is what the thesis's "simple top level routine" taught and played
back (§4.5): a list of reference points, each reached by a straight line in the
task frame whose segment carries its own speed and impedance settings.  On disk
it is a small TOML file::

    version = 1
    name = "letters"
    frame = "cylindrical"          # or "cartesian"

    [defaults]                     # every waypoint inherits these
    speed_mm_s = 20.0
    accel_mm_s2 = 200.0
    impedance = true
    preset = "writing"

    [[waypoints]]
    name = "above"
    r_m = 0.30                     # cylindrical: r_m, z_m, psi_rad
    z_m = 0.08                     # cartesian:   x_m, y_m, z_m
    psi_rad = 0.0
    speed_mm_s = 40.0              # the segment that arrives here
    dwell_s = 0.2
    contact = false                # True: the segment is meant to touch (metrics)
    stiffness = [2000.0, 20.0, 180.0]   # optional per-axis K (N/m, N m/rad on psi)
    damping = [0.0, 0.0, 0.0]           # optional per-axis B (N s/m, N m s/rad)
    p_gain = [2.0, 0.5, 2.0]            # optional workspace gain P of Fig. 4-2

Files are parsed as data only (:mod:`tomllib`, nothing is evaluated), checked
field by field, and every problem raises :class:`rhino_hil.errors.ProgramError`
naming the file, the line and the field.  :func:`save_program` writes atomically:
a temporary file in the same directory, ``fsync``, then :func:`os.replace`.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from protocol.errors import FileFormatError, line_of, read_user_file
from rhino_hil.errors import ProgramError
from rhino_hil.teach.plan_check import check_plan
from rhino_hil.vocabulary import DEFAULT_ACCEL_MM_S2, DEFAULT_SPEED_MM_S

__all__ = [
    "FORMAT_VERSION",
    "FRAMES",
    "POSE_KEYS",
    "PRESETS",
    "Program",
    "Waypoint",
    "dumps_program",
    "load_program",
    "loads_program",
    "program_from_dict",
    "save_program",
]

FORMAT_VERSION = 1
"""The program file format this module reads and writes."""

FRAMES = ("cylindrical", "cartesian")
"""Task frames a program may be written in (DESIGN §1)."""

POSE_KEYS: dict[str, tuple[str, str, str]] = {
    "cylindrical": ("r_m", "z_m", "psi_rad"),
    "cartesian": ("x_m", "y_m", "z_m"),
}
"""Waypoint coordinate keys per frame, in task-vector order."""

PRESETS = ("stiff", "writing", "free")
"""Impedance presets a segment may select (DESIGN §4)."""

MAX_FILE_BYTES = 1 << 20
MAX_WAYPOINTS = 10_000
MAX_NAME_CHARS = 40
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.:+\-]*$")

# Sanity bounds: a value outside these is a typo, not a wish.  The XR-1 reaches
# about 0.46 m (two 9 in links); the limits below leave room for either frame.
_POSE_BOUNDS: dict[str, tuple[float, float]] = {
    "r_m": (0.0, 1.0),
    "x_m": (-1.0, 1.0),
    "y_m": (-1.0, 1.0),
    "z_m": (-0.5, 1.0),
    "psi_rad": (-2.0 * math.pi, 2.0 * math.pi),
}
_SETTING_BOUNDS: dict[str, tuple[float, float]] = {
    "speed_mm_s": (0.01, 500.0),
    "accel_mm_s2": (0.1, 10_000.0),
    "dwell_s": (0.0, 3600.0),
}
_VECTOR_BOUNDS: dict[str, tuple[float, float]] = {
    "stiffness": (0.0, 1e6),  # N/m (N m/rad on psi); 0 = no spring (needs damping)
    "damping": (0.0, 1e5),  # N s/m (N m s/rad on psi)
    "p_gain": (0.0, 100.0),  # dimensionless workspace gain of Fig. 4-2
}

_SETTING_KEYS = (
    "speed_mm_s", "accel_mm_s2", "impedance", "preset", "stiffness", "damping", "p_gain", "dwell_s", "contact",
)
_TOP_KEYS = ("version", "name", "frame", "description", "defaults", "waypoints")

_BUILTIN_DEFAULTS: dict[str, Any] = {
    "speed_mm_s": DEFAULT_SPEED_MM_S,
    "accel_mm_s2": DEFAULT_ACCEL_MM_S2,
    "impedance": True,
    "preset": None,
    "stiffness": None,
    "damping": None,
    "p_gain": None,
    "dwell_s": 0.0,
    "contact": False,
}


@dataclass(frozen=True)
class Waypoint:
    """One taught point and the settings of the segment that arrives at it.

    Attributes
    ----------
    name
        Unique label within the program.
    pose
        Task coordinates in the program's frame: ``(r_m, z_m, psi_rad)`` or ``(x_m, y_m, z_m)``.
    speed_mm_s, accel_mm_s2
        Tool-tip speed and acceleration limits of the arriving segment.
    impedance
        Impedance control on (compliant) or off (stiff position control) on the segment.
    preset
        Gain preset applied at the segment start (``None``: keep the current gains).
    stiffness
        Per-axis stiffness override in task units (N/m, N m/rad on ``psi``), or ``None``.
    damping
        Per-axis reference-model damping override (N s/m, N m s/rad on ``psi``), or ``None``.
    p_gain
        Per-axis workspace gain P of thesis Fig. 4-2 (dimensionless), or ``None``.
    dwell_s
        Time to hold the pose after arriving.
    contact
        The segment is meant to be in contact (used by summaries and scenario metrics).
    """

    name: str
    pose: tuple[float, float, float]
    speed_mm_s: float = DEFAULT_SPEED_MM_S
    accel_mm_s2: float = DEFAULT_ACCEL_MM_S2
    impedance: bool = True
    preset: str | None = None
    stiffness: tuple[float, float, float] | None = None
    dwell_s: float = 0.0
    contact: bool = False
    damping: tuple[float, float, float] | None = None
    p_gain: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Program:
    """A named, versioned list of waypoints in one task frame."""

    name: str
    frame: str
    waypoints: tuple[Waypoint, ...]
    description: str = ""
    version: int = FORMAT_VERSION
    defaults: dict[str, Any] = field(default_factory=dict, compare=False)

    def __len__(self) -> int:
        return len(self.waypoints)

    def index_of(self, name: str) -> int:
        """Index of the waypoint called ``name`` (raises ``KeyError``)."""
        for i, wp in enumerate(self.waypoints):
            if wp.name == name:
                return i
        raise KeyError(name)

    def with_waypoint(self, wp: Waypoint) -> Program:
        """A copy with ``wp`` appended, or replacing the waypoint of the same name."""
        wps = list(self.waypoints)
        for i, old in enumerate(wps):
            if old.name == wp.name:
                wps[i] = wp
                break
        else:
            wps.append(wp)
        return replace(self, waypoints=tuple(wps))

    def to_dict(self) -> dict[str, Any]:
        """The program as plain data (the TOML structure), ready for :func:`program_from_dict`."""
        keys = POSE_KEYS[self.frame]
        wps: list[dict[str, Any]] = []
        for wp in self.waypoints:
            d: dict[str, Any] = {"name": wp.name}
            d.update({k: float(v) for k, v in zip(keys, wp.pose, strict=True)})
            d["speed_mm_s"] = wp.speed_mm_s
            d["accel_mm_s2"] = wp.accel_mm_s2
            d["impedance"] = wp.impedance
            if wp.preset is not None:
                d["preset"] = wp.preset
            for key in ("stiffness", "damping", "p_gain"):
                vec = getattr(wp, key)
                if vec is not None:
                    d[key] = list(vec)
            d["dwell_s"] = wp.dwell_s
            d["contact"] = wp.contact
            wps.append(d)
        out: dict[str, Any] = {"version": self.version, "name": self.name, "frame": self.frame}
        if self.description:
            out["description"] = self.description
        out["waypoints"] = wps
        return out


# -- locating fields in the source text ---------------------------------------------------------

_HEADER_RE = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_\-]+)\s*\]\]?")
_KEY_RE = re.compile(r"^\s*([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=")


def _line_index(text: str) -> dict[str, int]:
    """Map dotted field names (``waypoints[2].speed_mm_s``) to 1-based source lines, best effort."""
    where: dict[str, int] = {}
    table = ""
    counts: dict[str, int] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        m = _HEADER_RE.match(raw)
        if m:
            name = m.group(2)
            if m.group(1) == "[[":
                idx = counts.get(name, 0)
                counts[name] = idx + 1
                table = f"{name}[{idx}]"
            else:
                table = name
            where.setdefault(table, lineno)
            continue
        k = _KEY_RE.match(raw)
        if k:
            key = k.group(1).strip('"')
            where.setdefault(f"{table}.{key}" if table else key, lineno)
    return where


class _Checker:
    """Validates plain data field by field, raising :class:`ProgramError` with the line."""

    def __init__(self, source: str, lines: dict[str, int]) -> None:
        self.source = source
        self.lines = lines

    def fail(self, fld: str, problem: str) -> ProgramError:
        return ProgramError(self.source, line_of(self.lines, fld), fld, problem)

    def number(self, fld: str, value: Any, lo: float, hi: float) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(fld, f"expected a number, got {_kind(value)}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(fld, f"expected a finite number, got {value!r}")
        if not lo <= x <= hi:
            raise self.fail(fld, f"{x:g} is outside the sensible range [{lo:g}, {hi:g}]")
        return x

    def boolean(self, fld: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.fail(fld, f"expected true or false, got {_kind(value)}")
        return value

    def text(self, fld: str, value: Any, *, max_chars: int, pattern: re.Pattern[str] | None = None) -> str:
        if not isinstance(value, str):
            raise self.fail(fld, f"expected a string, got {_kind(value)}")
        if len(value) > max_chars:
            raise self.fail(fld, f"longer than {max_chars} characters")
        if pattern is not None and not pattern.match(value):
            raise self.fail(fld, f"{value!r} is not a valid name (letters, digits, space, _ . : + -)")
        return value

    def choice(self, fld: str, value: Any, options: tuple[str, ...]) -> str:
        if not isinstance(value, str) or value not in options:
            raise self.fail(fld, f"expected one of {', '.join(options)}, got {value!r}")
        return value

    def table(self, fld: str, value: Any, allowed: tuple[str, ...]) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(fld, f"expected a table, got {_kind(value)}")
        for key in value:
            if key not in allowed:
                sub = f"{fld}.{key}" if fld else str(key)
                raise self.fail(sub, f"unknown key {key!r} (allowed: {', '.join(allowed)})")
        return value

    def settings(self, fld: str, data: Mapping[str, Any], base: dict[str, Any]) -> dict[str, Any]:
        out = dict(base)
        for key in _SETTING_KEYS:
            if key not in data:
                continue
            sub = f"{fld}.{key}" if fld else key
            value = data[key]
            if key in _SETTING_BOUNDS:
                out[key] = self.number(sub, value, *_SETTING_BOUNDS[key])
            elif key in ("impedance", "contact"):
                out[key] = self.boolean(sub, value)
            elif key == "preset":
                out[key] = self.choice(sub, value, PRESETS)
            elif key in _VECTOR_BOUNDS:
                if not isinstance(value, list) or len(value) != 3:
                    raise self.fail(sub, f"expected a list of 3 numbers (one per task axis), got {_kind(value)}")
                out[key] = tuple(self.number(f"{sub}[{i}]", v, *_VECTOR_BOUNDS[key]) for i, v in enumerate(value))
        return out


def _check_gains(chk: _Checker, fld: str, wp: Waypoint, frame: str) -> None:
    """Refuse K = B = M = 0 on an axis (eq. 2-29 then leaves x_d undefined) where the file fixes all three."""
    from rhino_hil.control import defaults as td

    preset = td.PRESETS[wp.preset][frame] if wp.preset is not None and wp.preset in td.PRESETS else None
    for axis in range(3):
        k = wp.stiffness[axis] if wp.stiffness is not None else (preset[axis].stiffness if preset else None)
        b = wp.damping[axis] if wp.damping is not None else (preset[axis].damping if preset else None)
        m = preset[axis].mass if preset else 0.0 if wp.stiffness is not None and wp.damping is not None else None
        if k == 0.0 and b == 0.0 and m == 0.0 and wp.impedance:
            key = "stiffness" if wp.stiffness is not None else "damping"
            raise chk.fail(f"{fld}.{key}", f"axis {axis}: stiffness K = damping B = mass M = 0 leaves the reference "
                           "model without spring, damper or mass (eq. 2-29): give K or B")  # fmt: skip


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, Mapping):
        return "a table"
    return type(value).__name__


def program_from_dict(data: Any, source: str = "<program>", lines: dict[str, int] | None = None) -> Program:
    """Validate plain data (a parsed TOML document, or a pendant's dict) into a :class:`Program`.

    Parameters
    ----------
    data
        The document: ``version``, ``name``, ``frame``, optional ``description``
        and ``defaults``, and the ``waypoints`` list.
    source
        Name used in error messages (a path, or ``<command>``).
    lines
        Field-to-line map for error messages (from the source text), if any.

    Raises
    ------
    ProgramError
        On the first field that is missing, of the wrong type, unknown or absurd.
    """
    chk = _Checker(source, lines or {})
    doc = chk.table("", data, _TOP_KEYS)
    if "version" not in doc:
        raise chk.fail("version", f"missing; this reader understands version = {FORMAT_VERSION}")
    version = doc["version"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise chk.fail("version", f"expected an integer, got {_kind(version)}")
    if version != FORMAT_VERSION:
        raise chk.fail("version", f"format version {version} is not supported (this reader: {FORMAT_VERSION})")
    name = chk.text("name", doc.get("name", "program"), max_chars=MAX_NAME_CHARS, pattern=_NAME_RE)
    frame = chk.choice("frame", doc.get("frame", "cylindrical"), FRAMES)
    description = chk.text("description", doc.get("description", ""), max_chars=2000)
    defaults_doc = chk.table("defaults", doc.get("defaults", {}), _SETTING_KEYS)
    defaults = chk.settings("defaults", defaults_doc, _BUILTIN_DEFAULTS)
    raw_wps = doc.get("waypoints")
    if raw_wps is None:
        raise chk.fail("waypoints", "missing; a program needs at least one [[waypoints]] entry")
    if not isinstance(raw_wps, list):
        raise chk.fail("waypoints", f"expected a list of tables ([[waypoints]]), got {_kind(raw_wps)}")
    if not 1 <= len(raw_wps) <= MAX_WAYPOINTS:
        raise chk.fail("waypoints", f"a program has 1 to {MAX_WAYPOINTS} waypoints, this one has {len(raw_wps)}")
    keys = POSE_KEYS[frame]
    seen: set[str] = set()
    wps: list[Waypoint] = []
    for i, raw in enumerate(raw_wps):
        fld = f"waypoints[{i}]"
        wp_doc = chk.table(fld, raw, ("name", *keys, *_SETTING_KEYS))
        wp_name = chk.text(f"{fld}.name", wp_doc.get("name", f"p{i + 1}"), max_chars=MAX_NAME_CHARS, pattern=_NAME_RE)
        if wp_name in seen:
            raise chk.fail(f"{fld}.name", f"duplicate waypoint name {wp_name!r}")
        seen.add(wp_name)
        pose: list[float] = []
        for key in keys:
            if key not in wp_doc:
                raise chk.fail(f"{fld}.{key}", f"missing (a {frame} waypoint needs {', '.join(keys)})")
            pose.append(chk.number(f"{fld}.{key}", wp_doc[key], *_POSE_BOUNDS[key]))
        s = chk.settings(fld, wp_doc, defaults)
        wps.append(
            Waypoint(
                name=wp_name,
                pose=(pose[0], pose[1], pose[2]),
                speed_mm_s=s["speed_mm_s"],
                accel_mm_s2=s["accel_mm_s2"],
                impedance=s["impedance"],
                preset=s["preset"],
                stiffness=s["stiffness"],
                dwell_s=s["dwell_s"],
                contact=s["contact"],
                damping=s["damping"],
                p_gain=s["p_gain"],
            )
        )
    for i, wp in enumerate(wps):  # gains that would leave the reference model undefined mid-motion
        _check_gains(chk, f"waypoints[{i}]", wp, frame)
    # joint limits and singularities, before anything moves
    check_plan([wp.pose for wp in wps], frame, chk.fail, contact=[wp.contact for wp in wps])
    return Program(
        name=name, frame=frame, waypoints=tuple(wps), description=description, version=version, defaults=defaults
    )


_TOML_POS_RE = re.compile(r"\(at line (\d+), column (\d+)\)")


def loads_program(text: str, source: str = "<string>") -> Program:
    """Parse and validate program text (TOML).

    Raises
    ------
    ProgramError
        On a syntax error (with its line) or any invalid field.
    """
    if "\x00" in text:
        raise ProgramError(source, 0, "", "contains NUL bytes: not a text file")
    try:
        data = tomllib.loads(text)
    except RecursionError as exc:  # arrays or inline tables nested hundreds deep
        raise ProgramError(source, 0, "", "TOML nested too deeply to be a program") from exc
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _TOML_POS_RE.search(msg)
        if m:
            line = int(m.group(1))
        elif "end of document" in msg:
            line = max(1, text.count("\n") + (0 if text.endswith("\n") else 1))
        else:
            line = 0
        problem = _TOML_POS_RE.sub("", msg).replace("(at end of document)", "").strip()
        raise ProgramError(source, line, "", f"TOML syntax: {problem} (is the file truncated or edited?)") from exc
    return program_from_dict(data, source, _line_index(text))


def load_program(path: str | os.PathLike[str]) -> Program:
    """Read and validate a program file.

    Raises
    ------
    ProgramError
        The file cannot be read, is not UTF-8 text, too large, or invalid.
    """
    p = Path(path)
    try:
        blob = read_user_file(str(p), MAX_FILE_BYTES, "program file")  # no FIFOs, devices or giants
    except FileFormatError as exc:
        raise ProgramError(str(p), 0, "", exc.problem) from exc
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = blob[: exc.start].count(b"\n") + 1
        raise ProgramError(str(p), line, "", f"not UTF-8 text (byte 0x{blob[exc.start]:02x})") from exc
    return loads_program(text, str(p))


# -- writing ---------------------------------------------------------------------------------------


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
        return f'"{escaped}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def dumps_program(program: Program) -> str:
    """Render a program as TOML text that :func:`loads_program` reads back to an equal program."""
    d = program.to_dict()
    out = [f"# rhino-hil teach-and-playback program (format version {FORMAT_VERSION})"]
    for key in ("version", "name", "frame", "description"):
        if key in d:
            out.append(f"{key} = {_toml_value(d[key])}")
    for wp in d["waypoints"]:
        out.append("")
        out.append("[[waypoints]]")
        out.extend(f"{k} = {_toml_value(v)}" for k, v in wp.items())
    return "\n".join(out) + "\n"


def save_program(program: Program, path: str | os.PathLike[str]) -> None:
    """Write ``program`` to ``path`` atomically.

    The text goes to a fresh temporary file in the same directory (created with
    mode ``0o666`` filtered by the process umask, or the existing file's mode),
    is flushed and ``fsync``-ed, and then replaces ``path`` with
    :func:`os.replace`; a crash leaves either the old file or the new one.

    Raises
    ------
    ProgramError
        The directory is not writable or the disk is full.
    """
    p = Path(path)
    data = dumps_program(program).encode("utf-8")
    try:
        mode = p.stat().st_mode & 0o777
    except OSError:
        mode = 0o666  # os.open applies the umask
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            if mode != 0o666:
                os.chmod(tmp, mode)
            os.replace(tmp, p)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        dir_fd = os.open(p.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError as exc:
        raise ProgramError(str(p), 0, "", f"cannot save: {exc.strerror or exc}") from exc
