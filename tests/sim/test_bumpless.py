"""A bumpless start (the integral starts at the torque holding q(0)) and metrics after a start-up window."""

import dataclasses

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError
from pidrobust.control.laws import bumpless_integral, make_controller
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.sim.simulate import Scenario, simulate

SPEC = {"robot": "ur5", "duration": 1.0, "dt": 1e-4, "log_every": 1}


@pytest.fixture(scope="module")
def runs():
    return {b: simulate(build_scenario({**SPEC, "bumpless": b})) for b in (False, True)}


def test_bumpless_start_applies_the_gravity_torque_at_once(ur5, runs):
    """With bumpless the first torque is m_hat a_ref(0) + G(q0) (e = 0 at t = 0); without it m_hat a_ref(0) alone."""
    bumpless, plain = runs[True], runs[False]
    feedforward = plain.tau[0]
    np.testing.assert_allclose(bumpless.tau[0] - feedforward, ur5.gravity(bumpless.q[0]), rtol=1e-9, atol=1e-9)
    assert np.abs(ur5.gravity(bumpless.q[0])).max() > 1.0


def test_bumpless_start_removes_the_start_up_sag(runs):
    """UR5's shoulder and elbow sag while the integral builds gravity; a bumpless start tracks them >5x better."""
    plain, bumpless = (runs[b].metrics().max_abs_error for b in (False, True))
    assert np.all(bumpless[1:3] * 5 < plain[1:3])


def test_metrics_after_a_window_drop_the_start(runs):
    """metrics(after=T) counts only t >= T: max |e| can only fall, and after=0 is the whole run."""
    r = runs[False]
    whole, late = r.metrics(), r.metrics(after=0.5)
    np.testing.assert_array_equal(whole.max_abs_error, r.metrics(after=0.0).max_abs_error)
    assert np.all(late.max_abs_error <= whole.max_abs_error)
    np.testing.assert_allclose(late.max_abs_error, np.abs(r.error[r.t >= 0.5]).max(axis=0))
    with pytest.raises(ParameterError, match="start-up window"):
        r.metrics(after=-1.0)
    with pytest.raises(ParameterError, match="leaves no sample"):  # a window past the end, not metrics of 0
        r.metrics(after=float(r.t[-1]) + 1.0)


def test_generic_path_starts_from_the_same_integral(ur5):
    """A user's subclass of the robust PID (the Python path) starts from integral0 as the kernel does."""
    scenario = build_scenario({**SPEC, "duration": 0.05, "bumpless": True})
    controller = scenario.controller
    clone = object.__new__(type("UserRobustPID", (type(controller),), {}))
    vars(clone).update(vars(controller))
    generic = simulate(dataclasses.replace(scenario, controller=clone))
    np.testing.assert_allclose(generic.q, simulate(scenario).q, rtol=0, atol=1e-10)


def test_bumpless_needs_an_integrating_law_and_a_fitting_integral(ur5, paper_reference):
    """A law without an integral refuses a bumpless start; an integral0 of the wrong size raises DimensionError."""
    with pytest.raises(ParameterError, match="bumpless"):
        bumpless_integral(make_controller("computed-torque", nominal=ur5.copy()), ur5, ur5.q_home)
    with pytest.raises(ParameterError, match="bumpless"):
        build_scenario({**SPEC, "controller": "computed-torque", "bumpless": True})
    import pidrobust

    paper = pidrobust.load_robot("paper")
    bad = Scenario(paper, make_controller("robust-pid"), paper_reference, duration=0.01, integral0=np.zeros(3))
    with pytest.raises(DimensionError, match="integral0"):
        simulate(bad)
