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
    "read_user_file",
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


def read_user_file(path: str, limit_bytes: int | None, what: str) -> bytes:
    """Read a file a user named, refusing what is not a regular file or is too large, before reading.

    A FIFO would block forever, ``/dev/zero`` would be read without end, and a 100 MB "scene"
    would be read whole before being refused; so the file is opened without blocking, checked
    with ``fstat`` (a regular file, at most ``limit_bytes``), and read at most ``limit_bytes + 1``.

    Raises
    ------
    FileFormatError
        Cannot be opened, is not a regular file, or is larger than ``limit_bytes`` (line 0).
    """
    import os
    import stat

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise FileFormatError(path, 0, "", f"cannot read {what}: {exc.strerror or exc}") from exc
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode) else "not a file"
            raise FileFormatError(path, 0, "", f"{kind}, not a regular file: cannot be a {what}")
        if limit_bytes is not None and st.st_size > limit_bytes:
            size = st.st_size
            raise FileFormatError(path, 0, "", f"{size} bytes: larger than the {limit_bytes}-byte limit of a {what}")
        chunks: list[bytes] = []
        budget = (limit_bytes + 1) if limit_bytes is not None else None
        while True:
            chunk = os.read(fd, 1 << 16 if budget is None else min(1 << 16, budget))
            if not chunk:
                break
            chunks.append(chunk)
            if budget is not None:
                budget -= len(chunk)
                if budget <= 0:
                    raise FileFormatError(path, 0, "", f"larger than the {limit_bytes}-byte limit of a {what}")
        return b"".join(chunks)
    except OSError as exc:
        raise FileFormatError(path, 0, "", f"cannot read {what}: {exc.strerror or exc}") from exc
    finally:
        os.close(fd)
