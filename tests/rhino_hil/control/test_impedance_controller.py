"""The Fig. 4-2 controller on an ideal simulated arm (theta' = 0.1 u through tau = 0.1 s), no IK."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from rhino_hil.control import defaults as td
from rhino_hil.control import kinematics as kin
from rhino_hil.control.forces import task_force as task_force_frame
from rhino_hil.control.impedance import ImpedanceController
from rhino_hil.control.regulator import GainError
from rhino_hil.errors import SafetyTrip

T = td.LOOP_PERIOD_S
READY_CYL = np.array([0.30, 0.05, 0.2])
READY = np.concatenate([kin.inverse(READY_CYL), [0.3, -0.2, 0.5]])


def _run(
    ctl: ImpedanceController,
    plant: object,
    cycles: int,
    force: Callable[[np.ndarray], np.ndarray] | None = None,
    hook: Callable[[int], None] | None = None,
) -> np.ndarray:
    """Run the loop; return the voltages per cycle."""
    volts = np.zeros((cycles, td.N_JOINTS))
    for k in range(cycles):
        if hook is not None:
            hook(k)
        theta = plant.theta  # type: ignore[attr-defined]
        f = np.zeros(3) if force is None else force(theta)
        volts[k] = ctl.step(theta, f)
        plant.step(volts[k])  # type: ignore[attr-defined]
    return volts


@pytest.fixture
def no_ik(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make any call of the inverse kinematics fail."""

    def forbidden(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the controller called the inverse kinematics")

    monkeypatch.setattr(kin, "inverse", forbidden)


@pytest.mark.parametrize("frame", kin.TASK_FRAMES)
def test_drives_the_plant_to_a_task_target_without_inverse_kinematics(
    frame: str, plant_factory: type, no_ik: None
) -> None:
    plant = plant_factory(READY)
    ctl = ImpedanceController(frame=frame, preset="stiff", mode="task")
    ctl.reset(plant.theta)
    target = kin.convert_task(np.array([0.24, 0.10, 0.5]), "cylindrical", frame)
    ctl.set_reference(target)
    _run(ctl, plant, 6000)
    np.testing.assert_allclose(kin.forward(plant.theta, frame), target, atol=5e-4)
    np.testing.assert_allclose(plant.theta[3:], READY[3:], atol=1e-9)  # wrist, wristrot, gripper held


def test_stiffness_only_contact_reaches_the_spring_equilibrium(plant_factory: type) -> None:
    # A soft surface at height h under the pen: f_z = K_E (h - z) while pressed.  With the writing
    # preset (K_z = 20 N/m) and r_z 10 mm below the surface, eq. 4-3 gives K_z (z - r_z) = f_z.
    h, k_e = 0.03, 200.0
    plant = plant_factory(np.concatenate([kin.inverse([0.30, h + 0.005, 0.0]), [0.0, 0.0, 0.0]]))
    ctl = ImpedanceController(preset="writing", mode="task")
    ctl.reset(plant.theta)
    r = np.array([0.28, h - 0.010, 0.1])
    ctl.set_reference(r)

    def table(theta: np.ndarray) -> np.ndarray:
        z = kin.forward(theta)[1]
        return np.array([0.0, max(0.0, k_e * (h - z)), 0.0])

    _run(ctl, plant, 5000, force=table)
    k_z = td.PRESETS["writing"]["cylindrical"][1].stiffness
    z_eq = (k_z * r[1] + k_e * h) / (k_z + k_e)
    x = kin.forward(plant.theta)
    assert x[1] == pytest.approx(z_eq, abs=2e-5)
    np.testing.assert_allclose(x[[0, 2]], r[[0, 2]], atol=1e-4)  # stiff laterally (still settling)
    assert k_e * (h - x[1]) == pytest.approx(k_z * (x[1] - r[1]), rel=2e-3)
    np.testing.assert_allclose(ctl.x_d, x, atol=1e-4)  # the tracking regulator closes e_x


def test_impedance_off_is_stiff_position_control_in_contact(plant_factory: type) -> None:
    h, k_e = 0.03, 200.0
    plant = plant_factory(np.concatenate([kin.inverse([0.30, h + 0.005, 0.0]), [0.0, 0.0, 0.0]]))
    ctl = ImpedanceController(preset="writing", impedance=False, mode="task")
    ctl.reset(plant.theta)
    ctl.set_reference([0.30, h - 0.010, 0.0])
    _run(ctl, plant, 6000, force=lambda th: np.array([0.0, max(0.0, k_e * (h - kin.forward(th)[1])), 0.0]))
    assert kin.forward(plant.theta)[1] == pytest.approx(h - 0.010, abs=2e-5)  # pushes all the way


def test_joint_mode_leaves_the_singular_home_pose_and_switches_to_task_bumplessly(plant_factory: type) -> None:
    plant = plant_factory(np.zeros(6))
    ctl = ImpedanceController()  # joint mode by default: safe at the singular home pose
    ctl.reset(plant.theta)
    with pytest.raises(SafetyTrip) as info:
        ImpedanceController(mode="task").step(np.zeros(6), np.zeros(3))
    assert info.value.reason == "singular_jacobian"
    goal = READY.copy()

    def move(k: int) -> None:  # a smooth joint-space move the app would plan (smoothstep, 2.5 s)
        s = min(1.0, k / 2500)
        ctl.set_joint_targets(goal * (3 * s * s - 2 * s * s * s))

    volts = _run(ctl, plant, 5000, hook=move)
    # Still settling: the dominant closed-loop pole is at -1.45 rad/s (§4.4).
    np.testing.assert_allclose(plant.theta, goal, atol=0.01)
    pose = kin.forward(plant.theta)
    ctl.set_mode("task")
    after = _run(ctl, plant, 1000)
    assert np.max(np.abs(after[0] - volts[-1])) < 0.02
    np.testing.assert_allclose(kin.forward(plant.theta), pose, atol=5e-3)
    assert ctl.cond == pytest.approx(kin.task_condition(plant.theta))


def test_gain_changes_while_moving_are_bumpless(plant_factory: type) -> None:
    plant = plant_factory(READY)
    ctl = ImpedanceController(preset="writing", mode="task")
    ctl.reset(plant.theta)
    start = kin.forward(plant.theta)
    changes = {
        1000: lambda: ctl.set_axis_gains("z", p_gain=0.5),
        1300: lambda: ctl.set_axis_gains("r", p_gain=1.0),
        1600: lambda: ctl.set_axis_gains("z", stiffness=40.0),
        1900: lambda: ctl.set_impedance(False),
        2200: lambda: ctl.set_regulator_gains(kp_v_per_rad=60.0, ki_v_per_rad_s=30.0),
        2500: lambda: ctl.apply_preset("free"),
        2800: lambda: ctl.set_impedance(True),
    }
    naive: dict[int, float] = {}

    def hook(k: int) -> None:
        ctl.set_reference(start + np.array([0.02, -0.01, 0.1]) * k * T)  # moving: e_x is not zero
        if k in changes:
            naive[k] = float(np.max(np.abs(ctl.regulator.kp_v_per_rad * ctl.e_theta_rad)))
            changes[k]()

    volts = _run(ctl, plant, 3200, force=lambda th: np.array([0.05, 0.2, 0.0]), hook=hook)
    steps = np.max(np.abs(np.diff(volts, axis=0)), axis=1)  # steps[k - 1] = |u[k] - u[k - 1]|
    for k in changes:
        # A change may bend the voltage trajectory (a new x_d velocity), never make it jump:
        # the step across it is no larger than the steps around it.
        around = max(np.max(steps[k - 100 : k - 1]), np.max(steps[k : k + 100]))
        assert steps[k - 1] < 2 * around + 1e-4, (k, steps[k - 1], around)
        assert steps[k - 1] < 0.02
    assert min(naive.values()) > 0.05  # the errors being transferred were not negligible


def test_wrist_gripper_targets_and_frame_switch(plant_factory: type) -> None:
    plant = plant_factory(READY)
    ctl = ImpedanceController(mode="task", preset="stiff")
    ctl.reset(plant.theta)
    ctl.set_joint_targets([0.5, 0.0, 1.0], joints=[3, 4, 5])
    pose = kin.forward(plant.theta, "cartesian")
    _run(ctl, plant, 3000)
    np.testing.assert_allclose(plant.theta[3:], [0.5, 0.0, 1.0], atol=5e-3)
    before = ctl.volts.copy()
    ctl.set_frame("cartesian")
    assert ctl.axis_names == ("x", "y", "z")
    after = _run(ctl, plant, 2000)
    assert np.max(np.abs(after[0] - before)) < 0.02
    np.testing.assert_allclose(kin.forward(plant.theta, "cartesian"), pose, atol=1e-4)
    snap = ctl.snapshot()
    assert snap["frame"] == "cartesian" and snap["gains"][0]["stiffness"] is None  # rigid shown as None


def test_frame_switch_in_contact_keeps_x_d_continuous(plant_factory: type) -> None:
    h, k_e = 0.03, 200.0
    plant = plant_factory(np.concatenate([kin.inverse([0.30, h + 0.005, 0.4]), [0.0, 0.0, 0.0]]))
    ctl = ImpedanceController(preset="writing", mode="task")
    ctl.reset(plant.theta)
    ctl.set_reference([0.30, h - 0.010, 0.4])

    def table(theta: np.ndarray) -> np.ndarray:  # force in whichever frame the controller runs
        z = kin.forward(theta, "cartesian")[2]
        return task_force_frame(np.array([0.0, 0.0, max(0.0, k_e * (h - z))]), theta, ctl.frame)

    _run(ctl, plant, 3000, force=table)
    assert ctl.f_task[1] > 0.1  # pressing on the surface (N)
    before = kin.convert_task(ctl.x_d, "cylindrical", "cartesian")
    ctl.set_frame("cartesian")
    _run(ctl, plant, 1, force=table)
    np.testing.assert_allclose(ctl.x_d, before, atol=1e-4)  # no jump by f / K = 10 mm
    _run(ctl, plant, 3000, force=table)
    k_z = td.PRESETS["writing"]["cartesian"][2].stiffness
    assert kin.forward(plant.theta, "cartesian")[2] == pytest.approx(
        (k_z * (h - 0.010) + k_e * h) / (k_z + k_e), abs=5e-5
    )


def test_bad_settings_are_refused() -> None:
    ctl = ImpedanceController()
    with pytest.raises(GainError):
        ctl.set_axis_gains("psi_x", stiffness=1.0)
    with pytest.raises(GainError):
        ctl.apply_preset("squishy")
    with pytest.raises(GainError):
        ctl.set_mode("cartesian")
    with pytest.raises(GainError):
        ctl.set_reference([0.1, 0.2])
    with pytest.raises(GainError):
        ctl.set_axis_gains(0, stiffness=-5.0)
