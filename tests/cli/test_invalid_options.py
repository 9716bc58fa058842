"""Every numeric option of every command refuses what its range excludes, in one line naming the
option, exit status 2 (issue 33, property-based; in process, through ``pidrobust.cli.main.main``).

The options are enumerated from the parsers (`build_parser`'s actions): each action whose type is
one of the number types of `pidrobust.cli.common` is drawn the words its range refuses (words,
NaN, the infinities, ``1e400``, zero and negatives where excluded, fractions for counts, a
per-joint list holding one of them). A new numeric option is covered as soon as it exists; a new
number type must be given its range here (`test_every_numeric_option_has_a_known_type`).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pidrobust.cli import analyze, common
from pidrobust.cli.main import build_parser, main
from tests.invalid import NOT_NUMBER_WORDS, refused_list_text, refused_text

pytestmark = pytest.mark.filterwarnings("error")


def _options() -> list[tuple[tuple[str, ...], argparse.Action]]:
    """(the command's words, the action) of every value-taking option of every (sub-)command."""
    out = []

    def walk(parser, words):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, (*words, name))
            elif action.option_strings and action.nargs != 0 and action.help != argparse.SUPPRESS:
                out.append((words, action))

    walk(build_parser(), ())
    return out


#: The number types of the commands -> what each refuses (a strategy of command-line words).
TYPES = {
    common.positive_float: refused_text("positive"),
    common.nonnegative_float: refused_text("nonnegative"),
    common.finite_float: refused_text("any"),
    common.seed: refused_text(("integer", 0, 2**64 - 1)),
    common.positive_joint_numbers: st.one_of(refused_text("positive"), refused_list_text("positive")),
    common.nonnegative_joint_numbers: st.one_of(refused_text("nonnegative"), refused_list_text("nonnegative")),
    common.joint_numbers: st.one_of(refused_text("any"), refused_list_text("any")),
    common.torque_limit: st.one_of(refused_text("positive"), refused_list_text("positive")).filter(
        lambda w: w.strip().lower() not in ("urdf", "none")
    ),
    common.armature: st.one_of(
        refused_text("nonnegative"),
        refused_list_text("nonnegative"),
        st.sampled_from(["j1=abc", "j1=nan", "j1=-1", "j1=0.1,0.2", "=1"]),
    ),
    common.number_range: st.one_of(
        NOT_NUMBER_WORDS,
        st.sampled_from(["2,1", "1", "1,2,3", "nan,1", "1,inf", "-inf,1", "1,1e400"]),
    ),
    analyze._gammas: st.one_of(
        refused_text("positive").filter(lambda w: w.strip().lower() != "none"),
        st.sampled_from(["0.1:inf:3", "0.3:0.1:3", "0.1:0.2:1", "0.1:0.2:100000", "0:0.1:3", "nan:1:3", "0.1:0.2"]),
        st.just(",".join(["0.1"] * 10001)),
    ),
}


def _strategy(action: argparse.Action):
    """The refused words of ``action``'s type (a count's from its range), or None: not a number option."""
    kind = action.type
    if getattr(kind, "__name__", "") == "count":
        return refused_text(("integer", kind.minimum, kind.maximum))
    return TYPES.get(kind)


NUMERIC = [(words, action) for words, action in _options() if _strategy(action) is not None]


def test_every_numeric_option_has_a_known_type():
    """No option parses numbers with a type these tests do not know (bare int / float took 'nan')."""
    untyped = [
        (" ".join(words), max(a.option_strings, key=len))
        for words, a in _options()
        if a.type in (int, float) or (a.type is not None and a.type is not str and _strategy(a) is None)
    ]
    assert untyped == []
    assert len(NUMERIC) > 60  # every command's numbers: simulate, export, analyze *, view, reproduce, check, sweep


@functools.cache
def _parser() -> argparse.ArgumentParser:
    return build_parser()


def _run(argv: list[str]) -> tuple[int, str]:
    """(exit status, stderr) of ``pidrobust argv`` in this process: ``main``'s parser first (built
    once: it takes ~50 ms, and the argument types refuse almost every draw), then, for a value its
    type lets through, ``main`` itself, which must refuse it."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            _parser().parse_args(argv)
            status = main(argv)
        except SystemExit as exc:  # argparse's refusal
            status = exc.code
    return status, err.getvalue()


@pytest.mark.parametrize(
    ("words", "action"),
    NUMERIC,
    ids=[f"{' '.join(words)} {max(a.option_strings, key=len)}" for words, a in NUMERIC],
)
@given(data=st.data())
def test_a_numeric_option_refuses_what_its_range_excludes(words, action, data):
    """``pidrobust <command> --option <refused>``: exit 2, one line on stderr naming the option."""
    option = max(action.option_strings, key=len)
    word = data.draw(_strategy(action))
    positional = ["spec.toml"] if words == ("sweep",) else []
    status, err = _run([*words, *positional, f"{option}={word}"])
    assert status == 2, (word, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert option in lines[0] or any(s in lines[0] for s in action.option_strings), err
