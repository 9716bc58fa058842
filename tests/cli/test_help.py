"""``--help``: every command has a description, every option its default, physical options a unit."""

from __future__ import annotations

import argparse
import re

import pytest

from pidrobust.cli.main import build_parser
from pidrobust.io.spec_text import friction_keys

from .test_cli_options import commands

#: Options whose value is a physical quantity: their help names the unit in brackets.
PHYSICAL = {
    "--dt", "--duration", "--control-period", "--kp", "--kv", "--gamma", "--m-hat", "--pid-kp", "--pid-ki",
    "--pid-kd", "--noise", "--resolution", "--torque-limit", "--v-noise", "--target-error", "--payload-mass",
    "--amplitude",
}  # fmt: skip


def _options(parser: argparse.ArgumentParser):
    return [a for a in parser._actions if a.option_strings and a.help is not argparse.SUPPRESS and a.dest != "help"]


@pytest.mark.parametrize("words, parser", commands(), ids=lambda x: " ".join(x) if isinstance(x, tuple) else "")
def test_every_command_has_a_description(words, parser):
    """Each (sub-)command's --help starts with a description."""
    assert parser.description, words


@pytest.mark.parametrize("words, parser", commands(), ids=lambda x: " ".join(x) if isinstance(x, tuple) else "")
def test_every_option_shows_its_default(words, parser):
    """Each option's help says its default (``(default: ...)``, ``default none`` or ``off``)."""
    text = parser.format_help()
    for action in _options(parser):
        formatter = parser._get_formatter()
        shown = formatter._expand_help(action) if action.help else ""
        assert "default" in shown.lower(), (words, action.option_strings, shown)
    assert text


@pytest.mark.parametrize("words, parser", commands(), ids=lambda x: " ".join(x) if isinstance(x, tuple) else "")
def test_physical_options_show_a_unit(words, parser):
    """Options holding a physical quantity name its unit ``[...]``."""
    for action in _options(parser):
        if set(action.option_strings) & PHYSICAL:
            assert re.search(r"\[[^\]]+\]", action.help), (words, action.option_strings, action.help)


def test_friction_help_lists_every_model_and_its_keys():
    """``simulate --help`` lists each friction model with its keys."""
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = " ".join(sub.choices["simulate"].format_help().split())
    for name, keys in friction_keys().items():
        assert name in text
        for key in keys:
            assert key in text, (name, key)
