"""What the host knows about a device: :class:`DeviceDescription`, parsed from INFO."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol import DeviceKind, Info, InfoFlags

__all__ = ["HOST_VOLTAGE_LIMIT_MV", "DeviceDescription"]

HOST_VOLTAGE_LIMIT_MV = 12_000
"""The host's own rating of the motors it drives: the XR-1's 12 V DC gear motors (thesis §4.2,
field notes). A device's INFO can lower the host's clamp, never raise it (30 V to 12 V motors
would burn them)."""


@dataclass(frozen=True)
class DeviceDescription:
    """A device's identity and scales, from its INFO message (SPEC 4.2).

    Attributes
    ----------
    joint_names
        Motor names in frame order (``elbow``, ``shoulder``, ``waist`` ... on the XR-1).
    counts_per_rad
        Encoder counts per radian of joint motion, per motor.
    cell_names
        Load-cell channel names in frame order.
    counts_per_gram
        Raw ADC counts per gram-force, per channel.
    cell_range_g
        Rated range of each channel in grams.
    rates_hz
        Supported telemetry rates.
    voltage_limit_mv
        Largest magnitude the host will command: the smaller of the device's INFO and the host's
        :data:`HOST_VOLTAGE_LIMIT_MV`.
    watchdog_default_ms
        The device's default watchdog timeout as INFO says it (the host never sends a CONFIGURE
        outside SPEC 4.3's range, whatever this says).
    info_voltage_limit_mv
        What the device's INFO claimed, for the record.
    """

    kind: DeviceKind
    lockstep: bool
    firmware: tuple[int, int, int]
    serial: str
    proto_version: tuple[int, int]
    joint_names: tuple[str, ...]
    counts_per_rad: np.ndarray
    cell_names: tuple[str, ...]
    counts_per_gram: np.ndarray
    cell_range_g: np.ndarray
    rates_hz: tuple[int, ...]
    voltage_limit_mv: int
    watchdog_default_ms: int
    info_voltage_limit_mv: int = 0

    @classmethod
    def from_info(cls, info: Info, *, host_voltage_limit_mv: int = HOST_VOLTAGE_LIMIT_MV) -> DeviceDescription:
        """Build the description from a decoded INFO message, capped by the host's own motor rating."""
        return cls(
            kind=DeviceKind(info.device_kind) if info.device_kind in (0, 1) else DeviceKind.BOARD,
            lockstep=bool(info.flags & InfoFlags.LOCKSTEP),
            firmware=info.firmware,
            serial=info.serial,
            proto_version=(info.proto_major, info.proto_minor),
            joint_names=tuple(m.name for m in info.motors),
            counts_per_rad=np.array([m.counts_per_rad for m in info.motors], dtype=float),
            cell_names=tuple(c.name for c in info.cells),
            counts_per_gram=np.array([c.counts_per_gram for c in info.cells], dtype=float),
            cell_range_g=np.array([c.range_g for c in info.cells], dtype=float),
            rates_hz=info.rates_hz,
            voltage_limit_mv=min(info.voltage_limit_mv, host_voltage_limit_mv),
            watchdog_default_ms=info.watchdog_default_ms,
            info_voltage_limit_mv=info.voltage_limit_mv,
        )

    @property
    def n_motors(self) -> int:
        """Number of motors."""
        return len(self.joint_names)

    @property
    def n_cells(self) -> int:
        """Number of load-cell channels."""
        return len(self.cell_names)

    def joint_index(self, name: str) -> int:
        """Index of the motor called ``name``."""
        return self.joint_names.index(name)

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready view (for ``rhino-hil info --json``)."""
        return {
            "kind": self.kind.name.lower(),
            "lockstep": self.lockstep,
            "firmware": ".".join(map(str, self.firmware)),
            "serial": self.serial,
            "protocol": f"{self.proto_version[0]}.{self.proto_version[1]}",
            "joints": [
                {"name": n, "counts_per_rad": float(c)}
                for n, c in zip(self.joint_names, self.counts_per_rad, strict=True)
            ],
            "cells": [
                {"name": n, "counts_per_gram": float(c), "range_g": float(r)}
                for n, c, r in zip(self.cell_names, self.counts_per_gram, self.cell_range_g, strict=True)
            ],
            "rates_hz": list(self.rates_hz),
            "voltage_limit_mv": self.voltage_limit_mv,
            "watchdog_default_ms": self.watchdog_default_ms,
        }
