"""The C firmware as a ``spawn:`` device: ``spawn:?device=firmware`` and ``spawn:?device=simavr``.

``firmware/`` builds two programs that serve the protocol on a pty with the same
``PTY /dev/pts/N`` first line as ``virtual-rhino``:

- ``device=firmware``: ``firmware/build/native/rhino-fw``, the portable core built for
  Linux, its HAL coupled to the Python physics (``python -m virtual_rhino.plant_link``,
  started by the firmware with the interpreter passed as ``--python``);
- ``device=simavr``: ``firmware/build/sim/rhino-simavr``, the AVR build run in simavr.

:func:`device_command` names the program and says plainly how to build it when it is
missing.  ``device=virtual`` (the default) is ``python -m virtual_rhino``.
"""

from __future__ import annotations

import os
from pathlib import Path

from rhino_hil.errors import TransportError

__all__ = ["DEVICE_KINDS", "FIRMWARE_BINARIES", "FIRMWARE_ONLY_UNSUPPORTED", "device_command", "firmware_dir"]

FIRMWARE_BINARIES: dict[str, str] = {
    "firmware": "build/native/rhino-fw",
    "simavr": "build/sim/rhino-simavr",
}
"""``device=`` value -> program, relative to the ``firmware/`` directory."""
DEVICE_KINDS: tuple[str, ...] = ("virtual", *FIRMWARE_BINARIES)
"""Every ``device=`` value ``spawn:`` knows."""
FIRMWARE_ONLY_UNSUPPORTED: tuple[str, ...] = ("faults", "violate")
"""``spawn:`` options that only ``virtual-rhino`` implements (test features of the Python device)."""
_BUILD_HINT = {
    "firmware": "build it with `make -C firmware` (needs gcc: apt-get install gcc make)",
    "simavr": "build it with `make -C firmware` (needs avr-gcc and simavr: apt-get install gcc-avr avr-libc "
    "simavr libsimavr-dev libsimavrparts1 libelf-dev)",
}


def firmware_dir() -> Path:
    """The ``firmware/`` directory: ``$RHINO_FIRMWARE_DIR`` or the one next to this package."""
    env = os.environ.get("RHINO_FIRMWARE_DIR")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "firmware"


def device_command(kind: str, python: str) -> list[str]:
    """The command line (without device options) that starts the ``device=kind`` program.

    Parameters
    ----------
    kind
        ``firmware`` or ``simavr``.
    python
        Interpreter for the physics child of the native firmware.

    Raises
    ------
    TransportError
        The kind is unknown, or its program has not been built (the message says how).
    """
    rel = FIRMWARE_BINARIES.get(kind)
    if rel is None:
        raise TransportError(f"spawn: unknown device {kind!r} (known: {', '.join(DEVICE_KINDS)})")
    path = firmware_dir() / rel
    if not os.access(path, os.X_OK):
        raise TransportError(f"spawn: device={kind} needs {path}, which is not built: {_BUILD_HINT[kind]}")
    if kind == "firmware":
        return [str(path), "--python", python]
    return [str(path)]
