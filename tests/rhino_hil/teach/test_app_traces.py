"""ImpedanceApp reproduces the recorded reference traces to 1e-12 (issue 16: faster, same results).

The traces (:mod:`traces`, ``tests/data/control/app_traces.npz``) were recorded in lockstep with
the code before issue 16's optimisations: free-air jogs, writing in contact with the table, a
program run, gain changes mid-run and a supervisor trip.  Each test feeds the recorded TELEMETRY
and commands to a fresh app and compares every cycle's volts, the sampled ``x_d``, joint targets
and ``r``, the sampled rows of the CSV log, and the whole log's text (its SHA-256, from a replay with
the old code).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import traces

TOL = 1e-12


@pytest.mark.parametrize("name", list(traces.SCENARIOS))
def test_replay_matches_the_recorded_trace(name: str) -> None:
    ref = traces.load(name)
    out, log, digest = traces.replay(ref["meta"], ref["tlm"], ref["t_s"])
    assert len(out) == len(ref["volts"]) > 1000
    np.testing.assert_allclose(out[:, :6], ref["volts"], rtol=0.0, atol=TOL)
    np.testing.assert_array_equal(out[:, -1].astype(bool), ref["tripped"])
    np.testing.assert_allclose(out[:: ref["meta"]["pose_every"], 6:-1], ref["pose"], rtol=0.0, atol=TOL)
    # The log is text with 10 significant digits: equal as text is what "identical" can mean there.
    assert log.shape == ref["log"].shape
    np.testing.assert_allclose(log, ref["log"], rtol=1e-9, atol=TOL)
    assert digest == json.loads(traces.LOG_HASH_FILE.read_text())[name], "the log text differs from the old code's"


def test_the_traces_exercise_what_the_optimisation_touches() -> None:
    from rhino_hil.teach.application import LOG_COLUMNS

    col = LOG_COLUMNS.index
    write = traces.load("writing_contact_gain_change")
    log = write["log"]
    in_contact = np.flatnonzero(log[:, col("contact_expected")] == 1.0)
    assert len(in_contact) > 100
    pressing = log[in_contact[-len(in_contact) // 4 :], col("tool_z_g")]  # the stroke and the hold
    assert np.all((pressing > 10.0) & (pressing < 200.0))  # the writing band
    assert traces.load("trip")["tripped"].any()
    gains = [c[1] for c in write["meta"]["commands"]]
    assert {"gains", "preset", "frame", "compliant_axes", "tare"} <= set(gains)
    assert np.any(traces.load("free_air_jog")["volts"] != 0.0)
