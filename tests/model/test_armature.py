"""Rotor inertia (armature): Robot.with_armature, SRDF rotor data, the spec key and --armature."""

import numpy as np
import pytest

import pidrobust
from pidrobust import DimensionError, ParameterError
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.io.spec_text import parse_armature


def test_armature_adds_to_the_diagonal_of_m_and_leaves_the_original(ur5, rng):
    """with_armature(0.02) adds 0.02 kg m^2 to M's diagonal only; the original robot is untouched."""
    geared = ur5.with_armature(0.02)
    q = ur5.q_home + rng.uniform(-0.5, 0.5, ur5.nq)
    np.testing.assert_allclose(geared.mass_matrix(q) - ur5.mass_matrix(q), 0.02 * np.eye(ur5.nv), atol=1e-12)
    np.testing.assert_array_equal(ur5.armature, np.zeros(ur5.nv))
    np.testing.assert_array_equal(geared.armature, np.full(ur5.nv, 0.02))
    assert geared.data is not ur5.data


def test_rnea_of_aba_is_tau_with_armature(ur5, rng):
    """RNEA(ABA(tau)) == tau with rotor inertia: Pinocchio's algorithms all see model.armature."""
    geared = ur5.with_armature(np.linspace(0.01, 0.06, ur5.nv))
    for _ in range(20):
        q, v, tau = ur5.q_home + rng.uniform(-1, 1, 6), rng.uniform(-2, 2, 6), rng.uniform(-20, 20, 6)
        np.testing.assert_allclose(geared.inverse_dynamics(q, v, geared.forward_dynamics(q, v, tau)), tau, atol=1e-9)


def test_armature_by_joint_name_sets_only_those_joints(ur5):
    """A mapping sets the named joints and keeps the others' armature."""
    geared = ur5.with_armature(0.01).with_armature({"wrist_3_joint": 0.05})
    np.testing.assert_array_equal(geared.armature, [0.01] * 5 + [0.05])


@pytest.mark.parametrize(
    ("value", "error", "pattern"),
    [
        (-0.01, ParameterError, "must be >= 0"),
        (float("nan"), ParameterError, "must be finite"),
        ([0.01, 0.02], DimensionError, "2 values, robot 'ur5' has 6 joints"),
        ({"elbow": 0.1}, ParameterError, "no joint 'elbow'; valid"),
        ("abc", ParameterError, "a number, one per joint"),
    ],
)
def test_bad_armature_raises_naming_it(ur5, value, error, pattern):
    """A negative, non-finite, wrong-length or unknown-joint armature raises a one-line error."""
    with pytest.raises(error, match=pattern):
        ur5.with_armature(value)


def test_talos_arm_reads_rotor_data_from_its_srdf():
    """example-robot-data's TALOS SRDF carries rotor inertia and gear ratio: armature = I_r n^2 = 0.1 kg m^2."""
    robot = pidrobust.load_robot("talos_arm", lock_fingers=True)
    np.testing.assert_allclose(robot.armature, np.full(6, 0.1))
    override = pidrobust.load_robot("talos_arm", lock_fingers=True, armature={"arm_left_7_joint": 0.0})
    np.testing.assert_allclose(override.armature, [0.1] * 5 + [0.0])


def test_arms_without_rotor_data_load_with_none():
    """An SRDF without <rotor_params> (xArm7) leaves the armature at zero."""
    np.testing.assert_array_equal(pidrobust.load_robot("xarm7").armature, np.zeros(7))


@pytest.mark.parametrize(
    ("text", "expected"),
    [("0.02", 0.02), ("0.01,0.02", [0.01, 0.02]), ("j1=0.02, j2=0", {"j1": 0.02, "j2": 0.0}), (None, None)],
)
def test_parse_armature_reads_one_value_per_joint_or_by_name(text, expected):
    """'V', 'V1,V2,...' and 'JOINT=V,...' read as a number, an array and a mapping [kg m^2]."""
    value = parse_armature(text)
    if isinstance(expected, list):
        np.testing.assert_array_equal(value, expected)
    else:
        assert value == expected


@pytest.mark.parametrize("text", ["j1=0.1,0.2", "-1", "x", ""])
def test_parse_armature_refuses_bad_text(text):
    """Mixed plain and named tokens, negative values, non-numbers and empty text raise ParameterError."""
    with pytest.raises(ParameterError, match="armature"):
        parse_armature(text)


def test_spec_armature_reaches_plant_and_nominal():
    """The scenario key 'armature' gives the plant and the controller's model the same rotor inertia."""
    spec = {"robot": "asr_twodof", "controller": "computed-torque", "duration": 0.01, "dt": 1e-3}
    scenario = build_scenario({**spec, "armature": [0.01, 0.02]})
    np.testing.assert_array_equal(scenario.plant.armature, [0.01, 0.02])
    np.testing.assert_array_equal(scenario.controller.nominal.armature, [0.01, 0.02])
    plain = build_scenario(spec)
    np.testing.assert_array_equal(plain.plant.armature, [0.0, 0.0])


def test_arm_listing_says_which_arms_carry_rotor_inertia():
    """`pidrobust robots` data: TALOS's arm carries 0.1 kg m^2 (its SRDF), xArm7 none."""
    from pidrobust.model.arms import list_arms

    arms = {a.name: a for a in list_arms()}
    assert arms["talos_arm"].armature == pytest.approx(0.1)
    assert arms["xarm7"].armature == 0.0


def test_xarm7_with_rotor_inertia_tracks_every_joint_within_2_mrad():
    """Issue 14's done-when: xArm7, --armature 0.02 --friction static, designed robust PID, 5 s at dt 1e-4:
    every joint of the default reference within 2e-3 rad (without armature the wrist is off by ~1.8e-2 rad)."""
    from pidrobust.sim.simulate import simulate

    spec = {"robot": "xarm7", "armature": 0.02, "friction": "static", "duration": 5.0, "dt": 1e-4}
    scenario, design = build_scenario(spec, with_design=True)
    result = simulate(scenario)
    assert np.abs(result.error).max() < 2e-3
    assert not np.any(design.flagged)
    assert result.settings["armature"] == [0.02] * 7
