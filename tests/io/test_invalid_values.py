"""Values that cannot be meant are refused where they enter, naming the field (issue 33, property-based).

For every numeric field, enumerated from the code (the spec's key tables, the friction models'
constructors, the disturbances' keywords, Scenario's dataclass fields, the laws' gain schema),
hypothesis draws what its documented range refuses (bools, text, None, NaN, the infinities, zero
and negatives where the range excludes them, fractions for integers, lists holding one of them)
and checks: a ParameterError (or DimensionError) on one line that names the field, before any
step runs; never another exception, a run, or a warning (warnings are errors here).
"""

from __future__ import annotations

import dataclasses
import inspect
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pidrobust.control.gains import ALL_GAINS, GAIN_RANGES, GAINS
from pidrobust.control.laws import ROS2PID, make_controller
from pidrobust.exceptions import DimensionError, ParameterError, PidRobustError
from pidrobust.io import scenario_spec
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.io.spec_text import DISTURBANCE_KEYWORDS, friction_keys
from pidrobust.sim.simulate import Scenario, simulate
from tests.invalid import INF, NAN, NOT_NUMBERS, out_of_range, refused

pytestmark = pytest.mark.filterwarnings("error")

SHORT = {"duration": 0.01}


def _refused(call, *names: str) -> str:
    """Run ``call``; it must raise a ParameterError / DimensionError of one line naming one of ``names``."""
    with pytest.raises((ParameterError, DimensionError)) as info:
        call()
    message = str(info.value)
    assert "\n" not in message, message
    assert any(name in message for name in names), f"{message!r} names none of {names}"
    return message


# ----------------------------------------------------------------------------- the spec's keys
#: Every key of the spec grammar, by what it holds: a new key must be placed here (and so tested).
TEXT_KEYS = {
    "robot",
    "controller",
    "friction",
    "disturbance",
    "payload",
    "trajectory",
    "reference",
    "ros_distro",
    "antiwindup_strategy",
    "model",
}
STRUCTURED_KEYS = {"torque_limit", "lock", "armature"}


def test_every_spec_key_is_classified():
    """Each key of the grammar is a number, an integer, a flag, a gain, text or a structured value:
    the tests below draw the invalid values of every class, so a key left out would go untested."""
    classified = (
        set(scenario_spec.NUMBER_KEYS)
        | set(scenario_spec.INTEGER_KEYS)
        | set(scenario_spec.FLAG_KEYS)
        | TEXT_KEYS
        | STRUCTURED_KEYS
    )
    assert set(scenario_spec.DEFAULTS) == classified
    assert set(ALL_GAINS) == set(GAIN_RANGES)


def _range(checks: dict) -> str:
    return "positive" if checks.get("positive") else "nonnegative" if checks.get("nonnegative") else "any"


@pytest.mark.parametrize("key", sorted(scenario_spec.NUMBER_KEYS))
@given(data=st.data())
def test_a_number_key_refuses_what_its_range_excludes(key, data):
    """dt, duration, noise, ...: bools, text, NaN, inf and numbers outside the key's range are refused, naming the key."""
    value = data.draw(refused(_range(scenario_spec.NUMBER_KEYS[key])).filter(lambda v: v is not None))
    _refused(lambda: build_scenario({**SHORT, key: value}), f"'{key}'")


@pytest.mark.parametrize("key", sorted(scenario_spec.INTEGER_KEYS))
@given(data=st.data())
def test_an_integer_key_refuses_fractions_bools_and_out_of_range(key, data):
    """log_every, seed: never truncated (1.9 is not 1), never a bool, within bounds."""
    bounds = scenario_spec.INTEGER_KEYS[key]
    kind = ("integer", bounds.get("minimum"), bounds.get("maximum"))
    value = data.draw(refused(kind, lists=False).filter(lambda v: v is not None))
    _refused(lambda: build_scenario({**SHORT, key: value}), f"'{key}'")


NOT_FLAGS = st.one_of(
    st.text(max_size=6),
    st.none(),
    st.floats().filter(lambda x: x not in (0.0, 1.0)),
    st.integers().filter(lambda x: x not in (0, 1)),
)


@pytest.mark.parametrize("key", scenario_spec.FLAG_KEYS)
@given(value=NOT_FLAGS)
def test_a_flag_key_refuses_what_is_not_true_or_false(key, value):
    """delay, bumpless, ...: text such as "false" is refused, never read as True."""
    _refused(lambda: build_scenario({**SHORT, key: value}), f"'{key}'")


def _law_of(gain: str) -> str:
    return next(law for law, names in GAINS.items() if gain in names)


@pytest.mark.parametrize("gain", ALL_GAINS)
@given(data=st.data())
def test_a_gain_key_refuses_what_its_range_excludes(gain, data):
    """kp, gamma, Kd, ...: a bool (gamma = True is not 1), text, NaN, inf or a number outside the gain's range."""
    value = data.draw(refused(GAIN_RANGES[gain]).filter(lambda v: v is not None and not isinstance(v, dict)))
    _refused(lambda: build_scenario({**SHORT, "controller": _law_of(gain), gain: value}), gain)


def _not_limit_text(value) -> bool:
    return not (isinstance(value, str) and value.strip().lower() in ("urdf", "none"))


@given(value=refused("positive").filter(lambda v: v is not None and _not_limit_text(v)))
def test_torque_limit_refuses_what_is_no_positive_finite_limit(value):
    """torque_limit: 'urdf', 'none' or finite numbers > 0; anything else is refused, naming it."""
    _refused(lambda: build_scenario({**SHORT, "torque_limit": value}), "torque_limit")


def _armature_text(value) -> bool:
    """Text that the armature grammar reads as numbers (a valid armature): not drawn as invalid."""
    from pidrobust.io.spec_text import parse_armature

    try:
        parse_armature(value)
    except ParameterError:
        return False
    return True


@given(
    value=st.one_of(
        refused("nonnegative").filter(lambda v: v is not None and not (isinstance(v, str) and _armature_text(v))),
        refused("nonnegative", lists=False).map(lambda v: {"joint1": v}),
    )
)
def test_armature_refuses_negative_nonfinite_and_non_numbers(value):
    """armature [kg m^2]: a number, one per joint or joint -> number, each finite and >= 0."""
    _refused(lambda: build_scenario({**SHORT, "armature": value}), "armature")


@given(value=refused("any", lists=False))
def test_a_lock_value_must_be_a_finite_number(value):
    """lock {"joint": value}: the value a finite number [rad or m]."""
    _refused(lambda: build_scenario({**SHORT, "lock": {"joint1": value}}), "lock")


# ----------------------------------------------------------------------------- the text grammar
#: A value that no number field takes in the text grammar: words, NaN, the infinities, beyond a float.
BAD_WORDS = st.sampled_from(["nan", "inf", "-inf", "1e400", "abc", "true", "1e", "0x1p"])
#: The text grammar's friction keys (`friction_keys`: the models' constructors), none 'none'.
FRICTION_KEYS = sorted((name, key) for name, keys in friction_keys().items() for key in keys)


@pytest.mark.parametrize(("model", "key"), FRICTION_KEYS)
@given(word=st.one_of(BAD_WORDS, st.floats(max_value=-1e-9, allow_infinity=False).map(repr)))
def test_a_friction_key_refuses_words_nonfinite_and_negative_values(model, key, word):
    """Every friction parameter is a finite number >= 0 (some > 0): the rest is refused, naming the key."""
    _refused(lambda: build_scenario({**SHORT, "friction": f"{model}:{key}={word}"}), key)


#: What each disturbance keyword (`DISTURBANCE_KEYWORDS`) takes, from its class's checks.
DISTURBANCE_RANGES = {
    ("step", "start"): "nonnegative",
    ("sinusoid", "amp"): "any",
    ("sinusoid", "freq"): "nonnegative",
    ("sinusoid", "phase"): "any",
    ("random", "amp"): "nonnegative",
    ("random", "hold"): "positive",
    ("random", "bandwidth"): "positive",
    ("random", "seed"): ("integer", 0, 2**64 - 1),
    ("random", "components"): ("integer", 1, 10**4),
}
#: A keyword's name in the messages (the class's parameter name contains the keyword).
POSITIONAL = {"constant": "constant:{}", "step": "step:{},1", "sinusoid": "sinusoid:amp=1", "random": "random:amp=1"}


def test_every_disturbance_keyword_has_its_range():
    assert set(DISTURBANCE_RANGES) == {(name, key) for name, keys in DISTURBANCE_KEYWORDS.items() for key in keys}


def _number_words(kind) -> st.SearchStrategy:
    """Words the grammar reads as numbers that ``kind`` refuses (out of range, fractions of integers)."""
    numbers = out_of_range(kind).filter(lambda x: isinstance(x, float | int) and not isinstance(x, bool))
    return numbers.filter(lambda x: math.isfinite(x)).map(repr)


@pytest.mark.parametrize(("name", "key"), sorted(DISTURBANCE_RANGES, key=str))
@given(data=st.data())
def test_a_disturbance_keyword_refuses_what_its_range_excludes(name, key, data):
    """hold = 0, freq = -1, components = 1.5, seed = -1, amp = nan, ...: refused, naming the keyword."""
    word = data.draw(st.one_of(BAD_WORDS, _number_words(DISTURBANCE_RANGES[name, key])))
    base = POSITIONAL[name].format("1,1")
    _refused(lambda: build_scenario({**SHORT, "disturbance": f"{base},{key}={word}"}), key)


@pytest.mark.parametrize("name", ["constant", "step"])
@given(word=BAD_WORDS)
def test_a_disturbance_value_must_be_a_finite_number(name, word):
    """constant:V,V / step:V,V: each value a finite number [N m]."""
    _refused(lambda: build_scenario({**SHORT, "disturbance": POSITIONAL[name].format(f"1,{word}")}), name)


@given(
    text=st.one_of(
        BAD_WORDS.map(lambda w: f"link2:{w}"),
        BAD_WORDS.map(lambda w: f"link2:1@0,0,{w}"),
        st.sampled_from(["link2:0", "link2:1e30", "link2:1e300", "link2:1@1e300,0,0", "link2:-100%", "link2:nan%"]),
        st.sampled_from(["link2:inf%", "link2:-300%", "link2:1e300%", "link2:1@0,0"]),
    )
)
def test_a_payload_that_cannot_be_meant_is_refused(text):
    """LINK:KG@x,y,z and LINK:+P%: NaN, inf, zero, absurd masses (1e30 kg) and offsets are refused, naming the payload."""
    _refused(lambda: build_scenario({**SHORT, "payload": text}), "payload", "mass scale")


@pytest.mark.parametrize("key", ["payload_kg", "mass_scale"])
@given(value=st.sampled_from([1e30, 1e100, 1e300]))
def test_an_absurd_mass_is_named_as_such(key, value):
    """A 1e30 kg payload or mass scale makes M(q) ill-conditioned: the message says so, not 'move no mass'."""
    message = _refused(lambda: build_scenario({**SHORT, key: value}), "absurdly large", "ill-conditioned", "too large")
    assert "move no mass" not in message


HUGE_OR_TINY = st.one_of(st.floats(min_value=1e30, max_value=1e308), st.floats(min_value=1e-308, max_value=1e-30))


@pytest.mark.parametrize("key", sorted(scenario_spec.NUMBER_KEYS) + ["kp", "kv", "gamma", "m_hat"])
@given(value=HUGE_OR_TINY)
def test_a_huge_or_tiny_number_is_refused_by_name_or_built_without_a_warning(key, value):
    """Numbers inside a range but far from sense (1e300, 1e-300): a clear error or a scenario, never
    a numpy overflow warning or a traceback."""
    try:
        build_scenario({**SHORT, key: value})
    except PidRobustError as exc:
        assert "\n" not in str(exc)


# ----------------------------------------------------------------------------- Scenario's fields
_OBJECT_FIELDS = {"Robot", "Controller", "Trajectory", "Friction", "Disturbance", "Measurement | None", "str"}
#: Scenario's numeric fields (every field but the objects, the text and the flags), from the dataclass.
SCENARIO_NUMBERS = [f.name for f in dataclasses.fields(Scenario) if f.type not in _OBJECT_FIELDS | {"bool"}]
SCENARIO_FLAGS = [f.name for f in dataclasses.fields(Scenario) if f.type == "bool"]
#: Their documented ranges (Scenario's docstring): a field missing here is drawn as "any".
SCENARIO_RANGES = {
    "duration": "positive",
    "dt": "positive",
    "control_period": "positive",
    "log_every": ("integer", 1, None),
    "max_log_bytes": "positive",
    "divergence_bound": "positive",
    "torque_limit": "positive-or-inf",
}


@pytest.fixture(scope="module")
def scenario():
    return build_scenario({"duration": 0.02})


def test_scenario_has_the_numeric_fields_these_tests_draw():
    assert set(SCENARIO_NUMBERS) >= {"duration", "dt", "control_period", "q0", "v0", "integral0", "log_every"}
    assert set(SCENARIO_RANGES) <= set(SCENARIO_NUMBERS)
    assert set(SCENARIO_FLAGS) == {"delay", "stability_check"}


@pytest.mark.parametrize("field", SCENARIO_NUMBERS)
@given(data=st.data())
def test_a_scenario_number_refuses_what_its_range_excludes(scenario, field, data):
    """Scenario(duration=True), q0 = [nan, 0], torque_limit = 0, log_every = 2.5, ...: refused before a step, naming the field."""
    kind = SCENARIO_RANGES.get(field, "any")
    draws = refused(kind, lists=not isinstance(kind, tuple))
    value = data.draw(draws.filter(lambda v: v is not None and (field != "torque_limit" or _not_limit_text(v))))
    _refused(lambda: simulate(dataclasses.replace(scenario, **{field: value})), field)


@pytest.mark.parametrize("field", SCENARIO_FLAGS)
@given(value=NOT_FLAGS)
def test_a_scenario_flag_refuses_what_is_not_true_or_false(scenario, field, value):
    _refused(lambda: simulate(dataclasses.replace(scenario, **{field: value})), field)


# ----------------------------------------------------------------------------- the laws' parameters
@pytest.mark.parametrize(("law", "gain"), [(law, gain) for law, names in GAINS.items() for gain in names])
@given(data=st.data())
def test_make_controller_refuses_a_gain_outside_its_range(paper_robot, law, gain, data):
    """make_controller(law, gamma=True) and friends: refused naming the gain (True is never 1)."""
    value = data.draw(refused(GAIN_RANGES[gain]).filter(lambda v: v is not None))
    _refused(lambda: make_controller(law, nominal=paper_robot, **{gain: value}), gain)


#: ROS2PID's settings (keyword-only, numeric default) -> range.
ROS2PID_RANGES = {
    "u_clamp": "positive-or-inf",
    "i_clamp": "nonnegative-or-inf",
    "feedforward_gain": "any",
    "tracking_time_constant": "nonnegative",
    "error_deadband": "nonnegative",
}


def _ros2pid_numbers() -> list[str]:
    parameters = inspect.signature(ROS2PID).parameters.values()
    return [p.name for p in parameters if p.kind is p.KEYWORD_ONLY and type(p.default) is float]


def test_every_ros2pid_setting_has_its_range():
    assert set(_ros2pid_numbers()) == set(ROS2PID_RANGES)


@pytest.mark.parametrize("key", sorted(ROS2PID_RANGES))
@given(data=st.data())
def test_a_ros2pid_setting_refuses_what_its_range_excludes(key, data):
    kind = ROS2PID_RANGES[key]
    if kind == "nonnegative-or-inf":
        draws = st.one_of(NOT_NUMBERS, st.sampled_from([NAN, -INF, -1.0, -1e-300]))
    else:
        draws = refused(kind)
    value = data.draw(draws.filter(lambda v: v is not None))
    _refused(lambda: ROS2PID(**{key: value}), key)


def test_ros2pid_flags_refuse_text():
    """antiwindup, feedforward, angle_wraparound: "no" is not True."""
    for key in ("feedforward", "angle_wraparound"):
        _refused(lambda key=key: ROS2PID(**{key: "no"}), key)
    _refused(lambda: ROS2PID(distro="humble", antiwindup="no"), "antiwindup")
