"""The thesis demonstrations (§4.5) as scenarios against a spawned virtual Rhino in lockstep.

``rhino-hil scenario list`` names them; ``rhino-hil scenario run NAME [--impedance on|off]
[--json]`` spawns ``virtual-rhino`` with the scene (``spawn:?scene=..&lockstep=1&seed=..``),
runs a program through :class:`~rhino_hil.loop.LoopClient` and
:class:`~rhino_hil.app.ImpedanceApp` exactly as ``rhino-hil run`` would, logs every cycle to
CSV, and computes the metrics from that log.

Programs are designed from what a user knows: the scene file's ``[nominal]`` table (the
measured height and its uncertainty, the pad's thickness, the frame's range of motion),
never from the seeded true offset the device draws.  The vertical compliance is chosen so
that the pen force stays in a band over the whole uncertainty (:func:`compliance_for_band`,
the stiffness-only model of eq. 4-2: ``f = K (z_surface - r_z)``); the pen descends through
the uncertain band at :data:`DESCENT_MM_S`, because no controller can soften the impact
of the arm's reflected motor inertia (about 20 kg at the pen for 524:1 gears) faster than
the 0.1 s motor time constant allows.

Metrics (over the cycles of segments marked ``contact`` in the program):

``force_min_g``, ``force_mean_g``, ``force_max_g``
    Pen force along the surface normal from the tared load cells.
``lateral_rms_error_mm``
    RMS horizontal distance from the pen tip to the written strokes (the straight task-frame
    lines of the program): how far the ink is from where it should be.
``tracking_rms_error_mm``
    RMS horizontal distance from the pen tip to the reference at the same instant (includes
    the lag along the stroke of a PI loop without velocity feed-forward).
``contact_lost_fraction``
    Fraction of those cycles with a pen force under :data:`CONTACT_THRESHOLD_G`.
``supervisor_tripped``, ``trip``
    Whether (and why) the safety supervisor stopped the robot.
``oscillating``, ``oscillation_amplitude_g``, ``oscillation_frequency_hz``
    From the force with its 0.25 s moving average removed, in the worst 0.2 s window: oscillating
    when that window's RMS exceeds :data:`OSCILLATION_RMS_G` and 10 % of the mean force and the
    force is periodic there (autocorrelation one period later at least :data:`PERIODICITY`); a
    growing burst that the supervisor cuts short counts, a lone impact does not.  Amplitude is
    sqrt(2) times the RMS, frequency that of the autocorrelation peak.
``peak_force_g``
    Largest pen force of the whole run (impacts included).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import thesis_defaults as td
from .datalog import LogData, read_log
from .errors import LinkError
from .runner import TARE_WAIT_S, Progress, RunSummary, execute_program, program_with_impedance
from .state import G_TO_N

__all__ = [
    "CONTACT_THRESHOLD_G",
    "DESCENT_MM_S",
    "FORCE_BAND_G",
    "OSCILLATION_RMS_G",
    "PERIODICITY",
    "SCENARIOS",
    "Scenario",
    "compliance_for_band",
    "compute_metrics",
    "register",
    "run_scenario",
]

CONTACT_THRESHOLD_G = 5.0
"""A pen force below this counts as contact lost (7x the 0.7 g rms noise of two summed channels)."""

FORCE_BAND_G = (30.0, 150.0)
"""Pen-force band the writing programs design for, inside the 10-200 g target with margins."""

DESCENT_MM_S = 15.0
"""Speed through the band where the surface may be: an impact at 10 mm/s peaked at 97 g on the
table scene (measured, seed 1); at 40 mm/s it tripped the 450 g supervisor limit."""

CLEARANCE_M = 0.005
"""Safe height above the highest possible surface."""

OSCILLATION_RMS_G = 5.0
"""Residual force RMS above which contact counts as oscillating (if it is also periodic)."""

PERIODICITY = 0.3
"""Normalised autocorrelation the residual must reach one period later to count as periodic."""

STROKE_MM_S = 20.0
STROKE_ACCEL_MM_S2 = 100.0


@dataclass(frozen=True)
class Scenario:
    """A demonstration: a scene, a program designed from its nominal facts, and how to run it."""

    name: str
    scene: str
    description: str
    build: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]]
    normal_axis: str = "tool_z_g"
    normal_sign: float = 1.0
    lateral_dims: tuple[int, int] = (0, 1)
    repetitions: int = 1
    max_device_s: float = 60.0


def compliance_for_band(range_m: float, band_g: tuple[float, float] = FORCE_BAND_G) -> tuple[float, float]:
    """Vertical stiffness (N/m) and depth below the lowest surface (m) keeping ``f = K delta`` in ``band_g``.

    With the reference ``delta`` below the lowest possible surface, the force is ``K delta`` there
    and ``K (delta + range_m)`` at the highest: ``K = (f_hi - f_lo) / range`` and ``delta = f_lo / K``.
    """
    lo_n, hi_n = band_g[0] * G_TO_N, band_g[1] * G_TO_N
    k = (hi_n - lo_n) / max(range_m, 1e-3)
    return k, lo_n / k


def _letter_program(
    name: str, r0: float, psi0: float, z_low: float, z_high: float, letter: list[tuple[float, float]],
    options: dict[str, Any],
) -> dict[str, Any]:
    """A program that writes a continuous letter (points in mm, x radial, y tangential) once."""
    k_z, depth = compliance_for_band(z_high - z_low)
    z_safe = z_high + CLEARANCE_M
    z_write = z_low - depth
    writing = td.PRESETS["writing"]["cylindrical"]
    stiffness = [writing[0].stiffness, k_z, writing[2].stiffness]
    p_gain = [writing[0].p_gain, float(options.get("p_gain", writing[1].p_gain)), writing[2].p_gain]

    def pose(dx_mm: float, dy_mm: float, z: float) -> dict[str, float]:
        r = r0 + dx_mm * 1e-3
        return {"r_m": r, "z_m": z, "psi_rad": psi0 + dy_mm * 1e-3 / r0}

    x0, y0 = letter[0]
    wps: list[dict[str, Any]] = [
        {"name": "above", **pose(x0, y0, z_safe), "speed_mm_s": 40.0, "impedance": False, "preset": "stiff",
         "dwell_s": 0.1},
        {"name": "band", **pose(x0, y0, z_low), "speed_mm_s": DESCENT_MM_S, "accel_mm_s2": 50.0,
         "impedance": True, "preset": "writing", "stiffness": stiffness, "p_gain": p_gain},
        {"name": "touch", **pose(x0, y0, z_write), "speed_mm_s": 40.0, "accel_mm_s2": 100.0,
         "impedance": True, "preset": "writing", "stiffness": stiffness, "p_gain": p_gain, "dwell_s": 0.4},
    ]
    for i, (x, y) in enumerate(letter[1:], start=1):
        wps.append({"name": f"stroke{i}", **pose(x, y, z_write), "speed_mm_s": STROKE_MM_S,
                    "accel_mm_s2": STROKE_ACCEL_MM_S2, "impedance": True, "preset": "writing",
                    "stiffness": stiffness, "p_gain": p_gain, "dwell_s": 0.1, "contact": True})
    xl, yl = letter[-1]
    wps.append({"name": "lift", **pose(xl, yl, z_safe), "speed_mm_s": 60.0, "impedance": True,
                "preset": "writing", "stiffness": stiffness, "p_gain": p_gain})
    return {
        "version": 1, "name": name, "frame": "cylindrical", "waypoints": wps,
        "description": f"designed for a surface between {z_low:.4f} and {z_high:.4f} m: "
        f"K_z = {k_z:.1f} N/m, reference {depth * 1e3:.1f} mm below the lowest surface",
    }


_LETTER_Z = [(10.0, -10.0), (10.0, 10.0), (-10.0, -10.0), (-10.0, 10.0)]
"""A "Z" 20 mm tall (x is radial, away from the robot; y tangential), written without lifting the pen."""
_LETTER_W = [(10.0, -16.0), (-10.0, -8.0), (4.0, 0.0), (-10.0, 8.0), (10.0, 16.0)]
"""A "W" 20 mm tall and 32 mm wide, written without lifting the pen."""


def _writing_uncertain(nominal: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    h = float(nominal["table_height_m"])
    unc = float(nominal["height_uncertainty_m"])
    pad = float(nominal.get("pad_thickness_m", 0.0))
    _, r_hi = nominal.get("writing_radius_m", [0.18, 0.30])
    # Near the outer end of the writing range: at r < 0.24 m and table height the elbow nears its stop.
    r0 = float(r_hi) - 0.03
    return _letter_program("writing-uncertain", r0, 0.0, h - unc, h + unc + pad, _LETTER_Z, options)


def _writing_frame(nominal: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    h = float(nominal["sheet_height_m"])
    cx, cy, _ = (float(v) for v in nominal["sheet_center_m"])
    heave = float(nominal.get("heave_amplitude_m", 0.0))
    tilt = float(nominal.get("tilt_amplitude_rad", 0.0))
    half_y = max(abs(y) for _, y in _LETTER_W) * 1e-3 + abs(cy)
    swing = heave + math.tan(tilt) * half_y  # tilt about the x axis moves the sheet by y tan(tilt)
    r0, psi0 = math.hypot(cx, cy), math.atan2(cy, cx)
    return _letter_program("writing-frame", r0, psi0, h - swing, h + swing, _LETTER_W, options)


def _stiff_surface(nominal: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """Press radially on the wall with the writing compliance, K_r = 20 N/m, and workspace gain P_r.

    Measured on the virtual Rhino (seed 1, wall 1e5 N/m, in-process lockstep): the contact is
    steady for P_r = 1 to 8.5; at P_r = 10 it broke into a growing 71 Hz oscillation after 2 s
    of pressing, and at 15 and 20 (the default here) at the first touch, until the supervisor's
    force limit tripped.  ``p_gain = 1`` (thesis §4.5: "P small" in the stiff direction) presses
    steadily.
    """
    wall = float(nominal["wall_x_m"])
    k_r = float(options.get("stiffness", td.PRESETS["writing"]["cylindrical"][1].stiffness))
    force_g = float(options.get("force_g", 100.0))
    depth = force_g * G_TO_N / k_r
    lateral = td.PRESETS["writing"]["cylindrical"][0]
    stiff = [k_r, lateral.stiffness, lateral.stiffness * td.WRITING_RADIUS_M**2]
    p_gain = [float(options.get("p_gain", 20.0)), lateral.p_gain, lateral.p_gain]
    z = 0.10

    def wp(name: str, r: float, speed: float, **extra: Any) -> dict[str, Any]:
        return {"name": name, "r_m": r, "z_m": z, "psi_rad": 0.0, "speed_mm_s": speed, "impedance": True,
                "stiffness": stiff, "p_gain": p_gain, **extra}

    return {
        "version": 1, "name": "stiff-surface", "frame": "cylindrical",
        "description": f"press on the wall at x = {wall} m with K_r = {k_r:g} N/m and P_r = {p_gain[0]:g} "
        f"towards {force_g:g} g",
        "waypoints": [
            {"name": "clear", "r_m": wall - 0.03, "z_m": z, "psi_rad": 0.0, "speed_mm_s": 30.0,
             "impedance": False, "preset": "stiff"},
            wp("near", wall - 0.002, 20.0, dwell_s=0.2),
            wp("touch", wall + 0.001, 2.0, accel_mm_s2=20.0, contact=True),
            wp("press", wall + depth, 20.0, accel_mm_s2=100.0, contact=True),
            wp("hold", wall + depth, 20.0, dwell_s=1.5, contact=True),
            wp("back", wall - 0.03, 30.0),
        ],
    }


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("writing-uncertain", "pad",
                 "write a Z on a table known only to +-1 in; again after a 0.5 in pad is slipped under the paper",
                 _writing_uncertain, repetitions=2),
        Scenario("writing-frame", "frame", "write a W on a sheet in a space frame that heaves and tilts",
                 _writing_frame),
        Scenario("stiff-surface", "wall", "press on a stiff wall: does the contact oscillate (thesis Fig. 4-9)?",
                 _stiff_surface, normal_axis="tool_x_g", normal_sign=-1.0, lateral_dims=(1, 2)),
    )
}
"""The scenarios by name."""


# -- metrics ------------------------------------------------------------------------------------


def _cartesian(r: np.ndarray, z: np.ndarray, psi: np.ndarray) -> np.ndarray:
    return np.column_stack([r * np.cos(psi), r * np.sin(psi), z])


def _stroke_polyline(program: dict[str, Any], samples: int = 200) -> np.ndarray:
    """Cartesian points along the program's contact segments (straight lines in its cylindrical frame)."""
    wps = program["waypoints"]
    pts: list[np.ndarray] = []
    for prev, wp in itertools.pairwise(wps):
        if not wp.get("contact"):
            continue
        a = np.array([prev["r_m"], prev["z_m"], prev["psi_rad"]])
        b = np.array([wp["r_m"], wp["z_m"], wp["psi_rad"]])
        p = a + np.linspace(0.0, 1.0, samples)[:, None] * (b - a)
        pts.append(_cartesian(p[:, 0], p[:, 1], p[:, 2]))
    return np.vstack(pts) if pts else np.zeros((0, 3))


def _pose(log: LogData, prefix: str, mask: np.ndarray) -> np.ndarray:
    return _cartesian(log[f"{prefix}0"][mask], log[f"{prefix}1"][mask], log[f"{prefix}2"][mask])


def _oscillation(f: np.ndarray, period_s: float) -> tuple[float, float]:
    """Worst 0.2 s window RMS (g) of the force minus its 0.25 s moving average, and that window's frequency (Hz)."""
    n_avg = max(3, round(0.25 / period_s))
    n_win = max(16, round(0.2 / period_s))
    if len(f) < 16:
        return 0.0, math.nan
    if len(f) < 2 * n_avg:  # a short stretch (cut short by a trip): its mean is the baseline
        resid = f - np.mean(f)
        return float(np.sqrt(np.mean(resid**2))), _dominant_frequency_hz(resid, period_s)
    padded = np.pad(f, (n_avg // 2, n_avg - 1 - n_avg // 2), mode="edge")
    resid = f - np.convolve(padded, np.ones(n_avg) / n_avg, mode="valid")
    starts = np.arange(len(resid) - n_win, -1, -max(1, n_win // 20))  # from the end: a trip cuts it short
    windows = np.lib.stride_tricks.sliding_window_view(resid, n_win)[starts]
    rms = np.sqrt(np.mean(windows**2, axis=1))
    k = int(starts[int(np.argmax(rms))])
    raw = f[k : k + n_win]
    detrended = raw - np.polyval(np.polyfit(np.arange(n_win), raw, 1), np.arange(n_win))
    return float(rms.max()), _dominant_frequency_hz(detrended, period_s)


def _dominant_frequency_hz(x: np.ndarray, period_s: float) -> float:
    """Frequency of the first autocorrelation peak after its first zero crossing.

    nan when there is none, or when it is below :data:`PERIODICITY` of the zero-lag value.
    """
    x = x - np.mean(x)
    ac = np.correlate(x, x, mode="full")[len(x) - 1 :]
    if ac[0] <= 0.0:
        return math.nan
    neg = np.flatnonzero(ac < 0.0)
    if not len(neg):
        return math.nan
    half = len(x) // 2
    seg = ac[int(neg[0]) : half + 1] / ac[0]
    peaks = np.flatnonzero((seg[1:-1] > 0.0) & (seg[1:-1] >= seg[:-2]) & (seg[1:-1] >= seg[2:])) + 1
    if not len(peaks) or seg[peaks[0]] < PERIODICITY:  # a lone transient is not an oscillation
        return math.nan
    return 1.0 / ((int(neg[0]) + int(peaks[0])) * period_s)


def _nan_to_none(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)


def compute_metrics(
    log: LogData, program: dict[str, Any], *, normal_axis: str = "tool_z_g", normal_sign: float = 1.0,
    lateral_dims: tuple[int, int] = (0, 1), t_range: tuple[float, float] = (-math.inf, math.inf),
) -> dict[str, Any]:
    """Metrics of one run (see the module docstring) from its CSV log, within device times ``t_range``.

    Parameters
    ----------
    log
        The run's CSV log (a cylindrical-frame run of :class:`~rhino_hil.app.ImpedanceApp`).
    program
        The program dict that ran (its ``contact`` segments select the cycles and give the strokes).
    normal_axis, normal_sign
        Log column and sign giving the pen force along the surface normal (positive = pressing).
    lateral_dims
        Cartesian axes (0 x, 1 y, 2 z) spanning the surface: the lateral errors are measured there.
    t_range
        Device-time window.
    """
    t = log["t_s"]
    in_time = (t >= t_range[0]) & (t <= t_range[1])
    running = in_time & (log["motion"] == 3)
    contact = running & (log["contact_expected"] > 0)
    force = normal_sign * log[normal_axis]
    out: dict[str, Any] = {"contact_cycles": int(contact.sum())}
    if running.any():
        out["peak_force_g"] = float(np.max(force[running]))
    else:
        out["peak_force_g"] = None
    if not contact.any():
        out.update(force_min_g=None, force_mean_g=None, force_max_g=None, lateral_rms_error_mm=None,
                   tracking_rms_error_mm=None, contact_lost_fraction=None, oscillating=False,
                   oscillation_amplitude_g=None, oscillation_frequency_hz=None)
        return out
    f = force[contact]
    dims = list(lateral_dims)
    pen = _pose(log, "x", contact)[:, dims]
    ref = _pose(log, "r", contact)[:, dims]
    tracking = np.linalg.norm(pen - ref, axis=1)
    poly = _stroke_polyline(program)[:, dims]
    d = np.sqrt(((pen[:, None, :] - poly[None, :, :]) ** 2).sum(axis=2)).min(axis=1) if len(poly) else tracking
    period = float(np.median(np.diff(t))) if len(t) > 1 else td.LOOP_PERIOD_S
    osc_rms, freq = 0.0, math.nan
    idx = np.flatnonzero(contact)
    for part in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):  # contiguous stretches of contact
        rms, hz = _oscillation(force[part], period)
        if rms > osc_rms:
            osc_rms, freq = rms, hz
    mean_f = float(np.mean(f))
    oscillating = osc_rms > max(OSCILLATION_RMS_G, 0.1 * abs(mean_f)) and math.isfinite(freq)
    out.update(
        force_min_g=float(np.min(f)), force_mean_g=mean_f, force_max_g=float(np.max(f)),
        lateral_rms_error_mm=float(np.sqrt(np.mean(d**2)) * 1e3),
        tracking_rms_error_mm=float(np.sqrt(np.mean(tracking**2)) * 1e3),
        contact_lost_fraction=float(np.mean(f < CONTACT_THRESHOLD_G)),
        oscillating=bool(oscillating), oscillation_rms_g=osc_rms,
        oscillation_amplitude_g=math.sqrt(2.0) * osc_rms if oscillating else None,
        oscillation_frequency_hz=_nan_to_none(freq) if oscillating else None,
    )
    return out


# -- running ------------------------------------------------------------------------------------


def _load_nominal(scene: str) -> tuple[dict[str, Any], str]:
    """The scene's ``[nominal]`` facts and its TOML text (built-in name or path)."""
    from importlib import resources

    from virtual_rhino.scene import BUILTIN_SCENES, load_scene  # the device package knows its scenes

    sc = load_scene(scene)
    if scene in BUILTIN_SCENES:
        text = (resources.files("virtual_rhino") / "scenes" / f"{scene}.toml").read_text(encoding="utf-8")
    else:
        text = Path(scene).read_text(encoding="utf-8")
    return dict(sc.nominal), text


def _pad_scene(text: str, pad_at_s: float, directory: str) -> str:
    """A copy of the pad scene with the pad slipped in at ``pad_at_s`` (a user-written scene file)."""
    from virtual_rhino.scene import load_scene

    text, n_steps = re.subn(r"(?m)^(\s*at_s\s*=\s*)[0-9.eE+-]+", rf"\g<1>{pad_at_s:.3f}", text)
    text = re.sub(r"(?m)^(\s*pad_at_s\s*=\s*)[0-9.eE+-]+", rf"\g<1>{pad_at_s:.3f}", text)
    path = os.path.join(directory, "pad.toml")
    Path(path).write_text(text, encoding="utf-8")
    steps = [st.at_s for plane in load_scene(path).planes for st in plane.steps]
    if n_steps != 1 or steps != [round(pad_at_s, 3)]:
        raise LinkError(f"cannot move the pad of the scene to {pad_at_s:.3f} s (steps found: {steps})")
    return path


def _estimate_duration_s(program: dict[str, Any]) -> float:
    from .trajectory import Segment

    wps = program["waypoints"]
    total = 2.0  # joint-space approach from the power-up pose (at most ~2 s at 0.3 rad/s)
    for prev, wp in itertools.pairwise(wps):
        a = (prev["r_m"], prev["z_m"], prev["psi_rad"])
        b = (wp["r_m"], wp["z_m"], wp["psi_rad"])
        seg = Segment.line("cylindrical", a, b, wp["speed_mm_s"] * 1e-3, wp.get("accel_mm_s2", 200.0) * 1e-3,
                           dwell_s=wp.get("dwell_s", 0.0))
        total += seg.duration_s
    return total + wps[0].get("dwell_s", 0.0)


def run_scenario(
    name: str, *, impedance: bool = True, seed: int = 1, options: dict[str, Any] | None = None,
    log_path: str | None = None, progress: Progress | None = None,
) -> dict[str, Any]:
    """Run scenario ``name`` on a freshly spawned lockstep virtual Rhino and return its metrics.

    Parameters
    ----------
    name
        A key of :data:`SCENARIOS`.
    impedance
        Off plays the same program with impedance off on every segment (stiff position control).
    seed
        Device seed (draws the hidden true surface offset).
    options
        Scenario knobs: ``p_gain`` (compliant axis), and for ``stiff-surface`` ``stiffness`` (N/m)
        and ``force_g``.
    log_path
        Keep the CSV log here (default: a temporary file, deleted).
    """
    from .loop import LoopClient

    sc = SCENARIOS.get(name)
    if sc is None:
        raise LinkError(f"unknown scenario {name!r}; try: {', '.join(SCENARIOS)}")
    opts = dict(options or {})
    nominal, scene_text = _load_nominal(sc.scene)
    program = program_with_impedance(sc.build(nominal, opts), impedance)
    with tempfile.TemporaryDirectory(prefix="rhino-scenario-") as tmp:
        scene_arg = sc.scene
        pad_at = math.nan
        if sc.repetitions > 1 and "pad_at_s" in nominal:
            pad_at = TARE_WAIT_S + _estimate_duration_s(program) + 1.0
            scene_arg = _pad_scene(scene_text, pad_at, tmp)
        log = log_path or os.path.join(tmp, f"{name}.csv")
        url = f"spawn:?scene={scene_arg}&lockstep=1&seed={int(seed)}"
        runs: list[RunSummary] = []
        with LoopClient(url, handler_args={"frame": "cylindrical", "log_path": log}) as client:
            for rep in range(sc.repetitions):
                if rep > 0 and math.isfinite(pad_at):
                    _wait_until(client, pad_at + 0.5)
                summary = execute_program(client, program, max_device_s=sc.max_device_s, progress=progress,
                                          enable=rep == 0)
                runs.append(summary)
                if summary.trip or not summary.finished:
                    break
            client.command("log", path=None)
        data = read_log(log)
    result: dict[str, Any] = {
        "scenario": name, "scene": sc.scene, "seed": seed, "impedance": "on" if impedance else "off",
        "description": program.get("description", ""),
    }
    trip = next((r.trip for r in runs if r.trip), "")
    metrics = compute_metrics(data, program, normal_axis=sc.normal_axis, normal_sign=sc.normal_sign,
                              lateral_dims=sc.lateral_dims)
    result.update(metrics)
    result.update(supervisor_tripped=bool(trip), trip=trip, finished=all(r.finished for r in runs),
                  repetitions=len(runs), device_time_s=float(data["t_s"][-1]) if len(data) else 0.0)
    if sc.repetitions > 1:
        reps = []
        for r in runs:
            m = compute_metrics(data, program, normal_axis=sc.normal_axis, normal_sign=sc.normal_sign,
                                lateral_dims=sc.lateral_dims, t_range=(r.t_start_s, r.t_end_s))
            m.update(t_start_s=r.t_start_s, t_end_s=r.t_end_s)
            reps.append(m)
        result["runs"] = reps
        if math.isfinite(pad_at):
            result["pad_at_s"] = pad_at
            result["pad_during_writing"] = bool(runs and runs[0].t_end_s > pad_at)
    return result


def _wait_until(client: Any, t_s: float) -> None:
    import time

    deadline = time.monotonic() + 120.0
    while (client.snapshot() or {}).get("t_s", 0.0) < t_s:
        if time.monotonic() > deadline:
            raise LinkError(f"device time did not reach {t_s:.1f} s")
        time.sleep(0.02)


# -- command line -------------------------------------------------------------------------------


def _cmd_list(args: argparse.Namespace) -> int:
    for sc in SCENARIOS.values():
        print(f"{sc.name:18s} scene {sc.scene:6s} {sc.description}")
    return 0


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def _cmd_run(args: argparse.Namespace) -> int:
    options: dict[str, Any] = {}
    if args.p_gain is not None:
        options["p_gain"] = args.p_gain
    if args.stiffness is not None:
        options["stiffness"] = args.stiffness
    progress = Progress(None if args.quiet else sys.stderr)
    if args.save_program:
        from .program import program_from_dict, save_program

        nominal, _ = _load_nominal(SCENARIOS[args.name].scene)
        designed = program_with_impedance(SCENARIOS[args.name].build(nominal, options), args.impedance == "on")
        save_program(program_from_dict(designed, args.name), args.save_program)
    result = run_scenario(args.name, impedance=args.impedance == "on", seed=args.seed, options=options,
                          log_path=args.log, progress=progress)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            if key != "runs":
                print(f"{key:26s} {_fmt(value)}")
        for i, rep in enumerate(result.get("runs", [])):
            print(f"run {i + 1}: " + ", ".join(f"{k}={_fmt(v)}" for k, v in rep.items()))
    return 0


def register(subparsers: Any) -> None:
    """Add ``rhino-hil scenario list|run``."""
    p = subparsers.add_parser("scenario", help="the thesis demonstrations on a virtual Rhino")
    sub = p.add_subparsers(dest="scenario_command", metavar="ACTION")
    lst = sub.add_parser("list", help="list the scenarios")
    lst.set_defaults(func=_cmd_list)
    run = sub.add_parser("run", help="run one scenario and print its metrics")
    run.add_argument("name", choices=sorted(SCENARIOS))
    run.add_argument("--impedance", choices=("on", "off"), default="on")
    run.add_argument("--json", action="store_true", help="print the metrics as JSON")
    run.add_argument("--seed", type=int, default=1, help="device seed: draws the hidden surface offset")
    run.add_argument("--p-gain", type=float, help="workspace gain P on the compliant axis (thesis Fig. 4-2)")
    run.add_argument("--stiffness", type=float, help="stiff-surface: desired stiffness K_r in N/m")
    run.add_argument("--log", metavar="CSV", help="keep the per-cycle log here")
    run.add_argument("--save-program", metavar="TOML", help="also write the designed program to this file")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    run.set_defaults(func=_cmd_run)
