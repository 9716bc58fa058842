"""The continuous-time loop for scipy's solve_ivp: the 2R fit, one behaviour with the library's
NumPy laws, agreement with the fixed-step run, refusals."""

import dataclasses

import numpy as np
import pytest

from pidrobust.control.laws import make_controller
from pidrobust.exceptions import ParameterError
from pidrobust.plant.disturbance import SinusoidDisturbance
from pidrobust.plant.friction import Dahl, NoFriction, ViscousCoulomb
from pidrobust.sim import adaptive
from pidrobust.sim.simulate import simulate
from pidrobust.studies import paper
from pidrobust.studies.paper.readings import identity_model


def test_paper_arm_fits_the_printed_constants(paper_robot):
    """The fitted 2R coefficients of the paper arm are the printed ones (8.77, 0.51, 0.76, 0.62, 74.48, 6.174)."""
    a, bc, bs, c, d, g1s, g1c, g2s, g2c = adaptive.arm_coefficients(paper_robot)
    np.testing.assert_allclose([a, bc, c, d, g1s, g2s], [8.77, 0.51, 0.76, 0.62, 74.48, 6.174], rtol=1e-12)
    np.testing.assert_allclose([bs, g1c, g2c], 0.0, atol=1e-10)


def test_arm_that_is_not_planar_2r_is_refused(ur5):
    """A six-joint arm is refused with a one-line reason."""
    with pytest.raises(ParameterError, match="two-joint"):
        adaptive.arm_coefficients(ur5)


@pytest.mark.parametrize(
    "law, gains, nominal",
    [
        ("robust-pid", {"gamma": 0.1}, None),
        ("computed-torque", {}, "exact"),
        ("computed-torque", {}, "identity"),
        ("paper-eq5", {}, "exact"),
        ("nonlinear-hinf", {"gamma": 0.2}, "exact"),
        ("pd-gravity", {}, "exact"),
    ],
)
@pytest.mark.parametrize(
    "friction", [NoFriction(), ViscousCoulomb([1.0, 1.0], [5.0, 1.0]), Dahl([1.0, 1.2], [1.0, 1.0], [5.0, 1.0])]
)
def test_right_hand_side_is_the_library_loop(paper_robot, law, gains, nominal, friction):
    """dq, dv, dI, dz of the compiled right-hand side equal v, FD(q, v, tau - F - Td), e, Dahl's dz from
    the law's NumPy torque, the friction model and Pinocchio's forward dynamics, at random states."""
    model = {"exact": paper_robot.copy(), "identity": identity_model(2), None: None}[nominal]
    plant = paper.perturbed_plant(paper_robot)
    s = paper.scenario("case3-none", "robust-pid")
    s = dataclasses.replace(s, plant=plant, controller=make_controller(law, nominal=model, **gains), friction=friction)
    args = adaptive._ode_parameters(s)
    rng = np.random.default_rng(3)
    for _ in range(5):
        t = float(rng.uniform(0, 20))
        y = rng.uniform(-1.5, 1.5, 8)
        q, v, integral, z = y[:2], y[2:4], y[4:6], y[6:8]
        q_ref, v_ref, a_ref = (x[0] for x in s.trajectory.sample([t]))
        tau = s.controller.torque(q, v, q_ref - q, v_ref - v, integral, q_ref, v_ref, a_ref)
        f = friction.torque(v, z)
        d = s.disturbance.values([t])[0]
        dy, out = np.empty(8), np.empty(6)
        adaptive._loop(t, y, *args, dy, out)
        np.testing.assert_allclose(dy[:2], v)
        np.testing.assert_allclose(dy[2:4], plant.forward_dynamics(q, v, tau - f - d), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(dy[4:6], q_ref - q)
        np.testing.assert_allclose(dy[6:8], friction.state_derivative(v, z), atol=1e-12)
        np.testing.assert_allclose(out, np.concatenate([tau, f, d]), rtol=1e-10, atol=1e-9)


def test_adaptive_run_agrees_with_the_fixed_step(paper_robot):
    """RK45 (tight) and the converged fixed step give the same max |e| to 2 % (robust PID, computed torque)."""
    for law in ("robust-pid", "computed-torque"):
        s = paper.scenario("case2-dahl", law, robot=paper_robot, duration=1.0, log_interval=1e-3)
        fixed = simulate(s).metrics()
        run = adaptive.simulate_adaptive(s, rtol=1e-6, atol=1e-9)
        assert run.result.t.shape == (1000,) and run.step_t[0] == 0.0 and run.step_error.shape == (len(run.step_t), 2)
        np.testing.assert_allclose(run.result.metrics().max_abs_error, fixed.max_abs_error, rtol=2e-2)


def test_dense_output_is_scipys(paper_robot):
    """The vectorized evaluation of RK45's interpolants equals scipy's OdeSolution."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda t, y: np.array([y[1], -4 * y[0] - 0.3 * y[1]]), (0, 5), [1.0, 0.0], dense_output=True)
    t = np.linspace(0, 5, 777, endpoint=False)
    np.testing.assert_allclose(adaptive._dense(sol, t), sol.sol(t), rtol=1e-12, atol=1e-14)


def test_what_a_continuous_law_cannot_hold_is_refused(paper_robot):
    """Torque limits, a control period, a smooth disturbance off the 1 ms grid: one-line ParameterErrors."""
    s = paper.scenario("case1", "robust-pid", robot=paper_robot, duration=0.1)
    for change, match in (
        ({"torque_limit": [100.0, 100.0]}, "continuous-time"),
        ({"control_period": 1e-3}, "continuous-time"),
        ({"disturbance": SinusoidDisturbance([1.0, 1.0], 3.0)}, "piecewise constant"),
    ):
        with pytest.raises(ParameterError, match=match):
            adaptive.simulate_adaptive(dataclasses.replace(s, **change))
