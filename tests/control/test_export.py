"""Gains as a per-joint PID (pidrobust.control.export): exact for the PID laws, the rest named."""

import math

import numpy as np
import pytest

from pidrobust.control.design import design_robust_pid
from pidrobust.control.export import NOT_EXPRESSED, gain_export
from pidrobust.control.laws import CONTROLLERS, PID, ComputedTorque, RobustPID
from pidrobust.exceptions import ParameterError, UnstableSettingsError


def test_robust_pid_export_equals_eq8_gains_and_names_the_feedforward(paper_robot):
    """p, i, d are Eq. 8's Kp, Ki, Kd; the acceleration feed-forward m_hat is kept and listed as not expressed."""
    ctrl = RobustPID(gamma=0.0275, m_hat=1.0)
    ex = gain_export(ctrl, paper_robot, 1e-4, max_stable_period=6.67e-4)
    np.testing.assert_allclose(ex.p, [ctrl.Kp] * 2)
    np.testing.assert_allclose(ex.i, [ctrl.Ki] * 2)
    np.testing.assert_allclose(ex.d, [ctrl.Kd] * 2)
    np.testing.assert_array_equal(ex.acceleration_feedforward, [1.0, 1.0])
    with pytest.warns(DeprecationWarning, match="acceleration_feedforward"):
        np.testing.assert_array_equal(ex.feedforward, [1.0, 1.0])  # the former name, for one release
    assert not ex.exact and "m_hat * a_ref" in ex.not_expressed[0]
    assert ex.update_rate == 10000 and ex.joint_names == tuple(paper_robot.joint_names)


def test_pid_export_is_exact(paper_robot):
    """A plain PID is a per-joint PID: exact, nothing left out."""
    ex = gain_export(PID(Kp=[1, 2], Ki=[3, 4], Kd=[5, 6]), paper_robot, 1e-3, max_stable_period=1.0)
    assert ex.exact and ex.notes() == [ex.notes()[0]]
    np.testing.assert_array_equal(np.stack([ex.p, ex.i, ex.d]), [[1, 2], [3, 4], [5, 6]])


def test_computed_torque_exports_the_home_diagonal_and_names_the_model_terms(ur5):
    """Computed torque: p = diag(M^(q_home)) kp, d = diag(M^) kv, i = 0, and the model terms are named."""
    ex = gain_export(ComputedTorque(ur5, kp=100, kv=20), ur5, 1e-3, max_stable_period=0.1)
    m = np.diag(ur5.mass_matrix(ur5.q_home))
    np.testing.assert_allclose(ex.p, 100 * m)
    np.testing.assert_allclose(ex.d, 20 * m)
    np.testing.assert_array_equal(ex.i, 0.0)
    assert any("G^(q)" in t for t in ex.not_expressed)


def test_every_built_in_law_says_what_it_leaves_out():
    """The table of unexpressed terms covers every built-in controller name."""
    assert set(NOT_EXPRESSED) == set(CONTROLLERS)


def test_an_unstable_period_is_refused_with_the_limit(paper_robot):
    """Exporting gains for a period at or above their stable limit raises UnstableSettingsError naming it."""
    with pytest.raises(UnstableSettingsError, match="0.667 ms"):
        gain_export(RobustPID(), paper_robot, 1e-3, max_stable_period=6.67e-4)


def test_ros2_control_parameters_per_joint(ur5):
    """ros2_control(): dof_names, effort interface, position + velocity states, clamps and conditional integration."""
    design = design_robust_pid(ur5, 1e-3)
    limit = ur5.effort_limit
    ex = gain_export(design.controller(), ur5, 1e-3, max_stable_period=design.max_stable_period, torque_limit=limit)
    params = ex.ros2_control()
    assert params["controller_manager"]["ros__parameters"]["update_rate"] == 1000
    p = params["pid_controller"]["ros__parameters"]
    assert p["dof_names"] == list(ur5.joint_names) and p["command_interface"] == "effort"
    assert p["reference_and_state_interfaces"] == ["position", "velocity"]
    for j, name in enumerate(ur5.joint_names):
        g = p["gains"][name]
        assert (g["p"], g["i"], g["d"]) == (design.Kp[j], design.Ki[j], design.Kd[j])
        assert g["u_clamp_max"] == limit[j] == -g["u_clamp_min"]
        assert g["antiwindup_strategy"] == "conditional_integration"
    humble = ex.ros2_control(distro="humble")["pid_controller"]["ros__parameters"]["gains"]
    assert all(g["antiwindup"] is True and "u_clamp_max" not in g for g in humble.values())


def test_no_clamp_means_infinite_clamps(paper_robot):
    """Without a torque limit the clamps are infinite (conditional integration then never stops the integral)."""
    ex = gain_export(RobustPID(), paper_robot, 1e-4, max_stable_period=6.67e-4)
    g = ex.ros2_control()["pid_controller"]["ros__parameters"]["gains"]["joint1"]
    assert g["antiwindup_strategy"] == "conditional_integration" and math.isinf(g["u_clamp_max"])
    assert math.isinf(g["i_clamp_max"]) and ex.to_dict()["effort_limit"] is None


def test_bad_distro_and_controller_name_are_refused(paper_robot):
    """An unknown ROS distribution or a controller name with spaces raises ParameterError listing the valid ones."""
    ex = gain_export(RobustPID(), paper_robot, 1e-4, max_stable_period=6.67e-4)
    with pytest.raises(ParameterError, match="humble"):
        ex.ros2_control(distro="foxy")
    with pytest.raises(ParameterError, match="controller_name"):
        ex.ros2_control(controller_name="my pid")


def test_a_non_integer_update_rate_is_said_with_the_digits_that_differ(paper_robot):
    """3e-4 s is 3333 Hz, which runs at 0.30003 ms: the note shows enough digits to tell them apart."""
    ex = gain_export(RobustPID(), paper_robot, 3e-4, max_stable_period=6.67e-4)
    assert ex.update_rate == 3333
    note = next(n for n in ex.notes() if "integer" in n)
    assert "runs at 0.30003 ms, not 0.3 ms" in note


def test_prismatic_joints_get_linear_units(cartesian_robot):
    """A prismatic joint's gains are in N/m, N/(m s), N s/m and its clamp in N, not rotary units."""
    ex = gain_export(PID(Kp=1, Ki=1, Kd=1), cartesian_robot, 1e-3, max_stable_period=1.0)
    assert ex.joint_kinds == ("prismatic", "prismatic")
    assert [ex.unit(k, 0) for k in ("p", "i", "d", "effort_limit")] == ["N/m", "N/(m s)", "N s/m", "N"]


def test_the_feedforward_note_names_the_velocity_reference_not_the_position():
    """The robust PID's note says feedforward_gain multiplies the velocity reference (values_dot)."""
    note = NOT_EXPRESSED["robust-pid"][0]
    assert "velocity reference values_dot" in note and "position reference" not in note


def test_a_strategy_the_release_lacks_is_refused(paper_robot):
    """'legacy' exists on Jazzy only; Humble has no strategy at all: both refused naming the release's list."""
    with pytest.raises(ParameterError, match="kilted"):
        gain_export(
            RobustPID(), paper_robot, 1e-4, max_stable_period=6.67e-4, distro="kilted", antiwindup_strategy="legacy"
        )
    with pytest.raises(ParameterError, match="humble"):
        gain_export(
            RobustPID(), paper_robot, 1e-4, max_stable_period=6.67e-4, distro="humble", antiwindup_strategy="none"
        )
