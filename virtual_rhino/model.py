"""The interface board of the virtual Rhino as a pure state machine: :class:`DeviceModel`.

It implements the device side of ``protocol/SPEC.md``: bytes in with
:meth:`DeviceModel.receive`, time advanced by the caller with
:meth:`DeviceModel.advance`, bytes out with :meth:`DeviceModel.take_output`.  It
does no I/O and reads no clock: ``now_us`` is the caller's monotonic clock in
microseconds (the pty server passes ``time.monotonic_ns() // 1000``, tests pass
whatever they like), so every behaviour is reproducible.

Two clocks:

- *real-time* mode: device time is ``now_us`` minus the boot time; a period
  tick (physics, watchdog, TELEMETRY) is due at every absolute deadline
  ``k * period_us``, so pacing never drifts however late the caller wakes.
- *lockstep* mode (SPEC 5.5): device time advances one period for each
  SET_VOLTAGES answering the latest TELEMETRY, which is then followed by the
  next TELEMETRY.  ``now_us`` only drives the two wall-clock rules (re-send of
  the latest TELEMETRY after 200 ms of silence, pause after 1 s), so equal host
  bytes give equal device bytes.

The physics (a :class:`PlantLike`) is stepped with the applied voltages held between commands and ticks.
"""

from __future__ import annotations

import struct
from collections import deque
from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol

from protocol import (
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    CellInfo,
    Decoder,
    DeviceKind,
    DeviceState,
    Encoder,
    EventCode,
    Fault,
    Info,
    InfoFlags,
    MotorInfo,
    MsgType,
    NakCode,
    Severity,
    Status,
)
from protocol import messages as m
from protocol.framing import frame as _frame
from protocol.stale import at_or_after, next_telemetry_seq

from . import __version__
from .faults import FaultInjector
from .physics.constants import VOLTAGE_LIMIT_V
from .violations import RATE_VIOLATION_FACTOR, CrcBlindFilter, check_violation

__all__ = [
    "DEFAULT_WATCHDOG_MS",
    "DEVICE_REASONS",
    "IDLE_BATCH_US",
    "RATES_HZ",
    "RESEND_AFTER_US",
    "SILENCE_PAUSE_US",
    "VOLTAGE_LIMIT_MV",
    "DeviceModel",
    "PlantLike",
    "RecordRow",
]

RATES_HZ: tuple[int, ...] = (100, 200, 250, 500, 1000)
"""Telemetry rates the virtual board offers in INFO (SPEC 4.2); the default is the highest (5.2)."""
DEFAULT_WATCHDOG_MS = 50
"""Watchdog timeout until CONFIGURE changes it (INFO ``watchdog_default_ms``)."""
VOLTAGE_LIMIT_MV = round(VOLTAGE_LIMIT_V * 1000)
"""Largest applied magnitude (INFO ``voltage_limit_mv``): the motors' drive saturation, 12 V."""
SILENCE_PAUSE_US = 1_000_000
"""Streaming stops after this long without a valid frame (SPEC 5.2)."""
RESEND_AFTER_US = 200_000
"""A lockstep device re-sends the latest TELEMETRY after this much wall-clock silence (SPEC 5.5)."""
IDLE_BATCH_US = 50_000
"""Real time, not streaming and not ENABLED: ticks (physics, events into the void) run in batches this long."""
_MAX_CATCH_UP_US = 10_000_000
"""A real-time caller more than this late (process suspended) skips ticks instead of replaying them."""

_NAK_FOR_REJECT = {"version": NakCode.BAD_VERSION, "unknown": NakCode.UNKNOWN_TYPE,
                   "direction": NakCode.UNKNOWN_TYPE, "length": NakCode.BAD_LENGTH}  # fmt: skip
DEVICE_REASONS = ("version", "length", "bad_state", "bad_value", "stale_command", "throttled")
"""SPEC 6.6 (1.1): reasons under which the device itself (after the decoder) refuses a frame it decoded."""
_REASON_FOR_NAK = {NakCode.BAD_VERSION: "version", NakCode.BAD_LENGTH: "length", NakCode.BAD_STATE: "bad_state",
                   NakCode.BAD_VALUE: "bad_value", NakCode.STALE: "stale_command"}  # fmt: skip
_SV = int(MsgType.SET_VOLTAGES)
# Enum members as module constants: ``DeviceState.ENABLED`` costs ~0.4 us a lookup on 3.11 (1 kHz path).
_DISABLED, _ENABLED, _STOPPED, _FAULTED = (
    DeviceState.DISABLED,
    DeviceState.ENABLED,
    DeviceState.STOPPED,
    DeviceState.FAULTED,
)
# Status bits as plain ints: IntFlag arithmetic costs microseconds in the 1 kHz path.
_ST_ENABLED, _ST_STOP_LATCHED, _ST_FAULT_LATCHED, _ST_CMD_LATE, _ST_CLAMPED, _ST_LIMIT_ACTIVE, _ST_CELL_SATURATED = (
    int(Status[n])
    for n in ("ENABLED", "STOP_LATCHED", "FAULT_LATCHED", "CMD_LATE", "CLAMPED", "LIMIT_ACTIVE", "CELL_SATURATED")
)
_TLM_HEAD = struct.Struct("<BBHIIIIHHHBBBB")


class PlantLike(Protocol):
    """What the model needs of the physics (DESIGN.md section 2, ``virtual_rhino.physics.Plant``)."""

    def step(self, volts: Sequence[float], dt_s: float) -> None:
        """Advance ``dt_s`` seconds with ``volts`` (V, a tuple; DESIGN says ndarray, the Plant takes both) held."""

    def encoder_counts(self) -> tuple[int, ...]:
        """Integer encoder counts per motor."""

    def cell_raw(self) -> tuple[int, ...]:
        """Raw i16 load-cell ADC counts per channel."""

    def cell_saturated_bits(self) -> int:
        """Bit ``i`` set where channel ``i`` clipped in the latest :meth:`cell_raw` (not in DESIGN §2 yet)."""

    def limit_bits(self) -> int:
        """Bit ``2i`` = motor ``i`` at its lower travel limit, bit ``2i+1`` at its upper."""

    def motor_table(self) -> Sequence[MotorInfo]:
        """Motors as INFO reports them."""

    def cell_table(self) -> Sequence[CellInfo]:
        """Load-cell channels as INFO reports them."""


class RecordRow(NamedTuple):
    """What the board drove during one period, for the outputs-zero checks (issue 9)."""

    device_time_us: int
    state: int
    fault: int
    applied_mv: tuple[int, ...]


class DeviceModel:
    """The board logic of SPEC.md around a plant; pure, driven by the caller's clock.

    Parameters
    ----------
    plant
        The physics, stepped by the model.
    lockstep
        SPEC 5.5 lockstep instead of real-time pacing.
    rate_hz
        Initial telemetry rate (one of :data:`RATES_HZ`; default the highest).
    watchdog_ms
        Initial watchdog timeout in milliseconds.
    seed
        Used for the serial number and the fault streams.
    faults
        Byte and frame faults applied to everything received and sent.
    violation
        Name of a :mod:`virtual_rhino.violations` rule to break, or None.
    record_len
        Periods kept in :attr:`record` (the oldest are forgotten).
    record_sink
        Called with every :class:`RecordRow` as it is made (``--record FILE``).
    """

    def __init__(
        self,
        plant: PlantLike,
        *,
        lockstep: bool = False,
        rate_hz: int | None = None,
        watchdog_ms: int = DEFAULT_WATCHDOG_MS,
        seed: int = 0,
        faults: FaultInjector | None = None,
        violation: str | None = None,
        record_len: int = 60_000,
        record_sink: Callable[[RecordRow], None] | None = None,
    ) -> None:
        rate = RATES_HZ[-1] if rate_hz is None else int(rate_hz)
        if rate not in RATES_HZ:
            raise ValueError(f"telemetry rate {rate} Hz is not one of {RATES_HZ}")
        self.plant = plant
        self.lockstep = lockstep
        self.violation = check_violation(violation)
        self.faults = faults if faults is not None and faults.config.byte_faults else None
        motors = tuple(plant.motor_table())
        cells = tuple(plant.cell_table())
        self.n_motors = len(motors)
        self.n_cells = len(cells)
        self.info = Info(
            proto_major=PROTOCOL_MAJOR,
            proto_minor=PROTOCOL_MINOR,
            device_kind=int(DeviceKind.VIRTUAL),
            flags=int(InfoFlags.LOCKSTEP if lockstep else InfoFlags.NONE),
            firmware=_firmware_version(),
            serial=f"VR1-{seed % 100_000_000:08d}",
            voltage_limit_mv=VOLTAGE_LIMIT_MV,
            watchdog_default_ms=watchdog_ms,  # INFO says the timeout the board starts with
            rates_hz=RATES_HZ,
            motors=motors,
            cells=cells,
        )
        self._status_base = int(Status.LOCKSTEP) if lockstep else 0
        self._tlm = struct.Struct(_TLM_HEAD.format + f"{self.n_motors}i{self.n_motors}h{self.n_cells}h")
        self._dec = Decoder(accept="device")
        self._enc = Encoder()
        self._crc_blind = CrcBlindFilter() if self.violation == "crc" else None
        self._out: list[bytes] = []
        self.record: deque[RecordRow] = deque(maxlen=record_len)
        """The most recent periods: time, state, fault and the voltages actually driven."""
        self._record_sink = record_sink

        self.state = DeviceState.POWER_UP
        self.fault = Fault.NONE
        self._booted = self._hello_seen = self._prev_tlm_enabled = self._clamped = False
        self._t0_us = self._dev_us = 0  # boot time on the caller's clock; lockstep device time
        self.rate_hz = rate
        """Configured telemetry rate, Hz."""
        self.period_us = self._period_for(rate)
        """Telemetry period in device microseconds (``1e6 / rate_hz`` unless ``--violate rate``)."""
        self._watchdog_us = int(watchdog_ms) * 1000
        self._next_tick_us = self._last_tick_us = self._plant_us = 0  # device time
        self._last_rx_us = self._last_tlm_wall_us = 0  # caller time
        self._tlm_seq = self._applied_seq = self._turnaround_us = self._last_feed_us = 0
        self._unsent_tlm: list[int] = []  # TELEMETRY seqs produced but not yet taken by take_output()
        self._own_rejects = self._limits = self._sat_mask = 0
        self.refused: dict[str, int] = dict.fromkeys(DEVICE_REASONS, 0)
        """Frames the device decoded and refused, by the reasons of SPEC 6.6 (they count in ``rx_errors``)."""
        self._enable_anchor = 1  # SPEC 4.6: the first telemetry_seq a command may answer since ENABLE
        self._bad_state_nak_seq = -1
        self._last_tlm_raw = b""
        self._sent_at = [(-1, 0)] * 256  # (telemetry_seq, device time sent) by seq mod 256
        self._cmd_mv: tuple[int, ...] = (0,) * self.n_motors
        self._eff_mv: tuple[int, ...] = self._cmd_mv
        self._volts: tuple[float, ...] = (0.0,) * self.n_motors

    # ------------------------------------------------------------------ public
    @property
    def telemetry_seq(self) -> int:
        """``telemetry_seq`` of the latest TELEMETRY sent (0 before the first)."""
        return self._tlm_seq

    @property
    def applied_mv(self) -> tuple[int, ...]:
        """Voltages driven now, in millivolts (after clamp and the limit rule)."""
        return self._eff_mv

    @property
    def rx_errors(self) -> int:
        """Frames rejected for any reason, as TELEMETRY reports it (mod 2**16)."""
        return (self._dec.rejected_total + self._own_rejects) & 0xFFFF

    @property
    def decoder(self) -> Decoder:
        """The receiver (reject counts by reason)."""
        return self._dec

    def receive(self, data: bytes, now_us: int) -> None:
        """Consume bytes from the host at the caller's time ``now_us`` (microseconds)."""
        if not self._booted:
            self._boot(now_us)
        if not self.lockstep:
            self._run_ticks(now_us)
        if self.faults is not None:
            data = self.faults.inbound(data)
        if self._crc_blind is not None:
            data = self._crc_blind.feed(data)
        if not data:
            return
        dec = self._dec
        rej = dec.rejected
        seq_drops = rej["duplicate"] + rej["stale"]
        msgs = dec.feed_with_seq(data)
        rejects = dec.rejects
        if msgs or (
            self.violation != "valid-frame"
            and (rej["duplicate"] + rej["stale"] != seq_drops or any(r.reason != "version" for r in rejects))
        ):
            self._last_rx_us = now_us  # a valid frame (SPEC 5.2): CRC and version right, whatever the answer
        if msgs:
            for seq, msg in msgs:
                if msg.TYPE == _SV:
                    self._on_set_voltages(seq, msg, now_us)  # type: ignore[arg-type]
                else:
                    self._on_command(seq, msg, now_us)
        while rejects:
            r = rejects.popleft()
            self._nak(r.msg_type, r.seq, _NAK_FOR_REJECT[r.reason], count=False)

    def advance(self, now_us: int) -> None:
        """Let time pass to the caller's ``now_us``: run every period tick that is due."""
        if not self._booted:
            self._boot(now_us)
        if not self.lockstep:
            self._run_ticks(now_us)
            return
        if (
            self._tlm_seq
            and self._streaming(now_us)
            and now_us - self._last_rx_us >= RESEND_AFTER_US
            and now_us - self._last_tlm_wall_us >= RESEND_AFTER_US
        ):
            self._resend_telemetry(now_us)

    def next_deadline_us(self) -> int | None:
        """Caller time at which :meth:`advance` has work to do next, or None (wait for bytes)."""
        if not self._booted:
            return 0
        if not self.lockstep:
            due = self._t0_us + self._next_tick_us
            if self.state == _ENABLED or (self._hello_seen and due < self._last_rx_us + SILENCE_PAUSE_US):
                return due
            return due + IDLE_BATCH_US  # nothing is observable: tick in batches, receive() catches up first
        if not self._tlm_seq or not self._hello_seen:
            return None
        due = max(self._last_rx_us, self._last_tlm_wall_us) + RESEND_AFTER_US
        return due if due < self._last_rx_us + SILENCE_PAUSE_US else None

    def take_output(self, now_us: int | None = None) -> bytes:
        """Bytes for the host produced since the last call (complete frames).

        Parameters
        ----------
        now_us
            The caller's clock just before it writes the bytes. When given, every
            TELEMETRY in them is stamped as sent at this time, so its command's
            ``turnaround_us`` runs from the write, as SPEC 4.10 defines it, and does
            not include this period's physics. Without it, a TELEMETRY counts as
            sent when :meth:`advance` produced it.
        """
        pending = self._unsent_tlm
        if pending:
            if now_us is not None and not self.lockstep:
                sent = now_us - self._t0_us
                sent_at = self._sent_at
                for seq in pending:
                    sent_at[seq & 255] = (seq, sent)
            pending.clear()
        if not self._out:
            return b""
        data = b"".join(self._out)
        self._out.clear()
        if self.faults is not None:
            data = self.faults.outbound(data)
        return data

    # ------------------------------------------------------------------ time
    def _period_for(self, rate_hz: int) -> int:
        period = 1_000_000 // rate_hz
        if self.violation == "rate":
            period = round(period / RATE_VIOLATION_FACTOR)
        return period

    def _boot(self, now_us: int) -> None:
        self._booted = True
        self._t0_us = now_us
        self._next_tick_us = self.period_us
        self.state = _DISABLED  # self-test is instantaneous
        self._event(EventCode.BOOT, Severity.INFO, 0)

    def _now_dev(self, now_us: int) -> int:
        return self._dev_us if self.lockstep else now_us - self._t0_us

    def _streaming(self, now_us: int) -> bool:
        return self._hello_seen and now_us - self._last_rx_us < SILENCE_PAUSE_US

    def _run_ticks(self, now_us: int) -> None:
        dev = now_us - self._t0_us
        if dev - self._next_tick_us > _MAX_CATCH_UP_US:
            behind = (dev - self._next_tick_us) // self.period_us
            self._next_tick_us += behind * self.period_us
            self._plant_us = self._next_tick_us - self.period_us
        while self._next_tick_us <= dev:
            t = self._next_tick_us
            self._next_tick_us = t + self.period_us
            self._tick(t)
            if self._next_tick_us > dev and self._streaming(now_us):
                self._send_telemetry(t, now_us)

    def _integrate_to(self, t_us: int) -> None:
        dt = t_us - self._plant_us
        if dt > 0:
            self.plant.step(self._volts, dt * 1e-6)
            self._plant_us = t_us

    def _tick(self, t_us: int) -> None:
        """One period boundary at device time ``t_us``: physics, limits, watchdog, record."""
        self._last_tick_us = t_us
        dt = t_us - self._plant_us  # _integrate_to, written out (1 kHz path)
        if dt > 0:
            self.plant.step(self._volts, dt * 1e-6)
            self._plant_us = t_us
        limits = self.plant.limit_bits()
        if limits != self._limits:
            rising = limits & ~self._limits
            self._limits = limits
            for bit in range(2 * self.n_motors):
                if rising >> bit & 1:
                    self._event(EventCode.LIMIT_HIT, Severity.WARNING, bit >> 1, value=bit & 1, t_us=t_us)
            self._update_outputs()
        if self.state == _ENABLED and t_us - self._last_feed_us >= self._watchdog_us and self.violation != "watchdog":
            self.state = _FAULTED
            self.fault = Fault.WATCHDOG
            self._zero_outputs()
            self._event(EventCode.WATCHDOG_TRIPPED, Severity.FAULT, 0, value=t_us - self._last_feed_us, t_us=t_us)
        row = _new_row(RecordRow, (t_us, int(self.state), int(self.fault), self._eff_mv))
        self.record.append(row)
        if self._record_sink is not None:
            self._record_sink(row)

    def _lockstep_step(self, now_us: int) -> None:
        t = self._dev_us + self.period_us
        self._dev_us = t
        self._tick(t)
        self._send_telemetry(t, now_us)

    # ------------------------------------------------------------------ outputs
    def _zero_outputs(self) -> None:
        self._cmd_mv = (0,) * self.n_motors
        self._clamped = False
        self._update_outputs()

    def _update_outputs(self) -> None:
        cmd = self._cmd_mv
        lim = self._limits
        if lim:
            eff = tuple(
                0 if (v < 0 and lim >> (2 * i) & 1) or (v > 0 and lim >> (2 * i + 1) & 1) else v
                for i, v in enumerate(cmd)
            )
        else:
            eff = cmd
        if eff != self._eff_mv:
            self._eff_mv = eff
            if len(eff) == 6:  # the XR-1's six motors written out (a comprehension costs a frame in CPython)
                a, b, c, d, e, f = eff
                self._volts = (a * 1e-3, b * 1e-3, c * 1e-3, d * 1e-3, e * 1e-3, f * 1e-3)
            else:
                self._volts = tuple([v * 1e-3 for v in eff])

    # ------------------------------------------------------------------ telemetry
    def _send_telemetry(self, t_us: int, now_us: int) -> None:
        seq = self._tlm_seq + 1
        if seq > 0xFFFFFFFF:  # SPEC 4.10: telemetry_seq wraps from 2^32 - 1 to 1; 0 is never sent
            seq = 1
        self._tlm_seq = seq
        state = self.state
        plant = self.plant
        status = self._status_base
        if state == _ENABLED:
            status |= _ST_ENABLED
            if self._prev_tlm_enabled and self._applied_seq != seq - 1:
                status |= _ST_CMD_LATE
            if self._clamped:
                status |= _ST_CLAMPED
            self._prev_tlm_enabled = True
        else:
            if state == _STOPPED:
                status |= _ST_STOP_LATCHED
            self._prev_tlm_enabled = False
        if self.fault:
            status |= _ST_FAULT_LATCHED
        if self._limits:
            status |= _ST_LIMIT_ACTIVE
        cells = plant.cell_raw()
        sat = plant.cell_saturated_bits()
        if sat:
            status |= _ST_CELL_SATURATED
            if sat != self._sat_mask:
                rising = sat & ~self._sat_mask
                for i in range(self.n_cells):
                    if rising >> i & 1:
                        self._event(EventCode.CELL_SATURATED, Severity.WARNING, i, cells[i] & 0xFFFF, t_us)
        self._sat_mask = sat
        hseq = self._enc.seq
        self._enc.seq = (hseq + 1) & 0xFFFF
        rx_errors = (sum(self._dec.rejected.values()) + self._own_rejects) & 0xFFFF
        raw_frame = self._tlm.pack(  # header and payload in one struct call (SPEC 3.1, 4.10)
            PROTOCOL_MAJOR, 0x90, hseq, t_us & 0xFFFFFFFF, seq & 0xFFFFFFFF, self._applied_seq & 0xFFFFFFFF,
            self._turnaround_us, status, rx_errors, self._limits, state, self.fault, self.n_motors, self.n_cells,
            *plant.encoder_counts(), *self._eff_mv, *cells,
        )  # fmt: skip
        self._last_tlm_raw = raw_frame
        self._sent_at[seq & 255] = (seq, t_us if self.lockstep else now_us - self._t0_us)
        self._unsent_tlm.append(seq)
        self._last_tlm_wall_us = now_us
        self._out.append(_frame(raw_frame))

    def _resend_telemetry(self, now_us: int) -> None:
        """Send the latest TELEMETRY again under the next header sequence number."""
        hseq = self._enc.seq
        self._enc.seq = (hseq + 1) & 0xFFFF
        raw = self._last_tlm_raw
        self._last_tlm_wall_us = now_us
        self._out.append(_frame(raw[:2] + hseq.to_bytes(2, "little") + raw[4:]))

    # ------------------------------------------------------------------ answers
    def _send(self, msg: m.Message) -> None:
        self._out.append(self._enc.encode(msg))

    def _ack(self, mtype: int, seq: int) -> None:
        self._send(m.Ack(mtype, seq))

    def _nak(self, mtype: int, seq: int, code: NakCode, count: bool = True) -> None:
        if count:
            self._own_rejects += 1
            self.refused[_REASON_FOR_NAK[code]] += 1
        self._send(m.Nak(mtype, seq, int(code)))

    def _event(self, code: EventCode, severity: Severity, arg: int, value: int = 0, t_us: int | None = None) -> None:
        t = self._last_tick_us if t_us is None else t_us
        self._send(m.Event(int(code), int(severity), int(self.state), arg, t & 0xFFFFFFFF, value & 0xFFFFFFFF))

    def _set_state(self, new: DeviceState, now_us: int) -> None:
        old = self.state
        self.state = new
        self._event(EventCode.STATE_CHANGED, Severity.INFO, int(old), t_us=self._now_dev(now_us))

    # ------------------------------------------------------------------ commands
    def _on_set_voltages(self, seq: int, msg: m.SetVoltages, now_us: int) -> None:
        values = msg.voltages_mv
        if len(values) != self.n_motors:
            self._nak(_SV, seq, NakCode.BAD_LENGTH)
            return
        ts = msg.telemetry_seq
        answers_latest = ts == self._tlm_seq and ts > 0
        if self.state != _ENABLED:
            if self.lockstep and answers_latest:
                self._lockstep_step(now_us)
                return
            if self._bad_state_nak_seq == self._tlm_seq:
                self._own_rejects += 1  # refused, but at most one NAK per period (SPEC 4.6)
                self.refused["throttled"] += 1
            else:
                self._bad_state_nak_seq = self._tlm_seq
                self._nak(_SV, seq, NakCode.BAD_STATE)
            return
        # The stale rule of SPEC 4.6 (protocol.stale.command_is_current), split in the part about the
        # ENABLE (conditions 1 and 2) and the rest, because each has a --violate rule of its own.
        if self.violation != "stale-enable" and (ts == 0 or not at_or_after(ts, self._enable_anchor)):
            # SPEC 4.6 (1.1): it answers a TELEMETRY sent before the ENABLE was acted on (or names none)
            if self.lockstep and answers_latest:
                self._lockstep_step(now_us)  # SPEC 5.5: still the clock tick, but never applied
            else:
                self._nak(_SV, seq, NakCode.STALE)
            return
        applied = self._applied_seq
        if self.violation != "stale" and (
            not at_or_after(self._tlm_seq, ts) or (applied and not at_or_after(ts, applied))
        ):  # SPEC 4.6 conditions 3 and 4: newer than the last TELEMETRY sent, or older than the command applied
            self._nak(_SV, seq, NakCode.STALE)
            return
        if self.lockstep:
            dev = self._dev_us  # the plant is already integrated up to here
        else:
            dev = now_us - self._t0_us
            self._integrate_to(dev)
        limit = VOLTAGE_LIMIT_MV
        if self.violation == "clamp":
            self._clamped = False
        else:
            clamped = max(values) > limit or min(values) < -limit
            if clamped:
                values = tuple(limit if v > limit else -limit if v < -limit else v for v in values)
            self._clamped = clamped
        self._cmd_mv = values
        self._applied_seq = ts
        sent_seq, sent_t = self._sent_at[ts & 255]
        self._turnaround_us = max(0, dev - sent_t) & 0xFFFFFFFF if sent_seq == ts else 0
        self._last_feed_us = dev
        self._update_outputs()
        if self.lockstep and answers_latest:
            self._lockstep_step(now_us)

    def _on_command(self, seq: int, msg: m.Message, now_us: int) -> None:
        t = msg.TYPE
        state = self.state
        dev = self._now_dev(now_us)
        if t == MsgType.HELLO:
            assert isinstance(msg, m.Hello)
            if msg.proto_major != PROTOCOL_MAJOR and self.violation != "version":
                self._nak(t, seq, NakCode.BAD_VERSION)
                return
            again = self._hello_seen
            self._hello_seen = True
            self._send(self.info)
            if again:
                self._event(EventCode.LINK_RESET, Severity.INFO, 0, t_us=dev)
            if self.lockstep:
                if self._tlm_seq:
                    self._resend_telemetry(now_us)
                else:
                    self._tick(self._dev_us)
                    self._send_telemetry(self._dev_us, now_us)
        elif t == MsgType.PING:
            assert isinstance(msg, m.Ping)
            self._send(m.Pong(msg.token, dev & 0xFFFFFFFF))
        elif t == MsgType.STOP:
            self._integrate_to(dev)
            self.state = _STOPPED
            self._zero_outputs()
            self._ack(t, seq)
            self._event(EventCode.STOP_LATCHED, Severity.WARNING, int(state), t_us=dev)
        elif t == MsgType.ENABLE:
            if state == _DISABLED or (state == _STOPPED and self.violation == "stop-latch"):
                self._cmd_mv = (0,) * self.n_motors
                self._clamped = False
                self._applied_seq = 0
                self._turnaround_us = 0
                self._enable_anchor = next_telemetry_seq(self._tlm_seq)
                self._prev_tlm_enabled = False
                self._last_feed_us = dev
                self._update_outputs()
                self._ack(t, seq)
                self._set_state(_ENABLED, now_us)
            elif state == _ENABLED:
                self._ack(t, seq)
            else:
                self._nak(t, seq, NakCode.BAD_STATE)
        elif t == MsgType.DISABLE:
            self._ack(t, seq)
            if state == _ENABLED:
                self._integrate_to(dev)
                self._zero_outputs()
                self._set_state(_DISABLED, now_us)
        elif t == MsgType.CLEAR:
            self._ack(t, seq)
            if state in (_STOPPED, _FAULTED):
                self.state = _DISABLED
                self.fault = Fault.NONE
                self._event(EventCode.CLEARED, Severity.INFO, int(state), t_us=dev)
        elif t == MsgType.CONFIGURE:
            assert isinstance(msg, m.Configure)
            rate, wd = msg.telemetry_rate_hz, msg.watchdog_ms
            if state != _DISABLED:
                self._nak(t, seq, NakCode.BAD_STATE)
            elif rate not in RATES_HZ or not max(5.0, 2000.0 / rate) <= wd <= 2000:
                self._nak(t, seq, NakCode.BAD_VALUE)
            else:
                self.rate_hz = rate
                self.period_us = self._period_for(rate)
                self._watchdog_us = wd * 1000
                # The next TELEMETRY is the first at the new rate: one new period after the last tick.
                self._next_tick_us = self._last_tick_us + self.period_us
                self._ack(t, seq)


_new_row = tuple.__new__
"""Builds a :class:`RecordRow` from a tuple at a third of the cost of its constructor (1 kHz path)."""


def _firmware_version() -> tuple[int, int, int]:
    parts = [int(p) if p.isdigit() else 0 for p in __version__.split(".")[:3]]
    parts += [0] * (3 - len(parts))
    return (parts[0], parts[1], parts[2])
