"""Jogging from a keyboard that sends no key-up events.

A terminal reports a held key as one press, a pause (the autorepeat delay,
typically 250-660 ms), then repeats at 25-40 Hz, and nothing at all when the key
is released.  :class:`JogKeyTracker` turns that stream into start / renew / stop
decisions: a continuous jog starts on the first press, is renewed by every
repeat, and stops when no repeat has arrived within the release timeout.  The
first timeout is longer than the autorepeat delay so that a held key does not
stutter between its first press and its first repeat.

The tracker is pure (the caller passes the clock), so it is tested without
waiting.  The key map puts the thesis demo's three reference knobs (radius,
height, rotation, thesis §4.5 and Photo 4-1) on the first three key pairs of the
cylindrical space.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from rhino_hil.vocabulary import JOG_AXES, JogMode, JogSpace, StepSize

__all__ = [
    "AXES",
    "FIRST_RELEASE_TIMEOUT_S",
    "JOG_KEYS",
    "RENEW_INTERVAL_S",
    "REPEAT_RELEASE_TIMEOUT_S",
    "SPEED_OVERRIDE_STEPS_PERCENT",
    "JogDecision",
    "JogKeyTracker",
    "JogMode",
    "JogSpace",
    "JogTarget",
    "StepSize",
    "axis_for_key",
    "next_override_percent",
]

FIRST_RELEASE_TIMEOUT_S = 0.70
"""Release timeout after the first press: longer than common autorepeat delays (X11 660 ms default, tmux passes
the terminal's own), so a held key does not stop before its first repeat arrives."""

REPEAT_RELEASE_TIMEOUT_S = 0.15
"""Release timeout once repeats flow (25-40 Hz, i.e. 25-40 ms apart): a few missed repeats are tolerated."""

RENEW_INTERVAL_S = 0.10
"""How often a held key re-sends its jog command to the host (the host's own jog dead-man can then be short)."""

SPEED_OVERRIDE_STEPS_PERCENT: tuple[int, ...] = (1, 2, 5, 10, 25, 50, 75, 100)
"""Speed-override settings offered by the +/- keys, in percent of the capped manual speed."""


AXES: dict[JogSpace, tuple[str, ...]] = JOG_AXES
"""Axis names per space, in key-pair order (the vocabulary's :data:`~rhino_hil.vocabulary.JOG_AXES`)."""

JOG_KEYS: tuple[tuple[str, str], ...] = (("q", "a"), ("w", "s"), ("e", "d"), ("r", "f"), ("t", "g"), ("y", "h"))
"""Key pairs (plus, minus) for axis 1..6 of the active space."""


@dataclass(frozen=True, slots=True)
class JogTarget:
    """One axis and direction of one space: what a key press asks for."""

    space: JogSpace
    axis: str
    direction: int

    def command_args(self, mode: JogMode, step: StepSize) -> dict[str, object]:
        """Arguments of the host's ``jog`` command (DESIGN.md 4) for this target."""
        return {
            "space": self.space.value,
            "axis": self.axis,
            "direction": self.direction,
            "mode": mode.value,
            "step": step.value,
        }


def axis_for_key(space: JogSpace, key: str) -> JogTarget | None:
    """The jog target of ``key`` in ``space``, or None if the key jogs nothing there.

    Parameters
    ----------
    space
        The active jog space.
    key
        A Textual key name (``"q"``, ``"a"`` ...).
    """
    axes = AXES[space]
    for index, (plus, minus) in enumerate(JOG_KEYS[: len(axes)]):
        if key == plus:
            return JogTarget(space, axes[index], +1)
        if key == minus:
            return JogTarget(space, axes[index], -1)
    return None


class JogDecision(enum.Enum):
    """What the caller must send after feeding the tracker."""

    NOTHING = "nothing"
    START = "start"
    RENEW = "renew"
    STOP = "stop"
    SWITCH = "switch"
    """Stop the current jog and start the new target (a different key was pressed)."""


class JogKeyTracker:
    """Autorepeat with a release timeout for continuous jogging.

    Parameters
    ----------
    first_timeout_s
        Time after the first press with no repeat after which the key counts as released.
    repeat_timeout_s
        The same once at least one repeat has arrived.
    renew_interval_s
        Minimum time between two RENEW decisions while the key is held.
    """

    def __init__(
        self,
        first_timeout_s: float = FIRST_RELEASE_TIMEOUT_S,
        repeat_timeout_s: float = REPEAT_RELEASE_TIMEOUT_S,
        renew_interval_s: float = RENEW_INTERVAL_S,
    ) -> None:
        if not (0.0 < repeat_timeout_s <= first_timeout_s):
            raise ValueError("need 0 < repeat_timeout_s <= first_timeout_s")
        self.first_timeout_s = first_timeout_s
        self.repeat_timeout_s = repeat_timeout_s
        self.renew_interval_s = renew_interval_s
        self._active: JogTarget | None = None
        self._deadline_s = 0.0
        self._last_sent_s = 0.0
        self._repeats = 0

    @property
    def active(self) -> JogTarget | None:
        """The target being jogged, or None."""
        return self._active

    @property
    def repeats(self) -> int:
        """Repeats received for the active key since its first press."""
        return self._repeats

    def press(self, target: JogTarget, now_s: float) -> JogDecision:
        """Feed one key press (first or autorepeat) at time ``now_s``.

        Returns
        -------
        JogDecision
            START for a new jog, SWITCH when another target was active, RENEW when
            the held key's command is due to be re-sent, NOTHING otherwise.
        """
        if self._active is None or self._active != target:
            switched = self._active is not None
            self._active = target
            self._repeats = 0
            self._deadline_s = now_s + self.first_timeout_s
            self._last_sent_s = now_s
            return JogDecision.SWITCH if switched else JogDecision.START
        self._repeats += 1
        self._deadline_s = now_s + self.repeat_timeout_s
        if now_s - self._last_sent_s >= self.renew_interval_s:
            self._last_sent_s = now_s
            return JogDecision.RENEW
        return JogDecision.NOTHING

    def poll(self, now_s: float) -> JogDecision:
        """Check the held key at ``now_s``.

        Returns
        -------
        JogDecision
            STOP once, when the key has gone quiet for its release timeout; RENEW when
            the key still counts as held and its command is due to be re-sent (this
            keeps the host's own jog dead-man alive through the autorepeat delay);
            NOTHING otherwise.
        """
        if self._active is None:
            return JogDecision.NOTHING
        if now_s >= self._deadline_s:
            self._active = None
            self._repeats = 0
            return JogDecision.STOP
        if now_s - self._last_sent_s >= self.renew_interval_s:
            self._last_sent_s = now_s
            return JogDecision.RENEW
        return JogDecision.NOTHING

    def cancel(self) -> bool:
        """Forget the held key (after a stop or a mode change); True if a jog was active."""
        was_active = self._active is not None
        self._active = None
        self._repeats = 0
        return was_active


def next_override_percent(current: int, direction: int) -> int:
    """The speed-override step above (``direction`` > 0) or below ``current`` percent."""
    steps = SPEED_OVERRIDE_STEPS_PERCENT
    if direction > 0:
        return next((s for s in steps if s > current), steps[-1])
    return next((s for s in reversed(steps) if s < current), steps[0])
