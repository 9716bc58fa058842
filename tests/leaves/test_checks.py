"""The shared input checks' fast paths give what their numpy paths give (pidrobust._checks)."""

from __future__ import annotations

import numpy as np
import pytest

from pidrobust._checks import as_list, joint_vector, per_joint, scalar
from pidrobust.exceptions import DimensionError, ParameterError

CHECKS = [{}, {"positive": True}, {"nonnegative": True}]
NUMBERS = [0, 1, -1, 2.5, -0.0, 0.0, 1e-300, float("nan"), float("inf"), -float("inf"), True, np.float64(3.0), "2"]


def _outcome(call):
    """(value, None) or (None, (error class, message))."""
    try:
        return call(), None
    except (ParameterError, DimensionError) as exc:
        return None, (type(exc), str(exc))


@pytest.mark.parametrize("checks", CHECKS)
@pytest.mark.parametrize("value", NUMBERS)
def test_scalar_gives_the_numpy_paths_value_or_error(value, checks):
    """A Python float or int takes a path without numpy; its value, type and every error equal
    those of the general path (a one-number per_joint)."""

    def general():
        arr = per_joint(value, "x", **checks)
        if arr.size != 1:
            raise DimensionError("x must be a single number")
        return float(arr.reshape(-1)[0])

    got, got_error = _outcome(lambda: scalar(value, "x", **checks))
    want, want_error = _outcome(general)
    assert got_error == want_error
    if want_error is None:
        assert type(got) is float
        assert got == want or (np.isnan(got) and np.isnan(want))
        assert np.signbit(got) == np.signbit(want)


@pytest.mark.parametrize("value", [0.5, 2, [1.0, 2.0, 3.0], np.arange(3.0), [4.0], np.float64(-1.0)])
def test_joint_vector_equals_broadcast_to(value):
    """joint_vector is np.broadcast_to(np.asarray(value, float), (nv,)) in values, shape and dtype."""
    got = joint_vector(value, 3)
    want = np.broadcast_to(np.asarray(value, dtype=float), (3,))
    assert got.shape == (3,) and got.dtype == np.float64
    np.testing.assert_array_equal(got, want)


def test_joint_vector_refuses_a_wrong_count_as_broadcast_to_does():
    with pytest.raises(ValueError):
        joint_vector([1.0, 2.0], 3)
    with pytest.raises(ValueError):
        np.broadcast_to(np.asarray([1.0, 2.0]), (3,))


@pytest.mark.parametrize(
    "value",
    [0.5, -0.0, float("inf"), 3, True, np.float64(2.5), np.array(1.5), np.arange(3.0), [1.0, 2.0], [[1, 2], [3, 4]]],
)
def test_as_list_gives_the_numpy_paths_value_and_type(value):
    """as_list's fast paths (a Python float, an ndarray) return what np.asarray(x).tolist() or
    float(np.asarray(x)) does, of the same type (JSON-friendly: float or nested lists)."""
    arr = np.asarray(value)
    expected = float(arr) if arr.ndim == 0 else arr.tolist()
    got = as_list(value)
    assert type(got) is type(expected) and got == expected
    if arr.ndim == 0:
        assert np.signbit(got) == np.signbit(expected)


def test_json_copy_equals_its_value_and_shares_no_container():
    """json_copy gives an equal value (numbers, text, None, nested lists and dicts) in which no dict or
    list is the original's: editing the copy leaves the original as it was."""
    from pidrobust._checks import json_copy

    value = {"type": "x", "a": [[0.5, -0.0], [1.0, 2.0]], "b": {"c": [1, None, "t", {"d": [3.0]}]}, "e": 2.5}
    before = repr(value)
    copy = json_copy(value)
    assert copy == value and repr(copy) == before

    def containers(x):
        if isinstance(x, dict):
            yield x
            for item in x.values():
                yield from containers(item)
        elif isinstance(x, list):
            yield x
            for item in x:
                yield from containers(item)

    assert not {id(c) for c in containers(copy)} & {id(c) for c in containers(value)}
    copy["a"][0][0], copy["b"]["c"][3]["d"][0] = 9.0, 9.0
    assert repr(value) == before


@pytest.mark.parametrize(
    "value",
    [True, np.False_, "2", b"1", None, [1.0, True], (0.5, "1"), [[1.0], [None]], np.array([True]), np.array([1, None])],
    ids=repr,
)
def test_a_bool_text_or_none_is_never_a_number(value):
    """per_joint and scalar refuse a bool, text or None, alone or inside a list or array, naming the
    field: numpy would read True as 1.0, "2" as 2.0 and None as nan (issue 33)."""
    for check in (per_joint, scalar):
        with pytest.raises(ParameterError, match="^x must be a number"):
            check(value, "x")


def test_numbers_of_every_numeric_type_still_pass():
    """ints, floats, numpy scalars and arrays of numbers are numbers."""
    for value in (1, 2.5, np.float32(1.5), np.int64(3), np.array([1.0, 2.0]), [1, 2.0], ((1.0, 2.0), (3.0, 4.0))):
        assert np.all(np.isfinite(per_joint(value, "x")))
