"""mkdocs hook: the CLI reference page, generated from pidrobust's argparse parsers at build time.

A page containing the marker ``<!-- pidrobust-cli-reference -->`` gets, in its place, one section
per command and sub-command with its ``--help`` text, so the reference cannot drift from the code.
"""

from __future__ import annotations

import argparse
import os

MARKER = "<!-- pidrobust-cli-reference -->"


def _sections(parser: argparse.ArgumentParser, name: str, level: int = 2) -> list[str]:
    out = [f"{'#' * level} `{name}`", ""]
    if parser.description:
        out += [parser.description, ""]
    out += ["```text", parser.format_help().rstrip(), "```", ""]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                out += _sections(sub, f"{name} {sub_name}", min(level + 1, 4))
    return out


def reference() -> str:
    """The Markdown of every command's help, in ``pidrobust --help`` order."""
    os.environ["COLUMNS"] = "100"  # argparse wraps help at the terminal width: make it fixed
    from pidrobust.cli.main import build_parser

    parser = build_parser()
    parser.prog = "pidrobust"
    return "\n".join(_sections(parser, "pidrobust", 2))


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER in markdown:
        return markdown.replace(MARKER, reference())
    return markdown
