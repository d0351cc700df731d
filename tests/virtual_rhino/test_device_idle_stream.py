"""Issue 12 part 1: an idle host never loses the stream (SPEC 1.1, 5.2), on the pure DeviceModel with explicit time.

The loop answers a TELEMETRY with SET_VOLTAGES only in ENABLED (and always in lockstep) and
otherwise sends a keep-alive PING (``rhino_hil.link.keepalive``).  Before SPEC 1.1 it sent nothing
outside ENABLED, and a real-time device paused its stream 1 s after the last frame: the host saw
no TELEMETRY for 20 ms, declared the link lost and reconnected, once a second, forever.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Any

import pytest
from cobs import cobs
from vrhost import DoublePlant, Host, of

from protocol import Disable, Enable, MsgType, Ping, SetVoltages, Telemetry, frame
from protocol.golden import load_vectors
from rhino_hil.link.keepalive import KEEPALIVE_INTERVAL_S, answers_telemetry, keepalive_due
from virtual_rhino.model import SILENCE_PAUSE_US, DeviceModel

PERIOD_US = 1000  # the model's default rate, 1 kHz


class LoopLikeHost(Host):
    """A host that answers TELEMETRY exactly as the loop does (``keep_alive=False``: as it did before 1.1)."""

    def __init__(self, model: DeviceModel, keep_alive: bool = True) -> None:
        super().__init__(model)
        self.keep_alive = keep_alive
        self.last_tx_us = 0
        self.pings = self.commands = 0

    def run(self, duration_us: int) -> list[Telemetry]:
        """Let ``duration_us`` pass in 1-period steps, answering every TELEMETRY at the moment it arrives."""
        seen: list[Telemetry] = []
        end = self.now_us + duration_us
        while self.now_us < end:
            for tlm in of(Telemetry, self.wait(PERIOD_US)):
                seen.append(tlm)
                if answers_telemetry(tlm.state, tlm.status):
                    self.answer(tlm)
                    self.commands += 1
                    self.last_tx_us = self.now_us
                elif self.keep_alive and keepalive_due(self.now_us * 1e-6, self.last_tx_us * 1e-6):
                    self.send(Ping(7))
                    self.pings += 1
                    self.last_tx_us = self.now_us
        return seen


def _gaps_us(tl: list[Telemetry]) -> set[int]:
    return {b.device_time_us - a.device_time_us for a, b in pairwise(tl)}


def _loop_host(keep_alive: bool = True) -> LoopLikeHost:
    h = LoopLikeHost(DeviceModel(DoublePlant()), keep_alive)
    h.handshake()
    return h


def test_three_seconds_disabled_the_stream_never_pauses() -> None:
    h = _loop_host()
    tl = h.run(3_000_000)
    assert len(tl) >= 2998 and _gaps_us(tl) == {PERIOD_US}
    assert h.commands == 0  # no SET_VOLTAGES outside ENABLED: nothing for the device to NAK
    assert 3.0 / KEEPALIVE_INTERVAL_S - 1 <= h.pings <= 3.0 / KEEPALIVE_INTERVAL_S + 1
    assert h.model.rx_errors == 1  # only the lone 0x00 the handshake sends first (SPEC 2.4)


def test_disabled_then_enabled_then_disabled_never_pauses() -> None:
    h = _loop_host()
    tl = h.run(1_500_000)
    h.send(Enable())
    tl += h.run(1_500_000)
    assert h.model.state == 2 and h.commands >= 1400
    h.send(Ping(1))
    h.send(Disable())
    tl += h.run(1_500_000)
    assert _gaps_us(tl) == {PERIOD_US}
    assert h.model.rx_errors <= 3  # the lone 0x00, and SET_VOLTAGES in flight at DISABLE (NAK BAD_STATE)


def test_the_old_host_loses_the_stream_after_one_second() -> None:
    """The bug, reproduced: a host silent outside ENABLED sees the stream stop 1 s after its HELLO."""
    h = _loop_host(keep_alive=False)
    tl = h.run(3_000_000)
    assert max(t.device_time_us for t in tl) <= SILENCE_PAUSE_US + PERIOD_US
    assert len(tl) <= SILENCE_PAUSE_US // PERIOD_US + 1


SLOW_US = 10_000
"""The pause tests run the model at 100 Hz: the rule is about wall time, and 10x fewer ticks keep them quick."""


def _slow_host() -> Host:
    h = Host(DeviceModel(DoublePlant(), rate_hz=100))
    h.handshake()
    return h


def _quiet_then(h: Host, data: bytes) -> list[Telemetry]:
    """900 ms of silence, ``data``, then 900 ms more: the TELEMETRY of the second stretch."""
    h.wait(900_000)
    h.send_bytes(data)
    return of(Telemetry, h.wait(900_000))


def _streams(tl: list[Telemetry]) -> bool:
    return len(tl) >= 89 and _gaps_us(tl) == {SLOW_US}


def _paused(tl: list[Telemetry]) -> bool:
    return not [t for t in tl if t.device_time_us > SILENCE_PAUSE_US + SLOW_US]


def test_a_nakd_frame_is_a_valid_frame_for_the_pause() -> None:
    """SPEC 5.2: valid = framing, CRC and version right, whatever the answer (here NAK BAD_LENGTH)."""
    h = _slow_host()
    bad_length = frame(bytes([1, MsgType.PING, 1, 0, 1, 2, 3]))
    assert _streams(_quiet_then(h, bad_length))


def test_a_bad_state_set_voltages_is_a_valid_frame_for_the_pause() -> None:
    h = _slow_host()
    assert _streams(_quiet_then(h, h.enc.encode(SetVoltages(5, (0,) * 6))))


def test_a_duplicate_is_a_valid_frame_for_the_pause() -> None:
    h = _slow_host()
    h.send(Ping(1))
    h.enc.seq -= 1
    tl = _quiet_then(h, h.enc.encode(Ping(2)))
    assert h.model.decoder.rejected["duplicate"] == 1
    assert _streams(tl)


def test_a_bad_crc_or_another_version_is_not_a_valid_frame() -> None:
    for data in (
        cobs.encode(bytes([1, MsgType.PING, 1, 0, 1, 2, 3, 4, 0, 0])) + b"\x00",
        frame(bytes([2, MsgType.PING, 1, 0, 1, 2, 3, 4])),
    ):
        assert _paused(_quiet_then(_slow_host(), data)), data.hex(" ")


DEVICE_BAD_FRAMES = [v for v in load_vectors("bad_frames") if v["receiver"] == "device"]


@pytest.mark.parametrize("vec", DEVICE_BAD_FRAMES, ids=[v["name"] for v in DEVICE_BAD_FRAMES])
def test_the_device_pauses_exactly_as_each_bad_frame_vectors_valid_frame_says(vec: dict[str, Any]) -> None:
    """SPEC 5.2 and 7.1: ``valid_frame`` (or an accepted frame in the same bytes) keeps the stream going."""
    tl = _quiet_then(_slow_host(), bytes.fromhex(vec["bytes_hex"]))
    keeps = vec["valid_frame"] or bool(vec["accepted"])
    assert _streams(tl) if keeps else _paused(tl)
