"""The C core against the Python reference device, byte for byte, and its safety rules.

:class:`Twin` drives the core (through the test HAL, ``librhinofw.so``) and a
:class:`virtual_rhino.model.DeviceModel` with the same host bytes, the same clock and the
same sensor readings, and compares everything each one transmits.  Real time and lockstep
scripts cover the state machine, NAKs, clamping, limits, saturation, the watchdog, the
streaming pause and the lockstep re-send.  Where SPEC 1.1 changes a rule (a SET_VOLTAGES
answering a TELEMETRY from before the ENABLE), the difference is asserted explicitly.
"""

from __future__ import annotations

import binascii
import ctypes as C
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import pytest
from cobs import cobs
from fwcore import Sense

from protocol import (
    PROTOCOL_MINOR,
    CellInfo,
    Clear,
    Configure,
    Decoder,
    Disable,
    Enable,
    Encoder,
    EventCode,
    Hello,
    MotorInfo,
    NakCode,
    Ping,
    SetVoltages,
    Status,
    Stop,
    encode,
)
from protocol import messages as m
from virtual_rhino.model import DeviceModel

MOTORS = tuple(MotorInfo(n, 500400) for n in ("elbow", "shoulder", "waist", "wrist", "wristrot", "gripper"))
CELLS = tuple(CellInfo(n, 40000, 500) for n in ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry"))
ZERO = (0,) * 6
MODEL_11 = PROTOCOL_MINOR >= 1
"""Whether the Python model implements SPEC 1.1 (the firmware does); where it is 1.0 the tests assert the
difference instead of equality."""


@dataclass
class Inputs:
    """Sensor readings both devices see (set by the test between calls)."""

    encoders: list[int] = field(default_factory=lambda: [0] * 6)
    cells: list[int] = field(default_factory=lambda: [0] * 6)
    limits: int = 0
    saturated: int = 0


class FakePlant:
    """A PlantLike whose readings come from :class:`Inputs`."""

    def __init__(self, inputs: Inputs) -> None:
        self.inputs = inputs
        self.steps: list[tuple[tuple[float, ...], float]] = []

    def step(self, volts: Sequence[float], dt_s: float) -> None:
        self.steps.append((tuple(volts), dt_s))

    def encoder_counts(self) -> tuple[int, ...]:
        return tuple(self.inputs.encoders)

    def cell_raw(self) -> tuple[int, ...]:
        return tuple(self.inputs.cells)

    def cell_saturated_bits(self) -> int:
        return self.inputs.saturated

    def limit_bits(self) -> int:
        return self.inputs.limits

    def motor_table(self) -> Sequence[MotorInfo]:
        return MOTORS

    def cell_table(self) -> Sequence[CellInfo]:
        return CELLS


class Twin:
    """The C core and the Python model fed identically; :meth:`io` returns both outputs."""

    def __init__(self, lib: C.CDLL, *, lockstep: bool) -> None:
        self.lib = lib
        self.inputs = Inputs()
        self.model = DeviceModel(FakePlant(self.inputs), lockstep=lockstep, seed=0)
        if not MODEL_11:  # a 1.0 model says proto_minor 0 in INFO; the firmware implements 1.1
            self.model.info = dataclasses.replace(self.model.info, proto_minor=1)
        info = self.model.info
        b = lib.hal_test_board().contents
        C.memset(C.byref(b), 0, C.sizeof(b))
        b.device_kind, b.lockstep = info.device_kind, int(lockstep)
        b.serial = info.serial.encode("ascii")
        b.voltage_limit_mv, b.watchdog_default_ms = info.voltage_limit_mv, info.watchdog_default_ms
        b.n_rates = len(info.rates_hz)
        for i, r in enumerate(info.rates_hz):
            b.rates_hz[i] = r
        b.n_motors, b.n_cells = len(MOTORS), len(CELLS)
        for i, mo in enumerate(MOTORS):
            b.motors[i].name, b.motors[i].counts_per_rad_milli = mo.name.encode(), mo.counts_per_rad_milli
        for i, ce in enumerate(CELLS):
            b.cells[i].name = ce.name.encode()
            b.cells[i].counts_per_gram_milli, b.cells[i].range_g = ce.counts_per_gram_milli, ce.range_g
        lib.core_init()
        self.enc = Encoder()
        self.host_c = Decoder(accept="host")
        self.now = 1_000_000  # the caller's clock, us (any origin: both subtract their boot time)
        self.compared = 0
        """Bytes found equal so far."""

    def _sense(self) -> None:
        s = Sense()
        for i, v in enumerate(self.inputs.encoders):
            s.encoder_counts[i] = v
        for i, v in enumerate(self.inputs.cells):
            s.cell_raw[i] = v
        s.limits, s.cell_saturated = self.inputs.limits, self.inputs.saturated
        self.lib.hal_test_set_sense(C.byref(s))

    def io(self, data: bytes = b"", dt_us: int = 0) -> tuple[bytes, bytes]:
        """Let ``dt_us`` pass, deliver ``data`` at the new time; return (C bytes, Python bytes)."""
        self.now += dt_us
        now = self.now
        self._sense()
        self.lib.hal_test_set_time(now & 0xFFFFFFFF)
        if data:
            self.lib.hal_test_feed(data, len(data))
        self.lib.core_run(now & 0xFFFFFFFF)
        buf = (C.c_uint8 * 65536)()
        c_out = bytes(buf[: self.lib.hal_test_take(buf, len(buf))])
        if data:
            self.model.receive(data, now)
        self.model.advance(now)
        py_out = self.model.take_output(now)
        return c_out, py_out

    def same(self, data: bytes = b"", dt_us: int = 0) -> list[m.Message]:
        """:meth:`io` and assert both devices sent the same bytes; return the decoded frames."""
        c_out, py_out = self.io(data, dt_us)
        self.compared += len(c_out)
        assert c_out == py_out, f"\nC:  {Decoder(accept='host').feed(c_out)}\nPy: {Decoder(accept='host').feed(py_out)}"
        return self.host_c.feed(c_out)

    def send(self, msg: m.Message, dt_us: int = 0) -> list[m.Message]:
        return self.same(self.enc.encode(msg), dt_us)

    def c_only(self, msg: m.Message) -> tuple[list[m.Message], list[m.Message]]:
        """Send to both, return both decodings (for the rules where SPEC 1.1 differs from the model)."""
        c_out, py_out = self.io(self.enc.encode(msg))
        return self.host_c.feed(c_out), Decoder(accept="host").feed(py_out)


def _tlm(frames: list[m.Message]) -> list[m.Telemetry]:
    return [f for f in frames if isinstance(f, m.Telemetry)]


def _naks(frames: list[m.Message]) -> list[int]:
    return [f.code for f in frames if isinstance(f, m.Nak)]


def _events(frames: list[m.Message]) -> list[int]:
    return [f.code for f in frames if isinstance(f, m.Event)]


def test_real_time_matches_the_python_device(core: C.CDLL) -> None:
    tw = Twin(core, lockstep=False)
    assert _events(tw.same()) == [EventCode.BOOT]
    out = tw.send(Hello(), 300)
    assert isinstance(out[0], m.Info)
    for _ in range(5):
        out = tw.same(dt_us=1000)
        assert len(_tlm(out)) == 1
    # catch-up: 3.5 periods late -> the due ticks run, one TELEMETRY for the last
    out = tw.same(dt_us=3500)
    assert len(_tlm(out)) == 1
    assert _naks(tw.send(SetVoltages(_tlm(out)[0].telemetry_seq, ZERO), 100)) == [NakCode.BAD_STATE]
    assert _naks(tw.send(SetVoltages(1, ZERO), 10)) == []  # at most one BAD_STATE NAK per period (4.6)
    assert _naks(tw.send(Configure(500, 20), 10)) == []
    assert _naks(tw.send(Configure(500, 3), 10)) == [NakCode.BAD_VALUE]
    assert _naks(tw.send(Configure(300, 20), 10)) == [NakCode.BAD_VALUE]
    tw.send(Enable(), 10)
    seq = 0
    for k in range(30):  # answer every TELEMETRY after the ENABLE, with a clamped value now and then
        out = tw.same(dt_us=2000 if k else 1990)
        tl = _tlm(out)
        assert len(tl) == 1
        seq = tl[0].telemetry_seq
        volts = (13000, -200, 0, 0, 0, 40) if k % 7 == 3 else (100 * k, -50, 0, 0, 0, 0)
        assert _naks(tw.send(SetVoltages(seq, volts), 150 + 10 * k)) == []
    t = _tlm(tw.same(dt_us=2000))[0]
    assert t.status & Status.ENABLED and t.turnaround_us > 0 and t.applied_seq == seq
    # stale answers: newer than sent, older than applied
    assert _naks(tw.send(SetVoltages(seq + 5, ZERO), 100)) == [NakCode.STALE]
    assert _naks(tw.send(SetVoltages(seq - 1, ZERO), 100)) == [NakCode.STALE]
    # limits: a command into an active limit is applied as zero, LIMIT_HIT once per contact
    tw.inputs.limits = 0b01  # motor 0 lower
    out = tw.same(dt_us=2000)
    assert _events(out) == [EventCode.LIMIT_HIT]
    seq = _tlm(out)[0].telemetry_seq
    tw.send(SetVoltages(seq, (-3000, 500, 0, 0, 0, 0)), 100)
    t = _tlm(tw.same(dt_us=2000))[0]
    assert t.applied_mv[:2] == (0, 500) and t.status & Status.LIMIT_ACTIVE
    tw.inputs.limits = 0
    tw.inputs.saturated, tw.inputs.cells[2] = 0b100, 22000
    out = tw.same(dt_us=2000)
    assert _events(out) == [EventCode.CELL_SATURATED] and _tlm(out)[0].status & Status.CELL_SATURATED
    tw.inputs.saturated = 0
    # silence: the watchdog (20 ms) trips within a period, outputs zero, FAULTED latches
    tripped = []
    for _ in range(15):
        out = tw.same(dt_us=2000)
        tripped += _events(out)
    assert EventCode.WATCHDOG_TRIPPED in tripped
    t = _tlm(tw.same(dt_us=2000))[0]
    assert t.state == 4 and t.fault == 1 and t.applied_mv == ZERO
    assert _naks(tw.send(Enable(), 10)) == [NakCode.BAD_STATE]
    tw.send(Clear(), 10)
    tw.send(Ping(0xDEADBEEF), 10)
    tw.send(Stop(), 10)
    assert _naks(tw.send(Enable(), 10)) == [NakCode.BAD_STATE]
    tw.send(Disable(), 10)
    tw.send(Clear(), 10)
    # garbage and refused frames are counted in rx_errors; NAK-able ones are answered (then a PING, so that
    # the last valid frame is the same for a 1.0 model, which does not count a NAKed frame as valid)
    tw.same(b"\x00\x00\x05\x01\x02\x00" + encode(Ping(1), 7)[:-3] + b"\x00", 100)
    tw.same(encode(m.Hello(2, 0), 9), 100)
    tw.send(Ping(2), 100)
    # the streaming pause: 1 s without a valid frame stops TELEMETRY; a PING restarts it
    quiet = [len(_tlm(tw.same(dt_us=50_000))) for _ in range(30)]
    assert quiet[0] == 1 and quiet[-1] == 0
    out = tw.send(Ping(5), 100)
    assert len(_tlm(tw.same(dt_us=2000))) == 1
    assert tw.lib.core_rx_errors() == tw.model.rx_errors
    assert tw.compared > 5000


def test_refused_frame_keeps_streaming_alive(core: C.CDLL) -> None:
    """SPEC 1.1 (5.2): a frame the device refuses is still a valid frame for the 1 s pause."""
    tw = Twin(core, lockstep=False)
    tw.send(Hello())
    for _ in range(25):  # 1.25 s of SET_VOLTAGES in DISABLED: all refused, streaming goes on
        out = tw.same(dt_us=50_000)
        assert len(_tlm(out)) == 1
        tw.send(SetVoltages(_tlm(out)[0].telemetry_seq, ZERO), 10)


def test_lockstep_matches_the_python_device(core: C.CDLL) -> None:
    tw = Twin(core, lockstep=True)
    assert _events(tw.same()) == [EventCode.BOOT]
    out = tw.send(Hello())
    assert isinstance(out[0], m.Info) and _tlm(out)[0].telemetry_seq == 1
    latest = 1
    for _ in range(3):  # DISABLED: an answer to the latest advances time, unapplied, without NAK
        out = tw.send(SetVoltages(latest, (500,) * 6), 100)
        (t,) = _tlm(out)
        assert t.telemetry_seq == latest + 1 and t.applied_mv == ZERO and t.device_time_us == 1000 * latest
        latest = t.telemetry_seq
    assert _naks(tw.send(SetVoltages(latest - 1, ZERO))) == [NakCode.BAD_STATE]
    assert _naks(tw.send(SetVoltages(latest - 1, ZERO))) == []
    tw.send(Configure(250, 20))
    tw.send(Enable())
    # SPEC 1.1: the answer to the TELEMETRY sent before the ENABLE is not applied (a 1.0 model applies it);
    # in lockstep it still advances time, without NAK, so the loop never stalls.
    c_frames, py_frames = tw.c_only(SetVoltages(latest, (700,) + (0,) * 5))
    (tc,), (tp,) = _tlm(c_frames), _tlm(py_frames)
    assert tc.applied_seq == 0 and tc.applied_mv == ZERO and not _naks(c_frames)
    assert tc.telemetry_seq == tp.telemetry_seq == latest + 1 and tc.device_time_us == tp.device_time_us
    if MODEL_11:
        assert tp == tc
    else:
        assert tp.applied_seq == latest and tp.applied_mv[0] == 700
    latest += 1
    tw.send(SetVoltages(latest, ZERO))  # both apply this one; from here on the bytes agree again
    latest += 1
    for k in range(20):
        volts = (20000, -20000, 5, 0, 0, 0) if k == 5 else (10 * k,) * 6
        out = tw.send(SetVoltages(latest, volts), 100)
        (t,) = _tlm(out)
        assert t.telemetry_seq == latest + 1 and t.turnaround_us == 0 and t.applied_seq == latest
        latest = t.telemetry_seq
    tw.send(Ping(77), 10)
    assert _naks(tw.send(SetVoltages(latest + 1, ZERO))) == [NakCode.STALE]
    # 200 ms of wall silence: the latest TELEMETRY again (same telemetry_seq, new header seq)
    (t,) = _tlm(tw.same(dt_us=250_000))
    assert t.telemetry_seq == latest
    out = tw.send(Hello(), 10)  # a second HELLO: INFO, LINK_RESET, the latest TELEMETRY again
    assert _events(out) == [EventCode.LINK_RESET] and _tlm(out)[0].telemetry_seq == latest
    tw.send(Stop(), 10)
    (t,) = _tlm(tw.send(SetVoltages(latest, (900,) * 6), 10))
    assert t.state == 3 and t.applied_mv == ZERO
    quiet = [len(_tlm(tw.same(dt_us=210_000))) for _ in range(8)]
    assert quiet[:3] == [1, 1, 1] and quiet[-1] == 0  # re-sends stop with the 1 s pause
    assert tw.compared > 2500


def test_transmit_queue_full_drops_whole_frames(core: C.CDLL) -> None:
    tw = Twin(core, lockstep=False)
    tw.io(tw.enc.encode(Hello()))
    core.hal_test_set_tx_free(40)  # TELEMETRY (82 bytes) no longer fits; nothing partial is sent
    c_out, _ = tw.io(dt_us=5000)
    assert c_out == b""
    assert core.core_stats().contents.tx_dropped >= 1
    core.hal_test_set_tx_free(0xFFFF)
    c_out, _ = tw.io(dt_us=1000)
    frames = Decoder(accept="host").feed(c_out)
    assert len(_tlm(frames)) == 1


@pytest.mark.parametrize("lockstep", [False, True])
def test_outputs_zero_outside_enabled(core: C.CDLL, lockstep: bool) -> None:
    """Every state but ENABLED drives zero (SPEC 5.1): the HAL never sees a nonzero output there."""
    tw = Twin(core, lockstep=lockstep)
    out = tw.send(Hello(), 100)
    for msg in (SetVoltages(1, (9000,) * 6), Stop(), SetVoltages(2, (9000,) * 6), Clear(), Disable()):
        out = tw.send(msg, 1000) + tw.same(dt_us=1000)
        motors = core.hal_test_motors()
        assert [motors[i] for i in range(6)] == [0] * 6
    assert core.hal_test_motors_calls() > 0 and out is not None


def test_valid_frame_is_crc_and_version_whatever_the_answer(core: C.CDLL) -> None:
    """SPEC 1.1 (5.2): NAKed frames and sequence drops restart the pause; a bad CRC or version 2 does not."""
    tw = Twin(core, lockstep=False)
    tw.io(tw.enc.encode(Hello()))
    keep = [
        bytes(encode(m.Ping(3), 0)),  # header seq 0 again: a duplicate / stale drop
        b"\x02\x42\x01\x01\x01\x02\x00",  # unknown type 0x42 (bad CRC: filler only) ...
    ]
    unknown = tw.enc.encode(m.Ping(4))
    raw = bytearray(cobs.decode(unknown[:-1]))
    raw[1] = 0x42  # an unknown type, CRC recomputed: NAK UNKNOWN_TYPE
    raw[-2:] = binascii.crc_hqx(bytes(raw[:-2]), 0xFFFF).to_bytes(2, "little")
    keep[1] = cobs.encode(bytes(raw)) + b"\x00"
    for k in range(25):  # 1.25 s with only such frames: streaming goes on
        c_out, _ = tw.io(keep[k % 2], 50_000)
        assert len(_tlm(Decoder(accept="host").feed(c_out))) >= 1, k
    bad_version = bytearray(raw)
    bad_version[0] = 2
    bad_version[-2:] = binascii.crc_hqx(bytes(bad_version[:-2]), 0xFFFF).to_bytes(2, "little")
    frames = [len(_tlm(Decoder(accept="host").feed(tw.io(cobs.encode(bytes(bad_version)) + b"\x00", 50_000)[0])))
              for _ in range(25)]  # fmt: skip
    assert frames[0] == 1 and frames[-1] == 0  # version 2 is not a valid frame: the stream pauses
