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


class Overflowing(Controller):
    """Test double: a PD law that returns +inf (or nan) on joint 1 from time ``start`` [s] on,
    on the rows whose ``bad`` flag is 1 (a per-row numeric attribute, stacked by a batch)."""

    name = "overflowing"
    constant_damping = True

    def __init__(self, start=0.003, bad=1.0, value=np.inf):
        super().__init__()
        self.start, self.bad, self.value = start, bad, value

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        tau = 800.0 * e + 60.0 * de
        first = np.arange(tau.shape[-1]) == 0  # self.bad: a number, or (B, nv) when a batch stacks it
        hit = (self._t >= self.start) & (np.asarray(self.bad) > 0) & first
        return tau + np.where(hit, self.value, 0.0)

    def command(self, t, q, v, q_ref, v_ref, a_ref, integral):
        self._t = t
        return super().command(t, q, v, q_ref, v_ref, a_ref, integral)

    def linear_feedback(self, q):
        eye = np.eye(q.shape[-1])
        return 800.0 * eye, 0.0 * eye, 60.0 * eye


import pytest  # noqa: E402

from pidrobust.exceptions import SimulationDiverged  # noqa: E402


@pytest.mark.parametrize("value", [np.inf, -np.inf, np.nan])
def test_a_non_finite_torque_is_an_error_naming_the_law_and_the_step_not_clipped(paper_robot, value):
    """+inf under a torque limit is never clipped to the limit into an 'ok' run: the run ends at the
    step the law returned it, the error naming the law, the joint, the time and the step."""
    law = Overflowing(value=value)
    s = Scenario(paper_robot, law, paper.cases.trajectory(), duration=0.01, dt=1e-4, torque_limit=50.0)
    with pytest.raises(SimulationDiverged) as info:
        simulate(s)
    err = info.value
    assert err.step == 30 and err.time == pytest.approx(0.003)
    assert "Overflowing" in str(err) and "non-finite torque" in str(err) and "joint1" in str(err)
    assert "step 30" in str(err) and "t = 0.003" in str(err)
    assert np.all(np.abs(err.partial_result.tau) <= 50.0)  # the log ends before the bad torque


def test_a_direct_command_returns_the_non_finite_torque_unclipped(paper_robot):
    """Controller.command() (the protocol users call) saturates finite torques only: inf stays inf."""
    law = Overflowing(start=0.0)
    law.reset((2,), 1e-3, torque_limit=np.array([50.0, 50.0]))
    tau, _ = law.command(0.0, np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), np.zeros(2), np.zeros(2))
    assert tau[0] == np.inf and tau[1] == 50.0


def test_in_a_batch_only_the_row_with_the_non_finite_torque_stops(paper_robot):
    """on_error='return': the bad row's entry is its SimulationDiverged, the other row equals its own run."""
    ref = paper.cases.trajectory()
    good = Scenario(paper_robot, Overflowing(bad=0.0), ref, duration=0.01, dt=1e-4, torque_limit=50.0)
    bad = Scenario(paper_robot, Overflowing(bad=1.0), ref, duration=0.01, dt=1e-4, torque_limit=50.0)
    out = simulate_batch([good, bad], on_error="return")
    assert isinstance(out[1], SimulationDiverged) and "Overflowing" in str(out[1]) and out[1].step == 30
    np.testing.assert_array_equal(out[0].q, simulate(good).q)


def test_a_law_overriding_call_that_returns_inf_is_refused_too(paper_robot):
    """A law with its own __call__ (its own state) is checked the same way, before the kernel saturates it."""

    class Blowup(Controller):
        name = "blowup"

        def __call__(self, t, q, v, q_ref, v_ref, a_ref):
            return np.full(np.shape(q), np.inf if t >= 0.002 else 0.0)

    s = Scenario(
        paper_robot,
        Blowup(),
        paper.cases.trajectory(),
        duration=0.01,
        dt=1e-4,
        torque_limit=50.0,
        stability_check=False,
    )
    with pytest.raises(SimulationDiverged, match="Blowup returned a non-finite torque"):
        simulate(s)


@pytest.mark.parametrize("gains", [{"gamma": 1e-200}, {"kp": 1e306, "kv": 1e306}, {"m_hat": 1e308, "kv": 1e10}])
def test_built_in_gains_beyond_a_float_are_refused_before_the_compiled_path(gains):
    """The compiled laws get finite gains only (Kd, Kp, Ki worked out from kp, kv, gamma, m_hat), so
    their torque is finite for a finite state: refused by name instead, without a numpy warning."""
    import warnings

    from pidrobust.control.laws import make_controller
    from pidrobust.exceptions import ParameterError

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError, match="beyond what a float holds"):
            make_controller("robust-pid", **gains)
