"""The project's one exception hierarchy, rooted in :class:`RhinoHilError`.

It lives in :mod:`protocol` because both sides of the link (the host package
:mod:`rhino_hil` and the device package :mod:`virtual_rhino`) depend on this
package and on nothing of each other.  Chain causes with ``raise ... from``.
"""

from __future__ import annotations

__all__ = ["FileFormatError", "ProtocolError", "RhinoHilError"]


class RhinoHilError(Exception):
    """Root of every error this project raises on purpose."""


class ProtocolError(RhinoHilError):
    """Bytes or messages that do not follow SPEC.md."""


class FileFormatError(RhinoHilError, ValueError):
    """A user file (program, scene, configuration) that cannot be accepted.

    Parameters
    ----------
    path
        The file.
    line
        1-based line of the offending value, or 0 when unknown.
    field
        Dotted name of the offending field (``waypoints[2].speed_mm_s``), or "".
    problem
        What is wrong, in words a user can act on.
    """

    def __init__(self, path: str, line: int, field: str, problem: str) -> None:
        self.path = path
        self.line = line
        self.field = field
        self.problem = problem
        where = f"{path}:{line}" if line else path
        what = f" {field}:" if field else ""
        super().__init__(f"{where}:{what} {problem}")
