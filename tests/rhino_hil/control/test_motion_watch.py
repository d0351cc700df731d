"""Following-error and stall supervision trips as specified, and only then."""

from __future__ import annotations

import pytest

from rhino_hil.control.following import FollowingLimits, MotionWatch
from rhino_hil.errors import SafetyTrip

ZERO6 = [0.0] * 6


def _run(watch: MotionWatch, seconds: float, err: list[float], counts: list[int], volts: list[float],
         t0: float = 0.0, count_step: int = 0) -> float:  # fmt: skip
    t = t0
    for k in range(round(seconds * 1000)):
        t = t0 + k * 1e-3
        c = [x + count_step * k for x in counts]
        watch.check(t, err, c, volts)
    return t


def test_following_error_trips_after_its_window_naming_the_joint() -> None:
    watch = MotionWatch(FollowingLimits(following_error_rad=0.25, following_window_s=0.3))
    err = [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]
    _run(watch, 0.29, err, [0] * 6, ZERO6, count_step=5)  # just inside the window
    with pytest.raises(SafetyTrip, match="following_error: joint shoulder") as exc:
        _run(watch, 0.05, err, [0] * 6, ZERO6, t0=0.29, count_step=5)
    assert exc.value.reason == "following_error"
    with pytest.raises(SafetyTrip):  # latched
        watch.check(1.0, ZERO6, [0] * 6, ZERO6)
    watch.reset()
    watch.check(1.0, ZERO6, [0] * 6, ZERO6)


def test_an_error_that_comes_and_goes_does_not_trip() -> None:
    watch = MotionWatch(FollowingLimits(following_error_rad=0.25, following_window_s=0.3))
    t = 0.0
    for _ in range(10):
        t = _run(watch, 0.2, [0.3] + [0.0] * 5, [0] * 6, ZERO6, t0=t, count_step=3) + 1e-3
        t = _run(watch, 0.01, ZERO6, [0] * 6, ZERO6, t0=t) + 1e-3


def test_stall_trips_when_driven_hard_with_a_still_encoder() -> None:
    watch = MotionWatch(FollowingLimits(stall_volts=6.0, stall_window_s=0.25, stall_counts=2))
    volts = [0.0, 0.0, 7.5, 0.0, 0.0, 0.0]
    with pytest.raises(SafetyTrip, match=r"stall: joint waist: driven at \+7\.5 V"):
        _run(watch, 0.3, ZERO6, [100] * 6, volts)


def test_driving_hard_while_the_encoder_moves_is_not_a_stall() -> None:
    watch = MotionWatch(FollowingLimits(stall_volts=6.0, stall_window_s=0.25, stall_counts=2))
    _run(watch, 2.0, ZERO6, [0] * 6, [9.0] * 6, count_step=1)  # 1 count per ms: moving


def test_below_the_stall_voltage_a_still_joint_is_fine() -> None:
    watch = MotionWatch(FollowingLimits(stall_volts=6.0, stall_window_s=0.25))
    _run(watch, 2.0, ZERO6, [0] * 6, [5.9] * 6)  # holding against gravity or a surface
