"""The stability map of Fig. 4-9 over (k_z, k_Ez): proven safe, exactly stable, and how far apart.

Chapter 4's implementation (stiffness-only reference model, eq. 4-7; ``M_E = 0``, eq. 4-8) on
one task axis (z of the cylindrical frame by default, the thesis's vertical): the desired
stiffness ``k_z`` and the environment stiffness ``k_Ez`` vary over a grid, the other axes keep
their preset gains and feel no environment.  Per grid point:

- the singular value test in each form of :data:`rhino_hil.analysis.robustness.TESTS` plus
  ``scaled`` (eq. 3-16 with the best diagonal task scaling, ``min_D cond(D J)``) and
  ``direct_sampled`` (eq. 3-11 with the *sampled* tracking loop ``H(e^{jwT})``, which makes the
  test a valid sufficient condition for the loop the host runs);
- the exact linearised sampled-data loop (:mod:`rhino_hil.analysis.sampled`: period, latency);
- the continuous-time loop (no sampling, no delay), for contrast.

Each region is a wedge ``k_Ez < slope * k_z`` because only the ratio ``k_Ez / k_z`` enters
(``mu = p (1 + k_Ez / k_z)``); :func:`boundary_slopes` gives each slope in closed form, and the
ratios of slopes say how conservative each form of the test is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rhino_hil.analysis.robustness import (
    AnalysisError,
    curve_a,
    curve_b,
    direct_norm,
    frequency_grid_rad_s,
    min_scaled_cond,
    refined_bound,
)
from rhino_hil.analysis.robustness import cond as cond_of
from rhino_hil.analysis.sampled import SampledLoop, coupling_matrices
from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin

__all__ = ["REGIONS", "MapSpec", "StabilityMap", "arm_block_cond", "boundary_slopes", "default_theta", "stability_map"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

REGIONS: tuple[str, ...] = ("cond", "scaled", "refined", "direct", "direct_sampled", "exact_sampled", "continuous")
"""Map layers, most conservative first; ``exact_sampled`` is the truth of the linear model."""


def default_theta(r_m: float = td.WRITING_RADIUS_M, z_m: float = 0.05) -> FloatArray:
    """Joint angles (elbow, shoulder, waist) with the tool at ``(r, z, psi = 0)``: the writing pose."""
    return np.asarray(kin.inverse([r_m, z_m, 0.0], "cylindrical"), dtype=float)


@dataclass(frozen=True)
class MapSpec:
    """What the map is drawn for.

    Attributes
    ----------
    k_task_n_m
        Desired stiffness values on ``axis`` [N/m], the map's first axis.
    k_env_n_m
        Environment stiffness values on ``axis`` [N/m], the second axis.
    axis
        Task axis index (cylindrical: 0 r, 1 z, 2 psi).
    theta_rad
        Configuration (elbow, shoulder, waist) the loop is linearised at.
    other_k
        Stiffness of the other axes (``preset``'s values).
    p_task
        Diagonal of the work-space gain ``P`` (Fig. 4-2), from the preset.  The singular value
        tests put it inside the loop (:func:`~rhino_hil.analysis.robustness.curve_a` with
        ``p0 = p_task[axis]``), so their regions are proofs for this ``P``.
    env_damping_n_s_m
        Damping of the environment along ``axis`` (the virtual scenes have one; the thesis none).
    loop
        Sampled loop timing and dynamics.
    """

    k_task_n_m: FloatArray
    k_env_n_m: FloatArray
    axis: int = 1
    theta_rad: FloatArray = field(default_factory=default_theta)
    other_k: tuple[float, float, float] = tuple(a.stiffness for a in td.PRESETS["writing"]["cylindrical"])  # type: ignore[assignment]
    p_task: tuple[float, float, float] = tuple(a.p_gain for a in td.PRESETS["writing"]["cylindrical"])  # type: ignore[assignment]
    env_damping_n_s_m: float = 0.0
    loop: SampledLoop = field(default_factory=SampledLoop)

    @property
    def jacobian(self) -> FloatArray:
        """Cylindrical Jacobian at ``theta_rad`` (3x3, motor-order columns)."""
        th = np.zeros(6)
        th[:3] = self.theta_rad
        return np.asarray(kin.jacobian(th, "cylindrical"), dtype=float)

    def gain_stacks(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``K``, ``K_E`` and ``B_E`` as ``(n_k, n_e, 3, 3)`` diagonal stacks."""
        nk, ne = self.k_task_n_m.size, self.k_env_n_m.size
        kk = np.zeros((nk, ne, 3, 3))
        for i in range(3):
            kk[..., i, i] = self.other_k[i]
        kk[..., self.axis, self.axis] = self.k_task_n_m[:, None]
        ke = np.zeros((nk, ne, 3, 3))
        ke[..., self.axis, self.axis] = self.k_env_n_m[None, :]
        be = np.zeros((3, 3))
        be[self.axis, self.axis] = self.env_damping_n_s_m
        return kk, ke, be


@dataclass
class StabilityMap:
    """Boolean regions over the grid, indexed ``[k_task, k_env]``, and the numbers about them."""

    spec: MapSpec
    regions: dict[str, BoolArray]
    spectral_radius: FloatArray
    cond_j: float
    scaled_cond_j: float
    timings_s: dict[str, float] = field(default_factory=dict)
    simulated: dict[str, Any] | None = None

    def conservativeness(self) -> dict[str, Any]:
        """How much of the exactly stable region each test proves, and the largest ``k_Ez`` per ``k_z``."""
        truth = self.regions["exact_sampled"]
        ke = self.spec.k_env_n_m
        out: dict[str, Any] = {"stable_cells": int(truth.sum()), "cells": int(truth.size)}
        for name in REGIONS[:5]:
            reg = self.regions[name]
            unsafe_proven = int(np.sum(reg & ~truth))
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = [
                    float(_largest(ke, reg[i]) / _largest(ke, truth[i])) if _largest(ke, truth[i]) > 0 else math.nan
                    for i in range(truth.shape[0])
                ]
            out[name] = {
                "fraction_of_stable_proven": float(reg.sum() / max(1, truth.sum())),
                "proven_but_unstable_cells": unsafe_proven,
                "median_ratio_largest_k_env": float(np.nanmedian(ratio)) if np.any(np.isfinite(ratio)) else math.nan,
            }
        return out


def _largest(values: FloatArray, mask: BoolArray) -> float:
    """Largest grid value inside the region of one row (0 if none)."""
    return float(values[mask].max()) if np.any(mask) else 0.0


def _tracking_h(loop: SampledLoop, w: FloatArray, gain: float = 1.0) -> NDArray[np.complex128]:
    """Continuous tracking loop h = p q/(1 + p q), q = g k (eq. 3-4 with the §3.4 sign), per frequency.

    ``gain`` is the scalar ``p0`` of :func:`~rhino_hil.analysis.robustness.curve_a` (the mapped axis's P).
    """
    s = 1j * w
    q = gain * loop.plant_gain_rad_per_vs / (s * (loop.motor_tau_s * s + 1)) * (
        loop.kp_v_per_rad + loop.ki_v_per_rad_s / s
    )
    return q / (1 + q)


def arm_block_cond(jac: FloatArray) -> float:
    """cond of the r-z arm block of the cylindrical Jacobian (elbow, shoulder columns), psi apart.

    ``J = blockdiag(J_arm, 1)`` (the waist moves psi only), so ``sigma_max[J (H - I) J^-1] =
    max(sigma_max[J_arm (H_arm - I) J_arm^-1], |h_psi - 1|) <= cond(J_arm) sigma_max[H - I]``:
    a unit-consistent bound (each block's rows share a unit), unlike cond of the full 3x3 that
    mixes m/rad and rad/rad rows (:func:`rhino_hil.control.kinematics.task_condition`).
    """
    j = np.asarray(jac, dtype=float)
    if np.any(j[:2, 2] != 0.0) or np.any(j[2, :2] != 0.0):
        raise AnalysisError("the Jacobian is not block diagonal (r, z | psi): use the full cond")
    return float(max(1.0, float(cond_of(j[:2, :2]))))


def _test_regions(
    spec: MapSpec, w: FloatArray, jac: FloatArray, hw: NDArray[np.complex128], hw_d: NDArray[np.complex128]
) -> dict[str, BoolArray]:
    kk, ke, be = spec.gain_stacks()
    zero = np.zeros_like(kk)
    p0 = spec.p_task[spec.axis]
    a = curve_a(zero, zero, kk, ke, zero, w, np.diag(spec.p_task), b_e=be, p_nominal=p0)  # (n_k, n_e, n_w)
    cj = arm_block_cond(jac)
    cs = float(max(1.0, float(min_scaled_cond(jac[:2, :2]))))
    lhs = {
        "cond": cj * curve_b(hw),
        "refined": refined_bound(hw, cj)[0],
        "direct": direct_norm(hw, jac[None])[0],
        "scaled": cs * curve_b(hw),
    }
    out = {k: np.all(a > v, axis=-1) for k, v in lhs.items()}
    a_d = curve_a(
        zero, zero, kk, ke, zero, w[w < math.pi / spec.loop.period_s], np.diag(spec.p_task), b_e=be, p_nominal=p0
    )
    lhs_d = direct_norm(hw_d, jac[None])[0]
    out["direct_sampled"] = np.all(a_d > lhs_d, axis=-1)
    return out


def stability_map(spec: MapSpec, omega_rad_s: FloatArray | None = None, mimo: bool = True) -> StabilityMap:
    """Evaluate every region of :data:`REGIONS` over the grid of ``spec``.

    Parameters
    ----------
    spec
        Grid, configuration, gains and loop.
    omega_rad_s
        Frequencies for the singular value tests (default 400 points, 0.01 .. 3000 rad/s).
    mimo
        Exact analysis of the full 3-joint loop with the Jacobian (True), or per task
        eigenvalue ``mu`` (False; identical when all joints are alike, and faster).

    Returns
    -------
    StabilityMap
        Regions, spectral radii of the sampled loop, cond(J), and timings.
    """
    import time

    if spec.k_task_n_m.ndim != 1 or spec.k_env_n_m.ndim != 1 or np.any(spec.k_task_n_m <= 0):
        raise AnalysisError("k_task_n_m must be a 1-D array of positive stiffnesses and k_env_n_m 1-D")
    w = frequency_grid_rad_s(1e-2, 3e3, 400) if omega_rad_s is None else np.asarray(omega_rad_s, dtype=float)
    jac = spec.jacobian
    t0 = time.perf_counter()
    p0 = spec.p_task[spec.axis]
    h = _tracking_h(spec.loop, w, p0)
    hw = h[:, None, None] * np.eye(3)
    w_d = w[w < math.pi / spec.loop.period_s]
    hw_d = spec.loop.tracking_response(w_d, p0)[:, None, None] * np.eye(3)
    regions = _test_regions(spec, w, jac, hw, hw_d)
    t1 = time.perf_counter()
    kk, ke, be = spec.gain_stacks()
    p = np.diag(spec.p_task)
    if mimo:
        n_theta, n_b = coupling_matrices(jac, kk, ke, p, be if spec.env_damping_n_s_m else None)
        rad = spec.loop.mimo_radius(n_theta, n_b)
    else:
        mu_axis = spec.p_task[spec.axis] * (1 + spec.k_env_n_m[None, :] / spec.k_task_n_m[:, None])
        nu_axis = spec.p_task[spec.axis] * spec.env_damping_n_s_m / spec.k_task_n_m[:, None] * np.ones_like(mu_axis)
        rad = spec.loop.scalar_radius(mu_axis, nu_axis)
        others = [spec.loop.scalar_radius(np.array([spec.p_task[i]]))[0] for i in range(3) if i != spec.axis]
        rad = np.maximum(rad, max(others))
    regions["exact_sampled"] = rad < 1.0
    t2 = time.perf_counter()
    mu = spec.p_task[spec.axis] * (1 + spec.k_env_n_m[None, :] / spec.k_task_n_m[:, None])
    nu = spec.p_task[spec.axis] * spec.env_damping_n_s_m / spec.k_task_n_m[:, None]
    poles = spec.loop.continuous_poles(mu, nu)
    regions["continuous"] = np.all(poles.real < 0, axis=-1)
    return StabilityMap(
        spec,
        regions,
        rad,
        arm_block_cond(jac),
        float(max(1.0, float(min_scaled_cond(jac[:2, :2])))),
        {"singular_value_tests_s": t1 - t0, "exact_sampled_s": t2 - t1},
    )


def boundary_slopes(spec: MapSpec, omega_rad_s: FloatArray | None = None) -> dict[str, float]:
    """The largest ``k_Ez / k_z`` each region allows (the slope of its wedge), in closed form.

    For the tests (``M = B = 0``, no environment damping) the left side uses the tracking loop
    with the axis's gain ``p`` factored in (``p0 = p``, :func:`~rhino_hil.analysis.robustness.curve_a`),
    so on the mapped axis curve A is ``1 + k_z / k_Ez`` at every frequency and the test holds iff
    ``k_Ez / k_z < 1 / (peak(lhs) - 1)``, provided every other axis ``i`` (no environment) has
    ``|p_i / (p_i - p)| > peak(lhs)`` (else nothing is proven: slope 0); the sampled loop is
    stable iff ``p (1 + k_Ez / k_z) < mu_crit`` (:meth:`SampledLoop.critical_gain`).
    """
    w = frequency_grid_rad_s(1e-2, 3e3, 4000) if omega_rad_s is None else np.asarray(omega_rad_s, dtype=float)
    loop = spec.loop
    jac = spec.jacobian
    p = spec.p_task[spec.axis]
    h = _tracking_h(loop, w, p)
    hw = h[:, None, None] * np.eye(3)
    w_d = w[w < math.pi / loop.period_s]
    hw_d = loop.tracking_response(w_d, p)[:, None, None] * np.eye(3)
    cj = arm_block_cond(jac)
    cs = float(max(1.0, float(min_scaled_cond(jac[:2, :2]))))
    peaks = {
        "cond": cj * float(np.max(curve_b(hw))),
        "refined": float(np.max(refined_bound(hw, cj))),
        "direct": float(np.max(direct_norm(hw, jac[None]))),
        "scaled": cs * float(np.max(curve_b(hw))),
        "direct_sampled": float(np.max(direct_norm(hw_d, jac[None]))),
    }
    others = [abs(pi / (pi - p)) if pi != p else math.inf for i, pi in enumerate(spec.p_task) if i != spec.axis]
    out = {
        k: (0.0 if min(others) <= v else (math.inf if v <= 1 else 1.0 / (v - 1.0))) for k, v in peaks.items()
    }
    nu = spec.env_damping_n_s_m
    mu_c = loop.critical_gain(nu_per_mu_s=0.0) if nu == 0 else math.nan
    out["exact_sampled"] = mu_c / p - 1.0 if math.isfinite(mu_c) else (math.inf if nu == 0 else math.nan)
    # tau s^3 + s^2 + a mu kp s + a mu ki: Routh's condition a mu kp > tau a mu ki holds for every mu > 0 or none
    out["continuous"] = math.inf if loop.kp_v_per_rad > loop.motor_tau_s * loop.ki_v_per_rad_s else 0.0
    out["peak_sensitivity"] = float(np.max(curve_b(hw)))
    return out
