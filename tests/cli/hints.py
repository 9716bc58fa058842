"""The options a command has, to check that a message names only those (issue 23)."""

from __future__ import annotations

import argparse
import re

from pidrobust.cli.main import build_parser

#: An option named in a message: ``--word`` or ``--word-word``.
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9]*(?:-[a-z0-9]+)*")


def command_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The (sub-)parser of the command ``argv`` names (``analyze gamma``: the gamma parser)."""
    parser = build_parser()
    for word in argv:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or word not in subs[0].choices:
            break
        parser = subs[0].choices[word]
    return parser


def foreign_options(argv: list[str], message: str) -> list[str]:
    """The options ``message`` names that the command of ``argv`` does not have."""
    parser = command_parser(argv)
    known = {s for a in parser._actions for s in a.option_strings}
    return sorted({m for m in OPTION.findall(message) if m not in known})
