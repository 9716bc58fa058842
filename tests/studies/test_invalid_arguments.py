"""The design, the default reference and the analyses refuse numbers that cannot be meant, naming the argument, before they
run anything (issue 33, property-based: hypothesis draws what each argument's range refuses).

The arguments are enumerated from the functions' signatures (those with a number, a tuple of
numbers, or None annotated as a float by default), so that a new one must be given its range here.
"""

from __future__ import annotations

import inspect

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidrobust.control.design import design_robust_pid
from pidrobust.exceptions import DimensionError, ParameterError
from pidrobust.model.trajectory import default_reference
from pidrobust.studies.analysis.attenuation import attenuation_study
from pidrobust.studies.analysis.gamma import gamma_sweep
from pidrobust.studies.analysis.montecarlo import monte_carlo
from pidrobust.studies.analysis.sampling import sampling_limit
from tests.invalid import refused

pytestmark = pytest.mark.filterwarnings("error")

P, N = "positive", "nonnegative"
COUNT0, COUNT1, SEED = ("integer", 0, None), ("integer", 1, None), ("integer", 0, 2**64 - 1)

#: function -> its numeric arguments' ranges (from their docstrings and checks).
RANGES = {
    design_robust_pid: {
        "control_period": P,
        "kp": P,
        "kv": P,
        "margin": P,
        "duration": P,
        "samples": COUNT1,
        "seed": SEED,
        "friction_level": N,
        "disturbance_level": N,
        "tolerance": P,
    },
    default_reference: {"duration": P, "amplitude": P, "speed": P, "margin": N},
    gamma_sweep: {"gammas": P, "kp": P, "kv": P, "duration": P, "dt": P, "log_interval": P, "control_period": P},
    sampling_limit: {
        "gamma": P,
        "kp": P,
        "kv": P,
        "duration": P,
        "periods": COUNT1,
        "substeps": COUNT1,
        "rtol": P,
        "divergence_bound": P,
    },
    attenuation_study: {
        "gamma": P,
        "kp": P,
        "kv": P,
        "signals": COUNT0,
        "search_starts": COUNT0,
        "search_steps": COUNT0,
        "power_iterations": COUNT0,
        "duration": P,
        "dt": P,
        "amplitude_range": P,
        "seed": SEED,
    },
    monte_carlo: {
        "samples": COUNT1,
        "gamma": P,
        "kp": P,
        "kv": P,
        "duration": P,
        "dt": P,
        "log_interval": P,
        "percentiles": N,
        "seed": SEED,
    },
}


def _numeric(parameter: inspect.Parameter) -> bool:
    default = parameter.default
    if isinstance(default, tuple):
        return all(isinstance(x, int | float) for x in default)
    if default is None:
        return "float" in str(parameter.annotation)
    return isinstance(default, int | float) and not isinstance(default, bool)


def test_every_numeric_argument_has_its_range():
    """A numeric argument added to the design or an analysis must be given its range (and so tested)."""
    for function, ranges in RANGES.items():
        numeric = {p.name for p in inspect.signature(function).parameters.values() if _numeric(p)}
        assert numeric == set(ranges), function.__name__


CASES = [(f, name) for f, ranges in RANGES.items() for name in ranges]


@pytest.mark.parametrize(("function", "name"), CASES, ids=[f"{f.__name__}-{n}" for f, n in CASES])
@settings(max_examples=10)
@given(data=st.data())
def test_an_argument_outside_its_range_is_refused_by_name(paper_robot, function, name, data):
    """design_robust_pid(robot, control_period=True), gamma_sweep(duration=nan), monte_carlo(samples=2.5), ...:
    a ParameterError naming the argument, never a truncation, a run or a numpy warning."""
    kind = RANGES[function][name]
    tuple_default = isinstance(inspect.signature(function).parameters[name].default, tuple)
    value = data.draw(refused(kind, lists=not isinstance(kind, tuple)).filter(lambda v: v is not None))
    if tuple_default and not isinstance(value, list):
        value = [value, value] if function is attenuation_study else [value]
    robot = paper_robot if function in (design_robust_pid, default_reference) else "paper"
    with pytest.raises((ParameterError, DimensionError)) as info:
        function(robot, **{name: value})
    message = str(info.value)
    assert "\n" not in message and (name in message or name.rstrip("s") in message), message
