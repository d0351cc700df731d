"""Per-joint PI tracking regulator k(s) = (k s + P)/s (thesis eq. 4-6), discretised, with anti-windup.

The thesis's compensator in physical units is ``u = kp e + ki int(e) dt`` with ``kp`` in V/rad and
``ki`` in V/(rad s); its defaults (``40 (s + 1)/s``) come from :mod:`rhino_hil.control.defaults`.
At the loop period ``T`` the integral is accumulated by the backward (implicit) rectangle rule,
``I[n] = I[n-1] + ki T e[n]``, ``u[n] = kp e[n] + I[n]``, i.e. ``C(z) = kp + ki T z / (z - 1)``.

The integral is stored as volts (``ki`` inside the sum), so changing ``ki`` never moves the
output; changing ``kp`` shifts the stored integral by ``(kp_old - kp_new) e`` so that the
output computed from the last error is unchanged (bumpless transfer).  The same shift,
:meth:`PIRegulator.bumpless_transfer`, lets the caller change how the error itself is computed
(workspace gains, modes) without a jump.  Anti-windup is conditional integration (the integral
is frozen while the output is saturated and the error would push it further) plus a clamp of
the integral to the voltage limit.
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import le

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.errors import GainError

__all__ = ["GainError", "PIRegulator"]


def _per_joint(value: float | Sequence[float] | np.ndarray, n: int, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise GainError(f"{name}: expected a scalar or {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise GainError(f"{name}: gains must be finite and >= 0, got {arr.tolist()}")
    return arr


class PIRegulator:
    """``n`` independent discrete PI regulators sharing one period.

    Parameters
    ----------
    n
        Number of joints.
    period_s
        Loop period.
    kp_v_per_rad, ki_v_per_rad_s
        Proportional and integral gains, scalar or per joint.
    voltage_limit_v
        Output saturation (scalar or per joint); the anti-windup acts here.
    anti_windup
        Disable only to demonstrate windup (tests).
    """

    def __init__(
        self,
        n: int = td.N_JOINTS,
        period_s: float = td.LOOP_PERIOD_S,
        kp_v_per_rad: float | Sequence[float] | np.ndarray = td.PI_KP_V_PER_RAD,
        ki_v_per_rad_s: float | Sequence[float] | np.ndarray = td.PI_KI_V_PER_RAD_S,
        voltage_limit_v: float | Sequence[float] | np.ndarray = td.VOLTAGE_LIMIT_V,
        anti_windup: bool = True,
    ) -> None:
        if not period_s > 0.0:
            raise GainError(f"period_s must be > 0, got {period_s}")
        self.n = n
        self.period_s = float(period_s)
        self._kp = _per_joint(kp_v_per_rad, n, "kp_v_per_rad").tolist()
        self._ki = _per_joint(ki_v_per_rad_s, n, "ki_v_per_rad_s").tolist()
        self._lim = _per_joint(voltage_limit_v, n, "voltage_limit_v").tolist()
        self.anti_windup = anti_windup
        self._integral = [0.0] * n
        self._last_error = [0.0] * n
        self._last_output = [0.0] * n
        self._saturated = [False] * n

    # The cycle works on Python floats (a 6-element numpy pipeline costs ~10x more per call);
    # the public views are arrays.

    @property
    def kp_v_per_rad(self) -> np.ndarray:
        """Proportional gain k per joint (V/rad); change with :meth:`set_gains`."""
        return np.array(self._kp)

    @property
    def ki_v_per_rad_s(self) -> np.ndarray:
        """Integral gain P per joint (V/(rad s)); change with :meth:`set_gains`."""
        return np.array(self._ki)

    @property
    def voltage_limit_v(self) -> np.ndarray:
        """Output clamp per joint (V)."""
        return np.array(self._lim)

    @property
    def integral_v(self) -> np.ndarray:
        """Integral term per joint in volts (``ki`` inside the sum)."""
        return np.array(self._integral)

    @property
    def last_error_rad(self) -> np.ndarray:
        """Joint errors of the last step (or of the last bumpless transfer)."""
        return np.array(self._last_error)

    @property
    def last_output_v(self) -> np.ndarray:
        """Clamped output of the last step."""
        return np.array(self._last_output)

    @property
    def saturated(self) -> np.ndarray:
        """Joints whose last unclamped output exceeded the voltage limit."""
        return np.array(self._saturated, dtype=bool)

    def reset(self, integral_v: float | Sequence[float] | np.ndarray = 0.0) -> None:
        """Clear the state (call on enable); optionally preload the integral in volts."""
        self._integral = np.broadcast_to(np.asarray(integral_v, dtype=float), (self.n,)).tolist()
        self._last_error = [0.0] * self.n
        self._last_output = list(self._integral)
        self._saturated = [False] * self.n

    def set_gains(
        self,
        kp_v_per_rad: float | Sequence[float] | np.ndarray | None = None,
        ki_v_per_rad_s: float | Sequence[float] | np.ndarray | None = None,
        joint: int | None = None,
    ) -> None:
        """Change gains while running without an output jump.

        Parameters
        ----------
        kp_v_per_rad, ki_v_per_rad_s
            New gains; ``None`` keeps the current ones.  With ``joint`` they are scalars for that joint.
        joint
            Index of one joint to change, or ``None`` for all (scalar or per-joint values).
        """
        kp = self.kp_v_per_rad.copy()
        ki = self.ki_v_per_rad_s.copy()
        if joint is not None:
            if not 0 <= joint < self.n:
                raise GainError(f"joint index {joint} out of range 0..{self.n - 1}")
            if kp_v_per_rad is not None:
                kp[joint] = float(_per_joint(float(np.asarray(kp_v_per_rad)), 1, "kp_v_per_rad")[0])
            if ki_v_per_rad_s is not None:
                ki[joint] = float(_per_joint(float(np.asarray(ki_v_per_rad_s)), 1, "ki_v_per_rad_s")[0])
        else:
            if kp_v_per_rad is not None:
                kp = _per_joint(kp_v_per_rad, self.n, "kp_v_per_rad")
            if ki_v_per_rad_s is not None:
                ki = _per_joint(ki_v_per_rad_s, self.n, "ki_v_per_rad_s")
        # Bumpless: keep kp e + I unchanged for the last error.
        self._integral = (self.integral_v + (self.kp_v_per_rad - kp) * self.last_error_rad).tolist()
        self._kp = kp.tolist()
        self._ki = ki.tolist()

    def bumpless_transfer(self, error_before_rad: np.ndarray, error_after_rad: np.ndarray) -> None:
        """Shift the integral so that ``kp e + I`` is the same for the new error as for the old.

        Call when the way the error is computed changes (a workspace gain, a mode): the output
        stays continuous and the integral action removes the difference smoothly.
        """
        before = np.asarray(error_before_rad, dtype=float)
        after = np.asarray(error_after_rad, dtype=float)
        self._integral = (self.integral_v + self.kp_v_per_rad * (before - after)).tolist()
        self._last_error = after.tolist()

    def step(self, error_rad: np.ndarray | Sequence[float]) -> np.ndarray:
        """One period: joint errors in radians -> voltages, clamped to the voltage limit.

        Returns
        -------
        numpy.ndarray
            Voltages in volts (a new array).
        """
        e = error_rad.tolist() if isinstance(error_rad, np.ndarray) else [float(v) for v in error_rad]
        return np.array(self.step_values(e))

    def step_values(self, e: list[float]) -> list[float]:
        """:meth:`step` on a list of floats, for the loop: returns the voltages as a new list.

        The list ``e`` is kept as :attr:`last_error_rad` (not copied): do not modify it afterwards.
        """
        if len(e) != self.n:
            raise GainError(f"expected {self.n} joint errors, got {len(e)}")
        kp, ki, lim = self._kp, self._ki, self._lim
        integral = self._integral
        t = self.period_s
        # Nothing saturated (the normal case): the loop below reduces to these two lines, computed here
        # element-wise in C with the same operations in the same order.
        if self.n == 6:  # the XR-1's six motors written out (two list comprehensions cost 4x as much in CPython)
            i0, i1, i2, i3, i4, i5 = integral
            k0, k1, k2, k3, k4, k5 = ki
            p0, p1, p2, p3, p4, p5 = kp
            e0, e1, e2, e3, e4, e5 = e
            c0, c1, c2 = i0 + k0 * t * e0, i1 + k1 * t * e1, i2 + k2 * t * e2
            c3, c4, c5 = i3 + k3 * t * e3, i4 + k4 * t * e4, i5 + k5 * t * e5
            cands = [c0, c1, c2, c3, c4, c5]
            outs = [p0 * e0 + c0, p1 * e1 + c1, p2 * e2 + c2, p3 * e3 + c3, p4 * e4 + c4, p5 * e5 + c5]
        else:
            cands = [i + k * t * x for i, k, x in zip(integral, ki, e, strict=True)]
            outs = [p * x + c for p, x, c in zip(kp, e, cands, strict=True)]
        if all(map(le, map(abs, outs), lim)) and all(map(le, map(abs, cands), lim)):
            self._integral = cands
            self._last_error = e
            self._last_output = outs
            self._saturated = [False] * self.n
            return outs
        aw = self.anti_windup
        out = [0.0] * self.n
        sat = [False] * self.n
        for j in range(self.n):
            ej, lj = e[j], lim[j]
            cand = integral[j] + ki[j] * t * ej
            u = kp[j] * ej + cand
            if aw:
                # Integrate only where unsaturated or where integrating pulls the output back in.
                if (u > lj and ej > 0.0) or (u < -lj and ej < 0.0):
                    cand = integral[j]
                cand = lj if cand > lj else (-lj if cand < -lj else cand)
                u = kp[j] * ej + cand
            integral[j] = cand
            sat[j] = u > lj or u < -lj
            out[j] = lj if u > lj else (-lj if u < -lj else u)
        self._last_error = e
        self._last_output = out
        self._saturated = sat
        return out
