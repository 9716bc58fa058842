"""URDF structure through yourdfpy: what it reads, what it writes back, and the checks on top of it."""

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pidrobust
from pidrobust import RobotLoadError
from pidrobust.model.arms import with_flange_payload
from pidrobust.model.loader import bundled_urdf_path, load_source, unwrap_continuous
from pidrobust.model.urdf import read_urdf, robot_urdf, with_revolute_joints, write_urdf


def _paper_text():
    return bundled_urdf_path("paper_two_link.urdf").read_text()


def test_read_urdf_gives_the_paper_arm_structure():
    """Links, joints, inertials, limits, the rotor's mimic and the dynamics come from yourdfpy's model."""
    urdf = read_urdf(_paper_text(), "paper")
    assert urdf.robot.name == "paper_two_link"
    joints = {j.name: j for j in urdf.robot.joints}
    assert list(joints) == ["joint1", "rotor_joint", "joint2", "tool_joint"]
    assert joints["rotor_joint"].mimic.joint == "joint2" and joints["rotor_joint"].mimic.multiplier == 0.5
    assert joints["joint1"].limit.effort == 500.0 and float(joints["joint1"].dynamics.friction) == 5.0
    link2 = next(link for link in urdf.robot.links if link.name == "link2")
    assert link2.inertial.mass == 1.26 and link2.inertial.inertia[0, 0] == 0.165


def test_written_urdf_builds_the_same_model_mimic_included():
    """write_urdf(read_urdf(x)) builds the paper arm again: the geared rotor's <mimic> survives, M equal to 1e-12."""
    text = _paper_text()
    again = write_urdf(read_urdf(text, "paper"))
    assert "<mimic" in again
    a, b = pin.buildModelFromXML(text, mimic=True), pin.buildModelFromXML(again, mimic=True)
    assert a.nv == b.nv == 2
    q = np.array([0.3, -0.7])
    da, db = a.createData(), b.createData()
    assert np.abs(pin.crba(a, da, q) - pin.crba(b, db, q)).max() < 1e-12


def test_continuous_joints_become_revolute_with_the_same_bodies():
    """Kinova's continuous joints become unbounded revolute joints; bodies and placements stay to 1e-12."""
    raw = load_source("kinova", None, None)
    unwrapped = unwrap_continuous(raw)
    assert unwrapped.nq == unwrapped.nv == raw.nv
    for j in range(1, raw.model.njoints):
        assert (
            np.abs(raw.model.jointPlacements[j].homogeneous - unwrapped.model.jointPlacements[j].homogeneous).max()
            < 1e-12
        )
        assert raw.model.inertias[j].isApprox(unwrapped.model.inertias[j], 1e-12)
    assert np.isinf(unwrapped.upper_position_limit).any()
    types = {j.name: j.type for j in read_urdf(unwrapped.description.urdf_xml, "x").robot.joints}
    assert "continuous" not in types.values()


def test_with_revolute_joints_leaves_the_original_alone():
    """with_revolute_joints returns a copy; the URDF it came from keeps its continuous joints."""
    text = Path(load_source("kinova", None, None).description.urdf_path).read_text()
    urdf = read_urdf(text, "kinova")
    names = [j.name for j in urdf.robot.joints if j.type == "continuous"]
    assert names
    out = with_revolute_joints(urdf, names)
    assert {j.type for j in out.robot.joints if j.name in names} == {"revolute"}
    assert {j.type for j in urdf.robot.joints if j.name in names} == {"continuous"}


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('<axis xyz="0 1 0"/>', '<axis xyz="0 a 0"/>', r"joint 'joint1' <axis>: xyz='0 a 0' is not a number"),
        ('<axis xyz="0 1 0"/>', '<axis xyz="0 1"/>', r"joint 'joint1': axis xyz='0 1' must be three finite numbers"),
        ('izz="0.01"', 'izz="inf"', r"link 'link2' <inertia>.*not finite"),
        ("</robot>", "</robo>", r"URDF text: malformed XML"),
        ('<link name="link2">', "<link>", r"URDF text: an element .* has no 'name' attribute"),
        ('<parent link="link1"/>', "", r"URDF text: a required element is missing .*<parent link=...>"),
    ],
)
def test_read_urdf_names_what_yourdfpy_would_let_through(old, new, message):
    """Values yourdfpy rejects without a location, or accepts, are named in a RobotLoadError."""
    text = _paper_text()
    assert old in text
    with pytest.raises(RobotLoadError, match=message):
        pidrobust.load_robot(text.replace(old, new, 1))


def test_no_module_parses_xml_by_hand():
    """URDF structure is read through yourdfpy: no module of the toolkit imports xml.etree / ElementTree."""
    src = Path(pidrobust.__file__).parent
    offenders = [p.name for p in src.rglob("*.py") if "xml.etree" in p.read_text() or "ElementTree" in p.read_text()]
    assert offenders == []


def _same_dynamics(a, b, rng, n=10):
    worst = 0.0
    for _ in range(n):
        q, v = rng.uniform(-1, 1, a.nq), rng.uniform(-1, 1, a.nv)
        worst = max(
            worst,
            np.abs(a.mass_matrix(q) - b.mass_matrix(q)).max(),
            np.abs(a.nonlinear_effects(q, v) - b.nonlinear_effects(q, v)).max(),
        )
    return worst


@pytest.mark.parametrize(
    ("name", "lock_fingers"), [("paper", False), ("ur5", False), ("panda", True), ("kinova", False)]
)
def test_a_perturbed_plant_written_as_urdf_builds_the_same_dynamics(name, lock_fingers, rng):
    """robot_urdf of an arm with a flange payload and 10 % more mass (fingers locked, continuous joints
    unwrapped) loads back with the same M(q) and C(q, v) v + G(q) to 1e-12, and differs from the bare arm."""
    robot = pidrobust.load_robot(name, lock_fingers=lock_fingers)
    plant = with_flange_payload(robot, 1.5, com=(0.01, 0.02, 0.05)).with_mass_scale(1.1)
    text = robot_urdf(plant)
    again = pidrobust.load_robot(text, gravity=-float(robot.model.gravity.linear[2]))
    assert again.joint_names == plant.joint_names
    assert _same_dynamics(plant, again, rng) < 1e-12
    assert _same_dynamics(robot, again, rng) > 1e-3


def test_robot_urdf_refuses_a_mimic_of_a_locked_joint():
    """A joint that follows a locked joint through <mimic> cannot be written: the error says to lock both.

    (Pinocchio 4.1 refuses to lock such a joint itself; the description is made by hand here.)"""
    robot = pidrobust.load_robot("paper")
    robot.description = dataclasses.replace(robot.description, locked_joints=(("joint2", 0.3),))
    with pytest.raises(pidrobust.ParameterError, match=r"'rotor_joint' mimics the locked joint 'joint2'"):
        robot_urdf(robot)
