"""The thesis's controller arithmetic (§4.5): 16-bit integers and a 1-degree sine table, as a controller switch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rhino_hil.control import kinematics as kin
from rhino_hil.control import thesis_arith as ta
from rhino_hil.control.impedance import ImpedanceController
from rhino_hil.control.regulator import GainError


def test_sine_table_is_q15_by_whole_degrees() -> None:
    assert len(ta.SINE_TABLE_Q15) == 360
    assert ta.table_sin(math.radians(30.0)) == 16384
    assert ta.table_cos(0.0) == ta.INT16_MAX
    assert ta.table_sin(math.radians(30.4)) == ta.table_sin(math.radians(29.6))  # nearest degree, no interpolation
    assert all(-32768 <= v <= 32767 for v in ta.SINE_TABLE_Q15)


def test_task_error_matches_float_within_the_table_and_lsb() -> None:
    theta = [*kin.inverse([0.27, 0.05, 0.0], "cylindrical"), 0.0, 0.0, 0.0]
    xd = [0.271, 0.045, 0.01]
    xf, _exf, _ef, cf = kin.resolve_task_error(theta, xd, [1.0, 1.0, 1.0])
    xi, _exi, ei, ci = ta.resolve_task_error_int16(theta, xd, [1.0, 1.0, 1.0])
    half_degree_m = 2 * kin.XR1_NOMINAL.link_m * math.radians(0.5)  # worst-case table error in r or z
    assert abs(xi[0] - xf[0]) <= half_degree_m and abs(xi[1] - xf[1]) <= half_degree_m
    assert ci == pytest.approx(cf)
    # on whole degrees the table is exact to Q15: the joint error then agrees to a few LSB
    th_deg = [math.radians(round(math.degrees(v))) for v in theta[:3]] + [0.0, 0.0, 0.0]
    _, _, ef2, _ = kin.resolve_task_error(th_deg, xd, [1.0, 1.0, 1.0])
    _, _, ei2, _ = ta.resolve_task_error_int16(th_deg, xd, [1.0, 1.0, 1.0])
    assert np.allclose(ei2, ef2, atol=8 * ta.ANGLE_LSB_RAD + 1e-3 * np.abs(ef2))
    assert all(abs(v / ta.ANGLE_LSB_RAD - round(v / ta.ANGLE_LSB_RAD)) < 1e-9 for v in ei)


def test_controller_switch_quantises_the_output_and_is_refused_when_unknown() -> None:
    theta = np.array([*kin.inverse([0.27, 0.05, 0.0], "cylindrical"), 0.0, 0.0, 0.0])
    ref = kin.forward(theta, "cylindrical") + np.array([0.002, -0.003, 0.0])
    outs = {}
    for name in ("float", "thesis"):
        c = ImpedanceController(preset="writing", mode="joint")
        c.reset(theta)
        c.set_mode("task")
        c.set_arithmetic(name)
        c.set_reference(ref)
        outs[name] = c.step(theta, [0.0, 0.5, 0.0])
        assert c.arithmetic == name
    counts = outs["thesis"] / ta.VOLT_LSB_V
    assert np.allclose(counts, np.round(counts), atol=1e-9)
    assert np.max(np.abs(outs["thesis"][:3] - outs["float"][:3])) < 0.5  # the 1-degree table moves x by < 2 mm
    with pytest.raises(GainError):
        ImpedanceController().set_arithmetic("fixed")


def test_switch_is_bumpless() -> None:
    theta = np.array([*kin.inverse([0.27, 0.05, 0.0], "cylindrical"), 0.0, 0.0, 0.0])
    c = ImpedanceController(preset="writing", mode="joint")
    c.reset(theta)
    c.set_mode("task")
    c.set_reference(kin.forward(theta, "cylindrical") + np.array([0.0, -0.004, 0.0]))
    before = c.step(theta, [0.0, 0.0, 0.0])
    c.set_arithmetic("thesis")
    after = c.step(theta, [0.0, 0.0, 0.0])
    assert np.max(np.abs(after - before)) < 0.05  # the integral absorbed the change of e_theta
