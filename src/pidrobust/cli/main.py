"""Command line: ``pidrobust <command> ...``.

Each command lives in its own module of :mod:`pidrobust.cli` with a ``register(sub)`` that adds
its parser and sets ``func``, a function ``(args) -> int`` returning the exit status. Bad
arguments exit with status 2 and a one-line reason; a :class:`~pidrobust.exceptions.PidRobustError`
or an ``OSError`` raised by a command also gives status 2 and one line, Ctrl-C status 130.
A deprecated option spelling works, and its one-line note goes to stderr after the command ran.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from pidrobust import __version__
from pidrobust.cli.common import Parser, deprecation_notes
from pidrobust.exceptions import PidRobustError

__all__ = ["COMMAND_MODULES", "build_parser", "main"]

#: The modules that define ``register(sub)``, in the order of ``pidrobust --help``.
COMMAND_MODULES: tuple[str, ...] = (
    "pidrobust.cli.check",
    "pidrobust.cli.simulate",
    "pidrobust.cli.reproduce",
    "pidrobust.cli.sweep",
    "pidrobust.cli.view",
    "pidrobust.cli.robots",
    "pidrobust.cli.analyze",
    "pidrobust.cli.export",
)


def build_parser() -> argparse.ArgumentParser:
    """The ``pidrobust`` parser with every command of :data:`COMMAND_MODULES`."""
    parser = Parser(prog="pidrobust", description="Robust PID tracking control of robot arms on Pinocchio.")
    parser.add_argument("--version", action="version", version=f"pidrobust {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMAND_MODULES:
        importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``pidrobust`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = int(args.func(args) or 0)
    except PidRobustError as exc:
        print(f"pidrobust {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an unwritable --out: say which file and why, no traceback
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"pidrobust {args.command}: error: cannot access{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pidrobust {args.command}: interrupted", file=sys.stderr)
        return 130
    for note in deprecation_notes(args):
        print(note, file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
