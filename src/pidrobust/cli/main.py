"""Command line: ``pidrobust <command> ...``.

Each command lives in its own module of `pidrobust.cli` with a ``register(sub)`` that adds
its parser and sets ``func``, a function ``(args) -> int`` returning the exit status. Bad
arguments exit with status 2 and a one-line reason; a `PidRobustError`
or an ``OSError`` raised by a command also gives status 2 and one line, Ctrl-C status 130.
A deprecated option spelling works, and its one-line note goes to stderr after the command ran.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import threading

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
    """The ``pidrobust`` parser with every command of `COMMAND_MODULES`."""
    parser = Parser(prog="pidrobust", description="Robust PID tracking control of robot arms on Pinocchio.")
    parser.add_argument("--version", action="version", version=f"pidrobust {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMAND_MODULES:
        importlib.import_module(module).register(sub)
    _describe(parser)
    return parser


def _describe(parser: argparse.ArgumentParser) -> None:
    """Give every (sub-)command without a description its one-line help as description."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, child in action.choices.items():
                if not child.description and helps.get(name):
                    child.description = helps[name][0].upper() + helps[name][1:] + "."
                _describe(child)


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM, so that ``finally`` blocks clean up (pool workers,
    temporary files) before the command exits with status 143."""


#: The stop signals received by this command (a library may swallow the exception they raise).
_RECEIVED: set[int] = set()


def _terminate(signum, frame) -> None:
    _RECEIVED.add(signum)
    raise Terminated


def _interrupt(signum, frame) -> None:
    _RECEIVED.add(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def _signal_handlers():
    """Ctrl-C raises KeyboardInterrupt even when the shell started us with SIGINT ignored (a
    background job); SIGTERM raises `Terminated`. The previous handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def main(argv: list[str] | None = None) -> int:
    """Run ``pidrobust`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit status."""
    _RECEIVED.clear()
    with _signal_handlers():  # from the start: Ctrl-C works even while the commands are imported
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    name = "pidrobust"
    try:
        args = build_parser().parse_args(argv)
        name = " ".join(filter(None, ("pidrobust", args.command, getattr(args, "study", None))))
        status = int(args.func(args) or 0)
    except PidRobustError as exc:
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an unwritable --out: say which file and why, no traceback
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"{name}: error: cannot access{where}: {_one_line(exc.strerror or exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{name}: terminated", file=sys.stderr)
        return 143
    except Exception:
        # a Ctrl-C / SIGTERM that a library caught and turned into an error of its own (numba's
        # compiler, interrupted inside a callback, raises RuntimeError): report the signal
        if signal.SIGTERM in _RECEIVED:
            print(f"{name}: terminated", file=sys.stderr)
            return 143
        if signal.SIGINT in _RECEIVED:
            print(f"{name}: interrupted", file=sys.stderr)
            return 130
        raise
    for note in deprecation_notes(args):
        print(note, file=sys.stderr)
    return status


def _one_line(message) -> str:
    """A message on one line (what a library wrote over several lines, joined)."""
    return " ".join(str(message).split())


if __name__ == "__main__":
    sys.exit(main())
