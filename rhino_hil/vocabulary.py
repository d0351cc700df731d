"""The host's words, each defined once: joints, task frames and their axes, jog spaces, modes and
increments, device commands, units and the teach defaults.

Every room imports its words from here (the pendant's keys, the controller's frames, the loop's
device commands, the program format's defaults), so a word cannot drift between two places.
The enums are :class:`enum.StrEnum`: a member equals (and hashes as) its text, which is what the
program files, the CSV log and the command pipe carry.

The virtual device keeps its own copy of the joint names in ``virtual_rhino.physics.constants``
(the device package imports nothing of the host's, by the layer rules of DESIGN.md); the host
hears a board's names in INFO (:attr:`rhino_hil.device.DeviceDescription.joint_names`), and a
test checks that the two copies agree.
"""

from __future__ import annotations

import enum

__all__ = [
    "AXIS_NAMES",
    "DEFAULT_ACCEL_MM_S2",
    "DEFAULT_SPEED_MM_S",
    "DEVICE_COMMANDS",
    "G_TO_N",
    "JOG_AXES",
    "JOINT_NAMES",
    "TASK_FRAMES",
    "DeviceCommand",
    "Frame",
    "JogMode",
    "JogSpace",
    "StepSize",
]

G_TO_N = 9.80665e-3
"""Newtons per gram-force (standard gravity; the thesis and the load cells speak grams)."""

JOINT_NAMES: tuple[str, ...] = ("elbow", "shoulder", "waist", "wrist", "wristrot", "gripper")
"""Motor order in every frame (thesis §4.2 joint numbering, DESIGN.md 1)."""


class Frame(enum.StrEnum):
    """A task frame: the thesis demo's cylindrical knobs (radius, height, rotation) or Cartesian."""

    CYLINDRICAL = "cylindrical"
    CARTESIAN = "cartesian"


TASK_FRAMES: tuple[Frame, ...] = tuple(Frame)
"""The task frames, in the order the pendant cycles them."""

AXIS_NAMES: dict[str, tuple[str, str, str]] = {
    Frame.CYLINDRICAL: ("r", "z", "psi"),
    Frame.CARTESIAN: ("x", "y", "z"),
}
"""Axis names per task frame: ``(r_m, z_m, psi_rad)`` and ``(x_m, y_m, z_m)`` (DESIGN.md 1)."""


class JogSpace(enum.StrEnum):
    """Where a jog moves: joint by joint, or along the axes of a task frame."""

    JOINT = "joint"
    CYLINDRICAL = "cylindrical"
    CARTESIAN = "cartesian"

    def next(self) -> JogSpace:
        """The next space in the cycle joint -> cylindrical -> cartesian -> joint."""
        order = list(JogSpace)
        return order[(order.index(self) + 1) % len(order)]


JOG_AXES: dict[JogSpace, tuple[str, ...]] = {
    JogSpace.JOINT: JOINT_NAMES,
    JogSpace.CYLINDRICAL: AXIS_NAMES[Frame.CYLINDRICAL],
    JogSpace.CARTESIAN: AXIS_NAMES[Frame.CARTESIAN],
}
"""Axis names per jog space, in key-pair order."""


class JogMode(enum.StrEnum):
    """Continuous (hold a key, with a dead-man) or one fixed increment per press."""

    CONTINUOUS = "continuous"
    STEP = "step"


class StepSize(enum.StrEnum):
    """The three fixed jog increments; their sizes are the host's (``rhino_hil.teach.motion.STEP_SIZES``)."""

    SMALL = "small"
    MEDIUM = "medium"
    LARGE = "large"

    def next(self) -> StepSize:
        """The next increment in the cycle small -> medium -> large -> small."""
        order = list(StepSize)
        return order[(order.index(self) + 1) % len(order)]


class DeviceCommand(enum.StrEnum):
    """Commands a client sends to the device itself (through the loop), as opposed to the handler's."""

    ENABLE = "enable"
    DISABLE = "disable"
    STOP = "stop"
    CLEAR = "clear"


DEVICE_COMMANDS: frozenset[str] = frozenset(DeviceCommand)
"""The device commands as a set of text (``name in DEVICE_COMMANDS`` for a name off the command pipe)."""


DEFAULT_SPEED_MM_S = 20.0
"""Teach default: tool speed along a segment (assumed, because: the thesis demo wrote at about this pace)."""

DEFAULT_ACCEL_MM_S2 = 200.0
"""Teach default: trapezoidal acceleration along a segment (assumed, because: 0.1 s to full speed)."""
