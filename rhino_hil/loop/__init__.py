"""The 1 kHz loop in its own process: the client API (:class:`LoopClient`), the process
body, the pipes and shared memory between them, and the typed contract with handlers
(:class:`RobotState`, :class:`CycleHandler`, :class:`LoopEvent`, snapshots)."""

from rhino_hil.loop.client import LoopClient

__all__ = ["LoopClient"]
