"""The in-process lockstep runner gives the pty run's log and result, byte for byte.

Both runs use the same pieces: the DeviceModel (in the spawned ``virtual-rhino`` process behind
a pty, or in this process behind ``sim:``), the host Session and ImpedanceApp.  The one thing a
pty run does not fix is *when* the client's commands land: ``execute_program`` polls on the wall
clock, so ENABLE, ``program_set`` and ``run`` reach the loop at whatever cycle it is in.  The pty
run therefore uses :class:`RecordingApp`, which records those cycles (by telemetry sequence
number), and the in-process run replays them; with the timing equal, nothing else may differ
(but a TELEMETRY the device re-sends when the loop process was unscheduled for 200 ms: see below).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rhino_hil.headless import scenarios as scn
from rhino_hil.headless.inprocess import TimedCommand, replay, run_scenario_inprocess, scenario_metrics
from rhino_hil.headless.playback import execute_program
from rhino_hil.loop import LoopClient
from rhino_hil.teach.datalog import read_log

SEED = 3


def test_inprocess_replay_of_a_pty_run_gives_the_identical_log_and_result(tmp_path: Path) -> None:
    sc = scn.SCENARIOS["writing-frame"]  # a scenario on a shipped scene (the plate writes its own)
    nominal, _ = scn._load_nominal(sc.scene)
    program = sc.build(nominal, {})
    pty_log, sim_log = tmp_path / "pty.csv", tmp_path / "sim.csv"
    url = f"spawn:?scene={sc.scene}&lockstep=1&seed={SEED}"
    with LoopClient(url, handler="rhino_hil.headless.inprocess:RecordingApp",
                    handler_args={"frame": "cylindrical", "log_path": str(pty_log)}) as client:
        summary = execute_program(client, program, max_device_s=0.8)
        client.command("log", path=None)
        timeline = [TimedCommand(**c) for c in client.command("timeline")]
    assert summary.state == "timeout"  # 0.8 s of pressing: a short run on purpose
    names = [(c.kind, c.name) for c in timeline]
    assert names == [("device", "enable"), ("handler", "enable"), ("handler", "program_set"), ("handler", "run"),
                     ("handler", "abort"), ("handler", "log")], names
    replay(sc.scene, SEED, timeline, {"frame": "cylindrical", "log_path": str(sim_log)}, timeline[-1].after_seq)
    pty_lines, sim_lines = pty_log.read_text().splitlines(), sim_log.read_text().splitlines()
    seqs = read_log(str(pty_log))["telemetry_seq"]
    again = np.nonzero(np.diff(seqs) <= 0)[0]
    if again.size:
        # Explained difference: when the loop process was unscheduled for 200 ms (a loaded machine),
        # the lockstep device re-sent its TELEMETRY (SPEC 5.5) and the loop answered that sequence
        # number twice: a row the in-process path, which is never unscheduled from itself, cannot have.
        header = len(pty_lines) - len(seqs)
        n = header + int(again[0]) + 1
        assert pty_lines[:n] == sim_lines[:n]
    else:
        assert pty_log.read_bytes() == sim_log.read_bytes()
    pty, sim = read_log(str(pty_log)), read_log(str(sim_log))
    assert scenario_metrics(sc, pty, program) == scenario_metrics(sc, sim, program)


def test_inprocess_scenario_is_deterministic_and_reports_the_scenario_keys(tmp_path: Path) -> None:
    a = run_scenario_inprocess("writing-frame", seed=SEED, max_device_s=0.5, log_path=str(tmp_path / "a.csv"))
    b = run_scenario_inprocess("writing-frame", seed=SEED, max_device_s=0.5, log_path=str(tmp_path / "b.csv"))
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert a == b
    assert a["finished"] is False and a["device_time_s"] > 0.5
    for key in ("peak_force_g", "contact_cycles", "oscillating", "supervisor_tripped", "trip"):
        assert key in a


def test_inprocess_program_run_plays_a_shipped_program(tmp_path: Path) -> None:
    from rhino_hil.headless.inprocess import run_program_inprocess
    from rhino_hil.headless.playback import TARE_WAIT_S
    from rhino_hil.teach.program import load_program

    path = Path(__file__).resolve().parents[3] / "rhino_hil" / "programs" / "letters.toml"
    program = load_program(str(path)).to_dict()
    summary, t_end = run_program_inprocess(program, scene="table", seed=2, log_path=str(tmp_path / "p.csv"),
                                           max_device_s=1.0)
    assert summary.state == "timeout" and not summary.trip
    # the start is the last cycle answered before the first TELEMETRY at TARE_WAIT_S (held while the program went in)
    assert TARE_WAIT_S - 0.0015 <= summary.t_start_s < summary.t_end_s <= t_end
    assert summary.t_end_s - summary.t_start_s > 1.0
    data = read_log(str(tmp_path / "p.csv"))
    assert len(data) == round(t_end * 1000) + 1  # one row per cycle from t = 0, none twice


def test_a_scenario_run_through_the_pty_and_in_process_gives_the_identical_log(tmp_path: Path) -> None:
    """run_scenario (spawned device, pty, loop process holding device time) against run_scenario_inprocess.

    With the in-process runner deterministic (the test above), this also shows the pty path reproducible for a
    seed: ENABLE, the program and its end land on fixed cycles (without the hold they landed where the wall
    clock had the loop: two pty runs of one stiff-surface cell differed from the ENABLE's cycle on)."""
    opts = {"k_env_n_m": 2000.0, "hold_s": 0.3}
    pty = scn.run_scenario("stiff-surface", seed=SEED, options=opts, log_path=str(tmp_path / "pty.csv"))
    sim = run_scenario_inprocess("stiff-surface", seed=SEED, options=opts, log_path=str(tmp_path / "sim.csv"))
    assert (tmp_path / "pty.csv").read_bytes() == (tmp_path / "sim.csv").read_bytes()
    assert pty["contact_cycles"] > 500
    assert pty == sim
