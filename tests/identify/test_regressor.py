"""The identification regressor and its base parameters."""

import numpy as np
import pytest

import pidrobust
from pidrobust.identify.regressor import Layout, base_regressor, inertial_parameters, regressor, sign_columns


@pytest.fixture(scope="module")
def panda7():
    return pidrobust.load_robot("panda", lock_fingers=True, armature=[0.05, 0.04, 0.03, 0.03, 0.02, 0.02, 0.01])


def _states(robot, n=30, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, robot.nq)), rng.standard_normal((n, robot.nv)), rng.standard_normal((n, robot.nv))


def test_regressor_times_parameters_is_inverse_dynamics_plus_friction(panda7):
    """W theta equals RNEA (armature included) plus Fv v + Fc sgn(v) + offset on random states."""
    q, v, a = _states(panda7)
    layout = Layout.of(panda7)
    fv, fc, fo = np.linspace(0.1, 0.7, 7), np.linspace(0.5, 1.1, 7), np.linspace(-0.2, 0.2, 7)
    theta = np.concatenate([inertial_parameters(panda7), panda7.armature, fv, fc, fo])
    tau = (regressor(panda7, q, v, a, layout) @ theta).reshape(q.shape[0], panda7.nv)
    expected = (
        np.array([panda7.inverse_dynamics(*s) for s in zip(q, v, a, strict=True)]) + fv * v + fc * np.sign(v) + fo
    )
    np.testing.assert_allclose(tau, expected, atol=1e-10)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_base_parameters_reproduce_every_torque(name):
    """The base regressor times the base parameters equals the full regressor times any theta."""
    robot = pidrobust.load_robot(name, lock_fingers=name == "panda")
    base = base_regressor(robot)
    q, v, a = _states(robot, seed=7)
    W = regressor(robot, q, v, a, base.layout)
    theta = np.random.default_rng(2).standard_normal(base.layout.size)
    np.testing.assert_allclose(base.columns(W) @ base.base_parameters(theta), W @ theta, atol=1e-10)
    np.testing.assert_allclose(base.projection() @ theta, base.base_parameters(theta), atol=1e-12)
    assert np.linalg.matrix_rank(base.columns(W)) == base.rank < base.layout.size
    assert len(base.names) == base.rank


def test_base_parameters_name_the_regrouped_armature():
    """Panda's first joint: its armature is seen only together with the inertia about its axis."""
    base = base_regressor(pidrobust.load_robot("panda", lock_fingers=True))
    names = [n for n in base.names if n.startswith("panda_joint1.armature")]
    assert names == ["panda_joint1.armature + panda_link1.Izz + panda_link2.Iyy"]
    assert "panda_joint5.armature" in base.names
    assert (
        base_regressor(pidrobust.load_robot("ur5"), seed=3).names
        == base_regressor(pidrobust.load_robot("ur5"), seed=3).names
    )


def test_sign_columns_zero_in_dead_band():
    """sgn(v) is 0 at or below the dead band, +-1 above it."""
    np.testing.assert_array_equal(sign_columns(np.array([[-0.2, 0.005, 0.02]]), 0.01), [[-1.0, 0.0, 1.0]])
