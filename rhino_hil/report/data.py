"""A run read back for its report: the CSV log, its side files, and the series the figures draw.

:func:`load_run` checks the file before reading it (a FIFO would block a reader forever, a file
cut inside its header row has no columns to trust) and raises
:class:`~protocol.errors.FileFormatError` with one line a user can act on.  Everything a figure
derives (the pen in Cartesian metres, the force along the surface normal, the programmed contact
phases, trips, the true surface of a virtual scene, the letters) is computed here once.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocol import DeviceState
from protocol.errors import FileFormatError
from rhino_hil.report.runinfo import read_run_info
from rhino_hil.teach.datalog import LogData, read_log

__all__ = [
    "CONTACT_THRESHOLD_G",
    "MAX_SURFACE_SAMPLES",
    "RunData",
    "Span",
    "SurfaceTrace",
    "Trip",
    "load_run",
]

CONTACT_THRESHOLD_G = 5.0
"""Pen force above which the pen counts as touching (the value of :mod:`rhino_hil.headless.metrics`)."""

MAX_SURFACE_SAMPLES = 4000
"""The true surface is evaluated at most this many times along the run (it changes slowly)."""

FAULT_MERGE_S = 0.05
"""A fault event this close to a supervisor trip in the log is that trip (the event carries its text)."""

_TOOL_AXES = {"tool_x_g": 0, "tool_y_g": 1, "tool_z_g": 2}
"""Tool-force column -> the Cartesian axis it points along with the pen held vertical."""


@dataclass(frozen=True)
class Span:
    """A stretch of device time, s."""

    t0_s: float
    t1_s: float


@dataclass(frozen=True)
class Trip:
    """A stop seen in the log: the supervisor tripping, or the device entering STOPPED or FAULTED."""

    t_s: float
    kind: str
    text: str


@dataclass(frozen=True)
class SurfaceTrace:
    """Where a scene's surface was under the pen, along one Cartesian axis.

    Attributes
    ----------
    name
        The scene's name of the plane.
    axis
        0 x, 1 y, 2 z: the axis along the plane's normal.
    t_s
        Sample times.
    position_m
        The plane's coordinate along ``axis`` at the pen's other two coordinates.
    """

    name: str
    axis: int
    t_s: np.ndarray
    position_m: np.ndarray


@dataclass
class RunData:
    """A run's log and everything derived from it for the report."""

    path: Path
    log: LogData
    info: dict[str, Any]
    t_s: np.ndarray
    pen_m: np.ndarray | None
    ref_m: np.ndarray | None
    xd_m: np.ndarray | None
    normal_axis: str
    normal_g: np.ndarray | None
    force_mag_g: np.ndarray | None
    contact_spans: list[Span]
    trips: list[Trip]
    strokes_m: list[np.ndarray]
    surfaces: list[SurfaceTrace] = field(default_factory=list)
    surface_note: str = ""

    @property
    def meta(self) -> dict[str, Any]:
        """The log's ``.meta.json`` (device description, period)."""
        return self.log.meta

    def has(self, *columns: str) -> bool:
        """Whether the log has all ``columns``."""
        return all(c in self.log.columns for c in columns)

    def missing(self, *columns: str) -> list[str]:
        """Which of ``columns`` the log lacks."""
        return [c for c in columns if c not in self.log.columns]

    @property
    def normal_index(self) -> int:
        """Cartesian axis of the surface normal (2 for a table, 0 for the wall)."""
        return _TOOL_AXES.get(self.normal_axis, 2)

    @property
    def voltage_limit_v(self) -> float:
        """The device's voltage limit from the meta file (nan when unknown)."""
        dev = self.meta.get("device") or {}
        mv = dev.get("voltage_limit_mv")
        return float(mv) * 1e-3 if isinstance(mv, int | float) else math.nan

    @property
    def force_limit_g(self) -> float:
        """The supervisor's tool-force limit the run used (nan when not recorded)."""
        v = self.info.get("force_limit_g")
        return float(v) if isinstance(v, int | float) else math.nan

    @property
    def program(self) -> dict[str, Any] | None:
        """The program that ran, from the side files."""
        prog = self.info.get("program") or self.meta.get("program")
        return prog if isinstance(prog, dict) else None


def load_run(path: str | os.PathLike[str]) -> RunData:
    """Read a run's CSV log and side files and derive the report's series.

    Raises
    ------
    FileFormatError
        Missing, not a regular file, empty, cut inside its header, not a cycle log, or without rows.
    """
    p = Path(path)
    log = read_log(p)  # refuses a missing, non-regular, empty or header-cut file with its line
    if "t_s" not in log.columns:
        raise FileFormatError(str(p), 1, "", "not a rhino-hil cycle log: no t_s column in the header")
    if len(log) == 0:
        raise FileFormatError(str(p), 2, "", "the log has a header but no complete rows")
    info = read_run_info(p)
    t = log["t_s"]
    cart = log["frame_cartesian"] > 0.5 if "frame_cartesian" in log.columns else np.zeros(len(t), dtype=bool)

    def pose(prefix: str) -> np.ndarray | None:
        cols = [f"{prefix}{i}" for i in range(3)]
        if not all(c in log.columns for c in cols):
            return None
        a, b, c = (log[col] for col in cols)
        # cylindrical rows are (r, z, psi); Cartesian rows are (x, y, z)
        return np.column_stack([
            np.where(cart, a, a * np.cos(c)), np.where(cart, b, a * np.sin(c)), np.where(cart, c, b),
        ])  # fmt: skip

    normal_axis = str(info.get("normal_axis") or "tool_z_g")
    sign = float(info.get("normal_sign") or 1.0)
    normal = sign * log[normal_axis] if normal_axis in log.columns else None
    tool = [c for c in ("tool_x_g", "tool_y_g", "tool_z_g") if c in log.columns]
    mag = np.linalg.norm(np.column_stack([log[c] for c in tool]), axis=1) if len(tool) == 3 else None
    run = RunData(
        path=p, log=log, info=info, t_s=t, pen_m=pose("x"), ref_m=pose("r"), xd_m=pose("xd"),
        normal_axis=normal_axis, normal_g=normal, force_mag_g=mag,
        contact_spans=_spans(t, log["contact_expected"] > 0) if "contact_expected" in log.columns else [],
        trips=_trips(log, info), strokes_m=_strokes(info.get("program") or log.meta.get("program")),
    )
    run.surfaces, run.surface_note = _surfaces(run)
    return run


def _spans(t: np.ndarray, mask: np.ndarray) -> list[Span]:
    if not mask.any():
        return []
    edges = np.flatnonzero(np.diff(mask.astype(np.int8)))
    starts = [0] if mask[0] else []
    ends: list[int] = []
    for e in edges:
        (ends if mask[e] else starts).append(int(e) + (0 if mask[e] else 1))
    if mask[-1]:
        ends.append(len(t) - 1)
    return [Span(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def _trips(log: LogData, info: dict[str, Any]) -> list[Trip]:
    t = log["t_s"]
    out: list[Trip] = []
    reasons = [str(r.get("trip") or "") + (f" ({r['trip_detail']})" if r.get("trip_detail") else "")
               for r in info.get("runs") or [] if r.get("trip")]
    if "tripped" in log.columns:
        tripped = log["tripped"] > 0.5
        rises = np.flatnonzero(tripped[1:] & ~tripped[:-1]) + 1
        if tripped[0]:
            rises = np.concatenate([[0], rises])
        for k, i in enumerate(rises):
            text = reasons[k] if k < len(reasons) else "supervisor trip (reason not in this log)"
            out.append(Trip(float(t[i]), "supervisor", f"trip: {text}"))
    if "state" in log.columns:
        state = log["state"].astype(int)
        for st in (DeviceState.STOPPED, DeviceState.FAULTED):
            inside = state == int(st)
            for i in np.flatnonzero(inside[1:] & ~inside[:-1]) + 1:
                out.append(Trip(float(t[i]), st.name.lower(), f"device {st.name}"))
    # faults the log's columns do not show (a lost link, a device fault event): from the run's events
    for run in info.get("runs") or []:
        for ev in run.get("events") or []:
            if ev.get("level") != "fault" or not isinstance(ev.get("t_s"), int | float):
                continue
            t_ev = float(ev["t_s"])
            if not any(abs(tr.t_s - t_ev) < FAULT_MERGE_S and tr.kind == "supervisor" for tr in out):
                out.append(Trip(t_ev, "fault", str(ev.get("text", "fault"))))
    return sorted(out, key=lambda tr: tr.t_s)


def _cartesian(p: np.ndarray, frame: str) -> np.ndarray:
    if frame == "cartesian":
        return p
    r, z, psi = p[:, 0], p[:, 1], p[:, 2]
    return np.column_stack([r * np.cos(psi), r * np.sin(psi), z])


def _strokes(program: Any, samples: int = 100) -> list[np.ndarray]:
    """The program's contact segments as Cartesian polylines (straight lines in its frame)."""
    if not isinstance(program, dict):
        return []
    frame = str(program.get("frame", "cylindrical"))
    keys = ("x_m", "y_m", "z_m") if frame == "cartesian" else ("r_m", "z_m", "psi_rad")
    out: list[np.ndarray] = []
    try:
        for prev, wp in itertools.pairwise(program.get("waypoints") or []):
            if not wp.get("contact"):
                continue
            a = np.array([float(prev[k]) for k in keys])
            b = np.array([float(wp[k]) for k in keys])
            out.append(_cartesian(a + np.linspace(0.0, 1.0, samples)[:, None] * (b - a), frame))
    except (KeyError, TypeError, ValueError):
        return []
    return out


def _surfaces(run: RunData) -> tuple[list[SurfaceTrace], str]:
    """The true planes of a virtual scene under the pen (the device's own physics, offline)."""
    scene = run.info.get("scene")
    if not isinstance(scene, dict) or not scene.get("text"):
        return [], "surface not known to the host (a real device, or a log without its .run.json)"
    if run.pen_m is None:
        return [], "no pose columns"
    try:
        from rhino_hil.link.virtual_scene import virtual_plant

        plant = virtual_plant(str(scene["text"]), str(scene.get("name", "<scene>")), int(scene.get("seed", 0)))
    except Exception as exc:  # a report must render even if the scene no longer loads
        return [], f"scene could not be rebuilt: {exc}"
    n = len(run.t_s)
    idx = np.unique(np.linspace(0, n - 1, min(n, MAX_SURFACE_SAMPLES)).astype(int))
    t, pen = run.t_s[idx], run.pen_m[idx]
    out: list[SurfaceTrace] = []
    for surf in plant.surfaces:
        axis = int(np.argmax(np.abs(surf.n0)))
        surf.gated = False  # the plane itself, also where the pen is off a bounded sheet
        pos = np.full(len(idx), np.nan)
        for k, (ti, (px, py, pz)) in enumerate(zip(t, pen, strict=True)):
            probe = surf.probe(float(px), float(py), float(pz), float(ti))
            if probe is not None and abs(probe[axis]) > 1e-6:
                pos[k] = (px, py, pz)[axis] - probe[3] / probe[axis]
        out.append(SurfaceTrace(surf.name, axis, t, pos))
    return out, f"true surface of scene {scene.get('name')} seed {scene.get('seed')} (virtual Rhino)"
