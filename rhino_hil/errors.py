"""Host-side exceptions; all derive from :class:`protocol.errors.RhinoHilError`."""

from __future__ import annotations

from protocol.errors import FileFormatError, ProtocolError, RhinoHilError

__all__ = [
    "AnalysisError",
    "CheckFailed",
    "CommandError",
    "FileFormatError",
    "GainError",
    "HandshakeError",
    "KinematicsError",
    "LinkError",
    "LinkLostError",
    "LogWriteError",
    "NakError",
    "ProgramError",
    "ProtocolError",
    "ReportError",
    "RhinoHilError",
    "SafetyTrip",
    "TransportError",
    "VersionMismatchError",
]


class LinkError(RhinoHilError):
    """The byte stream to the device failed or cannot be opened."""


class TransportError(LinkError):
    """A transport could not be opened, read or written (wraps OSError / SerialException)."""


class LinkLostError(LinkError):
    """No valid frame arrived within the link-loss timeout."""


class HandshakeError(ProtocolError):
    """HELLO got no INFO, or INFO made no sense."""


class VersionMismatchError(HandshakeError):
    """The device speaks another protocol major version."""


class NakError(ProtocolError):
    """The device refused a command; ``code`` is a :class:`protocol.NakCode`."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


class SafetyTrip(RhinoHilError):
    """The safety supervisor stopped the robot; ``reason`` names the limit."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


class LogWriteError(SafetyTrip):
    """A per-cycle log that cannot be created or written (disk full, I/O error, missing folder).

    A run whose log fails stops like a safety trip (``reason`` ``log_write_failed``): the robot is
    at 0 V and the run reports why; ``str()`` is the detail alone (``log write failed: No space
    left on device (/dev/full)``), so the error crosses the loop process's pipe unchanged.
    """

    def __init__(self, detail: str) -> None:
        RhinoHilError.__init__(self, detail)
        self.reason = "log_write_failed"
        self.detail = detail


class ProgramError(FileFormatError):
    """A teach-and-playback program file that cannot be accepted."""


class GainError(RhinoHilError, ValueError):
    """A controller gain or parameter that cannot be accepted (negative, not finite, wrong shape)."""


class KinematicsError(RhinoHilError, ValueError):
    """A pose outside the workspace, a singular Jacobian or an unknown frame."""


class CommandError(RhinoHilError, ValueError):
    """A client command that cannot be carried out now (bad argument, wrong state)."""


class AnalysisError(RhinoHilError, ValueError):
    """Inputs to an analysis that cannot be used (shapes, non-square matrices, unstable nominal loop)."""


class CheckFailed(RhinoHilError):
    """A conformance check observed behaviour that contradicts its SPEC statement."""


class ReportError(RhinoHilError):
    """A run report cannot be written (the output directory cannot be created or written)."""
