"""Metrics of the thesis demonstrations, computed from a run's per-cycle CSV log.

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
``oscillating``, ``oscillation_amplitude_g``, ``oscillation_frequency_hz``, ``oscillation_growth_per_s``
    From the force with its 0.25 s moving average removed, in the worst 0.2 s window: oscillating
    when that window's RMS exceeds :data:`OSCILLATION_RMS_G` and 10 % of the mean force, the
    force is periodic there (autocorrelation one period later at least :data:`PERIODICITY`), and
    the ring does not die away: its envelope from that window to the end of the contact decays
    slower than :data:`DECAY_PER_S` (:func:`envelope_growth_per_s`).  A growing burst that the
    supervisor cuts short counts, a lone impact and a decaying ring do not (a stable loop rings
    after a kick; only one that keeps ringing or grows is unstable).  Amplitude is sqrt(2) times
    the RMS, frequency that of the autocorrelation peak, growth the envelope's log slope.
``peak_force_g``
    Largest pen force of the whole run (impacts included).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.teach.datalog import LogData

__all__ = [
    "CONTACT_THRESHOLD_G",
    "DECAY_PER_S",
    "OSCILLATION_RMS_G",
    "PERIODICITY",
    "TARGET_CONTACT_LOST",
    "TARGET_CRUSHED_G",
    "TARGET_FORCE_G",
    "TARGET_LATERAL_MM",
    "check_targets",
    "compute_metrics",
    "envelope_growth_per_s",
    "oscillation",
]

CONTACT_THRESHOLD_G = 5.0
"""A pen force below this counts as contact lost (7x the 0.7 g rms noise of two summed channels)."""


OSCILLATION_RMS_G = 5.0
"""Residual force RMS above which contact counts as oscillating (if it is also periodic)."""

DECAY_PER_S = 0.2
"""A ring whose envelope falls faster than this (1/s: 18 % a second) is a transient, not an oscillation.  The
stiff-surface loop's least damped mode decays at 1.5/s at mu = 300 and grows at 0.5/s at mu = 500 (exact
analysis); 0.2/s leaves undecided only the cells within about 4 % of the boundary."""

PERIODICITY = 0.1
"""Normalised autocorrelation the residual must reach one period later to count as periodic.  Measured:
0.003 after a lone touch bounce, 0.27 to 0.6 for the bouncing contact of the stiff-surface scenario."""


TARGET_FORCE_G = (10.0, 200.0)
"""Pen force band while writing with impedance on."""
TARGET_LATERAL_MM = 2.0
"""Largest lateral RMS error while writing."""
TARGET_CONTACT_LOST = 0.02
"""Largest fraction of writing cycles without contact."""
TARGET_CRUSHED_G = 500.0
"""With impedance off the pen is crushed above this force (the load cell's range) unless the supervisor stops it."""


def check_targets(result: dict[str, Any]) -> list[str]:
    """The thesis-demonstration targets a writing result misses (empty when it meets them all).

    Impedance on: every run's pen force within :data:`TARGET_FORCE_G`, lateral RMS error and
    contact lost at most :data:`TARGET_LATERAL_MM` and :data:`TARGET_CONTACT_LOST`, no trip.
    Impedance off: the pen crushed (over :data:`TARGET_CRUSHED_G`) or the supervisor stopped the
    robot.  ``stiff-surface`` has no targets (it reports).
    """
    if not result["scenario"].startswith("writing"):
        return []
    if result["impedance"] == "off":
        crushed = float(result.get("peak_force_g") or 0.0) > TARGET_CRUSHED_G
        return [] if result["supervisor_tripped"] or crushed else ["impedance off neither crushed nor tripped"]
    misses = ["supervisor tripped"] if result["supervisor_tripped"] else []
    lo, hi = TARGET_FORCE_G
    runs: list[dict[str, Any]] = result.get("runs") or [result]
    for i, run in enumerate(runs, start=1):
        if run.get("force_min_g") is None:
            misses.append(f"run {i}: no contact")
            continue
        if not lo <= run["force_min_g"] <= run["force_max_g"] <= hi:
            f_lo, f_hi = run["force_min_g"], run["force_max_g"]
            misses.append(f"run {i}: pen force {f_lo:.0f}-{f_hi:.0f} g not in {lo:g}-{hi:g}")
        if run["lateral_rms_error_mm"] > TARGET_LATERAL_MM:
            misses.append(f"run {i}: lateral RMS error {run['lateral_rms_error_mm']:.2f} mm")
        if run["contact_lost_fraction"] > TARGET_CONTACT_LOST:
            misses.append(f"run {i}: contact lost {100 * run['contact_lost_fraction']:.1f} %")
    return misses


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


def oscillation(f: np.ndarray, period_s: float) -> tuple[float, float]:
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


def envelope_growth_per_s(f: np.ndarray, period_s: float) -> float:
    """Log slope [1/s] of the residual's envelope from its worst 0.2 s window to the end of ``f``.

    The residual is :func:`oscillation`'s (the force minus its 0.25 s moving average); the envelope is
    its RMS in 0.1 s windows, fitted by least squares in ``ln``.  When fewer than three windows follow
    the worst one (the ring grew to the end, or the supervisor cut it short), the half second up to
    the end of the worst window is fitted instead; ``nan`` if the stretch is too short for either.
    """
    n_avg = max(3, round(0.25 / period_s))
    n_win = max(16, round(0.2 / period_s))
    n_env = max(8, round(0.1 / period_s))
    if len(f) < 2 * n_avg + n_win:
        return math.nan
    padded = np.pad(f, (n_avg // 2, n_avg - 1 - n_avg // 2), mode="edge")
    resid = f - np.convolve(padded, np.ones(n_avg) / n_avg, mode="valid")
    win = np.sqrt(np.convolve(resid**2, np.ones(n_win) / n_win, mode="valid"))
    start = int(np.argmax(win))
    tail = resid[start:]
    n = len(tail) // n_env
    if n < 3:  # worst at the end: growing (or cut short); the slope of the half second leading up to it
        tail = resid[max(0, start + n_win - 5 * n_env) : start + n_win]
        n = len(tail) // n_env
        if n < 3:
            return math.nan
    env = np.sqrt(np.mean(tail[: n * n_env].reshape(n, n_env) ** 2, axis=1))
    t = np.arange(n) * n_env * period_s
    slope = np.polyfit(t, np.log(np.maximum(env, 1e-9)), 1)[0]
    return float(slope)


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
        The run's CSV log (a cylindrical-frame run of :class:`~rhino_hil.teach.application.ImpedanceApp`).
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
                   oscillation_amplitude_g=None, oscillation_frequency_hz=None, oscillation_growth_per_s=None)
        return out
    f = force[contact]
    dims = list(lateral_dims)
    pen = _pose(log, "x", contact)[:, dims]
    ref = _pose(log, "r", contact)[:, dims]
    tracking = np.linalg.norm(pen - ref, axis=1)
    poly = _stroke_polyline(program)[:, dims]
    d = np.sqrt(((pen[:, None, :] - poly[None, :, :]) ** 2).sum(axis=2)).min(axis=1) if len(poly) else tracking
    period = float(np.median(np.diff(t))) if len(t) > 1 else td.LOOP_PERIOD_S
    osc_rms, freq, growth = 0.0, math.nan, math.nan
    idx = np.flatnonzero(contact)
    for part in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):  # contiguous stretches of contact
        rms, hz = oscillation(force[part], period)
        if rms > osc_rms:
            osc_rms, freq = rms, hz
            growth = envelope_growth_per_s(force[part], period)
    mean_f = float(np.mean(f))
    oscillating = (osc_rms > max(OSCILLATION_RMS_G, 0.1 * abs(mean_f)) and math.isfinite(freq)
                   and not growth < -DECAY_PER_S)
    out.update(
        force_min_g=float(np.min(f)), force_mean_g=mean_f, force_max_g=float(np.max(f)),
        lateral_rms_error_mm=float(np.sqrt(np.mean(d**2)) * 1e3),
        tracking_rms_error_mm=float(np.sqrt(np.mean(tracking**2)) * 1e3),
        contact_lost_fraction=float(np.mean(f < CONTACT_THRESHOLD_G)),
        oscillating=bool(oscillating), oscillation_rms_g=osc_rms,
        oscillation_amplitude_g=math.sqrt(2.0) * osc_rms if oscillating else None,
        oscillation_frequency_hz=_nan_to_none(freq) if oscillating else None,
        oscillation_growth_per_s=_nan_to_none(growth),
    )
    return out
