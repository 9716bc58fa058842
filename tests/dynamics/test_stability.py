"""stable_period(M, D, delay): the explicit / zero-order-hold rule (1 or 2) / lambda_max(M^-1 D)."""

import math

import numpy as np
import pytest

from pidrobust.control.laws import RobustPID
from pidrobust.dynamics.stability import stable_period


def _spd(rng, n, scale=1.0):
    """A random symmetric positive definite (n, n) matrix."""
    a = rng.normal(size=(n, n))
    return scale * (a @ a.T + 0.5 * np.eye(n))


def _lambda_max(M, D):
    return max(np.linalg.eigvals(np.linalg.solve(m, d)).real.max() for m, d in zip(M, D, strict=True))


@pytest.mark.parametrize("delay, rule", [(False, 2.0), (True, 1.0)])
def test_period_is_rule_over_lambda_max(rng, delay, rule):
    """The period is 2 / lambda_max(M^-1 D) without delay and 1 / lambda_max with a one-period delay."""
    M = np.stack([_spd(rng, 3) for _ in range(5)])
    D = np.stack([_spd(rng, 3, 50.0) for _ in range(5)])
    assert stable_period(M, D, delay) == pytest.approx(rule / _lambda_max(M, D), rel=1e-12)


def test_diagonal_case_is_the_smallest_mass_over_gain():
    """For diagonal M and D the period is 2 min_j m_j / d_j [s]."""
    M = np.diag([2.0, 0.5, 4.0])[None]
    D = np.diag([100.0, 80.0, 10.0])[None]
    assert stable_period(M, D) == pytest.approx(2 * 0.5 / 80.0, rel=1e-14)


def test_delay_halves_the_period(rng):
    """A one-period delay halves the stable period."""
    M, D = _spd(rng, 4)[None], _spd(rng, 4, 30.0)[None]
    assert stable_period(M, D, delay=True) == pytest.approx(stable_period(M, D) / 2, rel=1e-14)


@pytest.mark.parametrize("delay", [False, True])
def test_zero_damping_is_stable_at_any_period(rng, delay):
    """With D = 0 the velocity loop has nothing to overshoot: the period is inf."""
    M = np.stack([_spd(rng, 2) for _ in range(3)])
    assert stable_period(M, np.zeros((1, 2, 2)), delay) == math.inf
    assert stable_period(M, np.zeros((3, 2, 2)), delay) == math.inf


@pytest.mark.parametrize("c", [0.25, 3.0, 1000.0])
def test_scaling_damping_by_c_divides_the_period_by_c(rng, c):
    """stable_period(M, c D) == stable_period(M, D) / c."""
    M = np.stack([_spd(rng, 3) for _ in range(4)])
    D = np.stack([_spd(rng, 3, 20.0) for _ in range(4)])
    assert stable_period(M, c * D) == pytest.approx(stable_period(M, D) / c, rel=1e-12)


def test_scaling_mass_by_c_multiplies_the_period_by_c(rng):
    """A c times heavier arm holds the same gains up to a c times longer period."""
    M, D = _spd(rng, 3)[None], _spd(rng, 3, 20.0)[None]
    assert stable_period(3.0 * M, D) == pytest.approx(3.0 * stable_period(M, D), rel=1e-12)


def test_the_stack_gives_its_worst_configuration(rng):
    """Over a stack of configurations the period is the smallest of the single-configuration periods."""
    M = np.stack([_spd(rng, 2) for _ in range(6)])
    D = np.stack([_spd(rng, 2, 10.0) for _ in range(6)])
    singles = [stable_period(M[i : i + 1], D[i : i + 1]) for i in range(6)]
    assert stable_period(M, D) == pytest.approx(min(singles), rel=1e-14)


def test_one_damping_matrix_broadcasts_over_the_stack(rng):
    """D of shape (1, nv, nv) applies to every M of the stack: same as repeating it."""
    M = np.stack([_spd(rng, 3) for _ in range(5)])
    D = _spd(rng, 3, 10.0)[None]
    assert stable_period(M, D) == stable_period(M, np.repeat(D, 5, axis=0))


@pytest.mark.parametrize("delay", [False, True])
def test_period_is_the_boundary_of_the_sampled_velocity_loop(rng, delay):
    """Just below the period the sampled loop v+ = v - h M^-1 D v (delayed: by one sample) is stable, just above not."""
    M, D = _spd(rng, 3), _spd(rng, 3, 40.0)
    h_max = stable_period(M[None], D[None], delay)
    A = np.linalg.solve(M, D)
    n = len(A)

    def radius(h):
        if delay:  # state (v_k, v_{k-1}): v_{k+1} = v_k - h A v_{k-1}
            loop = np.block([[np.eye(n), -h * A], [np.eye(n), np.zeros((n, n))]])
        else:
            loop = np.eye(n) - h * A
        return np.abs(np.linalg.eigvals(loop)).max()

    assert radius(0.999 * h_max) < 1 < radius(1.001 * h_max)


def test_paper_gains_give_two_thirds_of_a_millisecond(paper_robot):
    """For the paper's Kd ~ 1342 at q = 0 the period is 2 lambda_min(M) / Kd ~ 0.667 ms."""
    Kd = float(RobustPID(kp=100, kv=20, gamma=0.0275, m_hat=1.0).Kd)
    M = paper_robot.mass_matrix(np.zeros(2))
    period = stable_period(M[None], (Kd * np.eye(2))[None])
    assert period == pytest.approx(2 * np.linalg.eigvalsh(M)[0] / Kd, rel=1e-12)
    assert period == pytest.approx(0.667e-3, rel=2e-3)


def test_symmetric_fast_path_equals_the_general_eigenproblem():
    """For a symmetric D the Cholesky (symmetric) route gives the general eig(M^-1 D) period to rounding."""
    rng = np.random.default_rng(11)
    A = rng.normal(size=(50, 4, 4))
    M = A @ np.swapaxes(A, 1, 2) + 4 * np.eye(4)
    Dh = rng.normal(size=(4, 4))
    D = (Dh @ Dh.T + np.eye(4))[None]
    general = 2.0 / float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, np.broadcast_to(D, M.shape))))))
    assert stable_period(M, D) == pytest.approx(general, rel=1e-12)
    assert stable_period(M, D, delay=True) == pytest.approx(general / 2, rel=1e-12)


def _scale_in_place(robot, factor: float) -> None:
    """Scale every body's mass and rotational inertia of ``robot.model`` in place."""
    import pinocchio as pin

    for j in range(1, robot.model.njoints):
        Y = robot.model.inertias[j]
        robot.model.inertias[j] = pin.Inertia(Y.mass * factor, Y.lever, Y.inertia * factor)


@pytest.mark.parametrize("factor", [0.1, 10.0], ids=["lighter", "heavier"])
def test_stability_limit_follows_a_model_changed_in_place(factor):
    """A model changed in place after one check gives the limit of a fresh robot with the same change (issue 23 keeps it)."""
    import pidrobust
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.sim.simulate import stability_limit

    s = build_scenario({"duration": 0.5, "robot": "ur5", "gamma": 0.05, "m_hat": 1.0})
    plant = s.plant.copy()
    stability_limit(plant, s.controller, s.trajectory, s.duration)  # fills the cache
    _scale_in_place(plant, factor)
    fresh = pidrobust.load_robot("ur5")
    _scale_in_place(fresh, factor)
    expected = stability_limit(fresh, s.controller, s.trajectory, s.duration)
    assert stability_limit(plant, s.controller, s.trajectory, s.duration) == pytest.approx(expected, rel=1e-9)


@pytest.fixture(scope="module")
def panda_arm():
    from pidrobust.model.loader import load_robot

    return load_robot("panda", lock_fingers=True)


def test_a_payload_keeps_the_kinematics_and_adds_a_psd_inertia(panda_arm):
    heavy = panda_arm.with_payload(panda_arm.end_effector_frame, 0.7, com=(0.0, 0.0, 0.05))
    assert heavy.kinematic_fingerprint() == panda_arm.kinematic_fingerprint()
    assert heavy.fingerprint() != panda_arm.fingerprint()
    dY = heavy.spatial_inertias() - panda_arm.spatial_inertias()
    assert np.linalg.eigvalsh(dY)[:, 0].min() > -1e-12 and np.abs(dY).max() > 0.1
    moved = panda_arm.copy()
    placement = moved.model.jointPlacements[3]
    placement.translation = placement.translation + np.array([0.0, 0.0, 0.01])
    moved.model.jointPlacements[3] = placement
    assert moved.kinematic_fingerprint() != panda_arm.kinematic_fingerprint()


@pytest.mark.parametrize("where", ["below the light limit", "between the limits", "above the heavy limit"])
def test_a_heavier_plant_is_certified_by_a_lighter_ones_matrices_only_where_it_is_stable(panda_arm, where):
    """certified_along reuses a lighter plant's M(q) along the reference (no CRBA for a heavier one)
    only to certify; its answer always equals the exact comparison with the heavier plant's own limit."""
    from pidrobust.dynamics import stability
    from pidrobust.model.trajectory import default_reference

    reference = default_reference(panda_arm)
    law = RobustPID(kp=100, kv=20, gamma=0.05, m_hat=0.1)
    D = law.damping_matrix(panda_arm.q_home)[None]
    stability.CACHE.clear()  # in any order: another case's plants are the same (equal payloads)
    light = panda_arm.with_payload(panda_arm.end_effector_frame, 0.1 + 1e-6 * len(where))
    heavy = light.with_payload(light.end_effector_frame, 2.0)
    memo: dict = {}
    light_limit = stability.stable_period(stability.mass_matrices_along(light, reference, 2.0, memo=memo), D)
    heavy_limit = stability.stable_period(
        stability.mass_matrices(heavy, reference.sample(np.linspace(0, 2.0, 200))[0]), D
    )
    assert heavy_limit > 1.001 * light_limit  # the payload makes the arm slower
    period = {
        "below the light limit": 0.99 * light_limit,
        "between the limits": 0.5 * (light_limit + heavy_limit),
        "above the heavy limit": 1.01 * heavy_limit,
    }[where]
    heavy_key = stability._along_key(heavy, reference, 2.0, 200, memo)
    certified = stability.certified_along(heavy, reference, 2.0, D, period, memo=memo)
    assert certified == (period < heavy_limit)
    computed_own = ("mass", heavy_key) in stability.CACHE
    assert computed_own == (where != "below the light limit"), "the light plant's matrices certify only below its limit"


def test_a_lighter_plant_is_never_certified_by_a_heavier_ones_matrices(panda_arm):
    from pidrobust.dynamics import stability
    from pidrobust.model.trajectory import default_reference

    reference = default_reference(panda_arm)
    D = RobustPID(kp=100, kv=20, gamma=0.05, m_hat=0.1).damping_matrix(panda_arm.q_home)[None]
    heavy = panda_arm.with_payload(panda_arm.end_effector_frame, 3.0 + 1e-7)
    light = heavy.with_payload(heavy.end_effector_frame, -2.9)
    memo: dict = {}
    heavy_limit = stability.stable_period(stability.mass_matrices_along(heavy, reference, 2.0, memo=memo), D)
    light_limit = stability.stable_period(
        stability.mass_matrices(light, reference.sample(np.linspace(0, 2.0, 200))[0]), D
    )
    assert light_limit < heavy_limit
    period = 0.5 * (light_limit + heavy_limit)  # the heavy plant's matrices would certify it: wrong
    assert not stability.certified_along(light, reference, 2.0, D, period, memo=memo)


@pytest.mark.parametrize("factor", [0.99, 1.01])
def test_damping_is_stable_answers_the_exact_comparison_and_decides_a_repeated_damper_once(
    panda_arm, factor, monkeypatch
):
    """damping_is_stable(plant, reference, duration, D, period) == (period < stable_period of M along
    the reference), on both sides of the limit; asked again for the same plant, reference, D and
    period (a batch's rows sharing a friction model), no new certificate is computed."""
    from pidrobust.dynamics import stability
    from pidrobust.model.trajectory import default_reference

    reference = default_reference(panda_arm)
    plant = panda_arm.with_payload(panda_arm.end_effector_frame, 0.3 + 1e-6 * factor)  # fresh caches
    D = np.diag(np.full(plant.nv, 3.0))[None]
    memo: dict = {}
    limit = stability.stable_period(stability.mass_matrices_along(plant, reference, 2.0, memo=memo), D)
    period = factor * limit
    assert stability.damping_is_stable(plant, reference, 2.0, D, period, memo=memo) == (period < limit)
    calls = []
    monkeypatch.setattr(stability, "certified_along", lambda *a, **k: calls.append(a) or True)
    for _ in range(3):
        assert stability.damping_is_stable(plant, reference, 2.0, D, period, memo=memo) == (period < limit)
    assert calls == [], "a decided (plant, reference, D, period) is not certified again"


@pytest.mark.parametrize(
    "D, period, error",
    [
        (np.eye(3)[None], 1e-3, "DimensionError"),  # three joints for a seven-joint arm
        (np.eye(7), 1e-3, "DimensionError"),  # no sample axis
        (np.ones((5, 7, 7)), 1e-3, "DimensionError"),  # neither one nor one per sample
        (np.eye(7)[None], 0.0, "ParameterError"),
        (np.eye(7)[None], float("nan"), "ParameterError"),
    ],
)
def test_damping_is_stable_refuses_a_gain_of_another_shape_and_a_bad_period(panda_arm, D, period, error):
    """A D whose shape does not fit the arm and the samples, or a period that is no positive number,
    is refused with an error that names it (the compiled check reads D by the arm's shape)."""
    from pidrobust import exceptions
    from pidrobust.dynamics import stability
    from pidrobust.model.trajectory import default_reference

    with pytest.raises(getattr(exceptions, error), match="D|period"):
        stability.damping_is_stable(panda_arm, default_reference(panda_arm), 2.0, D, period)
