"""Exact stability of the linearised sampled-data loop of Fig. 4-2 (stiffness-only model, eq. 4-2).

The loop the host actually runs, linearised about a contact configuration ``theta``:

- every period ``T`` the device samples the encoders (``theta_k``) and the load cells
  (``f_k = -K_E J (theta_k - theta_c)``: the environment of eq. 4-8 is a spring);
- the host computes ``x_d = r + K^-1 f`` (eq. 4-2), ``e_theta = J^-1 P (x_d - T(theta))``
  (Fig. 4-2, eq. 3-1), so ``e_k = -N_theta theta_k`` with ``N_theta = J^-1 P (I + K^-1 K_E) J``;
- the PI of :mod:`rhino_hil.control.regulator`, backward rectangle rule:
  ``I_k = I_{k-1} + ki T e_k``, ``u_k = kp e_k + I_k`` (eq. 4-6 discretised);
- the command reaches the motors ``latency_s`` after the sample (the link's turnaround;
  zero in lockstep, where device time waits for the command) and is held (ZOH) until
  the next one arrives;
- each joint is ``g(s) = a / (s (tau s + 1))`` rad/V (eq. 4-4, DESIGN §1).

Writing the latency as ``m T + eps`` (``0 <= eps < T``), the plant update is
``x_{k+1} = Phi x_k + Gamma_0 u_{k-m} + Gamma_1 u_{k-m-1}`` with
``Gamma_0 = int_0^{T-eps} e^{A s} ds B`` and ``Gamma_1 = e^{A (T-eps)} int_0^{eps} e^{A s} ds B``;
the closed loop is a linear recursion whose state matrix is affine in ``N_theta``, so its
eigenvalues for a whole grid of gains come from one batched ``numpy.linalg.eigvals``.
Stable means spectral radius < 1.

When every joint has the same plant and PI (the Rhino's case), ``det(I + q N_theta) =
det(I + q P (I + K^-1 K_E))``: the Jacobian drops out of the exact analysis and each
eigenvalue ``mu`` of ``P (I + K^-1 K_E)`` gives a scalar loop with gain ``mu``
(:meth:`SampledLoop.scalar_radius`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from rhino_hil.analysis.robustness import AnalysisError
from rhino_hil.control import defaults as td

__all__ = ["SampledLoop", "coupling_matrices", "zoh_delay"]

FloatArray = NDArray[np.float64]


def zoh_delay(
    a_gain_rad_per_vs: float, tau_s: float, period_s: float, latency_s: float
) -> tuple[FloatArray, FloatArray, FloatArray, int]:
    """ZOH discretisation of ``a / (s (tau s + 1))`` with an input delay.

    Returns
    -------
    phi, gamma0, gamma1 : ndarray
        ``(2, 2)``, ``(2,)``, ``(2,)`` for the state ``(theta_rad, omega_rad_s)``.
    m : int
        Whole periods of delay (``latency = m T + eps``).
    """
    if period_s <= 0 or latency_s < 0 or tau_s <= 0:
        raise AnalysisError(f"bad loop timing: T={period_s} s, latency={latency_s} s, tau={tau_s} s")
    a = np.array([[0.0, 1.0], [0.0, -1.0 / tau_s]])
    b = np.array([0.0, a_gain_rad_per_vs / tau_s])
    m = math.floor(latency_s / period_s + 1e-12)
    eps = latency_s - m * period_s
    if eps < 1e-15:
        eps = 0.0

    def phi_gamma(t: float) -> tuple[FloatArray, FloatArray]:
        aug = np.zeros((3, 3))
        aug[:2, :2] = a
        aug[:2, 2] = b
        e = expm(aug * t)
        return e[:2, :2], e[:2, 2]

    phi, _ = phi_gamma(period_s)
    phi_a, g0 = phi_gamma(period_s - eps)
    _, g_eps = phi_gamma(eps)
    g1 = phi_a @ g_eps
    return phi, g0, g1, m


def coupling_matrices(
    jac: ArrayLike, k_task: ArrayLike, k_env: ArrayLike, p_task: ArrayLike | None = None, b_env: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Joint-space loop couplings for broadcast stacks of ``K``, ``K_E`` (``(..., n, n)``).

    Returns
    -------
    n_theta : ndarray
        ``J^-1 P (I + K^-1 K_E) J`` (dimensionless).
    n_b : ndarray or None
        ``J^-1 P K^-1 B_E J`` [s] for an environment damping ``B_E`` [N s/m], else None.
    """
    j = np.asarray(jac, dtype=float)
    k = np.asarray(k_task, dtype=float)
    ke = np.asarray(k_env, dtype=float)
    n = j.shape[-1]
    p = np.eye(n) if p_task is None else np.asarray(p_task, dtype=float)
    task = p @ (np.eye(n) + np.linalg.solve(k, ke))
    n_theta = np.linalg.solve(j, task @ j)
    if b_env is None:
        return n_theta, None
    task_b = p @ np.linalg.solve(k, np.broadcast_to(np.asarray(b_env, dtype=float), ke.shape))
    return n_theta, np.linalg.solve(j, task_b @ j)


@dataclass(frozen=True)
class SampledLoop:
    """The sampled loop's timing and per-joint dynamics (defaults: thesis §4.4 and DESIGN §1).

    Attributes
    ----------
    period_s
        Loop period ``T`` (1 ms, §4.5).
    latency_s
        Delay from the sample to the command taking effect (measured link turnaround).
    plant_gain_rad_per_vs, motor_tau_s
        ``g(s) = a / (s (tau s + 1))`` (eq. 4-4).
    kp_v_per_rad, ki_v_per_rad_s
        PI gains ``40 (s + 1)/s`` (eq. 4-6).
    n_joints
        Size of the arm's task space (3: r, z, psi).
    joint_damping_nms_per_rad
        ``None`` (the thesis's model): each joint is an ideal velocity source, the contact force
        does not act back on it ("any coupling between joints is insignificant", §4.4).
        A value ``B`` [N m s/rad] instead models the gear motor as ``J_tot theta'' = K_u u -
        B theta' + tau_ext`` with ``K_u = a B`` and ``J_tot = tau B`` (so free motion is still
        eq. 4-4) and the environment pushing back through ``tau_ext = -J^T (K_E J theta +
        B_E J theta')``: see :meth:`backdrive_radius`.
    latency_model
        ``"delay"``: the command takes effect ``latency_s`` after the sample (a true delay).
        ``"blend"``: the fraction ``eps`` of a period is applied as the blend
        ``(1 - eps/T) u_k + (eps/T) u_{k-1}`` held over the whole period (whole periods are
        still true delays): what a host emulates when the device applies each command at the
        sample (lockstep), :class:`rhino_hil.analysis.contact.ContactApp`.
    """

    period_s: float = td.LOOP_PERIOD_S
    latency_s: float = 0.0
    plant_gain_rad_per_vs: float = td.PLANT_GAIN_RAD_PER_VS
    motor_tau_s: float = td.MOTOR_TIME_CONSTANT_S
    kp_v_per_rad: float = td.PI_KP_V_PER_RAD
    ki_v_per_rad_s: float = td.PI_KI_V_PER_RAD_S
    n_joints: int = 3
    joint_damping_nms_per_rad: float | None = None
    latency_model: str = "delay"

    def _scalar_parts(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``A0, A1, A2`` with ``A(mu, nu) = A0 + mu A1 + nu A2`` for one joint.

        State ``(theta, omega, I, u_{k-1} .. u_{k-m-1})``; the error is
        ``e_k = -mu theta_k - nu omega_k`` (``nu`` [s] from environment damping).
        """
        phi, g0, g1, m = zoh_delay(self.plant_gain_rad_per_vs, self.motor_tau_s, self.period_s, self.latency_s)
        if self.latency_model == "blend":
            whole = m * self.period_s
            frac = (self.latency_s - whole) / self.period_s
            phi, g_full, _, m = zoh_delay(self.plant_gain_rad_per_vs, self.motor_tau_s, self.period_s, whole)
            g0, g1 = (1.0 - frac) * g_full, frac * g_full
        elif self.latency_model != "delay":
            raise AnalysisError(f"latency_model must be 'delay' or 'blend', got {self.latency_model!r}")
        kp, ki, t = self.kp_v_per_rad, self.ki_v_per_rad_s, self.period_s
        ns = 3 + m + 1
        a0 = np.zeros((ns, ns))
        a1 = np.zeros((ns, ns))
        # u_k = (kp + ki T) e_k + I_k with e_k = -mu theta_k  ->  row vector (u0 + mu u1)
        u0 = np.zeros(ns)
        u0[2] = 1.0
        u1 = np.zeros(ns)
        u1[0] = -(kp + ki * t)
        # plant: x+ = phi x + g0 u_{k-m} + g1 u_{k-m-1}
        a0[:2, :2] = phi
        if m == 0:
            a0[:2] += np.outer(g0, u0)
            a1[:2] += np.outer(g0, u1)
        else:
            a0[:2, 3 + m - 1] += g0
        a0[:2, 3 + m] += g1
        # integral: I+ = I + ki T e
        a0[2, 2] = 1.0
        a1[2, 0] = -ki * t
        # delay line: d1+ = u_k, d_j+ = d_{j-1}
        a0[3] += u0
        a1[3] += u1
        for j in range(1, m + 1):
            a0[3 + j, 3 + j - 1] = 1.0
        # the same error entering through omega instead of theta
        a2 = np.zeros_like(a1)
        a2[:, 1] = a1[:, 0]
        return a0, a1, a2

    def scalar_radius(self, mu: ArrayLike, nu: ArrayLike = 0.0) -> FloatArray:
        """Spectral radius of one joint's loop with stiffness multiplier ``mu`` and damping multiplier ``nu`` [s].

        ``mu`` and ``nu`` broadcast (any shape, complex allowed).
        """
        a0, a1, a2 = self._scalar_parts()
        mu_arr, nu_arr = np.broadcast_arrays(np.asarray(mu), np.asarray(nu))
        mats = a0 + mu_arr[..., None, None] * a1 + nu_arr[..., None, None] * a2
        return np.max(np.abs(np.linalg.eigvals(mats)), axis=-1)

    def oscillatory_mode(self, mu: float, nu: float = 0.0, min_hz: float = 1.0) -> tuple[float, float]:
        """Growth rate [1/s] and frequency [Hz] of one joint's least damped oscillatory mode at ``mu``, ``nu``.

        The eigenvalue ``z`` of largest modulus among those turning faster than ``min_hz`` (the PI's
        slow real pole is left out): growth ``ln|z| / T`` (> 0 grows, < 0 decays), frequency
        ``|arg z| / (2 pi T)``.  ``(nan, nan)`` if the loop has no such mode.
        """
        a0, a1, a2 = self._scalar_parts()
        ev = np.linalg.eigvals(a0 + float(mu) * a1 + float(nu) * a2)
        hz = np.abs(np.angle(ev)) / (2.0 * math.pi * self.period_s)
        turning = ev[hz > min_hz]
        if not turning.size:
            return math.nan, math.nan
        z = turning[int(np.argmax(np.abs(turning)))]
        return float(np.log(abs(z)) / self.period_s), float(abs(np.angle(z)) / (2.0 * math.pi * self.period_s))

    def mimo_matrix(self, coupling: ArrayLike, damping_coupling: ArrayLike | None = None) -> NDArray[np.float64]:
        """Closed-loop state matrices for joint-space couplings ``N_theta`` of shape ``(..., n, n)``.

        State ordering: joint-major blocks of the scalar state; the coupling enters through
        ``e_k = -N_theta theta_k - N_b omega_k`` (``N_b`` from environment damping, optional).
        """
        a0, a1, _ = self._scalar_parts()
        nmat = np.asarray(coupling, dtype=float)
        n = nmat.shape[-1]
        ns = a0.shape[0]
        big = np.kron(np.eye(n), a0)
        big = np.broadcast_to(big, (*nmat.shape[:-2], n * ns, n * ns)).copy()
        col = a1[:, 0]  # how theta_j's error enters joint i's block
        nb = None if damping_coupling is None else np.broadcast_to(np.asarray(damping_coupling, float), nmat.shape)
        for i in range(n):
            for j in range(n):
                big[..., i * ns : (i + 1) * ns, j * ns] += col * nmat[..., i, j, None]
                if nb is not None:
                    big[..., i * ns : (i + 1) * ns, j * ns + 1] += col * nb[..., i, j, None]
        return np.asarray(big, dtype=float)

    def mimo_radius(self, coupling: ArrayLike, damping_coupling: ArrayLike | None = None) -> FloatArray:
        """Spectral radius of the full loop for each coupling matrix (batched)."""
        return np.max(np.abs(np.linalg.eigvals(self.mimo_matrix(coupling, damping_coupling))), axis=-1)

    def critical_gain(self, mu_max: float = 1e6, nu_per_mu_s: float = 0.0) -> float:
        """Smallest real ``mu > 0`` at which one joint's loop loses stability (inf if none below ``mu_max``).

        ``nu_per_mu_s``: environment damping over stiffness ``b_E / k_E`` [s] (the damping
        multiplier grows with ``mu - p`` in proportion; 0 for a pure spring).
        """
        grid = np.logspace(-3, math.log10(mu_max), 400)
        rad = self.scalar_radius(grid, grid * nu_per_mu_s)
        bad = np.nonzero(rad >= 1.0)[0]
        if bad.size == 0:
            return math.inf
        i = int(bad[0])
        if i == 0:
            return float(grid[0])
        lo, hi = float(grid[i - 1]), float(grid[i])
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if float(self.scalar_radius(np.array([mid]), mid * nu_per_mu_s)[0]) >= 1.0:
                hi = mid
            else:
                lo = mid
        return hi

    def critical_gain_at_damping(self, nu_s: float = 0.0, mu_max: float = 1e6) -> float:
        """Smallest ``mu >= 1`` at which one joint's loop loses stability with the damping multiplier fixed.

        ``nu_s = p B_E / K`` [s] stays constant while ``K_E`` (so ``mu = p (1 + K_E / K)``) grows:
        the boundary of a stiffness sweep at a given environment damping. ``inf`` if stable up to
        ``mu_max``.
        """
        a0, a1, a2 = self._scalar_parts()
        base = a0 + nu_s * a2

        def radius(mu: FloatArray) -> FloatArray:
            return np.max(np.abs(np.linalg.eigvals(base + mu[:, None, None] * a1)), axis=-1)

        grid = np.logspace(0.0, math.log10(mu_max), 300)
        bad = np.flatnonzero(radius(grid) >= 1.0)
        if bad.size == 0:
            return math.inf
        i = int(bad[0])
        if i == 0:
            return float(grid[0])
        lo, hi = float(grid[i - 1]), float(grid[i])
        for _ in range(4):  # 4 rounds of a 32-point grid: relative width 31^-4 ~ 1e-6 of the bracket
            pts = np.geomspace(lo, hi, 32)
            j = int(np.flatnonzero(radius(pts) >= 1.0)[0])
            lo, hi = float(pts[max(j - 1, 0)]), float(pts[j])
        return 0.5 * (lo + hi)

    def continuous_poles(self, mu: ArrayLike, nu: ArrayLike = 0.0) -> NDArray[np.complex128]:
        """Poles of the loop without sampling or delay, shape ``broadcast(mu, nu) + (3,)``.

        Roots of ``tau s^3 + (1 + a kp nu) s^2 + a (kp mu + ki nu) s + a ki mu`` (error
        ``e = -mu theta - nu omega`` through the PI and ``g(s)``).
        """
        mu_b, nu_b = np.broadcast_arrays(np.asarray(mu, dtype=complex), np.asarray(nu, dtype=complex))
        shape = mu_b.shape
        m_arr, n_arr = mu_b.ravel(), nu_b.ravel()
        a, kp, ki, tau = self.plant_gain_rad_per_vs, self.kp_v_per_rad, self.ki_v_per_rad_s, self.motor_tau_s
        c2 = (1.0 + a * kp * n_arr) / tau
        c1 = a * (kp * m_arr + ki * n_arr) / tau
        c0 = a * ki * m_arr / tau
        comp = np.zeros((m_arr.size, 3, 3), complex)
        comp[:, 0, :] = -np.stack([c2, c1, c0], -1)
        comp[:, 1, 0] = 1.0
        comp[:, 2, 1] = 1.0
        return np.asarray(np.linalg.eigvals(comp).reshape(*shape, 3), dtype=complex)

    def tracking_response(self, omega_rad_s: ArrayLike, gain: float = 1.0) -> NDArray[np.complex128]:
        """Discrete tracking closed loop ``h(e^{j w T}) = p q / (1 + p q)`` per joint (latency and ZOH included).

        This is the ``H`` of Fig. 3-5 for the sampled loop (``mu = p = gain``, 1 by default),
        usable in the singular value test so that the test is valid for the sampled system.
        """
        a0, a1, _ = self._scalar_parts()
        w = np.asarray(omega_rad_s, dtype=float)
        z = np.exp(1j * w * self.period_s)
        # open loop from e to theta: state matrix a0, input through the -a1 column scaled: use transfer of the
        # closed loop with reference r: e = r - theta, so A_cl = a0 + a1 (mu = 1) and input b = -a1[:, 0]
        acl = a0 + gain * a1
        bvec = -gain * a1[:, 0]
        eye = np.eye(a0.shape[0])
        x = np.linalg.solve(z[:, None, None] * eye - acl, np.broadcast_to(bvec, (w.size, bvec.size))[..., None])
        return np.asarray(x[:, 0, 0], dtype=complex)

    def backdrive_radius(
        self,
        jac: ArrayLike,
        k_task: ArrayLike,
        k_env: ArrayLike,
        p_task: ArrayLike | None = None,
        b_env: ArrayLike | None = None,
    ) -> FloatArray:
        """Spectral radius of the sampled loop when the contact force also acts on the joints.

        Same controller, timing and sensing as :meth:`mimo_radius`; the plant of the three arm
        joints becomes ``J_tot theta'' = K_u u - B theta' - J^T K_E J theta - J^T B_E J theta'``
        (``joint_damping_nms_per_rad`` must be set), discretised exactly (ZOH, latency) for
        every grid point with one batched matrix exponential.

        Parameters
        ----------
        jac
            Task Jacobian ``(3, 3)`` at the contact configuration (rows in the units of ``K_E``).
        k_task, k_env
            Stacks ``(..., 3, 3)`` of desired and environment stiffness.
        p_task
            Work-space gain ``P`` (diagonal), identity if None.
        b_env
            Environment damping [N s/m] ``(3, 3)``, optional.
        """
        if self.joint_damping_nms_per_rad is None:
            raise AnalysisError("backdrive_radius needs joint_damping_nms_per_rad")
        bj = float(self.joint_damping_nms_per_rad)
        jt = self.motor_tau_s * bj
        ku = self.plant_gain_rad_per_vs * bj
        j = np.asarray(jac, dtype=float)
        ke = np.asarray(k_env, dtype=float)
        kt = np.asarray(k_task, dtype=float)
        shape = np.broadcast_shapes(ke.shape[:-2], kt.shape[:-2])
        ke = np.broadcast_to(ke, (*shape, 3, 3))
        be = np.zeros((3, 3)) if b_env is None else np.asarray(b_env, dtype=float)
        n_theta, n_b = coupling_matrices(j, np.broadcast_to(kt, (*shape, 3, 3)), ke, p_task, be)
        assert n_b is not None
        kj = j.T @ ke @ j  # joint-space stiffness of the environment
        bjm = j.T @ be @ j
        n = 3
        m = math.floor(self.latency_s / self.period_s + 1e-12)
        eps = self.latency_s - m * self.period_s
        eps = 0.0 if eps < 1e-15 else eps
        # continuous plant, state (theta, omega), input u, batched over the grid
        a = np.zeros((*shape, 2 * n, 2 * n))
        a[..., :n, n:] = np.eye(n)
        a[..., n:, :n] = -kj / jt
        a[..., n:, n:] = -(bj * np.eye(n) + bjm) / jt
        bu = np.zeros((2 * n, n))
        bu[n:, :] = np.eye(n) * ku / jt

        def phi_gamma(t: float) -> tuple[FloatArray, FloatArray]:
            aug = np.zeros((*shape, 3 * n, 3 * n))
            aug[..., : 2 * n, : 2 * n] = a
            aug[..., : 2 * n, 2 * n :] = bu
            e = expm(aug * t)
            return e[..., : 2 * n, : 2 * n], e[..., : 2 * n, 2 * n :]

        phi, _ = phi_gamma(self.period_s)
        phi_a, g0 = phi_gamma(self.period_s - eps)
        _, g_eps = phi_gamma(eps)
        g1 = phi_a @ g_eps
        c = self.kp_v_per_rad + self.ki_v_per_rad_s * self.period_s
        # u_k = U x_k with x = (theta, omega, I, d_1 .. d_{m+1})
        ns = 2 * n + n + n * (m + 1)
        u_row = np.zeros((*shape, n, ns))
        u_row[..., :, :n] = -c * n_theta
        u_row[..., :, n : 2 * n] = -c * n_b
        u_row[..., :, 2 * n : 3 * n] = np.eye(n)
        acl = np.zeros((*shape, ns, ns))
        acl[..., : 2 * n, : 2 * n] = phi
        d = 3 * n  # first delay block
        if m == 0:
            acl[..., : 2 * n, :] += g0 @ u_row
        else:
            acl[..., : 2 * n, d + (m - 1) * n : d + m * n] += g0
        acl[..., : 2 * n, d + m * n : d + (m + 1) * n] += g1
        e_row = u_row.copy() / c  # e_k = -N theta - N_b omega: u_row without the integral columns
        e_row[..., :, 2 * n : 3 * n] = 0.0
        acl[..., 2 * n : 3 * n, :] = self.ki_v_per_rad_s * self.period_s * e_row
        acl[..., 2 * n : 3 * n, 2 * n : 3 * n] += np.eye(n)
        acl[..., d : d + n, :] = u_row
        for i in range(1, m + 1):
            acl[..., d + i * n : d + (i + 1) * n, d + (i - 1) * n : d + i * n] = np.eye(n)
        return np.max(np.abs(np.linalg.eigvals(acl)), axis=-1)
