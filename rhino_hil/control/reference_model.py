"""The reference model ``M x_d'' + B x_d' + K (x_d - r) = f`` (thesis eq. 2-29), per task axis.

Each task axis has its own diagonal ``M``, ``B``, ``K`` (:class:`~rhino_hil.control.defaults.AxisImpedance`)
and falls in one of four cases, decided when its gains are set:

``second``  ``M > 0``: state ``(x_d, v_d)``, discretised exactly with a zero-order hold on ``r`` and
            ``f``: ``exp([[A, B_u], [0, 0]] T)`` computed once per parameter set with
            :func:`scipy.linalg.expm`, never per cycle.
``first``   ``M = 0, B > 0``: ``B x_d' = K (r - x_d) + f``, the same exact ZOH in one state
            (``K = 0`` is the generalized damper of §2.2).
``static``  ``M = B = 0, 0 < K < inf``: the stiffness-only model ``x_d = r + K^-1 f`` (eq. 4-2, the
            thesis's implementation, §4.4).
``rigid``   ``K = inf``, or impedance off: stiff position control, ``x_d = r``.

``M = B = K = 0`` has no solution and is refused.  :meth:`ReferenceModel.step` holds ``r`` and
``f`` over the coming period and returns ``x_d`` at its end, so the n-th call returns the exact
continuous solution at ``t = n T``.  Changing gains or toggling impedance never makes ``x_d``
jump: the dynamic cases carry their state over, and an algebraic case (``static``, ``rigid``)
starts from an offset equal to the old ``x_d`` minus its new law that decays with
:data:`~rhino_hil.control.defaults.REFERENCE_BUMPLESS_TAU_S` (exactly, ``exp(-T / tau)`` per period).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from rhino_hil.control import defaults as td
from rhino_hil.control.defaults import AxisImpedance
from rhino_hil.control.regulator import GainError

__all__ = ["AxisModel", "ReferenceModel", "axis_model"]


@dataclass(frozen=True, slots=True)
class AxisModel:
    """Discrete update of one axis: ``s+ = Ad s + Bd (r, f)`` with ``s = (x_d, v_d)``.

    Attributes
    ----------
    kind
        ``"second"``, ``"first"``, ``"static"`` or ``"rigid"`` (see the module docstring).
    ad, bd
        Row-major 2x2 coefficients as tuples of floats (``x+ = ad[0] x + ad[1] v + bd[0] r + bd[1] f``,
        ``v+ = ad[2] x + ad[3] v + bd[2] r + bd[3] f``).
    """

    kind: str
    ad: tuple[float, float, float, float]
    bd: tuple[float, float, float, float]

    @property
    def algebraic(self) -> bool:
        """Whether ``x_d`` is a function of the inputs only (no state)."""
        return self.kind in ("static", "rigid")


def _check(gains: AxisImpedance) -> None:
    values = (gains.stiffness, gains.damping, gains.mass)
    if any(math.isnan(v) or v < 0.0 for v in values) or math.isinf(gains.damping) or math.isinf(gains.mass):
        raise GainError(f"impedance gains must be >= 0 (stiffness may be inf), got {gains}")
    if not (math.isfinite(gains.p_gain) and gains.p_gain >= 0.0):
        raise GainError(f"p_gain must be finite and >= 0, got {gains.p_gain}")
    if gains.mass == 0.0 and gains.damping == 0.0 and gains.stiffness == 0.0:
        raise GainError("M = B = K = 0 leaves x_d undefined; give at least one of stiffness, damping, mass")


def axis_model(gains: AxisImpedance, period_s: float, enabled: bool = True) -> AxisModel:
    """Discretise one axis of eq. 2-29 at ``period_s`` (exact zero-order hold on ``r`` and ``f``).

    Parameters
    ----------
    gains
        ``stiffness`` (N/m or N m/rad), ``damping``, ``mass``; ``p_gain`` is not used here.
    period_s
        Sample period T.
    enabled
        ``False`` gives the rigid model (impedance off).
    """
    _check(gains)
    k, b, m = gains.stiffness, gains.damping, gains.mass
    if not enabled or math.isinf(k):
        return AxisModel("rigid", (0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    if m == 0.0 and b == 0.0:
        return AxisModel("static", (0.0, 0.0, 0.0, 0.0), (1.0, 1.0 / k, 0.0, 0.0))
    if m == 0.0:
        # x' = -(K/B) x + (K/B) r + f/B ; v = x' at the end of the period with the inputs held.
        aug = np.array([[-k / b, k / b, 1.0 / b], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) * period_s
        e = scipy.linalg.expm(aug)
        a, br, bf = float(e[0, 0]), float(e[0, 1]), float(e[0, 2])
        g = k / b
        return AxisModel("first", (a, 0.0, -g * a, 0.0), (br, bf, -g * br + g, -g * bf + 1.0 / b))
    aug = np.zeros((4, 4))
    aug[0, 1] = 1.0
    aug[1, 0], aug[1, 1] = -k / m, -b / m
    aug[1, 2], aug[1, 3] = k / m, 1.0 / m
    e = scipy.linalg.expm(aug * period_s)
    ad = (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]))
    bd = (float(e[0, 2]), float(e[0, 3]), float(e[1, 2]), float(e[1, 3]))
    return AxisModel("second", ad, bd)


class ReferenceModel:
    """Three decoupled task axes of eq. 2-29 with bumpless parameter changes.

    Parameters
    ----------
    gains
        One :class:`AxisImpedance` per task axis, in frame order.
    period_s
        Loop period.
    enabled
        Impedance on (``True``) or stiff position control (``False``, ``x_d = r``).
    bumpless_tau_s
        Decay time of the transfer offset of the algebraic cases.
    """

    def __init__(
        self,
        gains: Sequence[AxisImpedance] = td.PRESETS["stiff"]["cylindrical"],
        period_s: float = td.LOOP_PERIOD_S,
        enabled: bool = True,
        bumpless_tau_s: float = td.REFERENCE_BUMPLESS_TAU_S,
    ) -> None:
        if not period_s > 0.0:
            raise GainError(f"period_s must be > 0, got {period_s}")
        if not bumpless_tau_s > 0.0:
            raise GainError(f"bumpless_tau_s must be > 0, got {bumpless_tau_s}")
        self.period_s = float(period_s)
        self._decay = math.exp(-self.period_s / bumpless_tau_s)
        self._enabled = bool(enabled)
        self._gains: list[AxisImpedance] = list(gains)
        if len(self._gains) != 3:
            raise GainError(f"expected 3 task axes, got {len(self._gains)}")
        self._set_models([axis_model(g, self.period_s, self._enabled) for g in self._gains])
        self._x = [0.0, 0.0, 0.0]
        self._v = [0.0, 0.0, 0.0]
        self._offset = [0.0, 0.0, 0.0]
        self._r = [0.0, 0.0, 0.0]
        self._f = [0.0, 0.0, 0.0]

    def _set_models(self, models: list[AxisModel]) -> None:
        """Install the per-axis updates and the plan :meth:`advance` runs (no property look-ups per cycle)."""
        self._models = models
        self._plan = [(m.algebraic, m.ad, m.bd) for m in models]

    # ----------------------------------------------------------------- state

    @property
    def x_d(self) -> np.ndarray:
        """Desired task position after the last step (frame units)."""
        return np.array(self._x)

    @property
    def v_d(self) -> np.ndarray:
        """Desired task velocity after the last step (0 on algebraic axes, which have no dynamics)."""
        return np.array(self._v)

    @property
    def enabled(self) -> bool:
        """Impedance on."""
        return self._enabled

    @property
    def gains(self) -> tuple[AxisImpedance, ...]:
        """The configured gains per axis (kept while impedance is off)."""
        return tuple(self._gains)

    @property
    def kinds(self) -> tuple[str, ...]:
        """The active case per axis (``second``, ``first``, ``static``, ``rigid``)."""
        return tuple(m.kind for m in self._models)

    def reset(
        self,
        x0: Sequence[float] | np.ndarray,
        r: Sequence[float] | np.ndarray | None = None,
        f: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Start at ``x_d = x0`` at rest (on enable).

        Parameters
        ----------
        x0
            Initial desired position (normally the measured pose ``T(theta)``).
        r, f
            Reference and force at that moment (default ``x0`` and zero); an algebraic axis
            starts with the offset ``x0 - (r + f/K)`` and blends into its law, so enabling in
            contact does not jump.
        """
        self._x = [float(v) for v in x0]
        self._v = [0.0, 0.0, 0.0]
        self._r = [float(v) for v in (x0 if r is None else r)]
        self._f = [0.0, 0.0, 0.0] if f is None else [float(v) for v in f]
        self._offset = [0.0, 0.0, 0.0]
        for i in range(3):
            self._rebase(i)

    def _law(self, i: int, r: float, f: float) -> float:
        bd = self._models[i].bd
        return bd[0] * r + bd[1] * f

    def _rebase(self, i: int) -> None:
        """After axis i changed case or gains: keep x_d continuous."""
        if self._models[i].algebraic:
            self._offset[i] = self._x[i] - self._law(i, self._r[i], self._f[i])
            self._v[i] = 0.0
        else:
            self._offset[i] = 0.0

    # ----------------------------------------------------------------- changes

    def set_axis(
        self,
        axis: int,
        stiffness: float | None = None,
        damping: float | None = None,
        mass: float | None = None,
        p_gain: float | None = None,
    ) -> None:
        """Change one axis's gains while running (bumpless); ``None`` keeps a value.

        ``p_gain`` is stored with the rest for the controller (Fig. 4-2) but does not affect x_d.
        """
        if not 0 <= axis < 3:
            raise GainError(f"task axis {axis} out of range 0..2")
        old = self._gains[axis]
        new = AxisImpedance(
            stiffness=old.stiffness if stiffness is None else float(stiffness),
            damping=old.damping if damping is None else float(damping),
            mass=old.mass if mass is None else float(mass),
            p_gain=old.p_gain if p_gain is None else float(p_gain),
        )
        model = axis_model(new, self.period_s, self._enabled)
        self._gains[axis] = new
        self._set_models([model if i == axis else m for i, m in enumerate(self._models)])
        self._rebase(axis)

    def set_gains(self, gains: Sequence[AxisImpedance]) -> None:
        """Replace all three axes' gains (a preset), bumpless."""
        gains = list(gains)
        if len(gains) != 3:
            raise GainError(f"expected 3 task axes, got {len(gains)}")
        models = [axis_model(g, self.period_s, self._enabled) for g in gains]
        self._gains = gains
        self._set_models(models)
        for i in range(3):
            self._rebase(i)

    def set_enabled(self, enabled: bool) -> None:
        """Impedance on or off (off: ``x_d`` blends into ``r``), bumpless."""
        self._enabled = bool(enabled)
        self._set_models([axis_model(g, self.period_s, self._enabled) for g in self._gains])
        for i in range(3):
            self._rebase(i)

    # ------------------------------------------------------------------ cycle

    def step(self, r: Sequence[float] | np.ndarray, f: Sequence[float] | np.ndarray) -> np.ndarray:
        """Advance one period with ``r`` and ``f`` held; return ``x_d`` at its end.

        Parameters
        ----------
        r
            Reference position per axis (frame units).
        f
            Force the environment exerts on the tool per axis (N, or N m on psi).
        """
        rl = r.tolist() if isinstance(r, np.ndarray) else [float(v) for v in r]
        fl = f.tolist() if isinstance(f, np.ndarray) else [float(v) for v in f]
        return np.array(self.advance(rl, fl))

    def advance(self, r: Sequence[float], f: Sequence[float]) -> list[float]:
        """:meth:`step` on plain floats, for the loop; returns the internal list (do not modify)."""
        decay = self._decay
        xs, vs, offs, rs, fs = self._x, self._v, self._offset, self._r, self._f
        for i, (algebraic, ad, bd) in enumerate(self._plan):
            ri, fi = r[i], f[i]
            if algebraic:
                off = offs[i] * decay
                offs[i] = off
                xs[i] = bd[0] * ri + bd[1] * fi + off
            else:
                x, v = xs[i], vs[i]
                xs[i] = ad[0] * x + ad[1] * v + bd[0] * ri + bd[1] * fi
                vs[i] = ad[2] * x + ad[3] * v + bd[2] * ri + bd[3] * fi
            rs[i], fs[i] = ri, fi
        return xs
