"""The thesis demonstrations (§4.5) as scenarios against a spawned virtual Rhino in lockstep.

``rhino-hil scenario list`` names them; ``rhino-hil scenario run NAME [--impedance on|off]
[--json]`` spawns ``virtual-rhino`` with the scene (``spawn:?scene=..&lockstep=1&seed=..``),
runs a program through :class:`~rhino_hil.loop.client.LoopClient` and
:class:`~rhino_hil.teach.application.ImpedanceApp` exactly as ``rhino-hil run`` would, logs every cycle to
CSV, and computes the metrics from that log.

Programs are designed from what a user knows: the scene file's ``[nominal]`` table (the
measured height and its uncertainty, the pad's thickness, the frame's range of motion),
never from the seeded true offset the device draws.  The vertical compliance is chosen so
that the pen force stays in a band over the whole uncertainty (:func:`compliance_for_band`,
the stiffness-only model of eq. 4-2: ``f = K (z_surface - r_z)``); the pen descends through
the uncertain band at :data:`DESCENT_MM_S`, because no controller can soften the impact
of the arm's reflected motor inertia (about 20 kg at the pen for 524:1 gears) faster than
the 0.1 s motor time constant allows.

The metrics are computed by :mod:`rhino_hil.headless.metrics` from the run's CSV log.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rhino_hil.control import defaults as td
from rhino_hil.errors import LinkError
from rhino_hil.headless.metrics import check_targets, compute_metrics
from rhino_hil.headless.playback import TARE_WAIT_S, Progress, RunSummary, execute_program, program_with_impedance
from rhino_hil.teach.datalog import read_log
from rhino_hil.vocabulary import G_TO_N

__all__ = [
    "DESCENT_MM_S",
    "FORCE_BAND_G",
    "SCENARIOS",
    "Scenario",
    "check_targets",
    "compliance_for_band",
    "compute_metrics",
    "run_scenario",
]

FORCE_BAND_G = (30.0, 150.0)
"""Pen-force band the writing programs design for, inside the 10-200 g target with margins."""

DESCENT_MM_S = 15.0
"""Speed through the band where the surface may be: an impact at 10 mm/s peaked at 97 g on the
table scene (measured, seed 1); at 40 mm/s it tripped the 450 g supervisor limit."""

CLEARANCE_M = 0.005
"""Safe height above the highest possible surface."""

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
    scene_text: Callable[[dict[str, Any]], str] | None = None
    """Writes the scene per run from the options (then ``scene`` is only its name)."""
    handler: str | None = None
    """Loop handler (default :class:`~rhino_hil.teach.application.ImpedanceApp`); gets ``handler_args(options)``."""
    handler_args: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    report: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    """Extra result keys from the options (the experiment's parameters and predictions)."""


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
    _, r_hi = nominal.get("writing_radius_m", [0.24, 0.30])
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


def _surface_experiment(options: dict[str, Any]) -> Any:
    """The :class:`~rhino_hil.analysis.contact.SurfaceExperiment` of the ``stiff-surface`` options."""
    from rhino_hil.analysis.contact import SurfaceExperiment

    keys = ("k_env_n_m", "b_env_n_s_m", "k_desired_n_m", "latency_ms", "p_gain", "force_g", "hold_s", "arithmetic",
            "kick_v", "friction_scale")
    return SurfaceExperiment(**{k: options[k] for k in keys if options.get(k) is not None})


def _stiff_surface(nominal: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """Thesis §4.5 / Fig. 4-9: press vertically on a hard undamped plate at the design gains (P = 1).

    See :mod:`rhino_hil.analysis.contact` (program, scene, latency, prediction).
    """
    from rhino_hil.analysis.contact import surface_program

    return surface_program(_surface_experiment(options))


def _stiff_surface_scene(options: dict[str, Any]) -> str:
    from rhino_hil.analysis.contact import surface_scene_text

    return surface_scene_text(_surface_experiment(options))


def _stiff_surface_handler_args(options: dict[str, Any]) -> dict[str, Any]:
    exp = _surface_experiment(options)
    return {"latency_ms": exp.latency_ms, "arithmetic": exp.arithmetic, "kick_v": exp.kick_v}


def _stiff_surface_report(options: dict[str, Any]) -> dict[str, Any]:
    from rhino_hil.analysis.contact import predicted_critical_mu, predicted_mode

    exp = _surface_experiment(options)
    growth, hz = predicted_mode(exp)
    return {
        "axis": "z", "p_gain": exp.p_gain, "k_desired_n_m": exp.k_desired_n_m, "k_env_n_m": exp.k_env_n_m,
        "b_env_n_s_m": exp.b_env_n_s_m, "latency_ms": exp.latency_ms, "friction_scale": exp.friction_scale,
        "mu": exp.mu,
        "predicted_critical_mu": predicted_critical_mu(exp),
        "predicted_growth_per_s": growth if math.isfinite(growth) else None,
        "predicted_frequency_hz": hz if math.isfinite(hz) else None,
    }


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("writing-uncertain", "pad",
                 "write a Z on a table known only to +-1 in; again after a 0.5 in pad is slipped under the paper",
                 _writing_uncertain, repetitions=2),
        Scenario("writing-frame", "frame", "write a W on a sheet in a space frame that heaves and tilts",
                 _writing_frame),
        Scenario("stiff-surface", "stiff_surface",
                 "press vertically on a hard undamped plate at P = 1: does the contact oscillate (thesis Fig. 4-9)?",
                 _stiff_surface, scene_text=_stiff_surface_scene,
                 handler="rhino_hil.analysis.contact:ContactApp", handler_args=_stiff_surface_handler_args,
                 report=_stiff_surface_report, max_device_s=30.0),
    )
}
"""The scenarios by name."""


# -- running ------------------------------------------------------------------------------------


def _load_nominal(scene: str) -> tuple[dict[str, Any], str]:
    """The scene's ``[nominal]`` facts and its TOML text (built-in name or path)."""
    from rhino_hil.link.virtual_scene import scene_nominal, scene_text  # the device package knows its scenes

    return scene_nominal(scene), scene_text(scene)


def _pad_scene(text: str, pad_at_s: float, directory: str) -> str:
    """A copy of the pad scene with the pad slipped in at ``pad_at_s`` (a user-written scene file)."""
    from rhino_hil.link.virtual_scene import validate_scene_file

    text, n_steps = re.subn(r"(?m)^(\s*at_s\s*=\s*)[0-9.eE+-]+", rf"\g<1>{pad_at_s:.3f}", text)
    text = re.sub(r"(?m)^(\s*pad_at_s\s*=\s*)[0-9.eE+-]+", rf"\g<1>{pad_at_s:.3f}", text)
    path = os.path.join(directory, "pad.toml")
    Path(path).write_text(text, encoding="utf-8")
    steps = validate_scene_file(path)
    if n_steps != 1 or steps != [round(pad_at_s, 3)]:
        raise LinkError(f"cannot move the pad of the scene to {pad_at_s:.3f} s (steps found: {steps})")
    return path


def _estimate_duration_s(program: dict[str, Any]) -> float:
    from rhino_hil.teach.trajectory import Segment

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
    log_path: str | None = None, progress: Progress | None = None, recorder: Any = None, port: str = "spawn:",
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
        Scenario knobs: ``p_gain`` (compliant axis), and for ``stiff-surface`` the fields of
        :class:`~rhino_hil.analysis.contact.SurfaceExperiment` (``k_env_n_m``, ``b_env_n_s_m``,
        ``k_desired_n_m``, ``latency_ms``, ``p_gain``, ``force_g``, ``hold_s``, ``arithmetic``).
    log_path
        Keep the CSV log here (default: a temporary file, deleted).
    recorder
        A :class:`rhino_hil.report.runinfo.RunRecorder` to fill for the run's side file, or None.
    port
        A ``spawn:`` URL naming the device, e.g. ``spawn:?device=firmware`` for the C firmware;
        the scenario sets its ``scene``, ``seed`` and ``lockstep=1``.
    """
    from rhino_hil.loop import LoopClient

    sc = SCENARIOS.get(name)
    if sc is None:
        raise LinkError(f"unknown scenario {name!r}; try: {', '.join(SCENARIOS)}")
    opts = dict(options or {})
    with tempfile.TemporaryDirectory(prefix="rhino-scenario-") as tmp:
        scene_arg = sc.scene
        if sc.scene_text is not None:
            scene_arg = os.path.join(tmp, f"{sc.scene}.toml")
            Path(scene_arg).write_text(sc.scene_text(opts), encoding="utf-8")
        nominal, scene_text = _load_nominal(scene_arg)
        program = program_with_impedance(sc.build(nominal, opts), impedance)
        pad_at = math.nan
        if sc.repetitions > 1 and "pad_at_s" in nominal:
            # after the last stroke of the first repetition: the estimate covers the start-up and the
            # lift (about 1.5 s after the last stroke) absorbs a late start; the log checks it below
            pad_at = TARE_WAIT_S + _estimate_duration_s(program) + 0.5
            scene_arg = _pad_scene(scene_text, pad_at, tmp)
        log = log_path or os.path.join(tmp, f"{name}.csv")
        url = _scenario_url(port, scene_arg, seed)
        if sc.scene_text is not None:
            from rhino_hil.analysis.contact import device_url

            url = _scenario_url(port, scene_arg, seed, base=device_url(scene_arg, seed, _surface_experiment(opts)))
        runs: list[RunSummary] = []
        hargs: dict[str, Any] = {"frame": "cylindrical", "log_path": log}
        if sc.handler_args is not None:
            hargs.update(sc.handler_args(opts))
        kw: dict[str, Any] = {} if sc.handler is None else {"handler": sc.handler}
        with LoopClient(url, handler_args=hargs, hold_at_s=0.0, **kw) as client:  # lockstep: cycle-exact commands
            for rep in range(sc.repetitions):
                if rep > 0 and math.isfinite(pad_at):
                    if client.holds:
                        client.run_until(pad_at + 0.5)
                    else:
                        _wait_until(client, pad_at + 0.5)
                summary = execute_program(client, program, max_device_s=sc.max_device_s, progress=progress,
                                          enable=rep == 0, on_snapshot=recorder.on_snapshot if recorder else None)
                runs.append(summary)
                if summary.trip or not summary.finished:
                    break
            client.command("log", path=None)
        data = read_log(log)
        if recorder is not None:  # now, while a scene file written for this run still exists
            from rhino_hil.report.runinfo import SceneInfo

            scene = SceneInfo.from_name(scene_arg, seed, label=sc.scene)
            recorder.attach(program, [r.to_dict() for r in runs], scene=scene, normal_axis=sc.normal_axis,
                            normal_sign=sc.normal_sign)
    return scenario_result(sc, name, seed, impedance, program, opts, data, runs, pad_at)


def scenario_result(
    sc: Scenario, name: str, seed: int, impedance: bool, program: dict[str, Any], opts: dict[str, Any],
    data: Any, runs: list[RunSummary], pad_at: float,
) -> dict[str, Any]:
    """A scenario run's JSON result from its log and run summaries (the pty and the in-process runner's both)."""
    result: dict[str, Any] = {
        "scenario": name, "scene": sc.scene, "seed": seed, "impedance": "on" if impedance else "off",
        "description": program.get("description", ""),
    }
    if sc.report is not None:
        result.update(sc.report(opts))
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
            t = data["t_s"]
            writing = (data["contact_expected"] > 0) & (t <= runs[0].t_end_s)
            ramp_s = 0.2
            result["pad_during_writing"] = bool(writing.any() and t[writing].min() <= pad_at + ramp_s
                                                and pad_at <= t[writing].max())
    return result


def _scenario_url(port: str, scene: str, seed: int, base: str | None = None) -> str:
    """``port`` (a ``spawn:`` URL naming the device) with the scenario's scene, seed and lockstep set.

    ``base`` is the scenario's own device URL where it has one (the stiff-surface plate): its options
    are kept, and ``port``'s (``device=firmware`` ...) are added to them.
    """
    from rhino_hil.link.url import DeviceURL

    url = DeviceURL.parse(port)
    if url.scheme != "spawn":
        raise LinkError(f"scenario --port must be a spawn: URL (the scenario chooses the scene), not {port!r}")
    own = DeviceURL.parse(base).params if base else {}
    return str(DeviceURL.parse("spawn:").with_params(**{**url.params, **own, "scene": scene, "lockstep": "1",
                                                        "seed": str(int(seed))}))


def _wait_until(client: Any, t_s: float) -> None:
    import time

    deadline = time.monotonic() + 120.0
    while (snap := client.snapshot()) is None or snap.loop.t_s < t_s:
        if time.monotonic() > deadline:
            raise LinkError(f"device time did not reach {t_s:.1f} s")
        time.sleep(0.02)
