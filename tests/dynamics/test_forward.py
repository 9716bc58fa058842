"""BatchDynamics: a = FD(q, v, tau) for many rows, on mimic (paper arm) and ABA (UR5, double pendulum) models."""

import numpy as np
import pytest

import pidrobust
from pidrobust.dynamics.forward import BatchDynamics

ARMS = ("paper", "ur5", "double_pendulum")
B = 6


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    return pidrobust.load_robot(request.param)


def _states(robot, n, seed=0):
    """n random (q [rad], v [rad/s], tau [N m]) rows: shapes (n, nq), (n, nv), (n, nv)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, robot.nq))
    v = rng.normal(0.0, 2.0, (n, robot.nv))
    tau = rng.normal(0.0, 20.0, (n, robot.nv))
    return q, v, tau


def _one_by_one(plants, q, v, tau):
    """Each row through its own single-row BatchDynamics, stacked to shape (n, nv)."""
    return np.vstack([BatchDynamics([p])(q[i : i + 1], v[i : i + 1], tau[i : i + 1]) for i, p in enumerate(plants)])


def test_paper_arm_is_a_mimic_model_and_the_others_are_not(arm):
    """The paper arm takes the mimic (CRBA + nonLinearEffects) path, UR5 and the double pendulum take ABA."""
    assert arm.has_mimic == (arm.entry.key == "paper")


@pytest.mark.parametrize("rows", [1, B])
def test_accelerations_satisfy_inverse_dynamics(arm, rows):
    """RNEA(q, v, FD(q, v, tau)) == tau for every row, alone and in a batch (rel. 1e-9)."""
    q, v, tau = _states(arm, rows)
    a = BatchDynamics([arm] * rows)(q, v, tau)
    assert a.shape == (rows, arm.nv)
    for i in range(rows):
        back = arm.inverse_dynamics(q[i], v[i], a[i])
        np.testing.assert_allclose(back, tau[i], rtol=1e-9, atol=1e-9 * (1 + np.abs(tau[i]).max()))


def test_accelerations_equal_robot_forward_dynamics(arm):
    """BatchDynamics agrees with Robot.forward_dynamics (ABA, or CRBA + solve for mimic) to rounding."""
    q, v, tau = _states(arm, B, seed=1)
    a = BatchDynamics([arm] * B)(q, v, tau)
    for i in range(B):
        np.testing.assert_allclose(a[i], arm.forward_dynamics(q[i], v[i], tau[i]), rtol=1e-9, atol=1e-9)


def test_batch_equals_single_rows_bit_for_bit(arm):
    """A batch of B rows gives exactly the bits of B single-row calls."""
    q, v, tau = _states(arm, B, seed=2)
    np.testing.assert_array_equal(BatchDynamics([arm] * B)(q, v, tau), _one_by_one([arm] * B, q, v, tau))


def test_thread_count_does_not_change_the_bits(arm):
    """One C++ thread or several give the same accelerations exactly."""
    q, v, tau = _states(arm, B, seed=3)
    one = BatchDynamics([arm] * B, threads=1)(q, v, tau)
    np.testing.assert_array_equal(one, BatchDynamics([arm] * B, threads=3)(q, v, tau))


@pytest.mark.parametrize("layout", ["interleaved", "contiguous"])
def test_rows_on_different_plants_are_grouped_by_content(arm, layout):
    """Rows holding equal plants (by content: copies too) form one group; each row is computed on its own plant."""
    heavy = arm.with_payload(arm.entry.flange, 2.0)
    twin = arm.copy()  # equal to `arm` but another object: in arm's group (grouped by content)
    if layout == "interleaved":
        plants = [arm, heavy, arm, twin, heavy, arm]
    else:
        plants = [arm, arm, arm, heavy, heavy, twin]
    dynamics = BatchDynamics(plants)
    assert len(dynamics.groups) == 2 and not dynamics.single_group
    covered = sorted(i for rows, _, _ in dynamics.groups for i in np.arange(len(plants))[rows])
    assert covered == list(range(len(plants)))
    for rows, robot, _ in dynamics.groups:
        assert all(plants[i].fingerprint() == robot.fingerprint() for i in np.arange(len(plants))[rows])
    q, v, tau = _states(arm, len(plants), seed=4)
    a = dynamics(q, v, tau)
    np.testing.assert_array_equal(a, _one_by_one(plants, q, v, tau))
    i_arm, i_heavy = plants.index(arm), plants.index(heavy)
    assert not np.array_equal(a[i_arm], heavy.forward_dynamics(q[i_arm], v[i_arm], tau[i_arm]))
    np.testing.assert_allclose(
        a[i_heavy], heavy.forward_dynamics(q[i_heavy], v[i_heavy], tau[i_heavy]), rtol=1e-9, atol=1e-9
    )


def test_mimic_and_aba_plants_share_a_batch():
    """A batch mixing a mimic plant and an ABA plant of the same size gives each row its own plant's dynamics."""
    paper, pendulum = pidrobust.load_robot("paper"), pidrobust.load_robot("double_pendulum")
    plants = [paper, pendulum, paper, pendulum]
    q, v, tau = _states(paper, len(plants), seed=5)
    a = BatchDynamics(plants)(q, v, tau)
    np.testing.assert_array_equal(a, _one_by_one(plants, q, v, tau))
    for i, p in enumerate(plants):
        np.testing.assert_allclose(p.inverse_dynamics(q[i], v[i], a[i]), tau[i], rtol=1e-9, atol=1e-8)


def test_inputs_are_not_modified(arm):
    """The call reads q, v, tau and writes only its output."""
    q, v, tau = _states(arm, B, seed=6)
    copies = [x.copy() for x in (q, v, tau)]
    BatchDynamics([arm, arm.copy()] * (B // 2))(q, v, tau)
    for x, c in zip((q, v, tau), copies, strict=True):
        np.testing.assert_array_equal(x, c)


def test_mimic_model_with_more_than_two_joints_uses_the_cholesky_solve():
    """Panda with its mimic finger honoured (nv = 8, CRBA + Cholesky): RNEA(q, v, a) == tau, alone and batched."""
    arm = pidrobust.load_robot("panda", mimic=True)
    assert arm.has_mimic and arm.nv > 2
    rng = np.random.default_rng(7)
    q = arm.q_home + 0.05 * rng.normal(size=(3, arm.nq))
    v, tau = rng.normal(size=(3, arm.nv)), rng.normal(size=(3, arm.nv))
    a = BatchDynamics([arm] * 3)(q, v, tau)
    for i in range(3):
        np.testing.assert_allclose(arm.inverse_dynamics(q[i], v[i], a[i]), tau[i], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(a, _one_by_one([arm] * 3, q, v, tau))


@pytest.mark.parametrize(
    "layout", ["lone rows", "contiguous group and lone rows", "contiguous groups", "interleaved groups", "one row"]
)
def test_plant_outputs_layouts_give_the_one_by_one_accelerations(arm, layout):
    """PlantOutputs' rows (lone rows by direct calls, contiguous groups on views, interleaved groups gathered; mimic rows
    by CRBA + nonLinearEffects) give the single-row accelerations bit for bit, and follow the state they read; ABA
    groups that are all contiguous write one (B, nv) array, which the step reads without a list."""
    from pidrobust.dynamics.forward import PlantOutputs, solve_mass_row

    heavy, light = arm.with_mass_scale(1.5), arm.with_mass_scale(0.7)
    plants = {
        "lone rows": [arm, heavy, light],
        "contiguous group and lone rows": [arm, arm.copy(), arm, heavy, light],
        "contiguous groups": [arm, arm, heavy, heavy, heavy],
        "interleaved groups": [arm, heavy, arm, heavy, light, arm],
        "one row": [heavy],
    }[layout]
    n = len(plants)
    for seed in (8, 9):  # the same outputs object, a new state written into the arrays it reads
        q, v, tau = _states(arm, n, seed=seed)
        if seed == 8:
            Q, V, T = q.copy(), v.copy(), tau.copy()
            outputs = PlantOutputs(plants, Q, V, T)
        else:
            Q[:], V[:], T[:] = q, v, tau
        MS, HS = outputs()
        one_array = outputs.kind == 0 and layout == "contiguous groups"
        assert isinstance(HS, np.ndarray) == (one_array or layout == "one row")
        a = np.empty((n, arm.nv))
        for b in range(n):
            if outputs.kind == 0:
                a[b] = HS[b]
            else:
                solve_mass_row(MS[b], HS[b], T[b], a[b])
        np.testing.assert_array_equal(a, _one_by_one(plants, q, v, tau))


def test_segments_cover_every_row_once_and_cut_lone_rows_into_cache_sized_pieces(arm):
    """PlantOutputs' segments advance rows b0 .. b1 - 1 in order, together every row once and every
    call once (in ``calls``' order); a group of equal plants is one segment, and consecutive rows on
    plants of their own are merged into segments of at most LONE_ROWS_PER_SEGMENT rows."""
    from pidrobust.dynamics.forward import LONE_ROWS_PER_SEGMENT, PlantOutputs

    lone = 2 * LONE_ROWS_PER_SEGMENT + 5
    plants = [arm.with_mass_scale(1.01 + 0.01 * i) for i in range(lone)] + [arm] * 3
    n = len(plants)
    q, v, tau = _states(arm, n, seed=10)
    outputs = PlantOutputs(plants, q, v, tau)
    bounds = [(b0, b1) for b0, b1, _ in outputs.segments]
    assert bounds[0][0] == 0 and bounds[-1][1] == n
    assert all(x[1] == y[0] for x, y in zip(bounds, bounds[1:], strict=False))
    assert tuple(c for *_, calls in outputs.segments for c in calls) == outputs.calls
    assert bounds[-1] == (lone, n)  # the group
    assert [b1 - b0 for b0, b1 in bounds[:-1]] == [LONE_ROWS_PER_SEGMENT] * 2 + [5]
