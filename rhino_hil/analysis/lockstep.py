"""The simulated region of Fig. 4-9: the real controller pushing on the virtual Rhino's wall, in lockstep.

For each (k, k_E) cell a scene file (the built-in ``wall`` with the stiffness set, written to a
temporary directory; :mod:`virtual_rhino.scene` schema) is served by a ``virtual-rhino`` in
lockstep (``spawn:?scene=FILE&lockstep=1``) and driven by :class:`ContactProbe` inside the
loop process of :class:`rhino_hil.loop.client.LoopClient`.  The probe runs the impedance controller
of Fig. 4-2 (:class:`rhino_hil.control.impedance.ImpedanceController`, writing preset, stiffness ``k``
on the radial axis) and the force pipeline (:class:`rhino_hil.control.forces.ForceSensor`); it tares
in free space, then moves the reference into the wall so that the static contact force is
``CONTACT_FORCE_N``, and records the radial force.  A cell is *stable* if the force settles:
the late peak-to-peak force stays below ``SETTLE_FRACTION`` of the static force (plus the
cells' resolution) and nothing saturated or tripped.

Results are cached as JSON per cell (key: every input plus :data:`PROBE_VERSION`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import SafetyTrip
from rhino_hil.loop.contract import LoopEvent, RobotState
from rhino_hil.loop.records import Record
from rhino_hil.vocabulary import G_TO_N

__all__ = [
    "PROBE_VERSION",
    "ContactProbe",
    "ProbeSnapshot",
    "contact_theta",
    "measure_latency",
    "model_plant_grid",
    "simulate_cell",
    "simulate_grid",
    "simulate_model_plant",
    "wall_scene_text",
]

PROBE_VERSION = 4
"""Bump when the probe's procedure changes: cached results of older versions are ignored."""

WALL_X_M = 0.30
"""Wall plane x (the built-in ``wall`` scene)."""
START_GAP_M = 0.003
"""The tool starts this far in front of the wall (scene ``[arm] initial_rad``)."""
APPROACH_SPEED_M_S = 0.01
"""Reference creep speed towards the wall: slow enough that touching it is no impact."""
CONTACT_DETECT_N = 0.2
"""Radial force that ends the approach."""
LOAD_S = 0.3
"""Time to raise the push from contact to ``CONTACT_FORCE_N`` (cosine ramp of the reference)."""
KICK_V = 3.0
"""At the start of the hold the reference steps by what makes the proportional term jump by this
many volts: well above the 0.8 V friction deadband of the arm motors, so that stiction does not
hide a linear instability, and (for k <= 300 N/m) inside the 500 g range of the x cells."""
SATURATION_TRIP = 5.0
"""Trip when the saturation count, decaying by 1 % per cycle, exceeds this (a few saturated cycles
in a row, or an oscillation hitting the range again and again; one impact spike does not)."""
GROWTH_FACTOR = 1.5
"""Late/early oscillation rms ratio that counts as growth."""
NOISE_RMS_N = 0.02
"""High-pass rms of the virtual cells' noise at rest is about 0.01 N (0.5 g per channel, two channels)."""
HF_WINDOW = 51
"""Moving-average length (cycles) removed before measuring oscillation: a 50 ms window keeps the
PI's slow drift and friction hunting (below 20 Hz) out of the instability measure."""
TOOL_Z_M = 0.10
"""Height of the tool during the experiment (the wall's nominal point)."""
CONTACT_FORCE_N = 1.5
"""Static push on the wall: inside the x cells' 500 g range with margin for the kick and oscillation."""
TARE_S = 0.15
SETTLE_FRACTION = 0.2
FORCE_RESOLUTION_N = 2.0 * G_TO_N / td.CELL_COUNTS_PER_G[1]
"""Two x cells' LSB (40 counts/g) in newtons: the smallest peak-to-peak the sensors can show."""
TARE_CYCLES = 50
"""Samples averaged for the free-space tare before contact."""


@dataclass(frozen=True, slots=True)
class ProbeSnapshot(Record):
    """:class:`ContactProbe`'s snapshot: its phase (``approach load hold done``), samples held, trip."""

    phase: str
    samples: int
    tripped: str


class ContactProbe:
    """A :class:`~rhino_hil.loop.contract.CycleHandler` that presses the tool on a wall and records the force.

    Parameters
    ----------
    k_task_n_m
        Desired stiffness on the radial axis (the map's k).
    hold_s
        Recording time after the ramp.
    contact_force_n
        Target static force.
    """

    def __init__(self, k_task_n_m: float, hold_s: float = 1.5, contact_force_n: float = CONTACT_FORCE_N) -> None:
        from rhino_hil.control.impedance import ImpedanceController

        self.k = float(k_task_n_m)
        self.hold_s = float(hold_s)
        self.contact_force_n = float(contact_force_n)
        self.ctrl = ImpedanceController(frame="cylindrical", preset="writing", mode="joint")
        self.sensor: Any = None
        self.t0: float | None = None
        self.phase = "wait"
        self.f: list[float] = []
        self.x: list[float] = []
        self.t: list[float] = []
        self.tripped = ""
        self._events: list[LoopEvent] = []
        self._ref = np.zeros(3)
        self._n = 6
        self._period_s = 1e-3
        self._sat_recent = 0.0
        self._t_load = self._t_hold = self._r_load = self._r_target = 0.0

    def start(self, device: DeviceDescription, period_s: float) -> None:
        """Size the output and build the force pipeline from the device's INFO."""
        from rhino_hil.control.forces import ForceSensor

        self._n = device.n_motors
        self._period_s = period_s
        self.sensor = ForceSensor.from_device(device, auto_tare=False)

    def step(self, state: RobotState) -> np.ndarray:
        """One cycle: tare, ramp the reference into the wall, hold and record."""
        from rhino_hil.control.forces import task_force

        theta = np.asarray(state.joint_rad, dtype=float)
        reading = self.sensor.update(state.cell_raw)
        if not state.enabled:
            return np.zeros(self._n)
        if self.t0 is None:
            self.t0 = state.t_s
            self.ctrl.reset(theta)
            self.sensor.request_tare(TARE_CYCLES)
            self.phase = "tare"
        t = state.t_s - self.t0
        f = task_force(reading.tool_n, theta, "cylindrical")
        x_r = float(kin.forward(theta, "cylindrical")[0])
        if self.phase == "tare" and t >= TARE_S and not self.sensor.tare_pending:
            self.ctrl.set_mode("task")
            self.ctrl.set_axis_gains("r", stiffness=self.k)
            self._ref = kin.forward(theta, "cylindrical")
            self.phase = "approach"
        if self.phase == "approach":
            # creep towards the wall until it pushes back (no impact transient)
            self._ref[0] += APPROACH_SPEED_M_S * self._period_s
            self.ctrl.set_reference(self._ref)
            if abs(float(f[0])) > CONTACT_DETECT_N or t > 10.0:
                self.phase = "load"
                self._t_load, self._r_load = t, float(self._ref[0])
                self._r_target = x_r + self.contact_force_n / self.k
        if self.phase in ("load", "hold"):
            s = min(1.0, (t - self._t_load) / LOAD_S)
            self._ref[0] = self._r_load + (self._r_target - self._r_load) * 0.5 * (1.0 - math.cos(math.pi * s))
            self.ctrl.set_reference(self._ref)
            if s >= 1.0 and self.phase == "load":
                self.phase = "hold"
                self._t_hold = t
                # a step kick of KICK_V on the joints excites the loop above the motors' friction deadband
                jac = kin.jacobian(theta, "cylindrical")
                per_m = float(np.linalg.norm(np.linalg.solve(jac, np.array([1.0, 0.0, 0.0]))))
                p_r = float(self.ctrl.gains[0].p_gain)
                self._r_target += KICK_V / (td.PI_KP_V_PER_RAD * p_r * per_m)
                self._r_load = self._r_target
            if self.phase == "hold":
                self.f.append(float(f[0]))
                self.x.append(x_r)
                self.t.append(t)
                if t - self._t_hold >= self.hold_s:
                    self.phase = "done"
        self._sat_recent = self._sat_recent * 0.99 + (1.0 if reading.saturated else 0.0)
        if self._sat_recent > SATURATION_TRIP and self.phase != "done":
            self.tripped = "cell_saturated"
            self.phase = "done"
            raise SafetyTrip("cell_saturated", "load cells saturating repeatedly during the contact experiment")
        if self.phase == "done":
            return np.zeros(self._n)
        volts = self.ctrl.step(theta, f)
        return np.asarray(volts[: self._n], dtype=float)

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """``record``: the hold-phase samples; anything else is acknowledged and ignored."""
        if name == "record":
            return {"t_s": self.t, "f_r_n": self.f, "r_m": self.x, "tripped": self.tripped, "phase": self.phase}
        return None

    def snapshot(self) -> ProbeSnapshot:
        """Phase and sample count (cheap)."""
        return ProbeSnapshot(self.phase, len(self.f), self.tripped)

    def drain_events(self) -> list[LoopEvent]:
        """No events of its own."""
        out, self._events = self._events, []
        return out


def contact_theta() -> np.ndarray:
    """Joint angles (elbow, shoulder, waist) with the tool on the wall at the experiment's height."""
    return np.asarray(kin.inverse([WALL_X_M, TOOL_Z_M, 0.0], "cylindrical"), dtype=float)


def wall_scene_text(k_env_n_m: float, damping_n_s_m: float = 0.0) -> str:
    """The built-in wall scene with the stiffness set, the arm starting in front of it, no friction."""
    theta = kin.inverse([WALL_X_M - START_GAP_M, TOOL_Z_M, 0.0], "cylindrical")
    init = [float(theta[0]), float(theta[1]), 0.0, 0.0, 0.0, 0.0]
    return (
        "version = 1\n"
        'name = "wall_map"\n'
        f'description = "Fig. 4-9 map cell: wall stiffness {k_env_n_m:g} N/m"\n\n'
        "[arm]\n"
        f"initial_rad = [{', '.join(f'{v:.9f}' for v in init)}]\n\n"
        "[[plane]]\n"
        'name = "wall"\n'
        f"point_m = [{WALL_X_M}, 0.0, {TOOL_Z_M}]\n"
        "normal = [-1.0, 0.0, 0.0]\n"
        f"stiffness_n_m = {float(k_env_n_m):.9g}\n"
        f"damping_n_s_m = {float(damping_n_s_m):.9g}\n"
        "friction = 0.0\n"
    )


def _classify(rec: dict[str, Any], contact_force_n: float) -> dict[str, Any]:
    """Stable iff nothing tripped and the oscillation above ~20 Hz, excited by the kick, dies out.

    On the high-pass residual (force minus its 50 ms moving average): the last 0.3 s must have a
    peak-to-peak below ``SETTLE_FRACTION`` of the static force plus the cells' resolution, and the
    rms of the last 0.1 s must not exceed ``GROWTH_FACTOR`` times that of the first 0.1 s (unless
    it is at the sensor noise, ``NOISE_RMS_N``).
    Slow drift (the PI's dominant pole near -1.45 rad/s, Coulomb-friction hunting) is not
    counted: it is no instability of the loop the analysis models.
    """
    f = np.asarray(rec["f_r_n"], dtype=float)
    out: dict[str, Any] = {"samples": int(f.size), "tripped": rec["tripped"]}
    if rec["tripped"] or f.size < 4 * HF_WINDOW:
        out.update(stable=False, reason=rec["tripped"] or "no hold phase")
        return out
    smooth = np.convolve(f, np.ones(HF_WINDOW) / HF_WINDOW, mode="valid")
    hf = f[HF_WINDOW // 2 : HF_WINDOW // 2 + smooth.size] - smooth
    n_w = 100  # 0.1 s windows
    rms = np.sqrt(np.mean(hf[: hf.size // n_w * n_w].reshape(-1, n_w) ** 2, axis=1))
    late = hf[-min(hf.size, 300) :]
    out.update(
        mean_force_n=float(np.mean(f[-300:])),
        ptp_late_n=float(np.ptp(f[-300:])),
        hf_ptp_late_n=float(np.ptp(late)),
        hf_rms_first_n=float(rms[0]),
        hf_rms_last_n=float(rms[-1]),
        threshold_n=SETTLE_FRACTION * contact_force_n + FORCE_RESOLUTION_N,
    )
    growing = rms[-1] > GROWTH_FACTOR * max(rms[0], 1e-12) and rms[-1] > NOISE_RMS_N
    large = out["hf_ptp_late_n"] > out["threshold_n"]
    out["stable"] = bool(not growing and not large)
    out["reason"] = "settled" if out["stable"] else ("sustained oscillation" if large else "growing oscillation")
    return out


def simulate_cell(
    k_task_n_m: float,
    k_env_n_m: float,
    duration_s: float = 1.5,
    seed: int = 1,
    damping_n_s_m: float = 0.0,
    transport: str = "spawn",
    timeout_s: float = 300.0,
) -> dict[str, Any]:
    """One lockstep run: scene file in a temp dir, LoopClient with :class:`ContactProbe`, classification.

    Parameters
    ----------
    k_task_n_m, k_env_n_m
        Desired and wall stiffness [N/m].
    duration_s
        Hold time recorded after the ramp (device time).
    transport
        ``spawn`` (a ``virtual-rhino`` process) or ``sim`` (in the loop process; faster).
    """
    from rhino_hil.loop import LoopClient

    with tempfile.TemporaryDirectory(prefix="rhino-map-") as tmp:
        path = Path(tmp) / "wall_map.toml"
        path.write_text(wall_scene_text(k_env_n_m, damping_n_s_m), encoding="utf-8")
        url = f"{transport}:?scene={path}&seed={seed}&lockstep=1"
        wall0 = time.monotonic()
        args = {"k_task_n_m": k_task_n_m, "hold_s": duration_s}
        handler = "rhino_hil.analysis.lockstep:ContactProbe"
        with LoopClient(url, handler=handler, handler_args=args, realtime=False) as lc:
            lc.enable()
            while True:
                snap = lc.snapshot()
                probe = snap.handler if snap is not None else None
                if (isinstance(probe, ProbeSnapshot) and probe.phase == "done") or not lc.alive:
                    break
                if time.monotonic() - wall0 > timeout_s:
                    break
                time.sleep(0.05)
            rec = lc.command("record")
            stats = lc.stats()
        res = _classify(rec, CONTACT_FORCE_N)
        res.update(k_task_n_m=k_task_n_m, k_env_n_m=k_env_n_m, wall_s=time.monotonic() - wall0)
        res["cycles"] = stats.get("enabled_cycles")
        res["late_fraction"] = stats.get("late_fraction")
        return res


def _cache_dir(cache_dir: str | None) -> Path:
    if cache_dir:
        return Path(cache_dir)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rhino-hil" / "lockstep-map"


SIM_K_RANGE_N_M = (10.0, 300.0)
"""Default desired-stiffness range of the simulated grid: above ~300 N/m a kick that clears the motors'
friction deadband would saturate the load cells (force step ~ k * 9 mm)."""
SIM_K_ENV_RANGE_N_M = (1.0e3, 1.0e6)
"""Default wall-stiffness range: penetration at most 2 mm, and the exact boundary (k_E/k ~ 200) inside."""


def simulate_grid(
    spec: Any,
    n: int,
    cache_dir: str | None = None,
    duration_s: float = 1.5,
    seed: int = 1,
    transport: str = "spawn",
    k_range_n_m: tuple[float, float] = SIM_K_RANGE_N_M,
    k_env_range_n_m: tuple[float, float] = SIM_K_ENV_RANGE_N_M,
) -> dict[str, Any]:
    """An ``n x n`` grid of :func:`simulate_cell` (radial axis, log-spaced over the ranges), cached.

    Returns
    -------
    dict
        ``cells`` (one dict per run), ``scene``, and ``agreement_with_exact``: the share of
        cells where the simulation and the exact sampled analysis (same latency, the
        wall's damping) agree.
    """
    from rhino_hil.analysis.stability import MapSpec, stability_map

    ks = np.logspace(np.log10(k_range_n_m[0]), np.log10(k_range_n_m[1]), n)
    kes = np.logspace(np.log10(k_env_range_n_m[0]), np.log10(k_env_range_n_m[1]), n)
    cdir = _cache_dir(cache_dir)
    cdir.mkdir(parents=True, exist_ok=True)
    cells = []
    for k in ks:
        for ke in kes:
            key = json.dumps([PROBE_VERSION, float(k), float(ke), duration_s, seed, spec.env_damping_n_s_m, transport])
            fn = cdir / (hashlib.sha256(key.encode()).hexdigest()[:20] + ".json")
            if fn.exists():
                cells.append(json.loads(fn.read_text(encoding="utf-8")))
                continue
            res = simulate_cell(float(k), float(ke), duration_s, seed, spec.env_damping_n_s_m, transport)
            fn.write_text(json.dumps(res), encoding="utf-8")
            cells.append(res)
    exact = stability_map(
        MapSpec(ks, kes, axis=0, theta_rad=contact_theta(), env_damping_n_s_m=spec.env_damping_n_s_m, loop=spec.loop),
    ).regions["exact_sampled"]
    sim = np.array([c["stable"] for c in cells]).reshape(n, n)
    return {
        "scene": "wall (file per cell)",
        "cells": cells,
        "agreement_with_exact": float(np.mean(sim == exact)),
        "sim_stable_exact_unstable": int(np.sum(sim & ~exact)),
        "sim_unstable_exact_stable": int(np.sum(~sim & exact)),
        "stable_share": float(np.mean(sim)),
        "exact_stable_share": float(np.mean(exact)),
    }


def simulate_model_plant(
    k_task_n_m: float, k_env_n_m: float, seconds: float = 3.0, loop: Any = None, push_n: float = CONTACT_FORCE_N
) -> dict[str, Any]:
    """The real controller (:class:`~rhino_hil.control.impedance.ImpedanceController`, writing preset) against
    the thesis's plant: each joint ``g(s)`` discretised exactly (ZOH), a frictionless wall spring
    on the radial axis, exact angles and forces, no latency.

    This separates the implementation from the model: on this plant the controller must show the
    decay (or growth) rate of the dominant eigenvalue of :mod:`rhino_hil.analysis.sampled`.

    Returns
    -------
    dict
        ``growth_rate_per_s`` (slope of the log of the oscillation rms over 0.2 s windows, after
        the first 0.4 s), ``max_abs_v`` (largest command), ``saturated`` (reached the voltage limit),
        ``contact_fraction_late`` (share of the second half spent touching the wall: an unstable
        loop grows until the tool bounces off the one-sided wall, the chatter the thesis saw).
    """
    from rhino_hil.analysis.sampled import SampledLoop, zoh_delay
    from rhino_hil.control.impedance import ImpedanceController

    lp = loop if loop is not None else SampledLoop()
    phi, g0, _, _ = zoh_delay(lp.plant_gain_rad_per_vs, lp.motor_tau_s, lp.period_s, 0.0)
    th = np.zeros(td.N_JOINTS)
    th[:3] = contact_theta()
    om = np.zeros(td.N_JOINTS)
    ctrl = ImpedanceController(frame="cylindrical", preset="writing", mode="joint", period_s=lp.period_s)
    ctrl.reset(th)
    ctrl.set_mode("task")
    ctrl.set_axis_gains("r", stiffness=k_task_n_m)
    ref = kin.forward(th, "cylindrical")
    ref[0] = WALL_X_M + push_n / k_task_n_m
    ctrl.set_reference(ref)
    n = round(seconds / lp.period_s)
    r = np.empty(n)
    vmax = 0.0
    for i in range(n):
        x = kin.forward(th, "cylindrical")
        f = np.array([-k_env_n_m * (x[0] - WALL_X_M) if x[0] > WALL_X_M else 0.0, 0.0, 0.0])
        u = ctrl.step(th, f)
        vmax = max(vmax, float(np.max(np.abs(u))))
        th, om = phi[0, 0] * th + phi[0, 1] * om + g0[0] * u, phi[1, 0] * th + phi[1, 1] * om + g0[1] * u
        r[i] = x[0]
    hf = r[HF_WINDOW - 1 :] - np.convolve(r, np.ones(HF_WINDOW) / HF_WINDOW, mode="valid")
    win = round(0.2 / lp.period_s)
    rms = np.sqrt(np.mean(hf[: hf.size // win * win].reshape(-1, win) ** 2, axis=1))
    t_mid = (np.arange(rms.size) + 0.5) * win * lp.period_s
    use = t_mid > 0.4
    slope = float(np.polyfit(t_mid[use], np.log(rms[use]), 1)[0]) if np.sum(use) >= 3 else math.nan
    limit = float(np.min(ctrl.regulator.voltage_limit_v))
    late = r[n // 2 :]
    return {
        "growth_rate_per_s": slope,
        "max_abs_v": vmax,
        "saturated": vmax >= limit - 1e-9,
        "contact_fraction_late": float(np.mean(late > WALL_X_M)),
    }


def model_plant_grid(
    n: int,
    seconds: float = 2.0,
    k_range_n_m: tuple[float, float] = SIM_K_RANGE_N_M,
    k_env_range_n_m: tuple[float, float] = SIM_K_ENV_RANGE_N_M,
) -> dict[str, Any]:
    """:func:`simulate_model_plant` on an ``n x n`` grid, compared with the exact analysis (radial axis).

    A cell is stable if the tool stays on the wall through the second half and the oscillation
    decays (growth rate < 0).  Agreement with :mod:`.sampled` says the implementation is the model.
    """
    from rhino_hil.analysis.stability import MapSpec, stability_map

    ks = np.logspace(np.log10(k_range_n_m[0]), np.log10(k_range_n_m[1]), n)
    kes = np.logspace(np.log10(k_env_range_n_m[0]), np.log10(k_env_range_n_m[1]), n)
    cells = []
    for k in ks:
        for ke in kes:
            res = simulate_model_plant(float(k), float(ke), seconds)
            res.update(k_task_n_m=float(k), k_env_n_m=float(ke))
            res["stable"] = bool(res["contact_fraction_late"] == 1.0 and res["growth_rate_per_s"] < 0.0)
            cells.append(res)
    exact = stability_map(MapSpec(ks, kes, axis=0, theta_rad=contact_theta())).regions["exact_sampled"]
    sim = np.array([c["stable"] for c in cells]).reshape(n, n)
    return {
        "cells": cells,
        "agreement_with_exact": float(np.mean(sim == exact)),
        "sim_stable_exact_unstable": int(np.sum(sim & ~exact)),
        "sim_unstable_exact_stable": int(np.sum(~sim & exact)),
    }


def measure_latency(url: str, seconds: float = 2.0) -> dict[str, Any]:
    """Median command turnaround on a real-time device URL (``turnaround_us`` of TELEMETRY, SPEC 4.10).

    Runs the zero-volt handler for ``seconds`` and reads the loop's link statistics.
    """
    from rhino_hil.loop import LoopClient

    with LoopClient(url, handler="rhino_hil.handlers:ZeroHandler") as lc:
        lc.enable()
        time.sleep(0.2)
        lc.stats(reset=True)
        time.sleep(seconds)
        stats = lc.stats()
    turn = stats.get("turnaround_us") or {}
    med = turn.get("p50") if isinstance(turn, dict) else None
    if med is None or not math.isfinite(med):
        from rhino_hil.analysis.robustness import AnalysisError

        raise AnalysisError(f"the loop's stats carry no turnaround median: {sorted(stats)}")
    return {"url": url, "turnaround_median_s": float(med) * 1e-6, "stats": turn}
