"""A user's controller (a Python subclass) keeps no state of its own in a run: its integral is the run's State."""

import numpy as np

from pidrobust.control.laws import Controller
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch
from pidrobust.studies import paper


class UserPI(Controller):
    """Test double: a PI law written as a user would (torque() only): tau = 800 e + 4000 I + 60 de."""

    name = "user-pi"
    constant_damping = True

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return 800.0 * e + 4000.0 * integral + 60.0 * de

    def linear_feedback(self, q):
        eye = np.eye(q.shape[-1])
        return 800.0 * eye, 4000.0 * eye, 60.0 * eye


def test_the_integral_lives_in_the_run_state_not_on_the_controller(paper_robot):
    """The final State's integral is the sum of e * dt over the run; the controller object does not advance and a second run is identical."""
    law = UserPI()
    s = Scenario(paper_robot, law, paper.cases.trajectory(), duration=0.05, dt=1e-4)
    (result,), state = simulate_batch([s], return_state=True)
    expected = ((result.q_ref - result.q) * s.dt).sum(axis=0)
    np.testing.assert_allclose(state.integral[0], expected, rtol=1e-9, atol=1e-15)
    assert law._integral is None or not np.any(law._integral)  # never advanced by the run
    np.testing.assert_array_equal(simulate(s).q, result.q)


def test_a_controller_overriding_call_keeps_its_own_state(paper_robot):
    """A law that overrides __call__ is called as before (its own state), and its State integral stays the start value."""

    class Clock(Controller):
        name = "clock"

        def __call__(self, t, q, v, q_ref, v_ref, a_ref):
            return np.full(np.shape(q), float(t))

    s = Scenario(
        paper_robot, Clock(), paper.cases.trajectory(), duration=0.01, dt=1e-4, stability_check=False, integral0=[1, 2]
    )
    (result,), state = simulate_batch([s], return_state=True)
    np.testing.assert_array_equal(result.tau[:, 0], result.t)
    np.testing.assert_array_equal(state.integral[0], [1.0, 2.0])
