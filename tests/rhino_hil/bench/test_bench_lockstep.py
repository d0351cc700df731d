"""``rhino-hil bench lockstep``'s floor: the device model's share is measured inside the same cycles."""

from __future__ import annotations

from rhino_hil.benchmarks.lockstep import _floor_cycle_cpu_us


def test_the_floor_splits_into_the_device_and_the_host_pieces() -> None:
    floor_us, device_us = _floor_cycle_cpu_us("table", 1)
    assert 0.0 < device_us < floor_us  # the codec, Session and state cost something on the host side too
