"""A hostile board on a pty: the virtual Rhino with one thing wrong, served like ``virtual-rhino``.

``python hostile_device.py --frozen-encoders [--lockstep] [--scene table] [--record FILE]``
prints ``PTY /dev/pts/N`` and serves a device whose arm moves but whose encoders never change
(an unplugged encoder cable): everything else is the real :class:`virtual_rhino.model.DeviceModel`
and :class:`virtual_rhino.physics.Plant`, so the record shows what the motors were really given.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from virtual_rhino.cli import RecordWriter
from virtual_rhino.model import DeviceModel
from virtual_rhino.physics import Plant
from virtual_rhino.scene import load_scene
from virtual_rhino.server import PtyServer


class FrozenEncoderPlant(Plant):
    """The arm moves; its encoders report the counts of power-up forever."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._frozen = super().encoder_counts()

    def encoder_counts(self) -> tuple[int, ...]:
        return self._frozen


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--frozen-encoders", action="store_true")
    p.add_argument("--lockstep", action="store_true")
    p.add_argument("--scene", default="table")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--record")
    args = p.parse_args(argv)
    cls = FrozenEncoderPlant if args.frozen_encoders else Plant
    plant = cls(load_scene(args.scene), args.seed)
    recorder = RecordWriter(args.record, [m.name for m in plant.motor_table()]) if args.record else None
    model = DeviceModel(plant, lockstep=args.lockstep, seed=args.seed, record_sink=recorder, record_len=1000)
    try:
        with PtyServer(model) as server:
            server.install_signal_handlers()
            server.open()
            return server.serve()
    finally:
        if recorder is not None:
            recorder.close()


if __name__ == "__main__":
    sys.exit(main())
