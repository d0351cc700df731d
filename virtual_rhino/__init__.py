"""The virtual Rhino XR-1: an interface board and a robot arm in a process on a pty.

- :mod:`virtual_rhino.model`: :class:`~virtual_rhino.model.DeviceModel`, the board
  logic of ``protocol/SPEC.md`` as a pure state machine.
- :mod:`virtual_rhino.physics` and :mod:`virtual_rhino.scene`: the arm and its world.
- :mod:`virtual_rhino.faults` and :mod:`virtual_rhino.violations`: a bad link on
  purpose, and a device that breaks one SPEC rule on purpose.
- :mod:`virtual_rhino.server` and :mod:`virtual_rhino.cli`: the ``virtual-rhino``
  process, which serves the model on a pseudo-terminal.
"""

from __future__ import annotations

from importlib import metadata

__all__ = ["__version__"]

try:
    __version__: str = metadata.version("rhino-hil")
except metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
