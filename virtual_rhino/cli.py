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
from collections.abc import Sequence

from protocol.errors import RhinoHilError

from .faults import parse_faults
from .violations import VIOLATIONS, check_violation, help_text

__all__ = ["build_parser", "main"]

_FAULT_HELP = (
    "fault injection, KEY=VALUE[,KEY=VALUE...]: corrupt=P (per-byte bit-flip probability), "
    "drop=P (per-frame loss probability), latency_ms=X, jitter_ms=X, "
    "disconnect_after_s=T (the pty goes away every T s and comes back at the same --link), down_s=X"
)


def build_parser() -> argparse.ArgumentParser:
    """The option parser of ``virtual-rhino`` (the bench has its own, see :mod:`virtual_rhino.bench`)."""
    from .model import DEFAULT_WATCHDOG_MS, RATES_HZ

    parser = argparse.ArgumentParser(
        prog="virtual-rhino",
        description="A virtual Rhino XR-1 with its interface board, serving protocol/SPEC.md on a pty. "
        "Prints 'PTY /dev/pts/N' as its first line. Run 'virtual-rhino bench --json' for the benchmark.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="violations (--violate NAME; each breaks exactly one SPEC rule):\n" + help_text(),
    )
    parser.add_argument(
        "--link", metavar="PATH", help="stable symlink to the pty (replaced atomically, removed at exit)"
    )
    parser.add_argument("--scene", default="free", metavar="NAME|FILE",
                        help="built-in scene (free table pad frame wall crank) or a scene TOML file (default free)")
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="seed of every random draw (default 0)")
    parser.add_argument("--lockstep", action="store_true",
                        help="advance one period per SET_VOLTAGES answering the latest TELEMETRY (SPEC 5.5)")
    parser.add_argument("--rate", type=int, choices=RATES_HZ, default=RATES_HZ[-1], metavar="HZ",
                        help=f"initial telemetry rate, one of {', '.join(map(str, RATES_HZ))} (default {RATES_HZ[-1]})")
    parser.add_argument("--watchdog-ms", type=int, default=DEFAULT_WATCHDOG_MS, metavar="MS",
                        help=f"initial watchdog timeout (default {DEFAULT_WATCHDOG_MS}; CONFIGURE changes it)")
    parser.add_argument("--faults", metavar="K=V,...", help=_FAULT_HELP)
    parser.add_argument("--violate", metavar="NAME", choices=tuple(VIOLATIONS),
                        help="break one SPEC rule on purpose: " + ", ".join(VIOLATIONS))
    parser.add_argument("--record", metavar="FILE",
                        help="CSV of what the board drove each period: device_time_us, state, fault, applied_mv...")
    return parser


def serve(args: argparse.Namespace) -> int:
    """Build the plant, the model and the pty server from parsed options and serve until a signal."""
    import signal

    from .faults import FaultInjector
    from .model import DeviceModel
    from .physics import Plant
    from .scene import load_scene
    from .server import PtyServer, RecordWriter

    # Until the server installs its own handlers, SIGTERM ends start-up like SIGINT (exit code 0).
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    faults = parse_faults(args.faults)
    violation = check_violation(args.violate)
    plant = Plant(load_scene(args.scene), args.seed)
    recorder = RecordWriter(args.record, [mt.name for mt in plant.motor_table()]) if args.record else None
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
        )
        with PtyServer(model, link=args.link, faults=faults, fault_seed=args.seed) as server:
            server.install_signal_handlers()
            server.open()
            return server.serve()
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
