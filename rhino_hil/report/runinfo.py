"""The run's side file ``<log>.run.json``: what a report needs that the per-cycle CSV does not hold.

The CSV (:mod:`rhino_hil.teach.datalog`) holds numbers per cycle and its ``<log>.meta.json`` the device
description, written when the log opens (before any program is loaded).  A report also wants the
program that ran (the letters to draw the pen's path over), the gains each segment used, the trip's
reason, the scenario's metrics and targets, and, on a virtual Rhino, the scene and seed that fix the
true surface.  ``rhino-hil run`` and ``rhino-hil scenario run`` know these at the end of the run, so
they write them beside the log with :func:`write_run_info`; nothing changes in the 1 kHz process or
in the CSV, and a log without the side file (an old one, or one the pendant wrote) still renders:
the plots that need a missing fact say so.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import parse_qsl

__all__ = ["RUN_INFO_SUFFIX", "RunRecorder", "SceneInfo", "read_run_info", "run_info_path", "write_run_info"]

RUN_INFO_SUFFIX = ".run.json"
"""Appended to the log's file name (``run.csv`` -> ``run.csv.run.json``), like ``.meta.json``."""

RUN_INFO_VERSION = 1


def run_info_path(log_path: str | os.PathLike[str]) -> Path:
    """Where the side file of ``log_path`` lives."""
    p = Path(log_path)
    return p.with_name(p.name + RUN_INFO_SUFFIX)


@dataclass(frozen=True)
class SceneInfo:
    """The scene a virtual Rhino ran, as TOML text, and its seed (together they fix the true surfaces).

    Attributes
    ----------
    name
        Built-in scene name or the file it was loaded from.
    seed
        Device seed (draws the hidden surface offsets).
    text
        The scene file's TOML text ("" when it could not be read).
    """

    name: str
    seed: int
    text: str

    @classmethod
    def from_url(cls, url: str) -> SceneInfo | None:
        """The scene of a ``spawn:`` or ``sim:`` URL (None for a real port or a scene that cannot be read)."""
        inner = url.removeprefix("spy:")
        if not inner.startswith(("spawn:", "sim:")):
            return None
        _, _, query = inner.partition("?")
        params = dict(parse_qsl(query, keep_blank_values=True))
        name = params.get("scene", "free")  # the default of virtual-rhino and of sim:
        try:
            seed = int(params.get("seed", "0"))
        except ValueError:
            return None
        return cls.from_name(name, seed)

    @classmethod
    def from_name(cls, name: str, seed: int, label: str | None = None) -> SceneInfo | None:
        """A built-in scene name or a scene file path with its seed (None when it cannot be read).

        ``label`` names it in the report instead of ``name`` (a temporary copy of a built-in scene).
        """
        try:
            from rhino_hil.link.virtual_scene import scene_text
        except ImportError:
            return None
        try:
            text = scene_text(name)
        except (OSError, UnicodeDecodeError):
            return None
        return cls(name=label or name, seed=int(seed), text=text)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"name": self.name, "seed": self.seed, "text": self.text}


@dataclass
class RunRecorder:
    """Collects, from the snapshots a run polls anyway, what the side file records.

    Pass :meth:`on_snapshot` as ``on_snapshot`` of :func:`rhino_hil.headless.playback.execute_program`; it
    keeps the gains the host reports for each waypoint the playback reaches (the first snapshot of
    each), the supervisor's force limit and the frame.

    Parameters
    ----------
    port
        The device URL of the run.
    kind
        ``run`` or ``scenario``.
    """

    port: str
    kind: str = "run"
    gains_by_waypoint: dict[str, dict[str, Any]] = field(default_factory=dict)
    force_limit_g: float = math.nan
    frame: str = ""

    def on_snapshot(self, snap: Any) -> None:
        """Record the gains of a waypoint the first time the playback is on it (a typed loop snapshot)."""
        app = getattr(snap, "handler", None)
        if app is None or not hasattr(app, "playback"):
            return
        limit = app.supervisor.force_limit_g
        if math.isfinite(limit):
            self.force_limit_g = float(limit)
        self.frame = str(app.frame)
        pb = app.playback
        name = getattr(pb, "waypoint", None)
        if pb.state == "running" and name and name not in self.gains_by_waypoint:
            self.gains_by_waypoint[str(name)] = {
                "gains": {g.axis: {"stiffness": g.stiffness, "damping": g.damping, "mass": g.mass, "p_gain": g.p_gain}
                          for g in app.gains},
                "impedance": bool(app.impedance), "preset": app.preset, "compliant_axes": list(app.compliant_axes),
            }  # fmt: skip

    program: dict[str, Any] = field(default_factory=dict)
    summaries: list[dict[str, Any]] = field(default_factory=list)
    scene: SceneInfo | None = None
    normal_axis: str = "tool_z_g"
    normal_sign: float = 1.0

    def attach(
        self,
        program: dict[str, Any],
        summaries: list[dict[str, Any]],
        *,
        scene: SceneInfo | None = None,
        normal_axis: str = "tool_z_g",
        normal_sign: float = 1.0,
    ) -> None:
        """Record what ran, at the end of the run (while a scene file written for it still exists).

        Parameters
        ----------
        program
            The program dict that ran (after ``--impedance off`` was applied).
        summaries
            :meth:`rhino_hil.headless.playback.RunSummary.to_dict` of each playback (a scenario may repeat).
        scene
            The virtual Rhino's scene; default: from :attr:`port`.
        normal_axis, normal_sign
            Log column and sign of the pen force along the surface normal.
        """
        self.program = program
        self.summaries = summaries
        self.scene = scene if scene is not None else SceneInfo.from_url(self.port)
        self.normal_axis = normal_axis
        self.normal_sign = normal_sign

    def to_dict(self, scenario: dict[str, Any] | None = None) -> dict[str, Any]:
        """The side file's content; ``scenario`` is a scenario's result (metrics, ``targets_met`` ...)."""
        sc = self.scene
        return {
            "version": RUN_INFO_VERSION, "kind": self.kind, "port": self.port,
            "program": self.program, "runs": self.summaries, "gains_by_waypoint": self.gains_by_waypoint,
            "force_limit_g": self.force_limit_g if math.isfinite(self.force_limit_g) else None,
            "frame": self.frame, "scene": sc.to_dict() if sc else None, "scenario": scenario,
            "normal_axis": self.normal_axis, "normal_sign": self.normal_sign,
        }


def write_run_info(log_path: str | os.PathLike[str], info: dict[str, Any]) -> Path:
    """Write ``info`` (from :meth:`RunRecorder.to_dict`) beside the log; returns the file written."""
    path = run_info_path(log_path)
    path.write_text(json.dumps(_finite(info), indent=2, default=str, allow_nan=False) + "\n", encoding="utf-8")
    return path


def _finite(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def read_run_info(log_path: str | os.PathLike[str]) -> dict[str, Any]:
    """The side file of ``log_path`` as a dict, or {} when there is none or it cannot be read."""
    path = run_info_path(log_path)
    try:
        if not path.is_file():
            return {}
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}
