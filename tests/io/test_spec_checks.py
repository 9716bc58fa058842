"""Dict specs and the Python API go through the same checks as the command line (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

import pidrobust
from pidrobust._checks import MAX_STEPS, integer, known_keys, seed
from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import build_scenario, check_spec


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"dt": 0}, "'dt' must be > 0"),
        ({"dt": float("nan")}, "'dt' must be finite"),
        ({"dt": [1e-4]}, "'dt' must be a number"),
        ({"dt": "1e-4"}, "'dt' must be a number"),
        ({"duration": -1}, "'duration' must be > 0"),
        ({"seed": -1}, "'seed' must be >= 0"),
        ({"seed": 1.5}, "'seed' must be an integer"),
        ({"seed": 2**64}, "'seed' must be <="),
        ({"seed": True}, "'seed' must be an integer"),
        ({"delay": "yes"}, "'delay' must be true or false"),
        ({"stability_check": "false"}, "true or false"),
        ({"log_every": 2.5}, "'log_every' must be an integer"),
        ({"log_every": 0}, "'log_every' must be >= 1"),
        ({"noise": -0.1}, "'noise' must be >= 0"),
        ({"controller": "lqr"}, "unknown controller 'lqr'"),
        ({"reference": "circle"}, "valid names: sines, quintic"),
        ({"torque_limit": "max"}, "'urdf', 'none' or numbers"),
        ({"torque_limit": [10, -1]}, "must be > 0"),
        ({"kp": "high"}, "'kp' must be a number"),
        ({"Kp": 10}, "takes gains"),
        ({"disturbance": 5}, "'disturbance' must be text"),
        ({"durration": 1}, "did you mean 'duration'"),
        ({"duration": 20, "dt": 1e-9}, "more than the limit"),
    ],
)
def test_bad_spec_values_are_refused_by_name(spec, message):
    """Each bad value raises a one-line ParameterError naming the key, before any robot is loaded."""
    with pytest.raises(ParameterError, match=message) as info:
        check_spec(spec)
    assert "\n" not in str(info.value)


def test_torque_limit_none_means_no_limit():
    """'none' (any case) and None both mean no torque limit."""
    assert check_spec({"torque_limit": "None"})["torque_limit"] is None
    assert check_spec({"torque_limit": None})["torque_limit"] is None
    assert np.array_equal(check_spec({"torque_limit": [10, 20]})["torque_limit"], [10.0, 20.0])


def test_log_every_longer_than_the_run_is_refused():
    """A log_every that logs the initial state only (errors of 0 from one sample) is refused."""
    with pytest.raises(ParameterError, match="initial state only"):
        build_scenario({"duration": 0.05, "log_every": 10**8})


def test_the_python_api_refuses_a_run_that_cannot_finish(paper_robot):
    """simulate() of a Scenario with 2e301 steps raises at once, saying how many steps."""
    scenario = build_scenario({"duration": 0.05})
    too_long = pidrobust.Scenario(paper_robot, scenario.controller, scenario.trajectory, duration=20, dt=1e-300)
    with pytest.raises(ParameterError, match=r"2e\+301, more than the limit") as info:
        pidrobust.simulate(too_long)
    assert f"{MAX_STEPS:.3g}" in str(info.value)


def test_leaf_checks():
    """integer refuses fractions and bools; seed is [0, 2**64); known_keys lists valid keys and a hint."""
    assert integer(3.0, "n") == 3 and seed(2**64 - 1) == 2**64 - 1
    for bad in (1.9, True, "3", float("inf")):
        with pytest.raises(ParameterError):
            integer(bad, "n")
    with pytest.raises(
        ParameterError, match=r"unknown grid key\(s\) 'gama' \(did you mean 'gamma'\?\); valid: 'gamma', 'kp'"
    ):
        known_keys({"gama": 1}, ["kp", "gamma"], "grid key")
