"""Reference trajectories: Eq. 9, derivatives against finite differences, quintic waypoints, bad input."""

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError
from pidrobust.model.trajectory import Constant, QuinticSegments, SumOfSines, default_reference
from pidrobust.studies import paper

QUINTIC = QuinticSegments(times=[0.0, 1.0, 2.5, 4.0], positions=[[0.0, 1.0], [0.5, -1.0], [0.5, 0.0], [-0.2, 0.3]])


def test_paper_reference_is_eq9():
    """paper.trajectory() is Eq. 9: q1 = 0.3 sin(0.7t - pi/2) + 0.3 sin(0.1t - pi/2) + 0.7, q2 likewise."""
    t = np.linspace(0, 20, 101)
    q, _, _ = paper.trajectory().sample(t)
    q1 = 0.3 * np.sin(0.7 * t - np.pi / 2) + 0.3 * np.sin(0.1 * t - np.pi / 2) + 0.7
    q2 = 0.5 * np.sin(0.9 * t - np.pi / 2) + 0.5 * np.sin(0.1 * t - np.pi / 2) + 1.1
    np.testing.assert_allclose(q, np.column_stack([q1, q2]), atol=1e-15)


@pytest.mark.parametrize("reference", [paper.trajectory(), QUINTIC], ids=["eq9", "quintic"])
def test_derivatives_match_finite_differences(reference):
    """v and a of sample(t) are the time derivatives of q and v (central differences, h = 1e-5 s)."""
    t = np.linspace(0.013, 3.97, 300)
    h = 1e-5
    q, v, a = reference.sample(t)
    qp, vp, _ = reference.sample(t + h)
    qm, vm, _ = reference.sample(t - h)
    np.testing.assert_allclose(v, (qp - qm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=1e-6)
    assert q.shape == v.shape == a.shape == (300, 2)


def test_quintic_passes_waypoints_at_rest_and_holds_the_last():
    """Quintic segments pass each waypoint with zero velocity and acceleration and hold the last one afterwards."""
    q, v, a = QUINTIC.sample(np.array([0.0, 1.0, 2.5, 4.0, 7.0]))
    np.testing.assert_allclose(q[:4], QUINTIC.positions, atol=1e-14)
    np.testing.assert_allclose(q[4], QUINTIC.positions[-1], atol=1e-14)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)


def test_default_reference_starts_at_home_within_limits(ur5):
    """default_reference starts at rest at q_home and stays inside the joint and velocity limits."""
    reference = default_reference(ur5)
    q, v, _ = reference.sample(np.linspace(0, 60, 3001))
    np.testing.assert_allclose(q[0], ur5.q_home, atol=1e-12)
    np.testing.assert_allclose(v[0], 0.0, atol=1e-12)
    assert np.all(q >= ur5.lower_position_limit) and np.all(q <= ur5.upper_position_limit)
    assert np.all(np.abs(v) <= ur5.velocity_limit)


def test_constant_reference():
    """Constant holds its position with zero velocity and acceleration."""
    q, v, a = Constant([0.2, -0.1]).sample(np.arange(4.0))
    np.testing.assert_array_equal(q, [[0.2, -0.1]] * 4)
    assert not v.any() and not a.any()


@pytest.mark.parametrize(
    "build, error",
    [
        (lambda: SumOfSines([[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], [0.0, 0.0]), DimensionError),
        (lambda: SumOfSines([[1.0]], [[np.nan]], [[0.0]], [0.0]), ParameterError),
        (lambda: QuinticSegments([0.0, 1.0, 1.0], [[0], [1], [2]]), ParameterError),
        (lambda: QuinticSegments([0.0], [[0.0]]), DimensionError),
        (lambda: QuinticSegments([0.0, 1.0], [[0.0], [np.inf]]), ParameterError),
    ],
    ids=["shapes", "nan", "not-increasing", "one-waypoint", "inf"],
)
def test_bad_trajectory_input(build, error):
    """Inconsistent shapes, non-finite values and non-increasing waypoint times are refused."""
    with pytest.raises(error):
        build()


def test_default_reference_keeps_away_from_badly_conditioned_postures():
    """Kinova's default reference used to drive its wrist where cond M(q) is 12x that at home; it now stays
    within CONDITION_FACTOR of home, and with conditioning=False the old reference comes back."""
    import pidrobust
    from pidrobust.model.trajectory import CONDITION_FACTOR, _worst_condition

    robot = pidrobust.load_robot("kinova")
    home = np.linalg.cond(robot.mass_matrix(default_reference(robot, 5.0).sample(np.zeros(1))[0][0]))
    assert _worst_condition(robot, default_reference(robot, 5.0), 5.0) <= CONDITION_FACTOR * home
    assert _worst_condition(robot, default_reference(robot, 5.0, conditioning=False), 5.0) > 10 * home


def test_default_reference_says_when_it_cannot_keep_conditioning(monkeypatch):
    """Where no choice of directions keeps cond M(q) within the factor, a UserWarning says so."""
    import pidrobust
    from pidrobust.model import trajectory

    monkeypatch.setattr(trajectory, "CONDITION_FACTOR", 0.99)  # below 1: no reference (it starts at home) meets it
    with pytest.warns(UserWarning, match="condition number reaches"):
        default_reference(pidrobust.load_robot("ur5"), 5.0)
