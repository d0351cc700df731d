"""The virtual Rhino's physics as a child process of the C firmware: ``python -m virtual_rhino.plant_link``.

The native build of the board firmware (``firmware/native/``) runs the portable C core
on a pty exactly like ``virtual-rhino``; its HAL has no physics of its own.  It starts
this module as a child and exchanges fixed-size little-endian records with it over the
child's stdin and stdout, one per plant step (the coupling of ArduPilot's SITL: the
firmware owns time and the protocol, the simulator owns the world).  So the Python
:class:`~virtual_rhino.physics.Plant` and the scenes stay the one physics of the
project, and a run through the C firmware integrates exactly what the Python device
integrates: the same :meth:`Plant.step` calls with the same volts and step lengths.

Records (``firmware/native/plant_link.h`` is the C side of the same layout):

- at start, child to firmware, :data:`DESCRIPTION` (198 bytes): magic ``RHPL``, motor
  count, cell count, then 8 motor slots (name ``char[8]``, counts per radian x 1000
  ``u32``) and 8 cell slots (name ``char[6]``, counts per gram x 1000 ``u32``, range in
  grams ``u16``), as INFO reports them (SPEC 4.2);
- firmware to child, :data:`REQUEST` (24 bytes): ``op u32`` (1 step, 2 step and sample,
  3 quit), ``dt_us u32``, ``mv i16[8]`` (the volts held during the step, mV);
- child to firmware, after op 2 only, :data:`SAMPLE` (76 bytes): ``encoder_counts
  i32[8]``, ``cell_raw i16[8]``, ``limits u16``, ``cell_saturated u16``, the true tool
  force ``f64[3]`` (``tool_force_n``, for ``--record``).

End of input (the firmware exited) ends the child with exit code 0.
"""

from __future__ import annotations

import argparse
import struct
import sys
from collections.abc import Sequence
from typing import BinaryIO

from protocol.errors import RhinoHilError

__all__ = [
    "DESCRIPTION",
    "MAGIC",
    "MAX_CELLS",
    "MAX_MOTORS",
    "OP_QUIT",
    "OP_SAMPLE",
    "OP_STEP",
    "REQUEST",
    "SAMPLE",
    "main",
    "serve",
]

MAGIC = b"RHPL"
"""First four bytes of the description record."""
MAX_MOTORS = 8
"""Motor slots in every record (the firmware's ``CFG_MAX_MOTORS``)."""
MAX_CELLS = 8
"""Load-cell slots in every record (the firmware's ``CFG_MAX_CELLS``)."""
OP_STEP, OP_SAMPLE, OP_QUIT = 1, 2, 3
"""Request operations: integrate only; integrate and answer with a sample; end."""
DESCRIPTION = struct.Struct("<4sBB" + "8sI" * MAX_MOTORS + "6sIH" * MAX_CELLS)
REQUEST = struct.Struct(f"<II{MAX_MOTORS}h")
SAMPLE = struct.Struct(f"<{MAX_MOTORS}i{MAX_CELLS}hHH3d")


def _read_exact(stream: BinaryIO, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = stream.read(n - len(data))
        if not chunk:
            return b""
        data += chunk
    return data


def serve(plant: object, stdin: BinaryIO, stdout: BinaryIO) -> int:
    """Answer requests on ``stdin``/``stdout`` until end of input or OP_QUIT; returns the steps taken.

    Parameters
    ----------
    plant
        A :class:`~virtual_rhino.physics.Plant` (anything with its methods).
    stdin, stdout
        Binary streams of the firmware's pipes.
    """
    from .physics import Plant
    from .server import freeze_startup_heap

    assert isinstance(plant, Plant)
    motors = tuple(plant.motor_table())
    cells = tuple(plant.cell_table())
    if len(motors) > MAX_MOTORS or len(cells) > MAX_CELLS:
        raise RhinoHilError(f"plant has {len(motors)} motors, {len(cells)} cells; the link carries 8 each")
    n = len(motors)
    fields: list[object] = [MAGIC, n, len(cells)]
    for i in range(MAX_MOTORS):
        fields += [motors[i].name.encode("ascii"), motors[i].counts_per_rad_milli] if i < n else [b"", 0]
    for i in range(MAX_CELLS):
        c = cells[i] if i < len(cells) else None
        fields += [c.name.encode("ascii"), c.counts_per_gram_milli, c.range_g] if c else [b"", 0, 0]
    stdout.write(DESCRIPTION.pack(*fields))
    stdout.flush()
    pad_m, pad_c = (0,) * (MAX_MOTORS - n), (0,) * (MAX_CELLS - len(cells))
    freeze_startup_heap()  # the firmware waits for every SAMPLE: no full collection of the start-up heap
    steps = 0
    held: tuple[int, ...] = ()
    volts: tuple[float, ...] = (0.0,) * n
    while True:
        rec = _read_exact(stdin, REQUEST.size)
        if not rec:
            return steps
        op, dt_us, *mv = REQUEST.unpack(rec)
        if op == OP_QUIT:
            return steps
        if dt_us > 0:
            cur = tuple(mv[:n])
            if cur != held:  # the same float tuple as DeviceModel._update_outputs makes
                held, volts = cur, tuple([v * 1e-3 for v in cur])
            plant.step(volts, dt_us * 1e-6)
            steps += 1
        if op == OP_SAMPLE:
            stdout.write(SAMPLE.pack(*plant.encoder_counts(), *pad_m, *plant.cell_raw(), *pad_c,
                                     plant.limit_bits() & 0xFFFF, plant.cell_saturated_bits() & 0xFFFF,
                                     *plant.tool_force_n()))  # fmt: skip
            stdout.flush()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: build the plant of ``--scene``/``--seed`` and serve the firmware on stdin/stdout."""
    p = argparse.ArgumentParser(prog="python -m virtual_rhino.plant_link", description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="free", help="built-in scene or scene TOML file (default free)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw (default 0)")
    args = p.parse_args(argv)
    from .physics import Plant
    from .scene import load_scene

    try:
        plant = Plant(load_scene(args.scene), args.seed)
        serve(plant, sys.stdin.buffer, sys.stdout.buffer)
    except RhinoHilError as exc:
        print(f"plant_link: error: {exc}", file=sys.stderr)
        return 1
    except (BrokenPipeError, KeyboardInterrupt):
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
