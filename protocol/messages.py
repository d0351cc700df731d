"""Header and message catalogue of the rhino-hil protocol (SPEC.md sections 3 and 4).

Every message is a frozen dataclass with a ``TYPE`` code, ``pack()`` giving its
payload bytes and ``unpack(payload)`` parsing them.  All fields are little-endian
integers; strings are ASCII, NUL-padded to a fixed width.  Host-to-device types
are below 0x80, device-to-host types are 0x80 and above (SPEC 4.0).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Self, TypeAlias

from .errors import ProtocolError
from .framing import HEADER_SIZE, MAX_PAYLOAD_SIZE, frame

__all__ = [
    "DEVICE_TO_HOST",
    "HOST_TO_DEVICE",
    "MAX_MOTORS",
    "MESSAGE_CLASSES",
    "PROTOCOL_MAJOR",
    "PROTOCOL_MINOR",
    "TELEMETRY_FIELDS",
    "WATCHDOG_MAX_MS",
    "WATCHDOG_MIN_MS",
    "Ack",
    "CellInfo",
    "Clear",
    "Configure",
    "DeviceKind",
    "DeviceState",
    "Disable",
    "Enable",
    "Encoder",
    "Event",
    "EventCode",
    "Fault",
    "Hello",
    "Info",
    "InfoFlags",
    "Message",
    "MotorInfo",
    "MsgType",
    "Nak",
    "NakCode",
    "PayloadError",
    "Ping",
    "Pong",
    "SetVoltages",
    "Severity",
    "Status",
    "Stop",
    "Telemetry",
    "encode",
    "message_fields",
    "watchdog_range_ms",
]

# --- 3.1 Header ----------------------------------------------------------------
PROTOCOL_MAJOR = 1
"""Carried in byte 0 of every header; a receiver rejects any other value (SPEC 3.1)."""
PROTOCOL_MINOR = 1
"""Carried in HELLO and INFO only; minor versions of one major interoperate (SPEC 4.1, 9)."""
MAX_MOTORS = 8
"""SPEC 4.2 (1.1): at most 8 motors, because TELEMETRY ``limits`` (u16) has two bits per motor."""

_HEADER = struct.Struct("<BBH")
SEQ_MODULUS = 1 << 16


class MsgType(enum.IntEnum):
    """Message type codes (SPEC 4.0)."""

    HELLO = 0x01
    CONFIGURE = 0x02
    ENABLE = 0x03
    DISABLE = 0x04
    SET_VOLTAGES = 0x05
    STOP = 0x06
    CLEAR = 0x07
    PING = 0x08
    INFO = 0x81
    PONG = 0x88
    TELEMETRY = 0x90
    ACK = 0xA0
    NAK = 0xA1
    EVENT = 0xB0


# --- 4.x Enumerations used in payloads ----------------------------------------
class DeviceState(enum.IntEnum):
    """Device state machine (SPEC 5.1)."""

    POWER_UP = 0
    DISABLED = 1
    ENABLED = 2
    STOPPED = 3
    FAULTED = 4


class DeviceKind(enum.IntEnum):
    """What answered HELLO (SPEC 4.2)."""

    BOARD = 0
    VIRTUAL = 1


class InfoFlags(enum.IntFlag):
    """INFO ``flags`` byte (SPEC 4.2)."""

    NONE = 0
    LOCKSTEP = 0x01


class Status(enum.IntFlag):
    """TELEMETRY ``status`` bits (SPEC 4.10)."""

    NONE = 0
    ENABLED = 0x0001
    STOP_LATCHED = 0x0002
    FAULT_LATCHED = 0x0004
    CMD_LATE = 0x0008  # no SET_VOLTAGES answered the previous TELEMETRY; the last command was reused
    CLAMPED = 0x0010  # the applied command had at least one value clamped to the voltage limit
    LIMIT_ACTIVE = 0x0020
    CELL_SATURATED = 0x0040
    LOCKSTEP = 0x0080


class Fault(enum.IntEnum):
    """TELEMETRY ``fault`` code of the latched fault (SPEC 5.3)."""

    NONE = 0
    WATCHDOG = 1
    STALL = 2
    INTERNAL = 3


class NakCode(enum.IntEnum):
    """NAK error codes (SPEC 6)."""

    UNKNOWN_TYPE = 1
    BAD_LENGTH = 2
    BAD_VERSION = 3
    BAD_STATE = 4
    BAD_VALUE = 5
    STALE = 6


class EventCode(enum.IntEnum):
    """EVENT codes (SPEC 4.13)."""

    BOOT = 1
    STATE_CHANGED = 2
    WATCHDOG_TRIPPED = 3
    STOP_LATCHED = 4
    CLEARED = 5
    LIMIT_HIT = 6
    CELL_SATURATED = 7
    STALL = 8
    LINK_RESET = 9


class Severity(enum.IntEnum):
    """EVENT severity."""

    INFO = 0
    WARNING = 1
    FAULT = 2


class PayloadError(ProtocolError, ValueError):
    """A payload that does not fit its message layout.

    ``reason`` is ``length`` (wrong size) or ``value`` (a field out of its
    domain, e.g. a count that disagrees with the size).
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def _need(payload: bytes, size: int, name: str) -> None:
    if len(payload) != size:
        raise PayloadError("length", f"{name} payload is {len(payload)} bytes, expected {size}")


def _ascii(raw: bytes) -> str:
    return raw.rstrip(b"\x00").decode("ascii", errors="replace")


def _pad(text: str, width: int, name: str) -> bytes:
    data = text.encode("ascii")
    if len(data) > width:
        raise ValueError(f"{name} {text!r} longer than {width} bytes")
    return data.ljust(width, b"\x00")


class _Fixed:
    """Base of the messages whose payload is one fixed ``struct`` layout ``_S`` of all fields."""

    __slots__ = ()
    TYPE: ClassVar[MsgType]
    _S: ClassVar[struct.Struct]

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        _need(payload, cls._S.size, cls.TYPE.name)
        return cls(*cls._S.unpack(payload))


# --- 4.1 HELLO -----------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Hello(_Fixed):
    """Host asks the device to identify itself; resets the sequence tracking."""

    TYPE: ClassVar[MsgType] = MsgType.HELLO
    _S: ClassVar[struct.Struct] = struct.Struct("<BB")
    proto_major: int = PROTOCOL_MAJOR
    proto_minor: int = PROTOCOL_MINOR

    def pack(self) -> bytes:
        return self._S.pack(self.proto_major, self.proto_minor)


# --- 4.2 INFO ------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class MotorInfo:
    """One motor in INFO: name and encoder resolution in milli-counts per radian."""

    name: str
    counts_per_rad_milli: int

    @property
    def counts_per_rad(self) -> float:
        """Encoder counts per radian of joint motion."""
        return self.counts_per_rad_milli / 1000.0


@dataclass(frozen=True, slots=True)
class CellInfo:
    """One load-cell channel in INFO: name, scale in milli-counts per gram, range in grams."""

    name: str
    counts_per_gram_milli: int
    range_g: int

    @property
    def counts_per_gram(self) -> float:
        """Raw ADC counts per gram-force."""
        return self.counts_per_gram_milli / 1000.0


_INFO_FIXED = struct.Struct("<BBBBBBBB12sHH")
_INFO_MOTOR = struct.Struct("<8sI")
_INFO_CELL = struct.Struct("<6sIH")


@dataclass(frozen=True, slots=True)
class Info:
    """Device description, the answer to HELLO (SPEC 4.2)."""

    TYPE: ClassVar[MsgType] = MsgType.INFO
    proto_major: int
    proto_minor: int
    device_kind: int
    flags: int
    firmware: tuple[int, int, int]
    serial: str
    voltage_limit_mv: int
    watchdog_default_ms: int
    rates_hz: tuple[int, ...]
    motors: tuple[MotorInfo, ...]
    cells: tuple[CellInfo, ...]

    def pack(self) -> bytes:
        parts = [
            _INFO_FIXED.pack(
                self.proto_major,
                self.proto_minor,
                self.device_kind,
                self.flags,
                *self.firmware,
                0,
                _pad(self.serial, 12, "serial"),
                self.voltage_limit_mv,
                self.watchdog_default_ms,
            ),
            struct.pack(f"<B{len(self.rates_hz)}H", len(self.rates_hz), *self.rates_hz),
            bytes([len(self.motors)]),
        ]
        parts += [_INFO_MOTOR.pack(_pad(m.name, 8, "motor name"), m.counts_per_rad_milli) for m in self.motors]
        parts.append(bytes([len(self.cells)]))
        parts += [
            _INFO_CELL.pack(_pad(c.name, 6, "cell name"), c.counts_per_gram_milli, c.range_g) for c in self.cells
        ]
        return b"".join(parts)

    @classmethod
    def unpack(cls, payload: bytes) -> Info:
        try:
            f = _INFO_FIXED.unpack_from(payload, 0)
            off = _INFO_FIXED.size
            n_rates = payload[off]
            rates = struct.unpack_from(f"<{n_rates}H", payload, off + 1)
            off += 1 + 2 * n_rates
            n_motors = payload[off]
            off += 1
            motors = [
                MotorInfo(_ascii(name), cpr)
                for name, cpr in (_INFO_MOTOR.unpack_from(payload, off + 12 * i) for i in range(n_motors))
            ]
            off += _INFO_MOTOR.size * n_motors
            n_cells = payload[off]
            off += 1
            cells = [
                CellInfo(_ascii(name), cpg, rng)
                for name, cpg, rng in (_INFO_CELL.unpack_from(payload, off + 12 * i) for i in range(n_cells))
            ]
            off += _INFO_CELL.size * n_cells
        except (struct.error, IndexError) as exc:
            raise PayloadError("length", f"INFO payload truncated: {exc}") from exc
        if off != len(payload):
            raise PayloadError("length", f"INFO payload has {len(payload) - off} trailing bytes")
        _check_info_ranges(f[9], rates, motors, cells)
        fw, serial = (f[4], f[5], f[6]), _ascii(f[8])
        return cls(f[0], f[1], f[2], f[3], fw, serial, f[9], f[10], tuple(rates), tuple(motors), tuple(cells))


def _check_info_ranges(
    voltage_limit_mv: int, rates: Sequence[int], motors: Sequence[MotorInfo], cells: Sequence[CellInfo]
) -> None:
    """SPEC 6.7: an INFO that decodes but describes no usable device raises ``PayloadError("value")``."""
    problem = ""
    if not rates:
        problem = "n_rates is 0"
    elif 0 in rates:
        problem = f"a telemetry rate of 0 Hz in rates_hz {list(rates)}"
    elif not motors:
        problem = "n_motors is 0"
    elif len(motors) > MAX_MOTORS:
        problem = f"n_motors is {len(motors)}, more than {MAX_MOTORS}"
    elif voltage_limit_mv == 0:
        problem = "voltage_limit_mv is 0"
    elif any(m.counts_per_rad_milli == 0 for m in motors):
        problem = "a motor's counts_per_rad_milli is 0"
    elif any(c.counts_per_gram_milli == 0 for c in cells):
        problem = "a load cell's counts_per_gram_milli is 0"
    if problem:
        raise PayloadError("value", f"INFO makes no sense: {problem}")


# --- 4.3 CONFIGURE -------------------------------------------------------------
WATCHDOG_MIN_MS = 5
"""SPEC 4.3: the watchdog timeout is at least 5 ms and at least two telemetry periods."""
WATCHDOG_MAX_MS = 2000
"""SPEC 4.3: the watchdog timeout is at most 2 s."""


def watchdog_range_ms(rate_hz: float) -> tuple[int, int]:
    """The ``watchdog_ms`` a CONFIGURE at ``rate_hz`` may carry: ``[max(5, ceil(2000 / rate)), 2000]`` (SPEC 4.3)."""
    return max(WATCHDOG_MIN_MS, -(-2000 // max(1, int(rate_hz)))), WATCHDOG_MAX_MS


@dataclass(frozen=True, slots=True)
class Configure(_Fixed):
    """Set the telemetry rate (Hz) and watchdog timeout (ms). Allowed in DISABLED only."""

    TYPE: ClassVar[MsgType] = MsgType.CONFIGURE
    _S: ClassVar[struct.Struct] = struct.Struct("<HH")
    telemetry_rate_hz: int
    watchdog_ms: int

    def pack(self) -> bytes:
        return self._S.pack(self.telemetry_rate_hz, self.watchdog_ms)


# --- 4.4 - 4.7 ENABLE, DISABLE, STOP, CLEAR (empty payloads) --------------------
class _Empty:
    __slots__ = ()
    TYPE: ClassVar[MsgType]

    def pack(self) -> bytes:
        return b""

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        _need(payload, 0, cls.TYPE.name)
        return cls()

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return int(self.TYPE)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class Enable(_Empty):
    """DISABLED -> ENABLED; arms the watchdog (SPEC 4.4)."""

    __slots__ = ()
    TYPE: ClassVar[MsgType] = MsgType.ENABLE


class Disable(_Empty):
    """ENABLED -> DISABLED; outputs to zero (SPEC 4.5)."""

    __slots__ = ()
    TYPE: ClassVar[MsgType] = MsgType.DISABLE


class Stop(_Empty):
    """Latching stop from any state: outputs to zero, state STOPPED (SPEC 4.7)."""

    __slots__ = ()
    TYPE: ClassVar[MsgType] = MsgType.STOP


class Clear(_Empty):
    """STOPPED or FAULTED -> DISABLED (SPEC 4.8)."""

    __slots__ = ()
    TYPE: ClassVar[MsgType] = MsgType.CLEAR


# --- 4.6 SET_VOLTAGES ----------------------------------------------------------
SET_VOLTAGES_MAX_MOTORS = (MAX_PAYLOAD_SIZE - 4) // 2
"""122 voltages fill a frame; a device NAKs any count but its own motor count (SPEC 4.6)."""


@functools.lru_cache(maxsize=256)
def _sv_struct(n: int) -> struct.Struct:
    return struct.Struct(f"<I{n}h")


@dataclass(frozen=True, slots=True)
class SetVoltages:
    """Motor voltages in millivolts, answering TELEMETRY ``telemetry_seq`` (SPEC 4.6)."""

    TYPE: ClassVar[MsgType] = MsgType.SET_VOLTAGES
    telemetry_seq: int
    voltages_mv: tuple[int, ...]

    def pack(self) -> bytes:
        return _sv_struct(len(self.voltages_mv)).pack(self.telemetry_seq, *self.voltages_mv)

    @classmethod
    def unpack(cls, payload: bytes) -> SetVoltages:
        n, odd = divmod(len(payload) - 4, 2)
        if n < 1 or odd or n > SET_VOLTAGES_MAX_MOTORS:
            raise PayloadError("length", f"SET_VOLTAGES payload of {len(payload)} bytes")
        vals = _sv_struct(n).unpack(payload)
        return cls(vals[0], vals[1:])

    @classmethod
    def from_values(cls, telemetry_seq: int, voltages_mv: tuple[int, ...]) -> SetVoltages:
        """Wrap already unpacked fields without the constructor (the decoder's fast path; no checks)."""
        self = _object_new(cls)
        _object_setattr(self, "telemetry_seq", telemetry_seq)
        _object_setattr(self, "voltages_mv", voltages_mv)
        return self


# --- 4.9 PING / PONG -----------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Ping(_Fixed):
    """Liveness probe with an opaque token, answered by PONG in any state (SPEC 4.9)."""

    TYPE: ClassVar[MsgType] = MsgType.PING
    _S: ClassVar[struct.Struct] = struct.Struct("<I")
    token: int

    def pack(self) -> bytes:
        return self._S.pack(self.token)


@dataclass(frozen=True, slots=True)
class Pong(_Fixed):
    """Answer to PING: the token and the device time in microseconds."""

    TYPE: ClassVar[MsgType] = MsgType.PONG
    _S: ClassVar[struct.Struct] = struct.Struct("<II")
    token: int
    device_time_us: int

    def pack(self) -> bytes:
        return self._S.pack(self.token, self.device_time_us)


# --- 4.10 TELEMETRY ------------------------------------------------------------
TELEMETRY_FIXED_SIZE = struct.calcsize("<IIIIHHHBBBB")
"""Bytes of TELEMETRY before the arrays (26); ``n_motors`` and ``n_cells`` are its last two."""


TELEMETRY_MAX_STATE = max(DeviceState)
"""Largest TELEMETRY ``state`` a host acts on (SPEC 5.1, 6.7)."""
TELEMETRY_MAX_FAULT = max(Fault)
"""Largest TELEMETRY ``fault`` a host acts on (SPEC 4.10, 6.7)."""


def telemetry_payload_size(n_motors: int, n_cells: int) -> int:
    """Payload bytes of a TELEMETRY frame: ``26 + 6 n_motors + 2 n_cells`` (SPEC 4.10)."""
    return TELEMETRY_FIXED_SIZE + 6 * n_motors + 2 * n_cells


@functools.lru_cache(maxsize=256)
def _tlm_struct(n_motors: int, n_cells: int) -> struct.Struct:
    """The whole TELEMETRY payload as one Struct (bounded cache: garbage cannot grow it)."""
    return struct.Struct(f"<IIIIHHHBBBB{n_motors}i{n_motors}h{n_cells}h")


TELEMETRY_FIELDS = (
    "device_time_us",
    "telemetry_seq",
    "applied_seq",
    "turnaround_us",
    "status",
    "rx_errors",
    "limits",
    "state",
    "fault",
    "encoder_counts",
    "applied_mv",
    "cell_raw",
)
"""TELEMETRY's fields in layout order (SPEC 4.10); ``n_motors`` and ``n_cells`` are implied by the arrays."""


class Telemetry:
    """The device's periodic state report, the loop's clock (SPEC 4.10): times in us, volts in
    mV, encoders and load cells in raw counts (INFO gives their scales).

    Construct it with the twelve fields of :data:`TELEMETRY_FIELDS`, like the other
    messages; read them as attributes. It is immutable, compares and hashes by value.
    Unlike the other messages it is not a dataclass: it keeps the payload as the one
    flat tuple that ``struct`` unpacks (``n_motors`` and ``n_cells`` included, arrays
    last) and its fields are read-only properties over that tuple. TELEMETRY is
    decoded every cycle of the 1 kHz loop, and building this object costs three slot
    stores where a frozen dataclass costs twelve ``object.__setattr__`` calls and three
    slices (measured 7x slower to construct).
    """

    __slots__ = ("_m", "_nm", "_v")
    __match_args__ = (
        "device_time_us", "telemetry_seq", "applied_seq", "turnaround_us", "status", "rx_errors",
        "limits", "state", "fault", "encoder_counts", "applied_mv", "cell_raw",
    )  # fmt: skip
    TYPE: ClassVar[MsgType] = MsgType.TELEMETRY
    FIELDS: ClassVar[tuple[str, ...]] = TELEMETRY_FIELDS

    _v: tuple[int, ...]
    _m: int
    _nm: int

    def __init__(
        self,
        device_time_us: int,
        telemetry_seq: int,
        applied_seq: int,
        turnaround_us: int,
        status: int,
        rx_errors: int,
        limits: int,
        state: int,
        fault: int,
        encoder_counts: Sequence[int],
        applied_mv: Sequence[int],
        cell_raw: Sequence[int],
    ) -> None:
        enc, mv, cells = tuple(encoder_counts), tuple(applied_mv), tuple(cell_raw)
        if len(mv) != len(enc):
            raise PayloadError("value", "applied_mv and encoder_counts differ in length")
        nm = len(enc)
        flat = (device_time_us, telemetry_seq, applied_seq, turnaround_us, status, rx_errors, limits, state, fault)
        self._v = (*flat, nm, len(cells), *enc, *mv, *cells)
        self._nm = nm
        self._m = 11 + nm

    @classmethod
    def from_flat(cls, values: tuple[int, ...]) -> Telemetry:
        """Wrap the tuple that ``struct`` unpacked from a TELEMETRY payload (no copy, no checks).

        ``values`` must follow the payload layout exactly: nine header fields,
        ``n_motors``, ``n_cells``, then the three arrays (see ``_tlm_struct``).
        """
        self = _object_new(cls)
        nm = values[9]
        self._v = values
        self._nm = nm
        self._m = 11 + nm
        return self

    @property
    def flat(self) -> tuple[int, ...]:
        """Every payload value in layout order, as ``struct`` unpacked it: the nine fields up to ``fault``,
        ``n_motors``, ``n_cells``, then the three arrays (one tuple, for readers that take several fields)."""
        return self._v

    @property
    def device_time_us(self) -> int:
        """Device time of the period boundary this report describes, us (wraps at 2**32)."""
        return self._v[0]

    @property
    def telemetry_seq(self) -> int:
        """Sequence number of this TELEMETRY (+1 per report)."""
        return self._v[1]

    @property
    def applied_seq(self) -> int:
        """``telemetry_seq`` carried by the SET_VOLTAGES currently applied (0: none since enable)."""
        return self._v[2]

    @property
    def turnaround_us(self) -> int:
        """Device-measured turnaround of the applied command, us."""
        return self._v[3]

    @property
    def status(self) -> int:
        """Status bits (:class:`Status`)."""
        return self._v[4]

    @property
    def rx_errors(self) -> int:
        """Frames the device rejected, mod 2**16."""
        return self._v[5]

    @property
    def limits(self) -> int:
        """Limit switches: bit 2i lower, 2i+1 upper travel limit of motor i."""
        return self._v[6]

    @property
    def state(self) -> int:
        """Device state (:class:`DeviceState`)."""
        return self._v[7]

    @property
    def fault(self) -> int:
        """Latched fault code (:class:`Fault`)."""
        return self._v[8]

    @property
    def encoder_counts(self) -> tuple[int, ...]:
        """Encoder counts per motor."""
        return self._v[11 : self._m]

    @property
    def applied_mv(self) -> tuple[int, ...]:
        """Voltages applied per motor, mV."""
        m = self._m
        return self._v[m : m + self._nm]

    @property
    def cell_raw(self) -> tuple[int, ...]:
        """Raw load-cell ADC counts per channel."""
        return self._v[self._m + self._nm :]

    def astuple(self) -> tuple[object, ...]:
        """The twelve fields in layout order (arrays as tuples)."""
        return (*self._v[:9], self.encoder_counts, self.applied_mv, self.cell_raw)

    def __eq__(self, other: object) -> bool:
        return type(other) is Telemetry and self._v == other._v

    def __hash__(self) -> int:
        return hash(self._v)

    def __repr__(self) -> str:
        inner = ", ".join(f"{n}={v!r}" for n, v in zip(TELEMETRY_FIELDS, self.astuple(), strict=True))
        return f"Telemetry({inner})"

    def __reduce__(self) -> tuple[object, ...]:
        return (Telemetry, self.astuple())

    def pack(self) -> bytes:
        v = self._v
        return _tlm_struct(v[9], v[10]).pack(*v)

    @classmethod
    def unpack(cls, payload: bytes) -> Telemetry:
        size = len(payload)
        if size < TELEMETRY_FIXED_SIZE or size > MAX_PAYLOAD_SIZE:
            raise PayloadError("length", f"TELEMETRY payload of {size} bytes")
        nm, nc = payload[24], payload[25]
        if size != telemetry_payload_size(nm, nc):
            raise PayloadError("length", f"TELEMETRY payload of {size} bytes for {nm} motors, {nc} cells")
        if payload[22] > TELEMETRY_MAX_STATE or payload[23] > TELEMETRY_MAX_FAULT:
            raise PayloadError("value", f"TELEMETRY state {payload[22]} / fault {payload[23]} out of range")
        return cls.from_flat(_tlm_struct(nm, nc).unpack(payload))


_object_new = object.__new__
_object_setattr = object.__setattr__


def message_fields(message: object) -> tuple[str, ...]:
    """Field names of any catalogue message, in layout order (empty for the payload-less ones)."""
    if isinstance(message, Telemetry):
        return TELEMETRY_FIELDS
    if dataclasses.is_dataclass(message):
        return tuple(f.name for f in dataclasses.fields(message))
    return ()


# --- 4.11 ACK / 4.12 NAK -------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Ack(_Fixed):
    """A command was accepted: its type and header sequence number (SPEC 4.11)."""

    TYPE: ClassVar[MsgType] = MsgType.ACK
    _S: ClassVar[struct.Struct] = struct.Struct("<BH")
    acked_type: int
    acked_seq: int

    def pack(self) -> bytes:
        return self._S.pack(self.acked_type, self.acked_seq)


@dataclass(frozen=True, slots=True)
class Nak(_Fixed):
    """A frame with a valid CRC was refused, with the reason (SPEC 4.12, 6)."""

    TYPE: ClassVar[MsgType] = MsgType.NAK
    _S: ClassVar[struct.Struct] = struct.Struct("<BHB")
    rejected_type: int
    rejected_seq: int
    code: int

    def pack(self) -> bytes:
        return self._S.pack(self.rejected_type, self.rejected_seq, self.code)


# --- 4.13 EVENT ----------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Event(_Fixed):
    """Something happened on the device: a fault, a state change, a limit (SPEC 4.13)."""

    TYPE: ClassVar[MsgType] = MsgType.EVENT
    _S: ClassVar[struct.Struct] = struct.Struct("<BBBBII")
    code: int
    severity: int
    state: int
    arg: int = 0
    device_time_us: int = 0
    value: int = 0

    def pack(self) -> bytes:
        return self._S.pack(self.code, self.severity, self.state, self.arg, self.device_time_us, self.value)


Message: TypeAlias = (
    Hello | Info | Configure | Enable | Disable | SetVoltages | Stop | Clear | Ping | Pong | Telemetry | Ack | Nak
    | Event
)

MESSAGE_CLASSES: dict[int, type[Message]] = {
    int(c.TYPE): c
    for c in (Hello, Info, Configure, Enable, Disable, SetVoltages, Stop, Clear, Ping, Pong, Telemetry, Ack, Nak, Event)
}
HOST_TO_DEVICE = frozenset(t for t in MESSAGE_CLASSES if t < 0x80)
DEVICE_TO_HOST = frozenset(t for t in MESSAGE_CLASSES if t >= 0x80)


# --- 3.2 / 2 Encoding a message into a frame ------------------------------------
def _payload(message: Message) -> bytes:
    try:
        return message.pack()
    except PayloadError:
        raise
    except (struct.error, ValueError, OverflowError) as exc:
        raise PayloadError("value", f"{type(message).__name__} cannot be packed: {exc}") from exc


def encode(message: Message, seq: int = 0) -> bytes:
    """Encode one message as a complete wire frame, delimiter included.

    Parameters
    ----------
    message
        Any message of the catalogue.
    seq
        Header sequence number (taken modulo 2**16).

    Returns
    -------
    bytes
        ``COBS(header | payload | crc16) | 0x00``.

    Raises
    ------
    PayloadError
        A field does not fit its wire type (``reason == "value"``).
    FramingError
        The frame would exceed ``MAX_RAW_SIZE`` (``reason == "oversize"``).
    """
    return frame(_HEADER.pack(PROTOCOL_MAJOR, message.TYPE, seq & 0xFFFF) + _payload(message))


@dataclass(slots=True)
class Encoder:
    """Encodes messages with this sender's running header sequence number (SPEC 3.2).

    ``seq`` is the number the next frame will carry; it increments by one per
    frame and wraps at 2**16.
    """

    seq: int = 0
    _header: struct.Struct = field(default=_HEADER, repr=False)

    def encode(self, message: Message) -> bytes:
        """Encode ``message`` with the next sequence number (see :func:`encode`)."""
        seq = self.seq & 0xFFFF
        data = frame(self._header.pack(PROTOCOL_MAJOR, message.TYPE, seq) + _payload(message))
        self.seq = (seq + 1) & 0xFFFF
        return data

    def set_voltages(self, telemetry_seq: int, voltages_mv: Sequence[int]) -> bytes:
        """The framed SET_VOLTAGES answering ``telemetry_seq`` (SPEC 4.6), without building a message.

        The host's per-cycle fast path: header and payload in one ``struct`` call, byte-identical
        to ``encode(SetVoltages(telemetry_seq, tuple(voltages_mv)))``.  Raises
        :class:`PayloadError` (reason ``value``) for a voltage outside i16.
        """
        seq = self.seq & 0xFFFF
        try:
            raw = _sv_frame_struct(len(voltages_mv)).pack(
                PROTOCOL_MAJOR, _SET_VOLTAGES_TYPE, seq, telemetry_seq & 0xFFFFFFFF, *voltages_mv
            )
        except struct.error as exc:
            raise PayloadError("value", f"SET_VOLTAGES voltages {list(voltages_mv)} do not fit i16 mV") from exc
        self.seq = (seq + 1) & 0xFFFF
        return frame(raw)

    def telemetry(self, fields: Sequence[int], n_motors: int, n_cells: int) -> bytes:
        """The framed TELEMETRY with these flat fields (SPEC 4.10), without building a message.

        ``fields`` are the payload values in layout order with ``n_motors`` and ``n_cells``
        in their places (``device_time_us, telemetry_seq, applied_seq, turnaround_us, status,
        rx_errors, limits, state, fault, n_motors, n_cells, counts..., applied_mv..., cells...``),
        the device's per-period fast path; byte-identical to encoding the :class:`Telemetry`.
        """
        seq = self.seq & 0xFFFF
        raw = _tlm_frame_struct(n_motors, n_cells).pack(PROTOCOL_MAJOR, _TELEMETRY_TYPE, seq, *fields)
        self.seq = (seq + 1) & 0xFFFF
        return frame(raw)


@functools.lru_cache(maxsize=256)
def _sv_frame_struct(n: int) -> struct.Struct:
    """Header and SET_VOLTAGES payload as one Struct (bounded cache)."""
    return struct.Struct(f"<BBHI{n}h")


@functools.lru_cache(maxsize=256)
def _tlm_frame_struct(n_motors: int, n_cells: int) -> struct.Struct:
    """Header and TELEMETRY payload as one Struct (bounded cache)."""
    return struct.Struct("<BBH" + _tlm_struct(n_motors, n_cells).format[1:])


_SET_VOLTAGES_TYPE = int(MsgType.SET_VOLTAGES)
_TELEMETRY_TYPE = int(MsgType.TELEMETRY)


assert _HEADER.size == HEADER_SIZE
