"""Helpers for the device-model tests: a tiny plant double and a scripted host (imported by the tests)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from protocol import (
    Ack,
    CellInfo,
    Decoder,
    Encoder,
    Event,
    Hello,
    Info,
    Message,
    MotorInfo,
    Nak,
    Pong,
    SetVoltages,
    Telemetry,
)
from virtual_rhino.model import DeviceModel

MOTORS = ("elbow", "shoulder", "waist", "wrist", "wristrot", "gripper")
CPR_MILLI = (500400, 500400, 416670, 724600, 229183, 100000)


class DoublePlant:
    """Integrator plant (0.1 rad per volt-second) with limits and cells set by the test."""

    def __init__(self) -> None:
        self.angle_rad = np.zeros(6)
        self.time_s = 0.0
        self.limits = 0
        self.cells: tuple[int, ...] = (0,) * 6
        self.steps: list[tuple[tuple[float, ...], float]] = []

    def step(self, volts: Sequence[float], dt_s: float) -> None:
        self.steps.append((tuple(float(v) for v in volts), dt_s))
        self.angle_rad += 0.1 * np.asarray(volts) * dt_s
        self.time_s += dt_s

    def encoder_counts(self) -> tuple[int, ...]:
        return tuple(round(a * c / 1000.0) for a, c in zip(self.angle_rad, CPR_MILLI, strict=True))

    def cell_raw(self) -> tuple[int, ...]:
        return self.cells

    def cell_saturated_bits(self) -> int:
        """Clipping at 110 % of range, as the real load cells do (22000 counts on every channel here)."""
        return sum(1 << i for i, c in enumerate(self.cells) if abs(c) >= 22000)

    def limit_bits(self) -> int:
        return self.limits

    def motor_table(self) -> Sequence[MotorInfo]:
        return tuple(MotorInfo(n, c) for n, c in zip(MOTORS, CPR_MILLI, strict=True))

    def cell_table(self) -> Sequence[CellInfo]:
        return tuple(CellInfo(n, 40000 if n[1] in "zx" else 10000, 500 if n[1] in "zx" else 2000)
                     for n in ("Lz", "Lx", "Ly", "Rz", "Rx", "Ry"))


class Host:
    """A scripted host on a :class:`DeviceModel`: encodes commands, decodes everything that comes back."""

    def __init__(self, model: DeviceModel, now_us: int = 0) -> None:
        self.model = model
        self.now_us = now_us
        self.enc = Encoder()
        self.dec = Decoder(accept="host")
        self.received: list[Message] = []
        self.raw = bytearray()

    def send(self, msg: Message, dt_us: int = 0) -> list[Message]:
        """Send one message (``dt_us`` after the previous action) and return what came back."""
        return self.send_bytes(self.enc.encode(msg), dt_us)

    def send_bytes(self, data: bytes, dt_us: int = 0) -> list[Message]:
        self.now_us += dt_us
        self.model.receive(data, self.now_us)
        return self.collect()

    def wait(self, dt_us: int) -> list[Message]:
        """Let ``dt_us`` of caller time pass, calling advance at every deadline on the way."""
        end = self.now_us + dt_us
        while True:
            nd = self.model.next_deadline_us()
            if nd is None or nd > end:
                break
            self.now_us = max(self.now_us, nd)
            self.model.advance(self.now_us)
        self.now_us = end
        self.model.advance(end)
        return self.collect()

    def collect(self) -> list[Message]:
        out = self.model.take_output()
        self.raw += out
        msgs = self.dec.feed(out)
        self.received += msgs
        return msgs

    def handshake(self) -> Info:
        msgs = self.send_bytes(b"\x00" + self.enc.encode(Hello()))
        infos = [x for x in msgs if isinstance(x, Info)]
        assert len(infos) == 1
        return infos[0]

    def answer(self, tlm: Telemetry, volts_mv: Sequence[int] = (0,) * 6, dt_us: int = 0) -> list[Message]:
        return self.send(SetVoltages(tlm.telemetry_seq, tuple(volts_mv)), dt_us)


def of(kind: type, msgs: Sequence[Message]) -> list:
    """The messages of one type."""
    return [x for x in msgs if isinstance(x, kind)]


def last_tlm(msgs: Sequence[Message]) -> Telemetry:
    t = of(Telemetry, msgs)
    assert t, f"no TELEMETRY in {msgs!r}"
    return t[-1]


__all__ = ["MOTORS", "Ack", "DoublePlant", "Event", "Host", "Nak", "Pong", "last_tlm", "of"]
