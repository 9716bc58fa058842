"""Controllers: the paper's gain formulas, each law's algebra, anti-windup, batches and bad gains."""

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError
from pidrobust.control.laws import CONTROLLERS, PID, ComputedTorque, RobustPID, make_controller

PERIOD = 1e-4


def _inputs(rng, nv, batch=()):
    """Random (q, v, q_ref, v_ref, a_ref), shape batch + (nv,)."""
    shape = batch + (nv,)
    q = rng.uniform(-2, 2, shape)
    return (
        q,
        rng.uniform(-2, 2, shape),
        q + rng.uniform(-0.1, 0.1, shape),
        rng.uniform(-1, 1, shape),
        rng.uniform(-3, 3, shape),
    )


def _all_controllers(robot):
    nominal = robot.copy()
    return [make_controller(name, nominal=nominal) for name in CONTROLLERS]


# ---------------------------------------------------------------- the paper's robust PID (Eq. 8)
def test_robust_pid_gains_match_paper_values():
    """kp = 100, kv = 20, gamma = 0.0275 give Kd ~ 1342, Kp ~ 26546, Ki ~ 132231 (Eq. 8)."""
    c = make_controller("robust-pid", kp=100, kv=20, gamma=0.0275)
    k = 1 / 0.0275**2
    assert c.Kd == pytest.approx(20 + k, rel=1e-14) and c.Kd == pytest.approx(1342.31, abs=0.01)
    assert c.Kp == pytest.approx(100 + 20 * k, rel=1e-14) and c.Kp == pytest.approx(26546.28, abs=0.01)
    assert c.Ki == pytest.approx(100 * k, rel=1e-14) and c.Ki == pytest.approx(132231.40, abs=0.01)
    assert c.gains()["Kd"] == pytest.approx(c.Kd)


def test_robust_pid_gains_per_joint_follow_m_hat():
    """With per-joint m_hat, Kd = kv m_hat + k and Kp = kp m_hat + kv k joint by joint; Ki = kp k."""
    m_hat = np.array([9.0, 0.6])
    c = RobustPID(kp=[100, 50], kv=[20, 15], gamma=[0.0275, 0.05], m_hat=m_hat)
    k = 1 / np.array([0.0275, 0.05]) ** 2
    np.testing.assert_allclose(c.Kd, np.array([20, 15]) * m_hat + k, rtol=1e-14)
    np.testing.assert_allclose(c.Kp, np.array([100, 50]) * m_hat + np.array([20, 15]) * k, rtol=1e-14)
    np.testing.assert_allclose(c.Ki, np.array([100, 50]) * k, rtol=1e-14)


def test_robust_pid_torque_is_eq8_reference_error_form(rng):
    """Over successive calls, tau = m_hat (a_ref + kv de + kp e) + k (de + kv e + kp I) with I = sum(e) * period."""
    kp, kv, gamma, m_hat = 100.0, 20.0, 0.0275, np.array([2.0, 0.7])
    k = 1 / gamma**2
    c = RobustPID(kp, kv, gamma, m_hat)
    c.reset((2,), PERIOD)
    integral = np.zeros(2)
    for _ in range(5):
        q, v, q_ref, v_ref, a_ref = _inputs(rng, 2)
        e, de = q_ref - q, v_ref - v
        integral = integral + e * PERIOD
        expected = m_hat * (a_ref + kv * de + kp * e) + k * (de + kv * e + kp * integral)
        np.testing.assert_allclose(c(0.0, q, v, q_ref, v_ref, a_ref), expected, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(c.integral, integral, rtol=1e-14)


def test_robust_pid_equals_nonlinear_hinf_on_constant_diagonal_model(cartesian_robot, rng):
    """On a model with M = diag(m_hat), C = 0, G = 0, nonlinear-hinf (Eq. 5 + 7) gives the robust PID's torque."""
    m_hat = np.diag(cartesian_robot.mass_matrix(np.zeros(2)))
    pid = RobustPID(kp=100, kv=20, gamma=0.0275, m_hat=m_hat)
    hinf = make_controller("nonlinear-hinf", nominal=cartesian_robot.copy(), kp=100, kv=20, gamma=0.0275)
    pid.reset((2,), PERIOD)
    hinf.reset((2,), PERIOD)
    for _ in range(5):
        args = _inputs(rng, 2)
        np.testing.assert_allclose(pid(0.0, *args), hinf(0.0, *args), rtol=1e-11, atol=1e-8)


# ---------------------------------------------------------------- the model-based laws
def test_computed_torque_is_classical_law(paper_robot, rng):
    """computed-torque gives M(q) (a_ref + kv de + kp e) + C(q, v) v + G(q) of its nominal model."""
    c = make_controller("computed-torque", nominal=paper_robot.copy(), kp=[100, 80], kv=[20, 30])
    c.reset((2,), PERIOD)
    for _ in range(5):
        q, v, q_ref, v_ref, a_ref = _inputs(rng, 2)
        acc = a_ref + np.array([20, 30]) * (v_ref - v) + np.array([100, 80]) * (q_ref - q)
        expected = paper_robot.mass_matrix(q) @ acc + paper_robot.nonlinear_effects(q, v)
        np.testing.assert_allclose(c(0.0, q, v, q_ref, v_ref, a_ref), expected, rtol=1e-11, atol=1e-9)


def test_paper_eq5_and_nonlinear_hinf_algebra(paper_robot, rng):
    """paper-eq5 is M qdd_r + C(q, v) qd_r + G with qd_r = v_ref + kv e + kp I; nonlinear-hinf adds k s."""
    kp, kv, gamma = 100.0, 20.0, 0.05
    eq5 = make_controller("paper-eq5", nominal=paper_robot.copy(), kp=kp, kv=kv)
    hinf = make_controller("nonlinear-hinf", nominal=paper_robot.copy(), kp=kp, kv=kv, gamma=gamma)
    assert (eq5.name, hinf.name) == ("paper-eq5", "nonlinear-hinf")
    eq5.reset((2,), PERIOD)
    hinf.reset((2,), PERIOD)
    integral = np.zeros(2)
    for _ in range(4):
        q, v, q_ref, v_ref, a_ref = _inputs(rng, 2)
        e, de = q_ref - q, v_ref - v
        integral = integral + e * PERIOD
        qd_r = v_ref + kv * e + kp * integral
        qdd_r = a_ref + kv * de + kp * e
        expected = (
            paper_robot.mass_matrix(q) @ qdd_r + paper_robot.coriolis_matrix(q, v) @ qd_r + paper_robot.gravity(q)
        )
        np.testing.assert_allclose(eq5(0.0, q, v, q_ref, v_ref, a_ref), expected, rtol=1e-10, atol=1e-9)
        s = de + kv * e + kp * integral
        np.testing.assert_allclose(hinf(0.0, q, v, q_ref, v_ref, a_ref), expected + s / gamma**2, rtol=1e-10, atol=1e-8)


def test_pid_and_pd_gravity_algebra(paper_robot, rng):
    """pid is Kp e + Ki I + Kd de; pd-gravity is Kp e + Kd de + G(q) of the nominal model."""
    pid = PID(Kp=[300, 200], Ki=[10, 5], Kd=[30, 20])
    pdg = make_controller("pd-gravity", nominal=paper_robot.copy(), Kp=[300, 200], Kd=[30, 20])
    pid.reset((2,), PERIOD)
    pdg.reset((2,), PERIOD)
    q, v, q_ref, v_ref, a_ref = _inputs(rng, 2)
    e, de = q_ref - q, v_ref - v
    kp, ki, kd = np.array([300, 200]), np.array([10, 5]), np.array([30, 20])
    np.testing.assert_allclose(pid(0.0, q, v, q_ref, v_ref, a_ref), kp * e + ki * e * PERIOD + kd * de, rtol=1e-12)
    np.testing.assert_allclose(
        pdg(0.0, q, v, q_ref, v_ref, a_ref), kp * e + kd * de + paper_robot.gravity(q), rtol=1e-12
    )


def test_damping_matrix_is_minus_dtau_dv(paper_robot):
    """Each controller's damping_matrix (used by the stability check) equals -d tau / d v at rest on the reference."""
    q = np.array([0.4, 1.1])
    zero, h = np.zeros(2), 1e-6
    for c in _all_controllers(paper_robot):
        jac = np.empty((2, 2))
        for j in range(2):
            dv = np.zeros(2)
            dv[j] = h
            c.reset((2,), PERIOD)
            plus = c(0.0, q, dv, q, zero, zero)
            c.reset((2,), PERIOD)
            minus = c(0.0, q, -dv, q, zero, zero)
            jac[:, j] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(-jac, c.damping_matrix(q), rtol=1e-6, atol=1e-6, err_msg=c.name)


def test_batch_call_equals_row_by_row(paper_robot, rng):
    """Every controller on a (batch, nv) state gives, row by row, the single-state torques."""
    batch = _inputs(rng, 2, batch=(4,))
    for c in _all_controllers(paper_robot):
        c.reset((4, 2), PERIOD)
        together = c(0.0, *batch)
        assert together.shape == (4, 2)
        for i in range(4):
            c.reset((2,), PERIOD)
            np.testing.assert_allclose(together[i], c(0.0, *(a[i] for a in batch)), rtol=1e-12, err_msg=c.name)


# ---------------------------------------------------------------- state, limits, anti-windup
def test_reset_clears_the_integral(rng):
    """reset() zeroes the integral: the same inputs after a reset give the same torque."""
    c = make_controller("robust-pid")
    args = _inputs(rng, 2)
    c.reset((2,), PERIOD)
    first = c(0.0, *args)
    c(0.0, *args)
    assert np.any(c.integral != 0)
    c.reset((2,), PERIOD)
    np.testing.assert_array_equal(c.integral, np.zeros(2))
    np.testing.assert_array_equal(c(0.0, *args), first)


def test_saturation_clips_and_freezes_integral_only_on_saturated_joints():
    """With a torque limit, a saturated joint's torque is clipped and its integral frozen; the other joint integrates."""
    c = make_controller("robust-pid")
    c.reset((2,), PERIOD, torque_limit=np.array([50.0, 1e9]))
    q = np.zeros(2)
    q_ref = np.array([0.1, 0.1])  # Kp e ~ 2655 N m: beyond joint 1's limit, within joint 2's
    for n in range(1, 4):
        tau = c(0.0, q, np.zeros(2), q_ref, np.zeros(2), np.zeros(2))
        assert tau[0] == 50.0 and tau[1] < 1e9
        assert c.integral[0] == 0.0
        assert c.integral[1] == pytest.approx(n * 0.1 * PERIOD, rel=1e-12)


def test_saturation_is_symmetric():
    """A negative torque beyond the limit is clipped to -limit."""
    c = make_controller("pid", Kp=1000, Ki=0, Kd=0)
    c.reset((2,), PERIOD, torque_limit=10.0)
    tau = c(0.0, np.zeros(2), np.zeros(2), np.array([-1.0, 0.005]), np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(tau, [-10.0, 5.0])


# ---------------------------------------------------------------- names and bad gains
def test_make_controller_builds_every_name(paper_robot):
    """Every name of CONTROLLERS builds a controller that reports that name."""
    for name in CONTROLLERS:
        assert make_controller(name, nominal=paper_robot.copy()).name == name


def test_unknown_controller_lists_valid_names():
    """An unknown controller name raises ParameterError listing every valid name."""
    with pytest.raises(ParameterError, match="unknown controller 'lqr'") as info:
        make_controller("lqr")
    for name in CONTROLLERS:
        assert name in str(info.value)


@pytest.mark.parametrize("name", ["computed-torque", "paper-eq5", "nonlinear-hinf", "pd-gravity"])
def test_model_based_controller_needs_nominal(name):
    """A model-based controller without nominal model raises ParameterError saying so."""
    with pytest.raises(ParameterError, match="nominal"):
        make_controller(name)


def test_wrong_gain_name_is_parameter_error():
    """A gain the controller does not take raises ParameterError, not TypeError."""
    with pytest.raises(ParameterError, match="robust-pid"):
        make_controller("robust-pid", Kp=3.0)


@pytest.mark.parametrize(
    "gains, pattern",
    [
        ({"kp": 100, "kv": 14}, r"kv\^2 > 2 kp"),  # 196 <= 200
        ({"kp": 50, "kv": 10}, r"kv\^2 > 2 kp"),  # equality is refused too
        ({"kp": [100, 100], "kv": [20, 14]}, r"kv\^2 > 2 kp"),  # one joint failing is enough
        ({"gamma": 0.0}, "gamma must be > 0"),
        ({"gamma": -0.1}, "gamma must be > 0"),
        ({"gamma": np.nan}, "gamma must be finite"),
        ({"kp": np.nan}, "kp must be finite"),
        ({"kv": np.inf}, "kv must be finite"),
        ({"kp": [100, np.nan]}, "kp must be finite"),
        ({"m_hat": 0.0}, "m_hat must be > 0"),
        ({"kp": "abc"}, "kp must be a number"),
    ],
)
def test_robust_pid_rejects_bad_gains(gains, pattern):
    """Invalid robust-PID design parameters raise ParameterError naming the failed condition."""
    with pytest.raises(ParameterError, match=pattern):
        make_controller("robust-pid", **gains)


@pytest.mark.parametrize("name", ["paper-eq5", "nonlinear-hinf"])
def test_reference_error_laws_check_paper_condition(paper_robot, name):
    """paper-eq5 and nonlinear-hinf refuse kv^2 <= 2 kp as the robust PID does."""
    with pytest.raises(ParameterError, match=r"kv\^2 > 2 kp"):
        make_controller(name, nominal=paper_robot, kp=100, kv=10)


def test_pid_rejects_negative_and_nan_gains():
    """PID gains must be finite and >= 0; ComputedTorque's > 0."""
    with pytest.raises(ParameterError, match="Kd must be >= 0"):
        PID(Kd=-1)
    with pytest.raises(ParameterError, match="Ki must be finite"):
        PID(Ki=np.nan)
    with pytest.raises(ParameterError, match="kv must be > 0"):
        ComputedTorque(None, kv=0)


def test_gain_with_wrong_joint_count_is_dimension_error():
    """A gain with 3 entries on a 2-joint robot raises DimensionError naming the gain."""
    with pytest.raises(DimensionError, match="gain kv has 3 entries"):
        RobustPID(kv=[20, 20, 20]).reset((2,), PERIOD)
