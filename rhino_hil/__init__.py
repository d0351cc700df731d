"""rhino-hil host: link, 1 kHz loop, impedance controller, analysis and teach pendant.

The front door: what a script needs, importable from the package itself::

    from rhino_hil import LoopClient
    with LoopClient("spawn:?lockstep=1", handler="rhino_hil.handlers:HoldHandler") as loop:
        loop.enable()

The names are loaded on first use (PEP 562), so ``import rhino_hil`` stays cheap and
the command line starts quickly.  The rooms behind them: ``rhino_hil.link`` (transports,
session), ``rhino_hil.loop`` (the loop process and its contract), ``rhino_hil.control``
(the thesis controller), ``rhino_hil.teach`` (the controller application, programs, logs),
``rhino_hil.headless`` (runs and scenarios), ``rhino_hil.analysis``, ``rhino_hil.conformance``,
``rhino_hil.pendant``, ``rhino_hil.testing``, ``rhino_hil.benchmarks``; words in
``rhino_hil.vocabulary``; every exception in ``rhino_hil.errors``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS: dict[str, str] = {
    "LoopClient": "rhino_hil.loop.client",
    "CycleHandler": "rhino_hil.loop.contract",
    "LoopEvent": "rhino_hil.loop.contract",
    "RobotState": "rhino_hil.loop.contract",
    "Session": "rhino_hil.link.session",
    "Transport": "rhino_hil.link.transport",
    "open_transport": "rhino_hil.link.transport",
    "register_transport": "rhino_hil.link.transport",
    "DeviceURL": "rhino_hil.link.url",
    "DeviceDescription": "rhino_hil.device",
    "ImpedanceApp": "rhino_hil.teach.application",
    "RhinoHilError": "rhino_hil.errors",
    "LinkError": "rhino_hil.errors",
    "LinkLostError": "rhino_hil.errors",
    "TransportError": "rhino_hil.errors",
    "HandshakeError": "rhino_hil.errors",
    "VersionMismatchError": "rhino_hil.errors",
    "NakError": "rhino_hil.errors",
    "SafetyTrip": "rhino_hil.errors",
    "ProgramError": "rhino_hil.errors",
}

__all__ = [
    "CycleHandler",
    "DeviceDescription",
    "DeviceURL",
    "HandshakeError",
    "ImpedanceApp",
    "LinkError",
    "LinkLostError",
    "LoopClient",
    "LoopEvent",
    "NakError",
    "ProgramError",
    "RhinoHilError",
    "RobotState",
    "SafetyTrip",
    "Session",
    "Transport",
    "TransportError",
    "VersionMismatchError",
    "open_transport",
    "register_transport",
]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from rhino_hil.device import DeviceDescription
    from rhino_hil.errors import (
        HandshakeError,
        LinkError,
        LinkLostError,
        NakError,
        ProgramError,
        RhinoHilError,
        SafetyTrip,
        TransportError,
        VersionMismatchError,
    )
    from rhino_hil.link.session import Session
    from rhino_hil.link.transport import Transport, open_transport, register_transport
    from rhino_hil.link.url import DeviceURL
    from rhino_hil.loop.client import LoopClient
    from rhino_hil.loop.contract import CycleHandler, LoopEvent, RobotState
    from rhino_hil.teach.application import ImpedanceApp


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'rhino_hil' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
