"""The thesis's stiff-surface experiment (§4.5, Fig. 4-9) on the virtual Rhino: one cell, its prediction, a map.

The experiment of ``rhino-hil scenario run stiff-surface``: the pen presses *vertically* on a
hard, undamped horizontal plate (the thesis's environment, eqs. 3-3, 3-10, 4-8: ``F = K_E``;
``B_E`` settable, 0 by default) with the thesis's design gains: stiffness-only reference model
``x_d = r + K^-1 f`` (eq. 4-2) with ``K_z = k_desired``, workspace gain ``P = I`` (Fig. 4-2),
joint PI ``40 (s + 1)/s`` (eq. 4-6).  The loop multiplier of the contact axis is
``mu = P (1 + K_E / K)`` (:mod:`.sampled`); :func:`predicted_critical_mu` is the ``mu`` at which the
exact linearised sampled loop with the same period, latency and environment damping loses
stability, and the run says whether the contact oscillates.

Latency.  In lockstep the device applies each command at the sample (latency 0 in device
time).  :class:`ContactApp` adds a latency ``L = m T + eps`` on the host: whole periods as a
true delay line, the fraction ``eps`` as the blend ``(1 - eps/T) u_k + (eps/T) u_{k-1}`` held
over the period, which the exact analysis models as such
(:attr:`~rhino_hil.analysis.sampled.SampledLoop.latency_model` ``"blend"``; it moves the
boundary by 0.1 % against a true delay at 0.5 ms: 225.6 vs 225.3).

Quantisation (encoder counts, load-cell counts, the thesis's 16-bit arithmetic) does not move
the boundary of a linear loop; it sets the floor of what "steady" can mean, which the
oscillation metric's thresholds (:mod:`rhino_hil.headless.metrics`) stand above.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from rhino_hil.analysis.robustness import AnalysisError
from rhino_hil.analysis.sampled import SampledLoop
from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.loop.contract import G_TO_N, RobotState
from rhino_hil.teach.application import ImpedanceApp

__all__ = [
    "SURFACE_HEIGHT_M",
    "SURFACE_RADIUS_M",
    "ContactApp",
    "SurfaceExperiment",
    "device_scene_set",
    "device_url",
    "predicted_critical_mu",
    "predicted_mode",
    "simulate_map",
    "surface_program",
    "surface_scene_text",
]

SURFACE_HEIGHT_M = 0.05
"""Plate height: the table height of the writing scenes (the same pose as the stability map's, r = 0.30 m)."""
SURFACE_RADIUS_M = 0.27
"""Radius of the press: inside the writing range (0.24-0.30 m) with the elbow clear of its stop."""
START_GAP_M = 0.015
"""The arm powers up with the pen this far above the plate (it sags a few mm under gravity before the
PI's integral takes the load)."""
ABOVE_M = 0.008
"""Stiff position hold this far above the plate before the impedance approach."""
TOUCH_MM_S = 2.0
"""Speed of the reference through the plate's surface: the touch is no impact."""
KICK_MAX_G = 150.0
"""The kick's force step ``K dz`` is capped at this (a stiff K would otherwise reach the 450 g supervisor limit)."""
SETTLE_S = 0.4
"""Pressing at the static force before the kick."""
KICK_V = 3.0
"""At the ``kick`` waypoint the reference steps down by what makes the proportional term jump by this
many volts: it rings the loop's least damped mode at 15-25 g, well above the floor of "steady" that
encoder and load-cell quantisation set (3-6 g rms measured), and small against the force range (a
3 V step is ``K * 17 mm``: 35 g at K = 20 N/m).  With the arm's friction on (``friction_scale`` 1)
it also clears the motors' 0.8 V deadband, which otherwise holds a pressing pen still whatever the
loop (measured before: the contact stayed still at mu = 1500 without it)."""


@dataclass(frozen=True)
class SurfaceExperiment:
    """One stiff-surface run: the surface, the desired stiffness, the latency.

    Attributes
    ----------
    k_env_n_m
        Plate stiffness ``K_E`` [N/m].
    b_env_n_s_m
        Plate damping ``B_E`` [N s/m] (the thesis's environment has none).
    k_desired_n_m
        Desired vertical stiffness ``K_z`` of the reference model [N/m].
    latency_ms
        Sample-to-command latency [ms] (host side, :class:`ContactApp`).
    p_gain
        Workspace gain ``P`` on every task axis (the thesis's design value 1).
    force_g
        Static pen force the reference asks for [g]: the reference goes ``f / K`` below the plate.
    hold_s
        Time pressing at that force.
    arithmetic
        Host controller arithmetic: ``float`` or ``thesis`` (16-bit integers, 1-degree sine table).
    kick_v
        Size of the reference step at the ``kick`` waypoint, as the jump of the P term [V] (:data:`KICK_V`).
    friction_scale
        The arm joints' gear-train (Coulomb) friction, as a multiple of the device's own
        (scene ``friction.sliding_scale``).  0 by default: the experiment measures the boundary of
        the linear loop the prediction analyses; 1 is the virtual Rhino's 0.8 V deadband, which
        holds a pressing pen still well past that boundary (README, "The stiff-surface experiment").
    """

    k_env_n_m: float = 1.0e4
    b_env_n_s_m: float = 0.0
    k_desired_n_m: float = 20.0
    latency_ms: float = 0.0
    p_gain: float = 1.0
    force_g: float = 100.0
    hold_s: float = 1.5
    arithmetic: str = "float"
    kick_v: float = 3.0
    friction_scale: float = 0.0

    def __post_init__(self) -> None:
        if not (self.k_env_n_m > 0 and math.isfinite(self.k_env_n_m)):
            raise AnalysisError(f"env stiffness must be > 0 N/m, got {self.k_env_n_m}")
        if not (self.b_env_n_s_m >= 0 and math.isfinite(self.b_env_n_s_m)):
            raise AnalysisError(f"env damping must be >= 0 N s/m, got {self.b_env_n_s_m}")
        if not (self.k_desired_n_m > 0 and math.isfinite(self.k_desired_n_m)):
            raise AnalysisError(f"desired stiffness must be > 0 N/m, got {self.k_desired_n_m}")
        if not (0.0 <= self.latency_ms <= 20.0):
            raise AnalysisError(f"latency must lie in 0..20 ms, got {self.latency_ms}")
        if not (self.p_gain > 0 and math.isfinite(self.p_gain)):
            raise AnalysisError(f"p_gain must be > 0, got {self.p_gain}")
        if not (0.0 <= self.kick_v <= 12.0):
            raise AnalysisError(f"kick must lie in 0..12 V, got {self.kick_v}")
        if not (0.0 <= self.friction_scale <= 5.0):
            raise AnalysisError(f"friction scale must lie in 0..5, got {self.friction_scale}")
        if self.arithmetic not in ("float", "thesis"):
            raise AnalysisError(f"arithmetic must be 'float' or 'thesis', got {self.arithmetic!r}")

    @property
    def mu(self) -> float:
        """Loop multiplier of the contact axis, ``P (1 + K_E / K)``."""
        return self.p_gain * (1.0 + self.k_env_n_m / self.k_desired_n_m)

    @property
    def depth_m(self) -> float:
        """How far below the plate the reference presses (``f / K``, eq. 4-2)."""
        return self.force_g * G_TO_N / self.k_desired_n_m

    def loop(self) -> SampledLoop:
        """The sampled loop of this run (thesis timing, host-emulated latency)."""
        return SampledLoop(latency_s=self.latency_ms * 1e-3, latency_model="blend")


def predicted_mode(exp: SurfaceExperiment) -> tuple[float, float]:
    """Growth rate [1/s] and frequency [Hz] of the least damped oscillatory mode of ``exp``'s exact sampled loop.

    What the run's ``oscillation_growth_per_s`` and ``oscillation_frequency_hz`` measure after the kick
    (:meth:`SampledLoop.oscillatory_mode` at this ``mu`` and damping multiplier).
    """
    nu = exp.p_gain * exp.b_env_n_s_m / exp.k_desired_n_m
    return exp.loop().oscillatory_mode(exp.mu, nu)


def predicted_critical_mu(exp: SurfaceExperiment, mu_max: float = 1e5) -> float:
    """``mu`` at which the exact sampled loop of ``exp`` (its latency, its ``B_E``) loses stability.

    ``K_E`` varies, everything else is kept: the damping multiplier ``nu = P B_E / K`` [s] is
    fixed, ``mu = P (1 + K_E / K)`` grows.  Computed on one joint's loop
    (:meth:`SampledLoop.scalar_radius`), which is exact for the Rhino's identical joints.
    ``inf`` if the loop is stable up to ``mu_max``.
    """
    nu = exp.p_gain * exp.b_env_n_s_m / exp.k_desired_n_m
    return exp.loop().critical_gain_at_damping(nu, mu_max)


def surface_scene_text(exp: SurfaceExperiment) -> str:
    """Scene file: a frictionless horizontal plate (``K_E``, ``B_E``) at :data:`SURFACE_HEIGHT_M`, pen above it.

    The non-idealities of the device are switched off by :func:`device_url` (``ideal=true``).
    """
    theta = kin.inverse([SURFACE_RADIUS_M, SURFACE_HEIGHT_M + START_GAP_M, 0.0], "cylindrical")
    init = [float(theta[0]), float(theta[1]), 0.0, 0.0, 0.0, 0.0]
    return (
        "version = 1\n"
        'name = "stiff_surface"\n'
        f'description = "thesis Fig. 4-9 cell: plate K_E = {exp.k_env_n_m:g} N/m, B_E = {exp.b_env_n_s_m:g} N s/m"\n'
        "\n[nominal]\n"
        f"plate_height_m = {SURFACE_HEIGHT_M}\n"
        f"stiffness_n_m = {exp.k_env_n_m:.9g}\n"
        f"damping_n_s_m = {exp.b_env_n_s_m:.9g}\n\n"
        "[arm]\n"
        f"initial_rad = [{', '.join(f'{v:.9f}' for v in init)}]\n\n"
        "[tool]\nmass_g = 10.0\nwidth_m = 0.010\npreload_n = 8.0\n\n"
        "[[plane]]\n"
        'name = "plate"\n'
        f"point_m = [0.0, 0.0, {SURFACE_HEIGHT_M}]\n"
        "normal = [0.0, 0.0, 1.0]\n"
        f"stiffness_n_m = {exp.k_env_n_m:.9g}\n"
        f"damping_n_s_m = {exp.b_env_n_s_m:.9g}\n"
        "friction = 0.0\n"
    )


def device_scene_set(exp: SurfaceExperiment) -> str:
    """``--scene-set`` of the plate's device: everything but the plate ideal, the friction as ``exp`` asks.

    ``ideal=true`` (docs/PHYSICS_INTERFACE.md): rigid pen and drive, ideal cells, no device compute delay, no
    stick-slip, so that the loop is the thesis's linear one plus the arm's own dynamics and the latency is the
    host's alone; ``friction.sliding_scale`` then sets the joints' Coulomb level
    (:attr:`SurfaceExperiment.friction_scale`).
    """
    return f"ideal=true,friction.sliding_scale={exp.friction_scale:g}"


def device_url(scene_path: str, seed: int = 1, exp: SurfaceExperiment | None = None) -> str:
    """``spawn:`` URL of a lockstep virtual Rhino serving ``scene_path`` with :func:`device_scene_set`."""
    from urllib.parse import urlencode

    query: dict[str, str] = {"scene": scene_path, "lockstep": "1", "seed": str(int(seed)),
                             "scene-set": device_scene_set(exp or SurfaceExperiment())}
    return "spawn:?" + urlencode(query, safe="/=,")


def surface_program(exp: SurfaceExperiment) -> dict[str, Any]:
    """The press as a program: down to the plate, through it slowly, to ``f / K`` below it, hold, lift.

    Every impedance segment has ``K = (2000, k_desired, 180)`` (writing preset laterally) and
    ``P = p_gain`` on all three axes.
    """
    z_s = SURFACE_HEIGHT_M
    writing = td.PRESETS["writing"]["cylindrical"]
    stiff = [writing[0].stiffness, exp.k_desired_n_m, writing[2].stiffness]
    p = [exp.p_gain] * 3
    r = SURFACE_RADIUS_M

    def wp(name: str, z: float, speed: float, **extra: Any) -> dict[str, Any]:
        return {"name": name, "r_m": r, "z_m": z, "psi_rad": 0.0, "speed_mm_s": speed, "impedance": True,
                "preset": "writing", "stiffness": stiff, "p_gain": p, **extra}

    return {
        "version": 1, "name": "stiff-surface", "frame": "cylindrical",
        "description": (
            f"press vertically on a plate K_E = {exp.k_env_n_m:g} N/m, B_E = {exp.b_env_n_s_m:g} N s/m with "
            f"K_z = {exp.k_desired_n_m:g} N/m, P = {exp.p_gain:g}: mu = {exp.mu:.4g}"
        ),
        "waypoints": [
            {"name": "above", "r_m": r, "z_m": z_s + ABOVE_M, "psi_rad": 0.0, "speed_mm_s": 20.0,
             "impedance": False, "preset": "stiff", "dwell_s": 0.5},
            wp("near", z_s + 0.001, 10.0, accel_mm_s2=50.0, dwell_s=0.1),
            wp("touch", z_s - 0.0005, TOUCH_MM_S, accel_mm_s2=20.0, contact=True),
            wp("press", z_s - exp.depth_m, 40.0, accel_mm_s2=200.0, contact=True),
            wp("hold", z_s - exp.depth_m, 40.0, dwell_s=SETTLE_S, contact=True),
            wp("kick", z_s - exp.depth_m, 40.0, dwell_s=exp.hold_s, contact=True),
            wp("lift", z_s + 0.004, 40.0, accel_mm_s2=200.0),
        ],
    }


class ContactApp(ImpedanceApp):
    """:class:`~rhino_hil.teach.application.ImpedanceApp` with a host-side command latency and an arithmetic switch.

    Parameters
    ----------
    latency_ms
        ``m T + eps``: the commands leave ``m`` periods late, blended with the previous one for
        the fraction ``eps / T`` (module docstring).  The log shows the controller's output.
    arithmetic
        ``float`` or ``thesis`` (:meth:`rhino_hil.control.impedance.ImpedanceController.set_arithmetic`).
    **kwargs
        As for :class:`~rhino_hil.teach.application.ImpedanceApp`.
    """

    def __init__(
        self, latency_ms: float = 0.0, arithmetic: str = "float", kick_v: float = KICK_V, **kwargs: Any
    ) -> None:
        self.latency_ms = float(latency_ms)
        self.arithmetic = arithmetic
        self.kick_v = float(kick_v)
        self._line: deque[np.ndarray] = deque()
        self._kick = np.zeros(3)
        super().__init__(**kwargs)

    def _build(self, voltage_limit_v: float, limits: Any, forces: Any) -> None:
        super()._build(voltage_limit_v, limits, forces)
        if self.arithmetic != "float":
            from rhino_hil.control.thesis_arith import enable_thesis_arithmetic

            enable_thesis_arithmetic(self.ctrl)
        ctrl = self.ctrl
        plain = ctrl.set_reference

        def set_reference(r_task: Any) -> None:  # the program's reference plus the kick's step
            plain(np.asarray(r_task, dtype=float) + self._kick)

        ctrl.set_reference = set_reference  # type: ignore[method-assign]

    def _update_kick(self, theta: np.ndarray) -> None:
        """Step the reference down at the waypoint named ``kick``; take the step back after it."""
        prog = self.program
        idx, _ = self.motion.contact_expected(prog)
        at_kick = prog is not None and 0 <= idx < len(prog) and prog.waypoints[idx].name == "kick"
        if at_kick and not self._kick.any() and self.kick_v > 0.0:
            th = np.zeros(6)
            th[:3] = theta[:3]
            jac = kin.jacobian(th, "cylindrical")
            per_m = float(np.linalg.norm(np.linalg.solve(jac, np.array([0.0, 1.0, 0.0]))))
            p_z = float(self.ctrl.gains[1].p_gain)
            dz = self.kick_v / (td.PI_KP_V_PER_RAD * max(p_z, 1e-6) * per_m)
            k_z = float(self.ctrl.gains[1].stiffness)
            if math.isfinite(k_z) and k_z > 0:
                dz = min(dz, KICK_MAX_G * G_TO_N / k_z)
            self._kick = np.array([0.0, -dz, 0.0])
        elif not at_kick and self._kick.any():
            self._kick = np.zeros(3)

    def step(self, state: RobotState) -> np.ndarray:
        """The app's cycle, then the latency: the output is the command of ``m`` (and ``m + 1``) periods ago."""
        self._update_kick(np.asarray(state.joint_rad, dtype=float))
        volts = np.asarray(super().step(state), dtype=float)
        if self.latency_ms <= 0.0:
            return volts
        ratio = self.latency_ms * 1e-3 / self.period_s
        m = math.floor(ratio + 1e-9)
        frac = max(0.0, ratio - m)
        self._line.append(volts)
        while len(self._line) > m + 2:
            self._line.popleft()
        hist = list(self._line)
        zero = np.zeros_like(volts)
        cur = hist[-1 - m] if len(hist) > m else zero
        prev = hist[-2 - m] if len(hist) > m + 1 else zero
        if not state.enabled:
            self._line.clear()
            return volts
        return np.asarray((1.0 - frac) * cur + frac * prev, dtype=float)


def simulate_map(
    k_desired_n_m: Any,
    k_env_n_m: Any,
    *,
    latency_ms: float = 0.0,
    b_env_n_s_m: float = 0.0,
    hold_s: float = 1.0,
    seed: int = 1,
    cache_dir: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Any = None,
) -> dict[str, Any]:
    """The simulated Fig. 4-9: a sweep of the stiff-surface scenario over the grid, against the exact analysis.

    One in-process lockstep run per cell (:func:`rhino_hil.sweep.run.run_sweep`: every core, or a Dask
    cluster with ``scheduler``; the runs are byte-identical to the pty path's, tests/rhino_hil/headless),
    kept in ``cache_dir`` (``runs.jsonl`` and ``results.csv``; a re-run only runs the missing cells).

    Returns
    -------
    dict
        ``cells`` (row-major over ``k_desired``, each with ``stable`` and ``predicted_stable``),
        ``agreement`` (share of cells where the run and the prediction agree), ``disagreements``
        (those that do not, with ``mu``, the prediction and the measured and predicted growth), and
        ``failed`` (cells whose run raised: recorded with their error, left out of the agreement).
    """
    import os
    from pathlib import Path

    from rhino_hil.sweep.grid import Axis, cells
    from rhino_hil.sweep.run import run_sweep

    base = Path(cache_dir) if cache_dir else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    out = (base if cache_dir else base / "rhino-hil" / "stiff-surface-map") / f"v{MAP_VERSION}"
    axes = [
        Axis("k_desired_n_m", tuple(float(k) for k in np.asarray(k_desired_n_m, dtype=float)), "log"),
        Axis("k_env_n_m", tuple(float(k) for k in np.asarray(k_env_n_m, dtype=float)), "log"),
        Axis("latency_ms", (float(latency_ms),)),
        Axis("b_env_n_s_m", (float(b_env_n_s_m),)),
        Axis("hold_s", (float(hold_s),)),
    ]
    outcome = run_sweep("stiff-surface", cells(axes, [int(seed)]), out, workers=workers, scheduler=scheduler,
                        progress=progress)
    good, failed = [], []
    for row in outcome.rows:
        if row.get("error"):
            failed.append({"k_desired_n_m": row["k_desired_n_m"], "k_env_n_m": row["k_env_n_m"], "error": row["error"]})
            continue
        cell = dict(row)
        cell["stable"] = bool(cell["finished"] and not cell["supervisor_tripped"] and not cell["oscillating"])
        cell["predicted_stable"] = bool(cell["mu"] < cell["predicted_critical_mu"])
        good.append(cell)
    agree = [c["stable"] == c["predicted_stable"] for c in good]
    return {
        "cells": good,
        "agreement": float(np.mean(agree)) if good else math.nan,
        "disagreements": [
            {k: c.get(k) for k in ("k_desired_n_m", "k_env_n_m", "mu", "predicted_critical_mu", "stable",
                                   "oscillation_growth_per_s", "predicted_growth_per_s", "oscillation_rms_g")}
            for c, ok in zip(good, agree, strict=True) if not ok
        ],
        "failed": failed,
        "directory": str(out),
    }


MAP_VERSION = 2
"""Bump when the experiment changes: cached cells of older versions are ignored."""
