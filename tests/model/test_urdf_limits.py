"""A URDF's limits are read as written: equal position limits hold a joint in place (refused with
what to do, never read as unlimited), a registry arm whose URDF writes placeholder zeros says so."""

from __future__ import annotations

import numpy as np
import pytest

from pidrobust import load_robot
from pidrobust.exceptions import RobotLoadError
from pidrobust.model.trajectory import default_reference
from tests.urdf_text import Link, chain_urdf, limit_tag

#: Two links, j2's <limit> tag a placeholder (`arm`).
TWO_LINK = chain_urdf(
    "limits_arm",
    [
        Link("0 1 0", limit_tag(-2, 2, 50), "2", "0 0 0.2", (0.02, 0.02, 0.01)),
        Link("0 1 0", "LIMIT", "1", "0 0 0.2", (0.01, 0.01, 0.005), origin="0 0 0.4"),
    ],
)


def arm(limit: str) -> str:
    return TWO_LINK.replace("LIMIT", limit)


@pytest.mark.parametrize(
    ("limit", "value"),
    [
        ('<limit lower="0.3" upper="0.3" effort="20" velocity="3"/>', "0.3"),
        ('<limit lower="0" upper="0" effort="20" velocity="3"/>', "0"),
        ('<limit effort="20" velocity="3"/>', "0"),  # URDF: a missing lower / upper is 0
    ],
)
def test_equal_position_limits_are_refused_naming_the_joint(limit, value):
    """lower == upper (written, or both left out) is a joint held in place: an error naming the
    joint, its value and what to do (lock it, make it fixed, distinct limits, continuous)."""
    with pytest.raises(RobotLoadError) as info:
        load_robot(arm(limit))
    message = str(info.value)
    assert "'j2'" in message and f"lower = upper = {value}" in message
    assert f"lock j2={value}" in message and 'type="fixed"' in message and "lower < upper" in message
    assert "'j1'" not in message


def test_a_joint_with_equal_limits_loads_once_locked_there():
    """Locked at its one value, the joint is no longer controlled: the arm loads with one joint;
    locked elsewhere it is outside its limits [0.3, 0.3]."""
    text = arm('<limit lower="0.3" upper="0.3" effort="20" velocity="3"/>')
    robot = load_robot(text, lock={"j2": 0.3})
    assert robot.joint_names == ["j1"]
    with pytest.raises(ValueError, match=r"outside its limits \[0.3, 0.3\]"):
        load_robot(text, lock={"j2": 0.0})


def test_lower_above_upper_is_refused():
    """lower > upper is an error naming the joint (never an unlimited joint)."""
    with pytest.raises(RobotLoadError, match="'j2'.*lower=1 is above upper=0.5"):
        load_robot(arm('<limit lower="1" upper="0.5" effort="20" velocity="3"/>'))


def test_hand_built_robot_with_equal_limits_is_held_by_the_default_reference(cartesian_robot):
    """A Robot whose model has equal limits (built without the loader) gets a default reference
    that holds that joint at its value: a range of zero, never an unlimited joint."""
    robot = cartesian_robot.copy()
    robot.model.lowerPositionLimit[1] = robot.model.upperPositionLimit[1] = 0.0
    robot.q_home = np.zeros(2)
    q, _, _ = default_reference(robot, 5.0).sample(np.linspace(0.0, 5.0, 501))
    assert np.ptp(q[:, 1]) == 0.0 and np.ptp(q[:, 0]) > 0.1


@pytest.mark.parametrize("name", ["double_pendulum", "double_pendulum_simple"])
def test_registry_placeholder_limits_are_read_as_none_and_said_so(name):
    """The double pendulums' URDFs write 0 for every limit: their registry entries say so, and
    the loader reads them as no position limits (unbounded), not as joints held at 0."""
    from pidrobust.model.registry import REGISTRY

    entry = REGISTRY[name]
    assert entry.placeholder_limits and "lower = upper" in entry.note
    robot = load_robot(name)
    assert np.all(np.isinf(robot.lower_position_limit)) and np.all(np.isinf(robot.upper_position_limit))


def test_cli_names_the_option_that_locks_the_joint(tmp_path, capsys):
    """On the command line: exit 2, one line naming the joint and ``--lock j2=0.3``."""
    from pidrobust.cli.main import main

    path = tmp_path / "held.urdf"
    path.write_text(arm('<limit lower="0.3" upper="0.3" effort="20" velocity="3"/>'))
    assert main(["simulate", "--robot", str(path), "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'j2'" in err and "--lock j2=0.3" in err


@pytest.mark.parametrize("dynamics", ['<dynamics damping="-1"/>', '<dynamics friction="-2"/>'])
def test_negative_urdf_damping_or_friction_is_refused_naming_the_joint(dynamics):
    """A negative <dynamics> damping or friction (energy put into the joint) is an error naming it."""
    key = "damping" if "damping" in dynamics else "friction"
    with pytest.raises(RobotLoadError, match=rf"joint 'j2': <dynamics> {key}=-\d is not >= 0"):
        load_robot(arm('<limit lower="-2" upper="2" effort="20" velocity="3"/>' + dynamics))
