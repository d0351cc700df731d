"""Recorded lockstep traces of :class:`ImpedanceApp`: the inputs of every cycle and what the app made of them.

Issue 16 made ``ImpedanceApp.step`` cheaper; its results must stay identical (to 1e-12) to the
code before.  :data:`SCENARIOS` drive the in-process rig (:mod:`app_rig`) through free-air jogs,
writing in contact with the table, a program run, gain changes mid-run and a supervisor trip.
:class:`Recorder` keeps, per cycle, the TELEMETRY as received (its flat tuple) and the device time,
the commands the app was given before that cycle, and the app's outputs: the volts it returned,
``x_d``, the joint targets, the task reference and whether it tripped; and every
:data:`LOG_EVERY`-th row of the app's CSV log.  :func:`replay` feeds the same TELEMETRY and
commands to a fresh app (no device: open loop) and returns the same outputs for comparison.

Recorded with the code before the optimisation by running this file (first at ``ca31ced``; recorded again
at ``22a1136``, the tree the optimisation was merged into, whose issue-19 approach and new physics
changed the closed-loop runs; the comparison is open loop, so either is a valid reference)::

    PYTHONPATH=$PWD python tests/rhino_hil/teach/traces.py   # writes tests/data/control/app_traces.npz

Never re-record to make a failing comparison pass: the file is the reference.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from protocol import DeviceKind, Telemetry
from rhino_hil.device import DeviceDescription
from rhino_hil.errors import CommandError, SafetyTrip
from rhino_hil.loop.contract import state_from_telemetry
from rhino_hil.teach.application import ImpedanceApp
from rhino_hil.teach.datalog import read_log

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from app_rig import Rig

TRACE_FILE = Path(__file__).resolve().parents[2] / "data" / "control" / "app_traces.npz"
"""Where the reference traces live."""
LOG_HASH_FILE = TRACE_FILE.with_name("app_traces_log_sha256.json")
"""SHA-256 of the whole CSV log text of each scenario's replay with the code before issue 16
(written by ``traces.py --log-hashes`` run on that code)."""
LOG_EVERY = 25
"""Every this many cycles the log row is kept."""
POSE_EVERY = 10
"""Every this many cycles ``x_d``, the joint targets and ``r`` are kept (the volts of every cycle are)."""


class Recorder(Rig):
    """The rig, keeping what :func:`replay` needs and what the app produced."""

    def __init__(self, log_dir: str, scene: str = "table", seed: int = 1, **app_args: Any) -> None:
        self.app_args = dict(app_args)
        self.log_file = str(Path(log_dir) / "cycles.csv")
        super().__init__(scene=scene, seed=seed, log_path=self.log_file, log_block_rows=50, **app_args)
        self.commands: list[tuple[int, str, dict[str, Any], bool]] = []
        self.tlm: list[tuple[int, ...]] = []
        self.t_s: list[float] = []
        self.out: list[list[float]] = []
        self.cycle = 0

    def cmd(self, command: str, /, **args: Any) -> Any:
        try:
            result = self.app.command(command, args)
        except CommandError:
            self.commands.append((self.cycle, command, args, False))
            raise
        self.commands.append((self.cycle, command, args, True))
        return result

    def enable(self) -> None:
        self.session.enable()
        self.cmd("enable")

    def run(self, seconds: float, until: Callable[[Rig], bool] | None = None) -> int:
        n = round(seconds * 1000)
        for k in range(n):
            sample = self.session.read_telemetry(2.0)
            assert sample is not None
            self.tlm.append(tuple(sample.telemetry._v))
            self.t_s.append(sample.t_s)
            self.state = state_from_telemetry(sample.telemetry, self.device, sample.t_s)
            tripped = False
            try:
                volts = self.app.step(self.state)
            except SafetyTrip as exc:
                self.trips.append(exc)
                tripped = True
                volts = np.zeros(self.device.n_motors)
            self.out.append(outputs(self.app, volts, tripped))
            self.cycle += 1
            self.session.send_voltages(self.state.telemetry_seq, volts)
            if tripped:
                self.session.stop()
                continue
            self.events.extend(self.app.drain_events())
            if until is not None and until(self):
                return k + 1
        return n


def outputs(app: ImpedanceApp, volts: np.ndarray, tripped: bool) -> list[float]:
    """One cycle's outputs: volts (6), x_d (3), joint targets (6), r (3), tripped (1)."""
    ctrl = app.ctrl
    return [*np.asarray(volts, dtype=float).tolist(), *ctrl.x_d.tolist(), *ctrl.joint_targets_rad.tolist(),
            *ctrl.r.tolist(), float(tripped)]


# ----------------------------------------------------------------------------- scenarios

FREE_AIR: dict[str, Any] = {
    "version": 1, "name": "square", "frame": "cylindrical",
    "defaults": {"speed_mm_s": 40.0, "accel_mm_s2": 200.0, "impedance": True, "preset": "stiff"},
    "waypoints": [
        {"name": "a", "r_m": 0.23, "z_m": 0.15, "psi_rad": 0.0, "dwell_s": 0.2},
        {"name": "b", "r_m": 0.25, "z_m": 0.14, "psi_rad": 0.05, "dwell_s": 0.2},
        {"name": "c", "r_m": 0.23, "z_m": 0.145, "psi_rad": 0.0, "dwell_s": 0.3},
    ],
}  # fmt: skip

WRITE: dict[str, Any] = {
    "version": 1, "name": "write", "frame": "cylindrical",
    "defaults": {"speed_mm_s": 40.0, "accel_mm_s2": 200.0, "impedance": True, "preset": "writing"},
    "waypoints": [
        {"name": "above", "r_m": 0.27, "z_m": 0.085, "psi_rad": 0.0},
        {"name": "down", "r_m": 0.27, "z_m": 0.012, "psi_rad": 0.0, "speed_mm_s": 30.0, "contact": True},
        {"name": "stroke", "r_m": 0.25, "z_m": 0.012, "psi_rad": 0.06, "speed_mm_s": 30.0, "contact": True},
        {"name": "hold", "r_m": 0.25, "z_m": 0.012, "psi_rad": 0.06, "dwell_s": 0.3, "contact": True},
    ],
}  # fmt: skip


def _free_air_jog(rig: Recorder) -> None:
    rig.run(0.3)
    rig.enable()
    rig.run(0.1)
    for _ in range(3):
        rig.cmd("jog", space="joint", axis="shoulder", direction=1)
        rig.run(0.1)
    rig.cmd("jog_stop")
    rig.run(0.2)
    rig.cmd("jog", space="cylindrical", axis="z", direction=-1, mode="step", step="medium")
    rig.run(0.5)
    rig.cmd("jog", space="cartesian", axis="y", direction=1)
    rig.run(0.2)
    rig.cmd("speed_override", percent=40)
    rig.cmd("jog", space="cartesian", axis="x", direction=-1)
    rig.run(0.4)
    rig.cmd("preset", name="writing")
    rig.run(0.1)
    rig.cmd("impedance", on=False)
    rig.run(0.1)
    rig.cmd("impedance", on=True)
    rig.run(0.1)


def _writing_contact(rig: Recorder) -> None:
    rig.run(0.3)
    rig.enable()
    rig.run(0.05)
    rig.cmd("program_set", program=WRITE)
    rig.cmd("run")
    rig.run(9.0, until=lambda r: r.snap().playback.state not in ("running", "pausing"))
    rig.run(0.3)


def _program_run(rig: Recorder) -> None:
    rig.run(0.3)
    rig.enable()
    rig.cmd("program_set", program=FREE_AIR)
    rig.cmd("run")
    rig.run(1.2)
    rig.cmd("pause")
    rig.run(0.4)
    rig.cmd("resume")
    rig.run(6.0, until=lambda r: r.snap().playback.state not in ("running", "pausing"))
    rig.run(0.2)


def _gain_change(rig: Recorder) -> None:
    _writing_contact(rig)  # holding the pen on the table at the end of the program
    rig.cmd("gains", axis="z", stiffness=40.0)
    rig.run(0.2)
    rig.cmd("gains", axis="r", p_gain=1.5, damping=5.0)
    rig.run(0.2)
    rig.cmd("gains", axis="z", mass=0.5, damping=30.0)
    rig.run(0.2)
    rig.cmd("compliant_axes", axes=["z"])
    rig.run(0.2)
    rig.cmd("preset", name="free")
    rig.run(0.2)
    rig.cmd("preset", name="writing")
    rig.run(0.2)
    rig.cmd("frame", name="cartesian")
    rig.run(0.2)
    rig.cmd("jog", space="cartesian", axis="x", direction=1)
    rig.run(0.3)
    rig.cmd("tare")
    rig.run(0.3)


def _trip(rig: Recorder) -> None:
    rig.run(0.3)
    rig.enable()
    crush = {"version": 1, "name": "crush", "waypoints": [
        {"name": "down", "r_m": 0.26, "z_m": 0.0, "psi_rad": 0.0, "impedance": False, "speed_mm_s": 30.0}]}
    rig.cmd("program_set", program=crush)
    rig.cmd("run")
    rig.run(8.0, until=lambda r: bool(r.trips))
    rig.run(0.1)
    rig.session.clear()
    rig.cmd("clear")
    rig.run(0.1)
    rig.enable()
    rig.run(0.3)


SCENARIOS: dict[str, tuple[dict[str, Any], Callable[[Recorder], None]]] = {
    "free_air_jog": ({"preset": "stiff"}, _free_air_jog),
    "program_run": ({"preset": "stiff"}, _program_run),
    "writing_contact_gain_change": ({"preset": "writing"}, _gain_change),
    "trip": ({"preset": "stiff"}, _trip),
}
"""Name -> (app arguments, the script that drives the rig)."""


# ----------------------------------------------------------------------------- file and replay


def _device_fields(device: DeviceDescription) -> dict[str, Any]:
    return {
        "kind": int(device.kind), "lockstep": device.lockstep, "firmware": list(device.firmware),
        "serial": device.serial, "proto_version": list(device.proto_version), "joint_names": list(device.joint_names),
        "counts_per_rad": device.counts_per_rad.tolist(), "cell_names": list(device.cell_names),
        "counts_per_gram": device.counts_per_gram.tolist(), "cell_range_g": device.cell_range_g.tolist(),
        "rates_hz": list(device.rates_hz), "voltage_limit_mv": device.voltage_limit_mv,
        "watchdog_default_ms": device.watchdog_default_ms,
    }


def device_from_fields(d: dict[str, Any]) -> DeviceDescription:
    """The :class:`DeviceDescription` a trace was recorded with."""
    return DeviceDescription(
        kind=DeviceKind(d["kind"]), lockstep=d["lockstep"], firmware=tuple(d["firmware"]), serial=d["serial"],
        proto_version=tuple(d["proto_version"]), joint_names=tuple(d["joint_names"]),
        counts_per_rad=np.array(d["counts_per_rad"]), cell_names=tuple(d["cell_names"]),
        counts_per_gram=np.array(d["counts_per_gram"]), cell_range_g=np.array(d["cell_range_g"]),
        rates_hz=tuple(d["rates_hz"]), voltage_limit_mv=d["voltage_limit_mv"],
        watchdog_default_ms=d["watchdog_default_ms"],
    )  # type: ignore[arg-type]


def record(name: str) -> dict[str, np.ndarray]:
    """Run scenario ``name`` with the current code; the arrays stored for it."""
    app_args, script = SCENARIOS[name]
    with tempfile.TemporaryDirectory() as tmp:
        rig = Recorder(tmp, **app_args)
        try:
            script(rig)
            rig.app.close_log()
            log = read_log(rig.log_file)
        finally:
            rig.close()
    meta = {"app_args": app_args, "device": _device_fields(rig.device),
            "commands": [[k, c, a, ok] for k, c, a, ok in rig.commands], "log_every": LOG_EVERY,
            "pose_every": POSE_EVERY}
    tlm = np.array(rig.tlm, dtype=np.int64)
    out = np.array(rig.out, dtype=float)
    return {
        f"{name}/meta": np.array(json.dumps(meta)),
        f"{name}/tlm_delta": np.diff(tlm, axis=0, prepend=np.zeros((1, tlm.shape[1]), dtype=np.int64)).astype(np.int32),
        f"{name}/t_s": np.array(rig.t_s, dtype=float),
        f"{name}/volts": out[:, :6],
        f"{name}/tripped": out[:, -1].astype(bool),
        f"{name}/pose": out[::POSE_EVERY, 6:-1],
        f"{name}/log": np.asarray(log.data[::LOG_EVERY], dtype=float),
    }


def load(name: str) -> dict[str, Any]:
    """Scenario ``name`` from :data:`TRACE_FILE`: ``meta``, ``tlm`` (per cycle), ``t_s``, ``volts``,
    ``tripped``, ``pose`` (x_d, joint targets, r every :data:`POSE_EVERY` cycles) and ``log``."""
    with np.load(TRACE_FILE) as z:
        return {
            "meta": json.loads(str(z[f"{name}/meta"])),
            "tlm": np.cumsum(z[f"{name}/tlm_delta"].astype(np.int64), axis=0),
            "t_s": z[f"{name}/t_s"], "volts": z[f"{name}/volts"], "tripped": z[f"{name}/tripped"],
            "pose": z[f"{name}/pose"], "log": z[f"{name}/log"],
        }


def replay(meta: dict[str, Any], tlm: np.ndarray, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Feed recorded TELEMETRY and commands to a fresh app: its outputs per cycle, sampled log, log SHA-256."""
    device = device_from_fields(meta["device"])
    commands: dict[int, list[tuple[str, dict[str, Any], bool]]] = {}
    for k, c, a, ok in meta["commands"]:
        commands.setdefault(int(k), []).append((c, a, ok))
    with tempfile.TemporaryDirectory() as tmp:
        log_file = str(Path(tmp) / "cycles.csv")
        app = ImpedanceApp(log_path=log_file, log_block_rows=50, **meta["app_args"])
        app.start(device, 1e-3)
        out: list[list[float]] = []
        rows = [tuple(int(v) for v in row) for row in tlm.tolist()]
        for k, (row, t) in enumerate(zip(rows, t_s.tolist(), strict=True)):
            for c, a, ok in commands.get(k, ()):
                try:
                    app.command(c, a)
                except CommandError:
                    assert not ok, f"cycle {k}: {c} {a} failed in the replay, not in the recording"
                else:
                    assert ok, f"cycle {k}: {c} {a} succeeded in the replay, failed in the recording"
            state = state_from_telemetry(Telemetry.from_flat(row), device, t)
            tripped = False
            try:
                volts = app.step(state)
            except SafetyTrip:
                tripped = True
                volts = np.zeros(device.n_motors)
            out.append(outputs(app, volts, tripped))
            app.drain_events()
        app.close()
        log = read_log(log_file)
        digest = hashlib.sha256(Path(log_file).read_bytes()).hexdigest()
    return np.array(out), np.asarray(log.data[:: int(meta["log_every"])], dtype=float), digest


def main() -> None:
    """Record every scenario into :data:`TRACE_FILE` (``--log-hashes``: only the log hashes of the replays)."""
    if "--log-hashes" in sys.argv:
        hashes = {}
        for name in SCENARIOS:
            ref = load(name)
            hashes[name] = replay(ref["meta"], ref["tlm"], ref["t_s"])[2]
        LOG_HASH_FILE.write_text(json.dumps(hashes, indent=2) + "\n", encoding="ascii")
        print(f"wrote {LOG_HASH_FILE}")
        return
    arrays: dict[str, np.ndarray] = {}
    for name in SCENARIOS:
        arrays |= record(name)
        tripped = arrays[f"{name}/tripped"]
        print(f"{name}: {len(tripped)} cycles, tripped cycles {int(tripped.sum())}")
    TRACE_FILE.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(TRACE_FILE, **arrays)
    print(f"wrote {TRACE_FILE} ({TRACE_FILE.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
