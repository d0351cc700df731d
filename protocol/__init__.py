"""The rhino-hil serial protocol, version 1.1: framing, messages and a streaming decoder.

The normative text is ``protocol/SPEC.md``; golden vectors are in ``protocol/vectors/``.
Host (:mod:`rhino_hil`) and device (:mod:`virtual_rhino`) both use this package.
"""

from .decoder import REJECT_REASONS, Decoder, Reject
from .errors import FileFormatError, ProtocolError, RhinoHilError
from .framing import CRC_CHECK_VALUE, MAX_ENCODED_SIZE, MAX_PAYLOAD_SIZE, FramingError, crc16, frame, unframe
from .messages import *  # noqa: F403
from .messages import __all__ as _messages_all

__all__ = [
    "CRC_CHECK_VALUE",
    "MAX_ENCODED_SIZE",
    "MAX_PAYLOAD_SIZE",
    "REJECT_REASONS",
    "Decoder",
    "FileFormatError",
    "ProtocolError",
    "RhinoHilError",
    "FramingError",
    "Reject",
    "crc16",
    "frame",
    "unframe",
    *_messages_all,
]
