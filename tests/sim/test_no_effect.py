"""Warnings a user sees: settings that resolve to nothing on some joints are named, and only those."""

import json
import subprocess
import sys

import numpy as np
import pytest

import pidrobust
from pidrobust.control.laws import make_controller
from pidrobust.plant.disturbance import ConstantDisturbance
from pidrobust.plant.friction import ViscousCoulomb
from pidrobust.sim.no_effect import scenario_warnings
from pidrobust.sim.result import Result
from pidrobust.sim.simulate import Scenario, simulate


def _cli_json(*args):
    run = subprocess.run(
        [sys.executable, "-m", "pidrobust", "simulate", "--duration", "0.05", "--json", *args],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(run.stdout), run.stderr


def test_static_friction_from_a_urdf_without_friction_warns_on_stderr_and_in_json():
    """UR5's URDF has no <dynamics friction damping>: --friction static is no friction, and the run says so."""
    out, err = _cli_json("--robot", "ur5", "--friction", "static")
    assert len(out["warnings"]) == 1 and "every joint" in out["warnings"][0] and "typical" in out["warnings"][0]
    assert err.count("warning: friction 'static' is zero") == 1


def test_static_friction_with_urdf_values_and_typical_friction_stay_quiet():
    """The paper arm's URDF carries friction: the warnings list is there and empty; typical friction is quiet too."""
    out, err = _cli_json("--friction", "static")
    assert out["warnings"] == [] and "warning" not in err
    out, err = _cli_json("--robot", "ur5", "--friction", "typical")
    assert out["warnings"] == [] and "warning" not in err


@pytest.fixture(scope="module")
def paper():
    return pidrobust.load_robot("paper")


def _scenario(robot, **kw):
    return Scenario(robot, make_controller("robust-pid"), pidrobust.paper.trajectory(), duration=0.02, **kw)


def test_warnings_name_only_the_idle_joints(paper):
    """A friction zero on joint 2 only and a disturbance zero on joint 1 only: each line names that joint."""
    s = _scenario(paper, friction=ViscousCoulomb(viscous=[1.0, 0.0], coulomb=[0.5, 0.0]))
    (line,) = scenario_warnings(s)
    assert paper.joint_names[1] in line and paper.joint_names[0] not in line
    s = _scenario(paper, disturbance=ConstantDisturbance([0.0, 5.0]))
    (line,) = scenario_warnings(s)
    assert paper.joint_names[0] in line and paper.joint_names[1] not in line
    assert scenario_warnings(_scenario(paper)) == ()  # no friction, no disturbance: nothing claimed


def test_result_carries_its_warnings_through_save_and_load(paper, tmp_path):
    """Result.warnings equals the scenario's warnings and survives the .npz round trip."""
    s = _scenario(paper, friction=ViscousCoulomb(viscous=0.0, coulomb=0.0))
    result = simulate(s)
    assert result.warnings == scenario_warnings(s) and len(result.warnings) == 1
    loaded = Result.load(result.save(tmp_path / "run.npz"))
    assert loaded.warnings == result.warnings
    np.testing.assert_array_equal(loaded.q, result.q)


def test_each_result_of_a_batch_names_its_own_plants_joints(paper):
    """The joint names are read once per plant of a batch: two plants whose joints are named
    differently each give their own names, in their Results and in their warnings."""
    from pidrobust.sim.simulate import simulate_batch

    renamed = paper.with_mass_scale(1.1, ["link2"])
    for j in range(1, renamed.model.njoints):
        renamed.model.names[j] = f"renamed_{j}"
    idle = ViscousCoulomb(viscous=[1.0, 0.0], coulomb=[0.5, 0.0])  # zero on the second joint
    rows = [paper, renamed, paper, renamed]
    results = simulate_batch([_scenario(p, friction=idle) for p in rows])
    for plant, result in zip(rows, results, strict=True):
        assert result.joint_names == tuple(plant.joint_names)
        (line,) = result.warnings
        assert plant.joint_names[1] in line and plant.joint_names[0] not in line
    assert results[1].joint_names != results[0].joint_names
