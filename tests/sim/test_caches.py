"""Caches of model-derived values cannot go stale: a model changed in place is answered as a fresh robot with the same change."""

import numpy as np
import pytest

import pidrobust
import pidrobust.model.robot
import pidrobust.model.trajectory
from pidrobust import UnstableSettingsError
from pidrobust.control.laws import ComputedTorque, make_controller
from pidrobust.dynamics.stability import mass_matrices_along, stability_limit
from pidrobust.sim.simulate import Scenario, simulate
from pidrobust.studies import paper


def _scale_in_place(robot, factor):
    """Multiply every body's mass and rotational inertia by ``factor``, in robot.model itself."""
    for j in range(1, robot.model.njoints):
        Y = robot.model.inertias[j]
        robot.model.inertias[j] = pidrobust.model.robot.pin.Inertia(Y.mass * factor, Y.lever, Y.inertia * factor)


def _run(robot, dt=1e-4):
    return simulate(Scenario(robot, make_controller("robust-pid"), paper.cases.trajectory(), duration=0.05, dt=dt))


def test_heavy_to_light_in_place_is_refused_before_running_as_a_fresh_light_robot():
    """Accepted while heavy; made 10x lighter in place, the next run is refused with the same message and limit as a freshly loaded light robot."""
    robot = pidrobust.load_robot("paper")
    _run(robot)  # fills the caches with the heavy model's values
    _scale_in_place(robot, 0.1)
    fresh = pidrobust.load_robot("paper").with_mass_scale(0.1)
    with pytest.raises(UnstableSettingsError) as changed:
        _run(robot)
    with pytest.raises(UnstableSettingsError) as loaded:
        _run(fresh)
    assert str(changed.value) == str(loaded.value)
    assert changed.value.max_stable_period == loaded.value.max_stable_period


def test_light_to_heavy_in_place_is_accepted_and_runs_as_a_fresh_heavy_robot():
    """Refused while light; made 10x heavier in place, the next run is accepted and equals a fresh robot's to the bit."""
    robot = pidrobust.load_robot("paper").with_mass_scale(0.1)
    with pytest.raises(UnstableSettingsError):
        _run(robot)
    _scale_in_place(robot, 10.0)
    fresh = pidrobust.load_robot("paper").with_mass_scale(0.1).with_mass_scale(10.0)
    assert robot.fingerprint() == fresh.fingerprint()
    changed, loaded = _run(robot), _run(fresh)
    np.testing.assert_array_equal(changed.q, loaded.q)
    np.testing.assert_array_equal(changed.tau, loaded.tau)


def test_a_changed_nominal_model_changes_the_limit_of_a_model_based_law(ur5):
    """A computed-torque law's nominal model changed in place gives the limit of a fresh nominal with that change."""
    reference = pidrobust.model.trajectory.default_reference(ur5, 1.0)
    nominal = ur5.copy()
    before = stability_limit(ur5, ComputedTorque(nominal, kp=100, kv=20), reference, 1.0)
    _scale_in_place(nominal, 2.0)
    after = stability_limit(ur5, ComputedTorque(nominal, kp=100, kv=20), reference, 1.0)
    fresh = stability_limit(ur5, ComputedTorque(ur5.with_mass_scale(2.0), kp=100, kv=20), reference, 1.0)
    assert after == fresh
    assert after != before


def test_mass_matrices_along_follow_an_in_place_change(ur5):
    """M along a reference, asked again after the model changed in place, is the changed model's M (not the cached one)."""
    robot = ur5.copy()
    reference = pidrobust.model.trajectory.default_reference(robot, 1.0)
    before = mass_matrices_along(robot, reference, 1.0, 20).copy()
    robot.model.armature[:] = 0.5
    after = mass_matrices_along(robot, reference, 1.0, 20)
    np.testing.assert_array_equal(after, mass_matrices_along(ur5.with_armature(0.5), reference, 1.0, 20))
    np.testing.assert_allclose(after - before, 0.5 * np.eye(robot.nv)[None].repeat(20, 0), atol=1e-12)
