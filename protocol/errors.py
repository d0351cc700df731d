"""The project's one exception hierarchy, rooted in :class:`RhinoHilError`.

It lives in :mod:`protocol` because both sides of the link (the host package
:mod:`rhino_hil` and the device package :mod:`virtual_rhino`) depend on this
package and on nothing of each other.  Chain causes with ``raise ... from``.
"""

from __future__ import annotations

__all__ = [
    "FileFormatError",
    "ProtocolError",
    "RhinoHilError",
    "line_of",
]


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


def line_of(lines: dict[str, int], field: str) -> int:
    """The line a dotted ``field`` (``plane[0].stiffness_n_m``) stands on, for an error message.

    Parameters
    ----------
    lines
        Field name -> 1-based line, as a file's parser recorded them.
    field
        The offending field.

    Returns
    -------
    int
        Its line if recorded, else that of its nearest enclosing table or array element
        (``plane[0]``, then ``plane``), else 0.
    """
    probe = field
    line = lines.get(probe, 0)
    while not line and ("." in probe or "[" in probe):
        probe = probe.rsplit("[", 1)[0] if probe.endswith("]") else probe.rsplit(".", 1)[0]
        line = lines.get(probe, 0)
    return line
