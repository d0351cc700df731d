"""``ImpedanceApp.step`` in process: in contact with the table, timed per cycle and per stage.

Part of ``rhino-hil bench loop --handler app`` (issue 16) and usable alone
(``python -m rhino_hil.benchmarks.app_step``).  A lockstep ``sim:`` device on the table
scene, the app with the writing preset and impedance on, is driven onto the table
deterministically: a go-to above the table, then a go-to onto a point below it, and cycles
until the tool's vertical force is in the writing band.  There every cycle keeps the load
cells, the reference model, ``J^-1`` and the supervisor busy, and the log row is written.
Then, on the same cycles of the same run:

- ``app``: :meth:`ImpedanceApp.step` timed alone;
- ``hold``: :class:`~rhino_hil.testing.handlers.HoldHandler` given the same states (the
  baseline every ratio uses);
- ``stages``: a second pass with each stage's method wrapped in a timer, the per-stage
  breakdown: forces (load cells -> tool force -> task frame), state (TELEMETRY -> RobotState),
  motion (the reference's source), reference model, impedance/J^-1 (the rest of
  :meth:`ImpedanceController.step`), regulator, supervisor, log row, and ``other`` (what
  ``app.step`` does around them).  The wrappers add their own cost, so the stages sum to more
  than the unwrapped step; compare stages with each other.

Medians of per-cycle times in microseconds; the machine is shared, so only ratios within one
run mean much.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CONTACT_PROGRAM", "WRITING_BAND_G", "StageTimer", "run_app_step"]

WRITING_BAND_G = (10.0, 200.0)
"""Pen force band of the writing demo (thesis §4.5, :mod:`rhino_hil.control.defaults`), grams."""

CONTACT_PROGRAM: dict[str, Any] = {
    "version": 1, "name": "bench-contact", "frame": "cylindrical",
    "defaults": {"speed_mm_s": 40.0, "accel_mm_s2": 200.0, "impedance": True, "preset": "writing"},
    "waypoints": [
        {"name": "above", "r_m": 0.27, "z_m": 0.085, "psi_rad": 0.0},
        # 10 mm below the lowest table the scene allows (0.05 - 0.0254 m): the writing preset's
        # design point (defaults: K_z 20 N/m gives 20-150 g over the uncertainty).
        # Down at 10 mm/s: an impact at that speed peaked at 97 g (measured, rhino_hil.headless.scenarios);
        # faster, a late loop under load can hit the tool-force limit.
        {"name": "on the table", "r_m": 0.27, "z_m": 0.0146, "psi_rad": 0.0, "speed_mm_s": 10.0, "contact": True},
    ],
}  # fmt: skip
"""Above the table, then onto it with the writing preset (the go-to targets of the benchmark)."""

_NS_TO_US = 1e-3


class StageTimer:
    """Per-call times (ns) of wrapped callables, by stage name."""

    def __init__(self) -> None:
        self.ns: dict[str, list[int]] = {}
        self._active = False

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` timed into stage ``name`` while :meth:`recording`."""
        samples = self.ns.setdefault(name, [])
        clock = time.perf_counter_ns

        def timed(*args: Any, **kwargs: Any) -> Any:
            if not self._active:
                return fn(*args, **kwargs)
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                samples.append(clock() - t0)

        return timed

    @contextmanager
    def recording(self) -> Iterator[None]:
        """Record while inside."""
        self._active = True
        try:
            yield
        finally:
            self._active = False

    def clear(self) -> None:
        """Forget the samples."""
        for v in self.ns.values():
            v.clear()


def _percentiles_us(ns: list[int]) -> dict[str, float]:
    if not ns:
        return {"p50": math.nan, "p99": math.nan, "mean": math.nan, "n": 0}
    a = np.asarray(ns, dtype=float) * _NS_TO_US
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "mean": float(a.mean()),
            "n": len(ns)}


class _ContactRig:
    """A lockstep device on the table scene and an ImpedanceApp writing on it (writing preset, impedance on)."""

    def __init__(self, log_dir: str, seed: int) -> None:
        from rhino_hil.link.session import Session
        from rhino_hil.link.transport import open_transport
        from rhino_hil.teach.application import ImpedanceApp

        self.transport = open_transport(f"sim:?scene=table&seed={seed}&lockstep=1")
        self.session = Session(self.transport)
        self.device = self.session.handshake()
        self.session.configure(1000)
        self.app = ImpedanceApp(preset="writing", impedance=True, log_path=str(Path(log_dir) / "bench-cycles.csv"))
        self.app.start(self.device, 1e-3)

    def close(self) -> None:
        self.app.close()
        self.transport.close()

    def cycle(self, step: Callable[[Any], np.ndarray] | None = None, *, keep: list[Any] | None = None) -> Any:
        """One lockstep cycle through ``step`` (default the app's); returns the state."""
        from rhino_hil.loop.contract import state_from_telemetry

        sample = self.session.read_telemetry(2.0)
        if sample is None:
            raise RuntimeError("no telemetry from the in-process device")
        state = state_from_telemetry(sample.telemetry, self.device, sample.t_s)
        volts = (step or self.app.step)(state)
        self.session.send_voltages(state.telemetry_seq, volts)
        self.app.drain_events()
        if keep is not None:
            keep.append((state, sample.telemetry))
        return state

    def tool_z_g(self) -> float:
        forces = self.app.snapshot().forces
        return float(forces.tool_g[2]) if forces is not None else math.nan

    def playing(self) -> bool:
        return self.app.snapshot().playback.state in ("goto", "running")

    def into_contact(self, max_s: float = 20.0) -> float:
        """Enable, go above the table, go onto it; cycle until f_z is in the writing band. Returns f_z (g)."""
        for _ in range(300):  # tare in free air
            self.cycle()
        self.session.enable()
        self.app.command("enable", {})
        self.app.command("program_set", {"program": CONTACT_PROGRAM})
        for index in (0, 1):
            self.cycle()
            self.app.command("goto", {"index": index})
            for _ in range(int(max_s * 1000)):
                self.cycle()
                if not self.playing():
                    break
        lo, hi = WRITING_BAND_G
        for _ in range(int(max_s * 1000)):
            self.cycle()
            f = self.tool_z_g()
            if lo <= f <= hi:
                break
        else:
            raise RuntimeError(f"the pen never reached the writing band (f_z {self.tool_z_g():.1f} g)")
        for _ in range(500):  # settle
            self.cycle()
        f = self.tool_z_g()
        if not lo <= f <= hi or self.app.trip is not None:
            raise RuntimeError(f"not writing: f_z {f:.1f} g, trip {self.app.trip}")
        return f


def _instrument(app: Any, timer: StageTimer) -> Callable[[], None]:
    """Wrap each stage of ``app.step`` in ``timer``; returns the undo."""
    import rhino_hil.teach.application as application

    undo: list[Callable[[], None]] = []

    def on_instance(obj: Any, attr: str, stage: str) -> None:
        setattr(obj, attr, timer.wrap(stage, getattr(obj, attr)))
        undo.append(lambda: delattr(obj, attr))

    def on_module(mod: Any, attr: str, stage: str) -> None:
        orig = getattr(mod, attr)
        setattr(mod, attr, timer.wrap(stage, orig))
        undo.append(lambda: setattr(mod, attr, orig))

    def first(obj: Any, *names: str) -> str:  # the cycle's method: the float path where the code has one
        return next(n for n in names if hasattr(obj, n))

    on_instance(app.forces, "update", "forces")
    on_module(application, first(application, "task_force_values", "task_force"), "forces_task_frame")
    on_instance(app.motion, "advance", "motion")
    on_instance(app.ctrl, first(app.ctrl, "step_values", "step"), "controller")
    on_instance(app.ctrl.reference_model, "advance", "reference_model")
    on_instance(app.ctrl.regulator, first(app.ctrl.regulator, "step_values", "step"), "regulator")
    on_instance(app.supervisor, "check", "supervisor")
    on_instance(app.supervisor, first(app.supervisor, "filter_values", "filter_volts"), "supervisor_filter")
    on_instance(app, "_log_row", "log_row")

    def restore() -> None:
        for u in reversed(undo):
            u()

    return restore


def run_app_step(cycles: int = 5000, rounds: int = 5, seed: int = 1) -> dict[str, Any]:
    """Time ``ImpedanceApp.step`` in contact against the hold handler on the same states.

    Parameters
    ----------
    cycles
        Cycles per round and per handler.
    rounds
        Repetitions; each figure is the median over rounds.
    seed
        Table-height seed of the scene.
    """
    from rhino_hil.loop.contract import state_from_telemetry
    from rhino_hil.testing.handlers import HoldHandler

    clock = time.perf_counter_ns
    with tempfile.TemporaryDirectory() as tmp:
        rig = _ContactRig(tmp, seed)
        try:
            f_start = rig.into_contact()
            hold = HoldHandler()
            hold.start(rig.device, 1e-3)
            hold.command("enable", {})
            per_round: dict[str, list[dict[str, float]]] = {"app": [], "hold": [], "state": []}
            timer = StageTimer()
            stage_rounds: list[dict[str, dict[str, float]]] = []
            app_ns: list[int] = []

            def timed_app(state: Any) -> np.ndarray:
                t0 = clock()
                out = rig.app.step(state)
                app_ns.append(clock() - t0)
                return out

            for _ in range(rounds):
                states: list[Any] = []
                app_ns.clear()
                for _ in range(cycles):
                    rig.cycle(timed_app, keep=states)
                hold_ns: list[int] = []
                for st, _ in states:  # the same states, the hold handler's step alone
                    t0 = clock()
                    hold.step(st)
                    hold_ns.append(clock() - t0)
                state_ns: list[int] = []
                for st, tlm in states:  # TELEMETRY -> RobotState (the loop does it before every step)
                    t0 = clock()
                    state_from_telemetry(tlm, rig.device, st.t_s)
                    state_ns.append(clock() - t0)
                per_round["app"].append(_percentiles_us(app_ns))
                per_round["hold"].append(_percentiles_us(hold_ns))
                per_round["state"].append(_percentiles_us(state_ns))
                restore = _instrument(rig.app, timer)
                try:
                    timer.clear()
                    with timer.recording():
                        for _ in range(cycles):
                            rig.cycle(timer.wrap("step", rig.app.step))
                finally:
                    restore()
                stage_rounds.append({k: _percentiles_us(v) for k, v in timer.ns.items()})
            f_end = rig.tool_z_g()
            tripped = rig.app.trip is not None
        finally:
            rig.close()

    def med(which: str, key: str) -> float:
        return float(statistics.median(r[key] for r in per_round[which]))

    stages = {name: float(statistics.median(r[name]["p50"] for r in stage_rounds)) for name in stage_rounds[0]}
    stages["impedance_jinv"] = stages["controller"] - stages["reference_model"] - stages["regulator"]
    stages["supervisor"] = stages.pop("supervisor") + stages.pop("supervisor_filter")
    stages["forces"] = stages.pop("forces") + stages.pop("forces_task_frame")
    stages["state"] = med("state", "p50")
    stages["other"] = stages["step"] - sum(
        stages[k] for k in ("forces", "motion", "controller", "supervisor", "log_row")
    )
    out: dict[str, Any] = {
        "step_p50_us": med("app", "p50"),
        "step_p99_us": med("app", "p99"),
        "step_mean_us": med("app", "mean"),
        "hold_step_p50_us": med("hold", "p50"),
        "hold_step_p99_us": med("hold", "p99"),
        "state_p50_us": med("state", "p50"),
        "stages_p50_us": {k: stages[k] for k in (
            "state", "forces", "motion", "reference_model", "impedance_jinv", "regulator", "supervisor", "log_row",
            "other", "step")},
        "stages_note": "p50 of each stage with timing wrappers on (they add their own cost); 'step' is the "
                       "wrapped total, 'other' what app.step does around the stages",
        "contact_f_z_g": [f_start, f_end],
        "tripped": tripped,
        "cycles": cycles,
        "rounds": rounds,
    }
    out["ratios"] = {"step_p50": out["step_p50_us"] / out["hold_step_p50_us"],
                     "step_p99": out["step_p99_us"] / out["hold_step_p99_us"]}
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m rhino_hil.benchmarks.app_step [--cycles N] [--rounds R] [--json]``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--cycles", type=int, default=5000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    r = run_app_step(args.cycles, args.rounds)
    if args.json:
        json.dump(r, sys.stdout, indent=2)
        print()
        return 0
    print(f"app step p50 {r['step_p50_us']:.1f} us p99 {r['step_p99_us']:.1f} us; hold p50 "
          f"{r['hold_step_p50_us']:.1f} p99 {r['hold_step_p99_us']:.1f}; ratios p50 {r['ratios']['step_p50']:.2f}x "
          f"p99 {r['ratios']['step_p99']:.2f}x; f_z {r['contact_f_z_g'][0]:.0f}..{r['contact_f_z_g'][1]:.0f} g")
    for k, v in r["stages_p50_us"].items():
        print(f"  {k:<16}{v:8.1f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
