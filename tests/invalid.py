"""Strategies of values that cannot be meant, by the range a field documents (issue 33).

A range is ``"any"`` (every finite number), ``"positive"`` (> 0), ``"nonnegative"`` (>= 0),
``"positive-or-inf"`` (> 0, inf meaning none), or ``("integer", minimum, maximum)`` (a whole number
within the bounds, None: unbounded). `refused` draws what a field of that range must refuse:
bools, text, None, containers and objects that are no numbers, NaN and the infinities it does not
take, and the numbers outside its range (zero and negatives, fractions for integers, ...), alone
or inside a list. `refused_text` draws the same as command-line text.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

#: Values that are no number whatever a field's range: a bool is never 1, text never a number.
NOT_NUMBERS = st.one_of(
    st.booleans(),
    st.sampled_from([np.True_, np.False_, None, 1j, object(), {"a": 1.0}, b"1", np.array([True, False])]),
    st.text(max_size=6),
    st.lists(st.one_of(st.booleans(), st.text(min_size=1, max_size=3)), min_size=1, max_size=3),
)

NAN = float("nan")
INF = float("inf")


def out_of_range(kind) -> st.SearchStrategy:
    """Finite numbers (and the infinities) outside the range ``kind`` (module notes)."""
    if kind == "any":
        return st.sampled_from([NAN, INF, -INF])
    if kind in ("positive", "positive-or-inf"):
        below = st.floats(max_value=0.0, allow_nan=False, allow_infinity=False)
        extra = [NAN, -INF] if kind == "positive-or-inf" else [NAN, INF, -INF]
        return st.one_of(below, st.sampled_from([0.0, -0.0, *extra]), st.integers(max_value=0))
    if kind == "nonnegative":
        below = st.floats(max_value=-1e-300, allow_nan=False, allow_infinity=False)
        return st.one_of(below, st.sampled_from([NAN, INF, -INF]), st.integers(max_value=-1))
    _, minimum, maximum = kind
    options = [
        st.floats(allow_nan=True, allow_infinity=True).filter(lambda x: not (math.isfinite(x) and x.is_integer()))
    ]
    if minimum is not None:
        options.append(st.integers(max_value=minimum - 1))
    if maximum is not None:
        options.append(st.integers(min_value=maximum + 1))
    return st.one_of(*options)


def refused(kind, *, lists: bool = True) -> st.SearchStrategy:
    """What a field of range ``kind`` refuses: no numbers, numbers out of range, and (``lists``) a
    list holding one of them among valid numbers."""
    alone = st.one_of(NOT_NUMBERS, out_of_range(kind))
    if not lists:
        return alone
    inside = st.tuples(st.sampled_from([1.0, 2.0]), st.one_of(st.booleans(), out_of_range(kind))).map(list)
    return st.one_of(alone, inside)


#: Command-line words that are no number (a number written with words, empty, a flag's word).
NOT_NUMBER_WORDS = st.sampled_from(["", "abc", "true", "True", "yes", "none?", "1,,x", "0x1g", "1e", "nan%"])


def _words(strategy) -> st.SearchStrategy:
    return strategy.map(repr)


def refused_text(kind) -> st.SearchStrategy:
    """``refused(kind)`` as one command-line word: no numbers, out-of-range numbers, NaN, the
    infinities and numbers beyond a float (``1e400``)."""
    overflow = st.sampled_from(["nan", "inf", "-inf", "1e400", "-1e400", "NaN", "Infinity"])
    if kind == "positive-or-inf":
        kind = "positive"
    if kind == "any":
        return st.one_of(NOT_NUMBER_WORDS, overflow)
    if isinstance(kind, tuple):
        _, minimum, maximum = kind
        ints = []
        if minimum is not None:
            ints.append(st.integers(max_value=minimum - 1).map(str))
        if maximum is not None:
            ints.append(st.integers(min_value=maximum + 1).map(str))
        fractions = st.floats(min_value=-1e6, max_value=1e6).filter(lambda x: not x.is_integer()).map(repr)
        return st.one_of(NOT_NUMBER_WORDS, overflow, fractions, *ints)
    numbers = out_of_range(kind).filter(lambda x: isinstance(x, float) and math.isfinite(x))
    return st.one_of(NOT_NUMBER_WORDS, overflow, _words(numbers))


def refused_list_text(kind) -> st.SearchStrategy:
    """A comma-separated list of per-joint values holding one that ``kind`` refuses."""
    bad = refused_text(kind).filter(lambda word: "," not in word and word.strip())
    return st.tuples(st.sampled_from(["1", "2.5"]), bad).map(",".join)
