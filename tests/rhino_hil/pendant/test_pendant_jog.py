"""Jog key autorepeat with a release timeout (rhino_hil.pendant.jog), on a simulated clock."""

from __future__ import annotations

import pytest

from rhino_hil.pendant.jog import (
    AXES,
    JogDecision,
    JogKeyTracker,
    JogMode,
    JogSpace,
    JogTarget,
    StepSize,
    axis_for_key,
    next_override_percent,
)

R_PLUS = JogTarget(JogSpace.CYLINDRICAL, "r", +1)
Z_MINUS = JogTarget(JogSpace.CYLINDRICAL, "z", -1)


POLL_S = 0.04  # the pendant polls at 25 Hz


def hold(tracker: JogKeyTracker, target: JogTarget, start_s: float, delay_s: float, period_s: float, n: int) -> list:
    """A held key as a terminal sends it (a press, the autorepeat delay, ``n`` repeats), polled at 25 Hz.

    Returns every decision, from key presses and polls, in time order.
    """
    events = [(start_s, "press")] + [(start_s + delay_s + i * period_s, "press") for i in range(n)]
    last = events[-1][0]
    events += [(start_s + k * POLL_S, "poll") for k in range(1, int((last - start_s) / POLL_S) + 1)]
    out = []
    for t, kind in sorted(events):
        decision = tracker.press(target, t) if kind == "press" else tracker.poll(t)
        assert decision is not JogDecision.STOP, f"released while the key is held, t={t:.3f}"
        out.append(decision)
    return out


def test_held_key_starts_once_renews_and_stops_after_release_timeout() -> None:
    tr = JogKeyTracker(first_timeout_s=0.7, repeat_timeout_s=0.15, renew_interval_s=0.1)
    decisions = hold(tr, R_PLUS, 0.0, 0.5, 0.033, 30)  # X11-like: 500 ms delay, 30 Hz
    assert decisions[0] is JogDecision.START
    assert JogDecision.START not in decisions[1:]
    renews = decisions.count(JogDecision.RENEW)
    # held for 0.5 + 29 * 0.033 = 1.457 s: one renewal per >= 0.1 s, also during the autorepeat delay,
    # so a host dead-man of 0.3 s never expires while the key is held
    assert 12 <= renews <= 14
    last_repeat_s = 0.5 + 29 * 0.033
    assert tr.poll(last_repeat_s + 0.14) is not JogDecision.STOP
    assert tr.poll(last_repeat_s + 0.15) is JogDecision.STOP
    assert tr.poll(last_repeat_s + 0.5) is JogDecision.NOTHING  # STOP is reported once
    assert tr.active is None


def test_first_timeout_covers_the_autorepeat_delay() -> None:
    tr = JogKeyTracker(first_timeout_s=0.7, repeat_timeout_s=0.15)
    assert tr.press(R_PLUS, 0.0) is JogDecision.START
    # a 660 ms delay (X11 default) must not stop the jog before the first repeat
    assert tr.poll(0.66) is JogDecision.RENEW  # still held: re-send, do not stop
    assert tr.press(R_PLUS, 0.66) is not JogDecision.START
    # a single tap stops after the first timeout
    tr2 = JogKeyTracker(first_timeout_s=0.7, repeat_timeout_s=0.15)
    tr2.press(R_PLUS, 10.0)
    assert tr2.poll(10.69) is not JogDecision.STOP
    assert tr2.poll(10.70) is JogDecision.STOP


def test_other_key_switches_and_cancel_forgets() -> None:
    tr = JogKeyTracker()
    tr.press(R_PLUS, 0.0)
    assert tr.press(Z_MINUS, 0.05) is JogDecision.SWITCH
    assert tr.active == Z_MINUS
    assert tr.cancel() is True
    assert tr.cancel() is False
    assert tr.poll(100.0) is JogDecision.NOTHING


def test_bad_timeouts_rejected() -> None:
    with pytest.raises(ValueError):
        JogKeyTracker(first_timeout_s=0.1, repeat_timeout_s=0.2)


def test_key_map_puts_the_thesis_knobs_on_the_first_three_pairs() -> None:
    assert AXES[JogSpace.CYLINDRICAL] == ("r", "z", "psi")  # radius, height, rotation (thesis §4.5)
    assert axis_for_key(JogSpace.CYLINDRICAL, "q") == JogTarget(JogSpace.CYLINDRICAL, "r", +1)
    assert axis_for_key(JogSpace.CYLINDRICAL, "s") == JogTarget(JogSpace.CYLINDRICAL, "z", -1)
    assert axis_for_key(JogSpace.CYLINDRICAL, "e") == JogTarget(JogSpace.CYLINDRICAL, "psi", +1)
    assert axis_for_key(JogSpace.CYLINDRICAL, "r") is None  # only three task axes
    assert axis_for_key(JogSpace.JOINT, "h") == JogTarget(JogSpace.JOINT, "gripper", -1)
    assert axis_for_key(JogSpace.CARTESIAN, "w") == JogTarget(JogSpace.CARTESIAN, "y", +1)
    args = R_PLUS.command_args(JogMode.STEP, StepSize.LARGE)
    assert args == {"space": "cylindrical", "axis": "r", "direction": 1, "mode": "step", "step": "large"}


def test_cycles_and_override_steps() -> None:
    assert JogSpace.CARTESIAN.next() is JogSpace.JOINT
    assert StepSize.LARGE.next() is StepSize.SMALL
    assert next_override_percent(25, +1) == 50
    assert next_override_percent(25, -1) == 10
    assert next_override_percent(100, +1) == 100
    assert next_override_percent(1, -1) == 1
    assert next_override_percent(30, -1) == 25
