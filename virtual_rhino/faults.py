"""Fault injection for the virtual Rhino's link (``virtual-rhino --faults K=V,...``).

Keys (all optional, SPEC-agnostic, they model a bad cable or a slow USB stack):

====================== ============================================================
``corrupt=P``          probability that any byte sent either way has one bit flipped
``drop=P``             probability that a frame sent either way is lost whole
``latency_ms=X``       every frame sent either way is delivered ``X`` ms late
``jitter_ms=X``        plus a uniform extra delay in ``[0, X)`` ms (order is kept)
``disconnect_after_s`` every ``T`` s of wall time the pty goes away, and a new one
                       comes back (at the same ``--link`` path) after ``down_s``
``down_s=X``           how long the pty stays away (default 0.5 s)
====================== ============================================================

Byte and frame faults are pure and seeded (:class:`FaultInjector`); the model
applies them (:class:`virtual_rhino.model.DeviceModel` ``faults=``).  Delays and
disconnects are wall-clock effects, applied by the pty server with
:class:`DelayLine` and :attr:`FaultConfig.disconnect_after_s`.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, fields

from protocol.errors import RhinoHilError

__all__ = ["DelayLine", "FaultConfig", "FaultInjector", "FaultSpecError", "parse_faults"]


class FaultSpecError(RhinoHilError, ValueError):
    """A ``--faults`` string that cannot be parsed (names the key and the problem)."""


@dataclass(frozen=True, slots=True)
class FaultConfig:
    """What to break on the link; all zero (the default) means a perfect link.

    Attributes
    ----------
    corrupt
        Per-byte probability of a single bit flip, both directions.
    drop
        Per-frame probability of losing the whole frame, both directions.
    latency_ms
        Fixed one-way delay in milliseconds, both directions.
    jitter_ms
        Extra one-way delay, uniform in ``[0, jitter_ms)`` milliseconds.
    disconnect_after_s
        Wall-clock seconds between disconnects of the pty (None: never).
    down_s
        Seconds the pty stays away at each disconnect.
    """

    corrupt: float = 0.0
    drop: float = 0.0
    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    disconnect_after_s: float | None = None
    down_s: float = 0.5

    @property
    def byte_faults(self) -> bool:
        """Whether any per-byte or per-frame fault is active."""
        return self.corrupt > 0.0 or self.drop > 0.0

    @property
    def delays(self) -> bool:
        """Whether frames are delayed."""
        return self.latency_ms > 0.0 or self.jitter_ms > 0.0


_PROBABILITIES = ("corrupt", "drop")


def parse_faults(text: str | None) -> FaultConfig:
    """Parse ``KEY=VALUE[,KEY=VALUE...]`` into a :class:`FaultConfig`.

    Parameters
    ----------
    text
        The ``--faults`` argument; None or empty gives a perfect link.

    Raises
    ------
    FaultSpecError
        For an unknown key, a value that is not a number, or one out of range.
    """
    if not text:
        return FaultConfig()
    known = {f.name for f in fields(FaultConfig)}
    values: dict[str, float] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep:
            raise FaultSpecError(f"--faults item {item!r} is not KEY=VALUE")
        if key not in known:
            raise FaultSpecError(f"--faults: unknown key {key!r}; known keys: {', '.join(sorted(known))}")
        try:
            value = float(raw)
        except ValueError as exc:
            raise FaultSpecError(f"--faults {key}: {raw!r} is not a number") from exc
        if not math.isfinite(value) or value < 0:
            raise FaultSpecError(f"--faults {key}: {raw!r} must be a finite number >= 0")
        if key in _PROBABILITIES and value > 1:
            raise FaultSpecError(f"--faults {key}: {raw!r} is a probability and must lie in [0, 1]")
        if key == "disconnect_after_s" and value <= 0:
            raise FaultSpecError("--faults disconnect_after_s must be > 0")
        values[key] = value
    return FaultConfig(**values)


class _Channel:
    """Byte and frame faults for one direction, with its own random stream."""

    __slots__ = ("_buf", "_corrupt", "_drop", "_log1mp", "_next", "_rng", "bytes_corrupted", "frames_dropped")

    def __init__(self, corrupt: float, drop: float, rng: random.Random) -> None:
        self._corrupt = corrupt
        self._drop = drop
        self._rng = rng
        self._buf = b""
        self._log1mp = math.log1p(-corrupt) if 0.0 < corrupt < 1.0 else 0.0
        self._next = self._gap() if corrupt > 0 else 0
        self.bytes_corrupted = 0
        self.frames_dropped = 0

    def _gap(self) -> int:
        """Bytes to leave intact before the next flip (geometric distribution)."""
        if self._corrupt >= 1.0:
            return 0
        return int(math.log(1.0 - self._rng.random()) / self._log1mp)

    def apply(self, data: bytes) -> bytes:
        if self._drop > 0.0:
            data = self._drop_frames(data)
        if self._corrupt > 0.0 and data:
            data = self._flip(data)
        return data

    def _drop_frames(self, data: bytes) -> bytes:
        buf = self._buf + data
        if 0 not in data:
            self._buf = buf
            return b""
        parts = buf.split(b"\x00")
        self._buf = parts.pop()
        rng, p = self._rng, self._drop
        kept = []
        for body in parts:
            if rng.random() < p:
                self.frames_dropped += 1
            else:
                kept.append(body)
        return b"".join(b + b"\x00" for b in kept)

    def _flip(self, data: bytes) -> bytes:
        i = self._next
        n = len(data)
        if i >= n:
            self._next = i - n
            return data
        out = bytearray(data)
        rng = self._rng
        while i < n:
            out[i] ^= 1 << rng.randrange(8)
            self.bytes_corrupted += 1
            i += 1 + self._gap()
        self._next = i - n
        return bytes(out)


class FaultInjector:
    """Seeded byte and frame faults of a :class:`FaultConfig`, both directions.

    Parameters
    ----------
    config
        What to break.
    seed
        Seed of the random streams (one per direction, plus one for delays), so
        a run is reproducible for a given seed and byte stream.
    """

    def __init__(self, config: FaultConfig, seed: int = 0) -> None:
        self.config = config
        self._rx = _Channel(config.corrupt, config.drop, random.Random(f"rx:{seed}"))
        self._tx = _Channel(config.corrupt, config.drop, random.Random(f"tx:{seed}"))
        self._delay_rng = random.Random(f"delay:{seed}")

    def inbound(self, data: bytes) -> bytes:
        """Bytes from the host as the device receives them after the faults."""
        return self._rx.apply(data)

    def outbound(self, data: bytes) -> bytes:
        """Bytes from the device as the host receives them after the faults."""
        return self._tx.apply(data)

    def delay_s(self) -> float:
        """One-way delay in seconds for the next chunk: latency plus uniform jitter."""
        c = self.config
        extra = c.jitter_ms * self._delay_rng.random() if c.jitter_ms > 0 else 0.0
        return (c.latency_ms + extra) * 1e-3

    @property
    def counts(self) -> dict[str, int]:
        """Faults injected so far, by kind and direction."""
        return {
            "rx_bytes_corrupted": self._rx.bytes_corrupted,
            "rx_frames_dropped": self._rx.frames_dropped,
            "tx_bytes_corrupted": self._tx.bytes_corrupted,
            "tx_frames_dropped": self._tx.frames_dropped,
        }


class DelayLine:
    """FIFO of byte chunks released at a given time; never reorders (a serial line does not)."""

    __slots__ = ("_last", "_q")

    def __init__(self) -> None:
        self._q: deque[tuple[float, bytes]] = deque()
        self._last = -math.inf

    def push(self, data: bytes, release_s: float) -> None:
        """Queue ``data`` for release at ``release_s`` (or after the chunk before it)."""
        if data:
            self._last = max(self._last, release_s)
            self._q.append((self._last, data))

    def pop_due(self, now_s: float) -> bytes:
        """All bytes whose release time is at or before ``now_s``."""
        out = []
        q = self._q
        while q and q[0][0] <= now_s:
            out.append(q.popleft()[1])
        return b"".join(out)

    def next_release_s(self) -> float | None:
        """Release time of the oldest queued chunk, or None when empty."""
        return self._q[0][0] if self._q else None

    def clear(self) -> None:
        """Forget everything queued (the link went away)."""
        self._q.clear()

    def __len__(self) -> int:
        return len(self._q)
