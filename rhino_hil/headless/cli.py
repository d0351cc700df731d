"""The command line of the headless room: ``rhino-hil run PROGRAM`` and ``rhino-hil scenario list|run``.

Argument parsing lives here, not in the domain modules: :mod:`rhino_hil.headless.playback` plays a
program through a loop client and :mod:`rhino_hil.headless.scenarios` builds and judges the thesis
demonstrations; both are usable from a script without argparse.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import IO, Any

from rhino_hil.errors import RhinoHilError
from rhino_hil.headless.playback import Progress, RunSummary, execute_program, program_with_impedance
from rhino_hil.headless.scenarios import SCENARIOS, _load_nominal, check_targets, run_scenario
from rhino_hil.teach.program import Program, load_program

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add ``rhino-hil run`` and ``rhino-hil scenario``."""
    _register_run(subparsers)
    _register_scenario(subparsers)


def _print_summary(summary: RunSummary, prog: Program, stream: IO[str]) -> None:
    names = [prog.waypoints[i].name for i in summary.waypoints_reached if 0 <= i < len(prog)]
    stream.write(f"program {summary.program!r}: {summary.state}")
    stream.write(f" after {summary.duration_s:.2f} s of device time\n")
    stream.write(f"  waypoints reached: {len(names)}/{len(prog)} ({', '.join(names) or 'none'})\n")
    stream.write(f"  peak tool force (UI-rate samples): {summary.peak_force_g:.1f} g\n")
    if summary.waypoints_missed:
        missed = [prog.waypoints[i].name for i in summary.waypoints_missed if 0 <= i < len(prog)]
        stream.write(f"  MISSED (segment ended with the tool off target): {', '.join(missed)}\n")
    if summary.trip:
        stream.write(f"  SAFETY TRIP: {summary.trip} {summary.trip_detail}\n")
    if summary.log_error:
        stream.write(f"  LOG INCOMPLETE: {summary.log_error}\n")


def _cmd_program_run(args: argparse.Namespace) -> int:
    from rhino_hil.loop import LoopClient
    from rhino_hil.report.cli import finish_run, log_for_report
    from rhino_hil.report.runinfo import RunRecorder

    prog = load_program(args.program)
    data = program_with_impedance(prog.to_dict(), args.impedance == "on")
    handler_args: dict[str, Any] = {"frame": prog.frame}
    progress = Progress(None if args.quiet else sys.stderr)
    with log_for_report(args.log, args.report) as log:  # a temporary log when only --report is given
        if log:
            handler_args["log_path"] = log
        recorder = RunRecorder(args.port)
        with LoopClient(args.port, handler_args=handler_args, rate_hz=args.rate, hold_at_s=0.0) as client:
            if args.speed is not None:
                client.command("speed_override", percent=args.speed)
            summary = execute_program(client, data, max_device_s=args.timeout, progress=progress,
                                      on_snapshot=recorder.on_snapshot)
            if log:
                try:
                    client.command("log", path=None)
                except RhinoHilError as exc:  # its last block failed: the summary still comes, with why
                    summary.log_error = str(exc)
        recorder.attach(data, [summary.to_dict()])
        if summary.trip == "log_write_failed" or summary.log_error:
            if args.report:
                summary.log_error = summary.log_error or "the log failed"
                print(f"rhino-hil: report not written: {summary.log_error}", file=sys.stderr)
        else:
            try:
                finish_run(log, args.report, recorder.to_dict())
            except (OSError, RhinoHilError) as exc:
                summary.log_error = f"run info or report not written: {exc}"
    if args.json:
        print(json.dumps(summary.to_dict(), indent=2))
    else:
        _print_summary(summary, prog, sys.stdout)
    if summary.state == "timeout":
        return 2
    ok = summary.finished and not summary.trip and not summary.waypoints_missed and not summary.log_error
    return 0 if ok else 1


def _register_run(subparsers: Any) -> None:
    """Add ``rhino-hil run PROGRAM``."""
    p = subparsers.add_parser("run", help="play a taught program headless and print a summary")
    p.add_argument("program", help="program file (TOML, see rhino_hil.teach.program)")
    p.add_argument("--port", default="spawn:?scene=table&lockstep=1", help="device URL (default: %(default)s)")
    p.add_argument("--impedance", choices=("on", "off"), default="on",
                   help="on: as programmed; off: every segment stiff position control")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--log", metavar="CSV", help="write every cycle to this CSV log")
    p.add_argument("--speed", type=float, metavar="PERCENT", help="speed override in percent (1-100)")
    p.add_argument("--rate", type=int, metavar="HZ",
                   help="telemetry rate (default: the best the device offers, up to 1000 Hz)")
    p.add_argument("--timeout", type=float, default=600.0, metavar="S", help="give up after S s of device time")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    from rhino_hil.report.cli import add_report_option

    add_report_option(p)
    p.set_defaults(func=_cmd_program_run)


def _cmd_list(args: argparse.Namespace) -> int:
    for sc in SCENARIOS.values():
        print(f"{sc.name:18s} scene {sc.scene:6s} {sc.description}")
    return 0


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def _cmd_scenario_run(args: argparse.Namespace) -> int:
    options: dict[str, Any] = {}
    if args.p_gain is not None:
        options["p_gain"] = args.p_gain
    for key, dest in (("env_stiffness", "k_env_n_m"), ("env_damping", "b_env_n_s_m"), ("latency_ms", "latency_ms"),
                      ("k_desired", "k_desired_n_m"), ("arithmetic", "arithmetic"), ("hold_s", "hold_s"),
                      ("friction_scale", "friction_scale"), ("kick_v", "kick_v")):
        if getattr(args, key, None) is not None:
            options[dest] = getattr(args, key)
    progress = Progress(None if args.quiet else sys.stderr)
    if args.save_program:
        from rhino_hil.teach.program import program_from_dict, save_program

        sc = SCENARIOS[args.name]
        nominal = {} if sc.scene_text is not None else _load_nominal(sc.scene)[0]
        designed = program_with_impedance(SCENARIOS[args.name].build(nominal, options), args.impedance == "on")
        save_program(program_from_dict(designed, args.name), args.save_program)
    from rhino_hil.report.cli import finish_run, log_for_report
    from rhino_hil.report.runinfo import RunRecorder

    with log_for_report(args.log, args.report) as log:  # a temporary log when only --report is given
        recorder = RunRecorder(f"spawn:?scene={SCENARIOS[args.name].scene}&lockstep=1&seed={args.seed}", "scenario")
        result = run_scenario(args.name, impedance=args.impedance == "on", seed=args.seed, options=options,
                              log_path=log, progress=progress, recorder=recorder, port=args.port)
        misses = check_targets(result)
        result["targets_met"] = not misses
        finish_run(log, args.report, recorder.to_dict(scenario=dict(result, target_misses=misses)))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            if key != "runs":
                print(f"{key:26s} {_fmt(value)}")
        for i, rep in enumerate(result.get("runs", [])):
            print(f"run {i + 1}: " + ", ".join(f"{k}={_fmt(v)}" for k, v in rep.items()))
    for miss in misses:
        print(f"target missed: {miss}", file=sys.stderr)
    return 1 if args.check and misses else 0


def _register_scenario(subparsers: Any) -> None:
    """Add ``rhino-hil scenario list|run``."""
    p = subparsers.add_parser("scenario", help="the thesis demonstrations on a virtual Rhino")
    sub = p.add_subparsers(dest="scenario_command", metavar="ACTION")
    lst = sub.add_parser("list", help="list the scenarios")
    lst.set_defaults(func=_cmd_list)
    run = sub.add_parser("run", help="run one scenario and print its metrics")
    run.add_argument("name", choices=sorted(SCENARIOS))
    run.add_argument("--impedance", choices=("on", "off"), default="on")
    run.add_argument("--json", action="store_true", help="print the metrics as JSON")
    run.add_argument("--seed", type=int, default=1, help="device seed: draws the hidden surface offset")
    run.add_argument("--p-gain", type=float, help="workspace gain P on the compliant axis (thesis Fig. 4-2)")
    run.add_argument("--env-stiffness", type=float, metavar="N/m", help="stiff-surface: plate stiffness K_E")
    run.add_argument("--env-damping", type=float, metavar="N s/m", help="stiff-surface: plate damping B_E (default 0)")
    run.add_argument("--latency-ms", type=float, metavar="X", help="stiff-surface: sample-to-command latency")
    run.add_argument("--k-desired", type=float, metavar="N/m", help="stiff-surface: desired vertical stiffness K_z")
    run.add_argument("--arithmetic", choices=("float", "thesis"),
                     help="stiff-surface: host controller arithmetic (thesis: 16-bit integers, 1-degree sine table)")
    run.add_argument("--hold-s", type=float, help="stiff-surface: time pressing")
    run.add_argument("--friction-scale", type=float, metavar="X",
                     help="stiff-surface: the arm joints' Coulomb friction as a multiple of the device's "
                          "(default 0: the linear loop the prediction analyses; 1: the 0.8 V deadband)")
    run.add_argument("--kick-v", type=float, metavar="V",
                     help="stiff-surface: size of the reference step at the kick, as the P term's jump (default 3)")
    run.add_argument("--log", metavar="CSV", help="keep the per-cycle log here")
    run.add_argument("--port", default="spawn:", metavar="URL",
                     help="spawn: URL of the device, e.g. 'spawn:?device=firmware' (default %(default)s)")
    run.add_argument("--save-program", metavar="TOML", help="also write the designed program to this file")
    run.add_argument("--check", action="store_true", help="exit 1 when a writing target is missed")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    from rhino_hil.report.cli import add_report_option

    add_report_option(run)
    run.set_defaults(func=_cmd_scenario_run)
