"""``virtual-rhino``: the virtual Rhino XR-1 on a pseudo-terminal, and ``virtual-rhino bench``.

The first line on stdout is ``PTY /dev/pts/N`` (and again after every
``disconnect_after_s`` fault, with the new pty); nothing else is printed on
stdout, so a parent process can read that line and open the port.  Diagnostics
go to stderr.  SIGINT and SIGTERM end the process with exit code 0 after
removing the ``--link`` symlink.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import TextIO

from protocol import watchdog_range_ms
from protocol.errors import RhinoHilError

from .faults import parse_faults
from .model import RecordRow
from .violations import VIOLATIONS, check_violation, help_text

__all__ = ["RecordFileError", "RecordWriter", "build_parser", "main"]


class RecordFileError(RhinoHilError):
    """The ``--record`` file cannot be written."""


_FAULT_HELP = (
    "fault injection, KEY=VALUE[,KEY=VALUE...]: corrupt=P (per-byte bit-flip probability), "
    "drop=P (per-frame loss probability), latency_ms=X, jitter_ms=X, "
    "disconnect_after_s=T (the pty goes away every T s and comes back at the same --link), down_s=X"
)


class RecordWriter:
    """CSV of what the board drove each period (``--record FILE``), written in blocks.

    Columns: ``device_time_us, state, fault, applied_mv_<motor>...`` and then
    the ``extra`` columns (one row per period tick, device time unwrapped).

    Parameters
    ----------
    path
        File to (over)write.
    motor_names
        Names for the ``applied_mv_`` columns, in frame order.
    extra_names
        Names of further columns, filled by ``extra()`` at each row.
    extra
        Called once per row (at the tick, so it sees the plant of that instant).
    block_rows
        Rows buffered between writes.
    """

    def __init__(
        self,
        path: str,
        motor_names: Sequence[str],
        extra_names: Sequence[str] = (),
        extra: Callable[[], Sequence[float]] | None = None,
        block_rows: int = 1000,
    ) -> None:
        try:
            self._fh: TextIO | None = open(path, "w", encoding="ascii", newline="")  # noqa: SIM115
        except OSError as exc:
            raise RecordFileError(f"cannot write record file {path}: {exc}") from exc
        self._rows: list[str] = []
        self._block = block_rows
        self._extra = extra if extra_names else None
        cols = ["device_time_us", "state", "fault", *(f"applied_mv_{n}" for n in motor_names), *extra_names]
        self._fh.write(",".join(cols) + "\n")

    def __call__(self, row: RecordRow) -> None:
        """Append one row (the model's ``record_sink``)."""
        line = f"{row.device_time_us},{row.state},{row.fault},{','.join(map(str, row.applied_mv))}"
        if self._extra is not None:
            line += "," + ",".join(f"{x:.6g}" for x in self._extra())
        self._rows.append(line + "\n")
        if len(self._rows) >= self._block:
            self.flush()

    def flush(self) -> None:
        """Write buffered rows to the file."""
        if self._fh is not None and self._rows:
            self._fh.write("".join(self._rows))
            self._rows.clear()
            self._fh.flush()

    def close(self) -> None:
        """Flush and close; idempotent."""
        if self._fh is not None:
            self.flush()
            self._fh.close()
            self._fh = None


def build_parser() -> argparse.ArgumentParser:
    """The option parser of ``virtual-rhino`` (the bench has its own, see :mod:`virtual_rhino.bench`)."""
    from .model import DEFAULT_WATCHDOG_MS, RATES_HZ

    parser = argparse.ArgumentParser(
        prog="virtual-rhino",
        description="A virtual Rhino XR-1 with its interface board, serving protocol/SPEC.md on a pty.\n"
        "Prints 'PTY /dev/pts/N' as its first line. Run 'virtual-rhino bench --json' for the benchmark.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="violations (--violate NAME; each breaks exactly one SPEC rule):\n" + help_text(),
    )
    parser.add_argument(
        "--link", metavar="PATH", help="stable symlink to the pty (replaced atomically, removed at exit)"
    )
    parser.add_argument(
        "--scene",
        default="free",
        metavar="NAME|FILE",
        help="built-in scene (free table pad frame wall crank) or a scene TOML file (default free)",
    )
    parser.add_argument(
        "--scene-set",
        action="append",
        default=[],
        metavar="KEY=VALUE[,...]",
        help="override scene fields for this run, e.g. plane.table.damping_n_s_m=0,pen.rigid=true or ideal=true "
        "(repeatable; keys in docs/PHYSICS_INTERFACE.md)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="seed of every random draw (default 0)")
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="advance one period per SET_VOLTAGES answering the latest TELEMETRY (SPEC 5.5)",
    )
    parser.add_argument(
        "--rate",
        type=int,
        choices=RATES_HZ,
        default=RATES_HZ[-1],
        metavar="HZ",
        help=f"initial telemetry rate, one of {', '.join(map(str, RATES_HZ))} (default {RATES_HZ[-1]})",
    )
    parser.add_argument(
        "--watchdog-ms",
        type=int,
        default=DEFAULT_WATCHDOG_MS,
        metavar="MS",
        help=f"initial watchdog timeout (default {DEFAULT_WATCHDOG_MS}; CONFIGURE changes it)",
    )
    parser.add_argument("--faults", metavar="K=V,...", help=_FAULT_HELP)
    parser.add_argument(
        "--violate",
        metavar="NAME",
        choices=tuple(VIOLATIONS),
        help="break one SPEC rule on purpose: " + ", ".join(VIOLATIONS),
    )
    parser.add_argument(
        "--record",
        metavar="FILE",
        help="CSV, one row per period: device_time_us, state, fault, applied_mv_<motor>..., "
        "then the true tool force tool_f_r_n, tool_f_z_n, tool_tau_psi_nm",
    )
    return parser


RECORD_ROWS_IN_MEMORY = 1000
"""The process keeps only the last second of its record in memory (``--record FILE`` streams all of it);
the model's default history (for in-process tests) would otherwise cost ~14 MB of resident memory."""


def serve(args: argparse.Namespace) -> int:
    """Build the plant, the model and the pty server from parsed options and serve until a signal."""
    import signal

    from .faults import FaultInjector
    from .model import DeviceModel
    from .physics import Plant
    from .scene import load_scene, override_scene, parse_scene_sets
    from .server import PtyServer

    # Until the server installs its own handlers, SIGTERM ends start-up like SIGINT (exit code 0).
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    low_ms, high_ms = watchdog_range_ms(args.rate)
    if not low_ms <= args.watchdog_ms <= high_ms:
        print(f"virtual-rhino: error: --watchdog-ms {args.watchdog_ms} is outside SPEC 4.3's [{low_ms}, {high_ms}] ms "
              f"at {args.rate} Hz", file=sys.stderr)  # fmt: skip
        return 2
    faults = parse_faults(args.faults)
    violation = check_violation(args.violate)
    scene = load_scene(args.scene)
    for text in args.scene_set:
        scene = override_scene(scene, parse_scene_sets(text))
    plant = Plant(scene, args.seed)
    recorder = None
    if args.record:  # the true contact force (task frame, DESIGN section 1) rides along for the scene checks
        names = [mt.name for mt in plant.motor_table()]
        recorder = RecordWriter(args.record, names, ("tool_f_r_n", "tool_f_z_n", "tool_tau_psi_nm"), plant.tool_force_n)
    try:
        model = DeviceModel(
            plant,
            lockstep=args.lockstep,
            rate_hz=args.rate,
            watchdog_ms=args.watchdog_ms,
            seed=args.seed,
            faults=FaultInjector(faults, args.seed),
            violation=violation,
            record_sink=recorder,
            record_len=RECORD_ROWS_IN_MEMORY,
        )
        mode = "lockstep" if args.lockstep else f"real time at {args.rate} Hz"
        print(f"virtual-rhino: scene {args.scene}, seed {args.seed}, {mode}", file=sys.stderr)
        with PtyServer(model, link=args.link, faults=faults, fault_seed=args.seed) as server:
            server.install_signal_handlers()
            server.open()
            code = server.serve()
            print(
                f"virtual-rhino: stopped after {model.telemetry_seq} TELEMETRY, rx_errors {model.rx_errors}, "
                f"{server.bytes_lost} output bytes nobody read",
                file=sys.stderr,
            )
            return code
    finally:
        if recorder is not None:
            recorder.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``virtual-rhino``; returns the process exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    try:
        if args_list[:1] == ["bench"]:
            from .bench import main as bench_main

            return bench_main(args_list[1:])
        args = build_parser().parse_args(args_list)
        return serve(args)
    except RhinoHilError as exc:
        print(f"virtual-rhino: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    sys.exit(main())
