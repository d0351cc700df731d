"""Trapezoidal straight-line segments and their playback with speed override, pause and step-through."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rhino_hil.teach.trajectory import OVERRIDE_RAMP_PER_S, Playback, Segment, Trapezoid, path_length_m

DT = 1e-3


def test_path_length_in_both_frames() -> None:
    assert path_length_m("cartesian", (0, 0, 0), (0.03, 0.04, 0)) == pytest.approx(0.05)
    # a pure rotation of 0.1 rad at r = 0.3 m is 30 mm of arc
    assert path_length_m("cylindrical", (0.3, 0.1, 0.0), (0.3, 0.1, 0.1)) == pytest.approx(0.03)
    with pytest.raises(ValueError):
        path_length_m("polar", (0, 0, 0), (1, 1, 1))


@given(
    st.floats(min_value=0.0, max_value=0.5),
    st.floats(min_value=1e-3, max_value=0.5),
    st.floats(min_value=1e-2, max_value=5.0),
)
def test_trapezoid_respects_limits_and_ends_at_rest(length: float, v: float, a: float) -> None:
    prof = Trapezoid(length, v, a)
    n = 200
    ts = np.linspace(0.0, prof.duration_s, n)
    samples = np.array([prof.at(t) for t in ts])
    assert samples[0][0] == pytest.approx(0.0, abs=1e-9) and samples[0][1] == 0.0
    assert samples[-1][0] == pytest.approx(length, abs=1e-12) and samples[-1][1] == pytest.approx(0.0, abs=1e-9)
    assert np.all(samples[:, 1] <= v * (1 + 1e-9))
    assert np.all(np.diff(samples[:, 0]) >= -1e-12)
    if n > 2 and prof.duration_s > 0:
        acc = np.abs(np.diff(samples[:, 1])) / (ts[1] - ts[0])
        assert np.all(acc <= a * (1 + 1e-6) + 1e-9)


def test_triangle_when_too_short_to_cruise() -> None:
    prof = Trapezoid(0.001, 0.1, 1.0)  # v^2/a = 10 mm > 1 mm
    assert prof.v_peak_m_s == pytest.approx(math.sqrt(0.001))
    assert prof.duration_s == pytest.approx(2 * math.sqrt(0.001))


def test_segment_velocity_is_the_derivative_of_pose() -> None:
    seg = Segment.line("cylindrical", (0.3, 0.1, 0.0), (0.25, 0.05, 0.2), 0.02, 0.2)
    t = 0.7 * seg.profile.duration_s
    p0, v0 = seg.sample(t)
    p1, _ = seg.sample(t + 1e-6)
    np.testing.assert_allclose((p1 - p0) / 1e-6, v0, rtol=1e-3, atol=1e-9)


def _run(pb: Playback, seconds: float) -> list[np.ndarray]:
    return [pb.advance(DT)[0] for _ in range(round(seconds / DT))]


def _segments() -> list[Segment]:
    a, b, c = (0.3, 0.1, 0.0), (0.3, 0.05, 0.0), (0.25, 0.05, 0.0)
    return [
        Segment.line("cylindrical", a, b, 0.05, 0.5, index=0),
        Segment.line("cylindrical", b, c, 0.05, 0.5, index=1),
    ]


def test_playback_plays_all_segments_to_the_end() -> None:
    segs = _segments()
    pb = Playback(segs)
    total = sum(s.duration_s for s in segs)
    _run(pb, total + 0.01)
    assert pb.done and pb.index == 1
    np.testing.assert_allclose(pb.advance(DT)[0], segs[1].end)


def test_half_override_takes_twice_as_long() -> None:
    segs = _segments()
    total = sum(s.duration_s for s in segs)
    pb = Playback(segs, override=0.5)
    _run(pb, 2 * total - 0.02)
    assert not pb.done
    _run(pb, 0.04)
    assert pb.done


def test_pause_decelerates_then_holds_and_resume_continues() -> None:
    pb = Playback(_segments())
    _run(pb, 0.5)
    pb.pause()
    ramp = _run(pb, 1.0 / OVERRIDE_RAMP_PER_S + 0.01)
    steps = np.linalg.norm(np.diff(np.array(ramp), axis=0), axis=1)
    assert np.all(np.diff(steps) <= 1e-9)  # speed only falls while pausing
    held = _run(pb, 0.5)
    assert np.ptp(np.array(held), axis=0).max() == 0.0
    pb.resume()
    _run(pb, 5.0)
    assert pb.done


def test_step_through_holds_after_each_segment() -> None:
    segs = _segments()
    pb = Playback(segs, stop_after_each=True)
    _run(pb, segs[0].duration_s + 0.2)
    assert pb.held and pb.index == 0 and not pb.done
    np.testing.assert_allclose(pb.advance(DT)[0], segs[0].end)
    assert pb.step_next()
    _run(pb, segs[1].duration_s + 0.2)
    assert pb.done and pb.index == 1  # the last segment ends the playback
    assert not pb.step_next()
