"""Following-error and stall supervision: the arm must go where it is driven.

The supervisor of :mod:`rhino_hil.control.supervisor` looks at where the arm *is*; this watch
compares that with what it is *told*.  A joint whose encoder never changes (a stuck joint, an
unplugged encoder cable, a seized gear) looks perfectly still to every position check, while
the PI regulator's integral winds the motor up to the voltage limit.  Every servo drive has a
following-error fault for this, and libfranka's reflexes stop the robot on a joint position
error; the XR-1 has neither, so the host must.

Two latching trips, each naming the joint:

``following_error``
    ``|commanded - measured|`` above :attr:`FollowingLimits.following_error_rad` on a joint for
    longer than :attr:`FollowingLimits.following_window_s` (the commanded position is the
    controller's joint-space error ``e_theta``, i.e. the first-order ``T^-1(x_d) - theta`` of
    eq. 3-1, so it covers joint and task modes alike).
``stall``
    ``|V|`` at or above :attr:`FollowingLimits.stall_volts` on a joint while its encoder moved
    fewer than :attr:`FollowingLimits.stall_counts` counts for :attr:`FollowingLimits.stall_window_s`.

With the thesis PI (40 (s + 1)/s V/rad) a frozen encoder under a 20 mm/s segment raises the
command past 6 V in about half a second; the stall window then trips it before it reaches
11 V (a test drives a device with frozen encoders and bounds the time above 11 V).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rhino_hil.control import defaults as td
from rhino_hil.errors import SafetyTrip
from rhino_hil.vocabulary import JOINT_NAMES

__all__ = ["FOLLOWING_TRIP_REASONS", "FollowingLimits", "MotionWatch"]

FOLLOWING_TRIP_REASONS: tuple[str, ...] = ("following_error", "stall")
"""Trip reasons this watch gives."""


@dataclass(frozen=True, slots=True)
class FollowingLimits:
    """The watch's limits.

    Attributes
    ----------
    following_error_rad
        Largest joint error sustained for ``following_window_s`` (rad). Design choice: 0.25 rad is
        57 mm at the tool on the 0.23 m links, ten times the largest error a writing run shows
        and a quarter of the soft-limit span of the smallest joint.
    following_window_s
        How long the error must persist (s): shorter than the time a stuck joint needs to wind up.
    stall_volts
        Command magnitude that counts as driving hard (V): half the 12 V rating (design choice:
        holding the arm against gravity and writing forces takes under 3 V on the virtual XR-1).
    stall_window_s
        How long a joint may be driven that hard without its encoder moving (s).
    stall_counts
        Encoder motion (counts) that counts as moving: 2 counts, above one count of quantisation.
    """

    following_error_rad: float = 0.25
    following_window_s: float = 0.30
    stall_volts: float = 0.5 * td.VOLTAGE_LIMIT_V
    stall_window_s: float = 0.25
    stall_counts: int = 2


class MotionWatch:
    """Per-joint following-error and stall timers; raises a latched :class:`SafetyTrip`.

    Parameters
    ----------
    limits
        The limits (defaults: :class:`FollowingLimits`).
    n_joints
        Joints watched (the first ``n_joints`` motors; the gripper is watched like the rest).
    """

    def __init__(self, limits: FollowingLimits | None = None, n_joints: int = td.N_JOINTS) -> None:
        self.limits = limits or FollowingLimits()
        self.n = n_joints
        self._err_since: list[float | None] = [None] * n_joints
        self._stall_since: list[float | None] = [None] * n_joints
        self._anchor_counts: list[int] = [0] * n_joints
        self._trip: SafetyTrip | None = None

    def reset(self) -> None:
        """Forget every timer (on enable, after a trip is cleared, when the controller resets)."""
        self._err_since = [None] * self.n
        self._stall_since = [None] * self.n
        self._trip = None

    def check(
        self,
        t_s: float,
        error_rad: Sequence[float] | np.ndarray,
        counts: Sequence[int],
        volts: Sequence[float] | np.ndarray,
    ) -> None:
        """One cycle: device time ``t_s``, joint errors (rad), encoder counts, commanded volts.

        Raises
        ------
        SafetyTrip
            ``following_error`` or ``stall``, naming the joint; latched until :meth:`reset`.
        """
        if self._trip is not None:
            raise self._trip
        lim = self.limits
        err = error_rad.tolist() if isinstance(error_rad, np.ndarray) else error_rad
        v = volts.tolist() if isinstance(volts, np.ndarray) else volts
        n = self.n
        if (
            len(err) == n and len(v) == n and len(counts) >= n
            and max(map(abs, err)) <= lim.following_error_rad and max(map(abs, v)) < lim.stall_volts
        ):  # the common case, every joint inside both limits: what the loop below does then (a NaN included)
            if self._err_since.count(None) != n:
                self._err_since = [None] * n
            if self._stall_since.count(None) != n:
                self._stall_since = [None] * n
            return
        for j in range(min(self.n, len(err), len(counts), len(v))):
            e = abs(err[j])
            if e > lim.following_error_rad:
                since = self._err_since[j]
                if since is None:
                    self._err_since[j] = t_s
                elif t_s - since >= lim.following_window_s:
                    self._raise("following_error", f"joint {self._name(j)}: commanded and measured positions "
                                f"differ by {e:.3f} rad for {t_s - since:.2f} s (limit {lim.following_error_rad} rad "
                                f"for {lim.following_window_s} s)")  # fmt: skip
            else:
                self._err_since[j] = None
            c = int(counts[j])
            if abs(v[j]) >= lim.stall_volts:
                since = self._stall_since[j]
                if since is None or abs(c - self._anchor_counts[j]) >= lim.stall_counts:
                    self._stall_since[j] = t_s
                    self._anchor_counts[j] = c
                elif t_s - since >= lim.stall_window_s:
                    self._raise("stall", f"joint {self._name(j)}: driven at {v[j]:+.1f} V for {t_s - since:.2f} s "
                                f"with its encoder still (moved {abs(c - self._anchor_counts[j])} counts, "
                                f"fewer than {lim.stall_counts})")  # fmt: skip
            else:
                self._stall_since[j] = None

    @staticmethod
    def _name(j: int) -> str:
        return JOINT_NAMES[j] if j < len(JOINT_NAMES) else str(j)

    def _raise(self, reason: str, detail: str) -> None:
        self._trip = SafetyTrip(reason, detail)
        raise self._trip
