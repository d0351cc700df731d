"""One protocol conversation with a device over a :class:`~rhino_hil.link.transport.Transport`.

:class:`Session` speaks the host side of ``protocol/SPEC.md``: HELLO/INFO with
a version check, CONFIGURE, ENABLE, DISABLE, STOP, CLEAR, PING, the stream of
TELEMETRY (device time unwrapped across the u32 wrap) and SET_VOLTAGES (volts
converted to millivolt integers clamped to the device's limit).  It keeps the
link statistics of :class:`LinkStats`.

The blocking calls (``handshake``, ``configure``, ``enable`` ...) read the line
while they wait and queue the TELEMETRY and EVENTs that arrive meanwhile.  The
loop process uses the non-blocking :meth:`Session.send` and picks answers up
from :attr:`Session.replies` instead, so it never stops answering telemetry.
"""

from __future__ import annotations

import math
import time
from array import array
from collections import deque
from collections.abc import Sequence
from itertools import repeat
from operator import mul
from types import TracebackType
from typing import Any, NamedTuple

import numpy as np

from protocol import (
    PROTOCOL_MAJOR,
    Ack,
    Clear,
    Configure,
    Decoder,
    Disable,
    Enable,
    Encoder,
    Event,
    Hello,
    Info,
    Message,
    MsgType,
    Nak,
    NakCode,
    Ping,
    Pong,
    Status,
    Stop,
    Telemetry,
    watchdog_range_ms,
)
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import HandshakeError, LinkLostError, NakError, VersionMismatchError
from rhino_hil.link.transport import Transport

__all__ = [
    "LINK_LOSS_MIN_S",
    "LINK_LOSS_PERIODS",
    "LinkStats",
    "PingResult",
    "SampleRing",
    "Session",
    "TelemetrySample",
    "link_timeout_s",
]

LINK_LOSS_MIN_S = 0.020
"""SPEC 6.4: 20 ms without a valid TELEMETRY (or 5 periods, whichever is longer) is a lost link."""
LINK_LOSS_PERIODS = 5
"""SPEC 6.4: the link-loss timeout in telemetry periods."""
REPLY_TIMEOUT_S = 0.5
"""How long a blocking request waits for its ACK or NAK."""
_READ_CHUNK = 4096
_ENABLED = 2  # DeviceState.ENABLED, as the raw byte TELEMETRY carries
_CMD_LATE = int(Status.CMD_LATE)
_SV_TYPE = int(MsgType.SET_VOLTAGES)


def link_timeout_s(rate_hz: float) -> float:
    """The SPEC 6.4 link-loss timeout in seconds for a telemetry rate in Hz."""
    return max(LINK_LOSS_MIN_S, LINK_LOSS_PERIODS / rate_hz)


class TelemetrySample(NamedTuple):
    """A checked TELEMETRY with its unwrapped device time and host arrival time."""

    telemetry: Telemetry
    t_s: float
    """Device time in seconds, unwrapped (monotonic across the u32 wrap; restarts at a new handshake)."""
    received_s: float
    """Host ``time.monotonic()`` when the bytes were read."""


class PingResult(NamedTuple):
    """Answer to :meth:`Session.ping`."""

    rtt_s: float
    device_time_us: int


class SampleRing:
    """The last ``capacity`` float samples, preallocated (no allocation per sample)."""

    __slots__ = ("_buf", "_cap", "_i", "count")

    def __init__(self, capacity: int) -> None:
        self._cap = capacity
        self._buf = array("d", bytes(8 * capacity))
        self._i = 0
        self.count = 0
        """Samples added since the last clear (may exceed the capacity)."""

    def add(self, value: float) -> None:
        """Store one sample, forgetting the oldest when full."""
        i = self._i
        self._buf[i] = value
        self._i = i + 1 if i + 1 < self._cap else 0
        self.count += 1

    def values(self) -> np.ndarray:
        """The retained samples (oldest order not guaranteed)."""
        n = min(self.count, self._cap)
        return np.frombuffer(self._buf, dtype=float, count=n).copy()

    def clear(self) -> None:
        """Forget every sample."""
        self._i = 0
        self.count = 0

    def summary(self) -> dict[str, float]:
        """``n``, ``p50``, ``p99`` and ``max`` of the retained samples (NaN when empty)."""
        v = self.values()
        if not len(v):
            return {"n": 0, "p50": math.nan, "p99": math.nan, "max": math.nan}
        p50, p99 = np.percentile(v, [50.0, 99.0])
        return {"n": len(v), "p50": float(p50), "p99": float(p99), "max": float(v.max())}


class LinkStats:
    """Counters of one host-device link (kept across reconnections; :meth:`reset` clears them).

    ``late`` counts TELEMETRY in ENABLED carrying CMD_LATE (the device saw no
    answer to the previous one in time); ``missed`` counts telemetry sequence
    numbers that never arrived; ``skipped`` those the host read but did not answer
    because a newer one was already queued.  ``rtt_us`` is host-side: from writing
    the SET_VOLTAGES answering seq n to reading the first TELEMETRY whose
    ``applied_seq`` is n.  ``turnaround_us`` is the device's own measurement.
    """

    def __init__(self, capacity: int = 1 << 15) -> None:
        self.rtt_us = SampleRing(capacity)
        self.turnaround_us = SampleRing(capacity)
        self.naks: dict[str, int] = {}
        self.reset()

    def reset(self) -> None:
        """Zero every counter and forget every sample."""
        self.telemetry = 0
        self.commands = 0
        self.enabled_cycles = 0
        self.late = 0
        self.missed = 0
        self.skipped = 0
        self.clamped_commands = 0
        self.nan_commands = 0
        self.device_events = 0
        self.first_rx_s = 0.0
        self.last_rx_s = 0.0
        self.first_cmd_s = 0.0
        self.last_cmd_s = 0.0
        self.rtt_us.clear()
        self.turnaround_us.clear()
        self.naks.clear()

    def as_dict(self, decoder: Decoder, now_s: float) -> dict[str, Any]:
        """A picklable, JSON-ready summary (rates in Hz, times in microseconds or seconds)."""
        span = self.last_rx_s - self.first_rx_s
        cspan = self.last_cmd_s - self.first_cmd_s
        return {
            "telemetry": self.telemetry,
            "commands": self.commands,
            "enabled_cycles": self.enabled_cycles,
            "late": self.late,
            "late_fraction": self.late / self.enabled_cycles if self.enabled_cycles else 0.0,
            "missed": self.missed,
            "skipped": self.skipped,
            "clamped_commands": self.clamped_commands,
            "nan_commands": self.nan_commands,
            "telemetry_rate_hz": (self.telemetry - 1) / span if span > 0 else 0.0,
            "command_rate_hz": (self.commands - 1) / cspan if cspan > 0 else 0.0,
            "rtt_us": self.rtt_us.summary(),
            "turnaround_us": self.turnaround_us.summary(),
            "rejected": dict(decoder.rejected),
            "rejected_total": decoder.rejected_total,
            "lost_frames": decoder.lost,
            "naks": dict(self.naks),
            "device_events": self.device_events,
            "heartbeat_age_s": now_s - self.last_rx_s if self.last_rx_s else math.inf,
        }


class Session:
    """The host side of the protocol over one transport; closes the transport on close.

    Parameters
    ----------
    transport
        An open transport (the session owns it from now on).
    stats_capacity
        Samples kept for the RTT and turnaround percentiles.
    """

    def __init__(self, transport: Transport, *, stats_capacity: int = 1 << 15) -> None:
        self.transport = transport
        self.device: DeviceDescription | None = None
        """What INFO said; None before :meth:`handshake`."""
        self.info: Info | None = None
        self.rate_hz = 0
        """Telemetry rate in Hz: the highest in INFO after HELLO (SPEC 5.2), then what CONFIGURE set."""
        self.watchdog_ms = 0
        self.stats = LinkStats(stats_capacity)
        self.replies: dict[int, Ack | Nak] = {}
        """ACK/NAK answers to our frames by their header sequence number (SET_VOLTAGES NAKs are only counted)."""
        self.events: deque[Event] = deque(maxlen=256)
        """Device EVENTs not yet taken."""
        self.last_rx_s = 0.0
        """Host time of the last valid TELEMETRY."""
        self.last_tx_s = 0.0
        """Host time of the last frame written to the device (the keep-alive of SPEC 5.2 runs from it)."""
        self._enc = Encoder()
        self._dec = Decoder(accept="host")
        self._tlm: deque[TelemetrySample] = deque(maxlen=256)
        self._pongs: dict[int, tuple[Pong, float]] = {}
        self._sent_seq = [-1] * 256
        self._sent_s = [0.0] * 256
        self._limit_mv = 0
        self._n_motors = 0
        self._closed = False
        self._info_arrived = False
        self._wrap_s = 0.0
        self._last_dev_us = -1
        self._last_tlm_seq = 0
        self._last_applied = 0

    # ------------------------------------------------------------------ plumbing
    def _reset_stream(self) -> None:
        self._tlm.clear()
        self.replies.clear()
        self._pongs.clear()
        self._wrap_s = 0.0
        self._last_dev_us = -1
        self._last_tlm_seq = 0
        self._last_applied = 0
        self._dec.reset_sequence()
        self._dec.expect_counts(None)  # SPEC 6.7: until the INFO of this session says otherwise

    @property
    def decoder(self) -> Decoder:
        """The receiver; ``decoder.rejected`` counts rejected frames by reason."""
        return self._dec

    @property
    def link_timeout_s(self) -> float:
        """SPEC 6.4 link-loss timeout for the current rate, in seconds."""
        return link_timeout_s(self.rate_hz) if self.rate_hz else LINK_LOSS_MIN_S

    def send(self, message: Message) -> int:
        """Write one message now; return the header sequence number it carried."""
        seq = self._enc.seq
        self.transport.write(self._enc.encode(message))
        self.last_tx_s = time.monotonic()
        return seq

    def _pump(self, timeout_s: float) -> bool:
        """Read once (waiting up to ``timeout_s``) and file what arrived; True if bytes came."""
        data = self.transport.read(_READ_CHUNK, timeout_s)
        if not data:
            return False
        self._ingest(data, time.monotonic())
        return True

    def _ingest(self, data: bytes, rx_s: float) -> None:
        st = self.stats
        for _seq, msg in self._dec.feed_with_seq(data):
            if type(msg) is Telemetry:
                us = msg.device_time_us
                if us < self._last_dev_us - 0x80000000:
                    self._wrap_s += 4294.967296
                self._last_dev_us = us
                self._tlm.append(TelemetrySample(msg, self._wrap_s + us * 1e-6, rx_s))
                self.last_rx_s = rx_s
                st.telemetry += 1
                if not st.first_rx_s:
                    st.first_rx_s = rx_s
                st.last_rx_s = rx_s
                tseq = msg.telemetry_seq
                last = self._last_tlm_seq
                if last and tseq > last + 1:
                    st.missed += tseq - last - 1
                self._last_tlm_seq = tseq
                if msg.state == _ENABLED:
                    st.enabled_cycles += 1
                    if msg.status & _CMD_LATE:
                        st.late += 1
                applied = msg.applied_seq
                if applied != self._last_applied:
                    self._last_applied = applied
                    if applied:
                        st.turnaround_us.add(msg.turnaround_us)
                        i = applied & 255
                        if self._sent_seq[i] == applied:
                            st.rtt_us.add((rx_s - self._sent_s[i]) * 1e6)
            elif type(msg) is Ack:
                self._file_reply(msg.acked_seq, msg)
            elif type(msg) is Nak:
                name = NakCode(msg.code).name if msg.code in NakCode._value2member_map_ else str(msg.code)
                st.naks[name] = st.naks.get(name, 0) + 1
                if msg.rejected_type != _SV_TYPE:
                    self._file_reply(msg.rejected_seq, msg)
            elif type(msg) is Event:
                st.device_events += 1
                self.events.append(msg)
            elif type(msg) is Info:
                self.info = msg
                self._info_arrived = True
            elif type(msg) is Pong:
                self._pongs[msg.token] = (msg, rx_s)

    def _file_reply(self, seq: int, msg: Ack | Nak) -> None:
        replies = self.replies
        replies[seq] = msg
        if len(replies) > 64:
            del replies[next(iter(replies))]

    def request(self, message: Message, timeout_s: float = REPLY_TIMEOUT_S) -> Ack:
        """Send a command and wait for its ACK.

        Raises
        ------
        NakError
            The device refused it (``code`` is the :class:`protocol.NakCode`).
        LinkLostError
            No answer within ``timeout_s`` seconds.
        """
        seq = self.send(message)
        name = MsgType(message.TYPE).name
        deadline = time.monotonic() + timeout_s
        while True:
            reply = self.replies.pop(seq, None)
            if isinstance(reply, Nak):
                code = NakCode(reply.code).name if reply.code in NakCode._value2member_map_ else str(reply.code)
                raise NakError(f"device refused {name}: NAK {code}", reply.code)
            if reply is not None:
                return reply
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkLostError(f"no ACK or NAK for {name} within {timeout_s:.3g} s")
            self._pump(remaining)

    # ------------------------------------------------------------------ protocol
    def handshake(self, timeout_s: float = REPLY_TIMEOUT_S, attempts: int = 3) -> DeviceDescription:
        """Say HELLO until INFO arrives, check the version and parse INFO.

        Parameters
        ----------
        timeout_s
            Wait per attempt, in seconds.
        attempts
            HELLOs sent before giving up.

        Raises
        ------
        VersionMismatchError
            The device answered NAK BAD_VERSION, reported another major version
            in INFO, or sent only frames with another version byte.
        HandshakeError
            No INFO at all, or an INFO without motors.
        """
        self._reset_stream()
        version_rejects = self._dec.rejected["version"]
        range_rejects = self._dec.rejected["range"]
        self.transport.write(b"\x00")  # SPEC 2.4: terminate any partial frame in the device's buffer
        info: Info | None = None
        for _ in range(attempts):
            self._info_arrived = False
            seq = self.send(Hello())
            deadline = time.monotonic() + timeout_s
            while not self._info_arrived:
                reply = self.replies.pop(seq, None)
                if isinstance(reply, Nak):
                    if reply.code == NakCode.BAD_VERSION:
                        raise VersionMismatchError(
                            f"{self.transport.url}: device refused protocol {PROTOCOL_MAJOR}.x (NAK BAD_VERSION); "
                            "host and device firmware speak different protocol major versions"
                        )
                    raise HandshakeError(f"{self.transport.url}: device refused HELLO with NAK code {reply.code}")
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._pump(remaining)
            if self._info_arrived:
                info = self.info
                break
        if info is None:
            if self._dec.rejected["version"] > version_rejects:
                raise VersionMismatchError(
                    f"{self.transport.url}: device answers in frames whose version byte is not {PROTOCOL_MAJOR}"
                )
            if self._dec.rejected["range"] > range_rejects:  # SPEC 6.7: an INFO that decodes but makes no sense
                raise HandshakeError(f"{self.transport.url}: refused the device's {self._dec.last_problem}")
            raise HandshakeError(f"{self.transport.url}: no INFO after {attempts} HELLO ({timeout_s:.3g} s each)")
        if info.proto_major != PROTOCOL_MAJOR:
            raise VersionMismatchError(
                f"{self.transport.url}: device speaks protocol {info.proto_major}.{info.proto_minor}, "
                f"this host speaks {PROTOCOL_MAJOR}.x"
            )
        if not info.motors or not info.rates_hz or info.voltage_limit_mv <= 0:
            raise HandshakeError(f"{self.transport.url}: INFO without motors, rates or voltage limit: {info}")
        self.device = DeviceDescription.from_info(info)
        self._dec.expect_counts(len(info.motors), len(info.cells))  # SPEC 6.7: other TELEMETRY layouts are dropped
        self._limit_mv = self.device.voltage_limit_mv  # INFO can lower the host's motor rating, never raise it
        self._n_motors = len(info.motors)
        self.rate_hz = max(info.rates_hz)
        self.watchdog_ms = info.watchdog_default_ms
        return self.device

    def configure(self, rate_hz: int, watchdog_ms: int | None = None) -> None:
        """Set the telemetry rate (Hz) and the watchdog timeout (ms); device must be DISABLED.

        ``watchdog_ms`` defaults to the device's default, brought into SPEC 4.3's range
        ``[max(5, 2 * 1000 / rate_hz), 2000]``; an explicit value outside it is a ValueError.
        """
        device = self._need_device()
        if rate_hz not in device.rates_hz:
            raise ValueError(f"{rate_hz} Hz is not a rate this device offers ({device.rates_hz})")
        low_ms, high_ms = watchdog_range_ms(rate_hz)
        if watchdog_ms is None:  # the device's default, brought into SPEC 4.3's range (INFO may say 65535)
            watchdog_ms = min(high_ms, max(low_ms, device.watchdog_default_ms))
        elif not low_ms <= watchdog_ms <= high_ms:
            raise ValueError(f"watchdog {watchdog_ms} ms is outside SPEC 4.3 [{low_ms}, {high_ms}] ms at {rate_hz} Hz")
        self.request(Configure(rate_hz, watchdog_ms))
        self.rate_hz = rate_hz
        self.watchdog_ms = watchdog_ms

    def enable(self) -> None:
        """DISABLED -> ENABLED (outputs start at zero; the watchdog is armed)."""
        self.request(Enable())

    def disable(self) -> None:
        """ENABLED -> DISABLED with outputs zero."""
        self.request(Disable())

    def stop(self) -> None:
        """Latching stop from any state; only :meth:`clear` leaves it."""
        self.request(Stop())

    def clear(self) -> None:
        """STOPPED or FAULTED -> DISABLED; ENABLE is needed again afterwards."""
        self.request(Clear())

    def ping(self, timeout_s: float = REPLY_TIMEOUT_S) -> PingResult:
        """Round trip of a PING, in seconds, with the device's clock."""
        token = int(time.monotonic_ns() & 0xFFFFFFFF)
        t0 = time.monotonic()
        self.send(Ping(token))
        deadline = t0 + timeout_s
        while token not in self._pongs:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkLostError(f"no PONG within {timeout_s:.3g} s")
            self._pump(remaining)
        pong, rx_s = self._pongs.pop(token)
        return PingResult(rx_s - t0, pong.device_time_us)

    def read_telemetry(self, timeout_s: float = REPLY_TIMEOUT_S, *, latest: bool = False) -> TelemetrySample | None:
        """The next TELEMETRY, waiting up to ``timeout_s`` seconds; None on timeout.

        With ``latest`` the newest queued sample is returned and older ones are
        dropped (counted in ``stats.skipped``): a late host answers only the
        telemetry that is still current.
        """
        q = self._tlm
        if not q:
            deadline = time.monotonic() + timeout_s
            while True:
                self._pump(timeout_s)
                if q:
                    break
                timeout_s = deadline - time.monotonic()
                if timeout_s <= 0:
                    return None
        if latest:
            n = len(q)
            if n > 1:
                self.stats.skipped += n - 1
                sample = q.pop()
                q.clear()
                return sample
        return q.popleft()

    def send_voltages(self, telemetry_seq: int, volts: Sequence[float] | np.ndarray) -> int:
        """Answer TELEMETRY ``telemetry_seq`` with motor voltages in volts.

        Values are rounded to millivolts and clamped to ``+-voltage_limit_mv``
        (counted in ``stats.clamped_commands``); a NaN is sent as 0 V and counted
        in ``stats.nan_commands``.  Returns the header sequence number.
        """
        if not self._n_motors:
            raise HandshakeError("send_voltages before handshake")
        vals = volts.tolist() if isinstance(volts, np.ndarray) else volts
        lim = self._limit_mv
        clamped = bad = False
        xs = list(map(mul, vals, repeat(1000.0)))  # v * 1000.0 each
        if xs and max(xs) <= lim and min(xs) >= -lim and (total := sum(xs)) == total:
            mv = list(map(round, xs))  # the common case, all finite and inside the limit: what the loop below does
        else:  # (max and min may skip a NaN; the sum does not)
            mv = [0] * len(xs)
            for i, x in enumerate(xs):
                if x > lim:
                    mv[i] = lim
                    clamped = True
                elif x < -lim:
                    mv[i] = -lim
                    clamped = True
                elif x == x:
                    mv[i] = round(x)
                else:
                    bad = True
        if len(mv) != self._n_motors:
            raise ValueError(f"{len(mv)} voltages for a device with {self._n_motors} motors")
        enc = self._enc
        hseq = enc.seq
        self.transport.write(enc.set_voltages(telemetry_seq, mv))
        now = time.monotonic()
        self.last_tx_s = now
        i = telemetry_seq & 255
        self._sent_seq[i] = telemetry_seq
        self._sent_s[i] = now
        st = self.stats
        st.commands += 1
        if not st.first_cmd_s:
            st.first_cmd_s = now
        st.last_cmd_s = now
        if clamped:
            st.clamped_commands += 1
        if bad:
            st.nan_commands += 1
        return hseq

    def statistics(self) -> dict[str, Any]:
        """The link statistics as a picklable dict (see :class:`LinkStats`)."""
        out = self.stats.as_dict(self._dec, time.monotonic())
        out["rate_hz_configured"] = self.rate_hz
        return out

    def reset_statistics(self) -> None:
        """Zero the counters of :attr:`stats` and the decoder's reject counts."""
        self.stats.reset()
        for key in self._dec.rejected:
            self._dec.rejected[key] = 0

    def _need_device(self) -> DeviceDescription:
        if self.device is None:
            raise HandshakeError("no handshake yet")
        return self.device

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Close the transport (idempotent)."""
        if not self._closed:
            self._closed = True
            self.transport.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
