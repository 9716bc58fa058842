"""Command line: ``pidrobust <command> ...``.

Each command lives in its own module of `pidrobust.cli` with a ``register(sub)`` that adds
its parser and sets ``func``, a function ``(args) -> int`` returning the exit status. Bad
arguments exit with status 2 and a one-line reason; a `PidRobustError`
or an ``OSError`` raised by a command also gives status 2 and one line, Ctrl-C status 130.
A deprecated option spelling works, and its one-line note goes to stderr after the command ran.

Output never loses what was computed: every command prints in any encoding (a character the
stream cannot encode is spelled plainly, `pidrobust._text.plain_streams`), writes its files before
it prints, and prints what it computed even when a file cannot be written (then exit 2 naming the
file, `pidrobust.cli.common.Outputs`). A stdout closed by its reader (``| head``) ends the command
quietly as Unix tools do: no traceback, nothing more written, exit status 141 (128 + SIGPIPE, what
a shell reports for a tool a closed pipe stops), after the files were written. Every output path
is checked before any work and locked while the command runs (`pidrobust.cli.common.output_locks`).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import re
import select
import signal
import sys
import threading

from pidrobust import __version__
from pidrobust._text import plain_streams
from pidrobust.cli.common import Parser, check_outputs, deprecation_notes, library_deprecations, output_locks
from pidrobust.exceptions import PidRobustError

__all__ = ["COMMAND_MODULES", "build_parser", "main"]

#: The modules that define ``register(sub)``, in the order of ``pidrobust --help``.
COMMAND_MODULES: tuple[str, ...] = (
    "pidrobust.cli.check",
    "pidrobust.cli.simulate",
    "pidrobust.cli.reproduce",
    "pidrobust.cli.sweep",
    "pidrobust.cli.view",
    "pidrobust.cli.tune",
    "pidrobust.cli.robots",
    "pidrobust.cli.analyze",
    "pidrobust.cli.export",
    "pidrobust.cli.excite",
    "pidrobust.cli.identify",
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
#: Seconds after which a stop signal is sent again while the command still runs: the exception
#: it raised was swallowed (or a finally block hangs). Short inside code that swallows it.
_AGAIN_S = 0.5
_AGAIN_IN_COMPILER_S = 0.05
#: Timers that send a stop signal again; cancelled when the command ends.
_TIMERS: list[threading.Timer] = []
#: Set while a command runs; a timer sends a signal only while it is set, under the lock.
_ACTIVE = threading.Event()
_LOCK = threading.Lock()


#: Modules in whose frames a stop exception is not raised: numba's and llvmlite's compiler catch
#: exceptions (a KeyboardInterrupt raised while numba typed a typed list was swallowed and the
#: sweep ran on to exit 0), and so does an import inside a library's ``try: import x except
#: BaseException`` (trimesh's optional shapely: a Ctrl-C lost while simulate started).
_SWALLOWING = ("numba.", "llvmlite.", "importlib._bootstrap", "_frozen_importlib")


def _in_compiler(frame) -> bool:
    """True when the interrupted code runs inside `_SWALLOWING`: the signal waits until it is left."""
    while frame is not None:
        if frame.f_globals.get("__name__", "").startswith(_SWALLOWING) or frame.f_code.co_filename.startswith(
            "<frozen importlib"
        ):
            return True
        frame = frame.f_back
    return False


def _send_again(signum: int, after: float) -> None:
    """Send ``signum`` to this process again after ``after`` seconds, unless the command ended."""

    def fire() -> None:
        with _LOCK:  # never after the command ended (its handlers may be gone)
            if _ACTIVE.is_set():
                os.kill(os.getpid(), signum)

    timer = threading.Timer(after, fire)
    timer.daemon = True
    _TIMERS.append(timer)
    timer.start()


def _pending_signals() -> None:
    """A Python call: a signal already delivered (its C handler ran) reaches the Python handler
    here, while ours (which now ignores it) is still installed."""


def _stop(signum, frame, exception: type[BaseException]) -> None:
    """Raise ``exception`` for a stop signal, where it cannot be lost: inside numba's compiler it
    is raised just after (the signal is sent again in a moment); anywhere else it is raised now,
    and sent again every few seconds while the command has not ended (a library swallowed it)."""
    if not _ACTIVE.is_set():  # a signal sent again just as the command ended: it has ended
        return
    _RECEIVED.add(signum)
    if _in_compiler(frame):
        _send_again(signum, _AGAIN_IN_COMPILER_S)
        return
    _send_again(signum, _AGAIN_S)
    raise exception


def _terminate(signum, frame) -> None:
    _stop(signum, frame, Terminated)


def _interrupt(signum, frame) -> None:
    _stop(signum, frame, KeyboardInterrupt)


@contextlib.contextmanager
def _signal_handlers():
    """Ctrl-C raises KeyboardInterrupt even when the shell started us with SIGINT ignored (a
    background job); SIGTERM raises `Terminated`. The previous handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    _ACTIVE.set()
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        with _LOCK:
            _ACTIVE.clear()
        while _TIMERS:
            _TIMERS.pop().cancel()
        _pending_signals()
        for s, handler in previous.items():
            signal.signal(s, handler)


def main(argv: list[str] | None = None) -> int:
    """Run ``pidrobust`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit status."""
    _RECEIVED.clear()
    with _signal_handlers(), plain_streams():  # from the start: Ctrl-C works even while the commands are imported
        try:
            return _main(argv)
        except BrokenPipeError:  # stdout closed by its reader (`| head`): end quietly
            return _closed_pipe()


#: The exit status of a command whose stdout was closed by its reader: 128 + SIGPIPE, as a shell
#: reports a Unix tool that a closed pipe stopped (``yes | head`` gives 141 in PIPESTATUS).
CLOSED_PIPE_STATUS = 141


def _stdout_closed() -> bool:
    """Whether stdout is a pipe its reader closed (poll reports an error on it); True when stdout
    is no file descriptor (a replaced stream that raised BrokenPipeError itself)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):
        return True
    poll = select.poll()
    poll.register(fd, select.POLLOUT)
    return any(event & select.POLLERR for _, event in poll.poll(0))


def _closed_pipe() -> int:
    """Point stdout at /dev/null (what is still buffered for the closed pipe is dropped, and the
    interpreter's last flush finds nothing to complain about); returns `CLOSED_PIPE_STATUS`."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (AttributeError, ValueError, OSError):  # stdout is no file (replaced, e.g. under a test)
        sys.stdout = open(os.devnull, "w", encoding="utf-8")  # noqa: SIM115 - lives as long as the process
    finally:
        os.close(devnull)
    return CLOSED_PIPE_STATUS


def _main(argv: list[str] | None) -> int:
    words = [w for w in (sys.argv[1:] if argv is None else argv) if not w.startswith("-")]
    name = "pidrobust"  # the command (and study) of argv, before it is parsed: for an early Ctrl-C
    if words and words[0] in {m.rsplit(".", 1)[1] for m in COMMAND_MODULES}:
        name = " ".join(["pidrobust", *words[: 2 if words[0] == "analyze" else 1]])
    args = None
    try:
        args = build_parser().parse_args(argv)
        name = " ".join(filter(None, ("pidrobust", args.command, getattr(args, "study", None))))
        check_outputs(args)  # every output path before any work: no result is computed to be lost
        with output_locks(args), library_deprecations(name) as library_notes:  # one run per --out at a time
            status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe is found here, not by the interpreter's last flush
    except BrokenPipeError as exc:
        if _stdout_closed():
            raise  # `main` ends quietly
        print(f"{name}: error: {_os_error(exc, args)}", file=sys.stderr)  # another pipe (a worker's)
        return 2
    except PidRobustError as exc:
        print(f"{name}: error: {_for_command(_one_line(exc), args)}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an unwritable --out: say which file and why, no traceback
        print(f"{name}: error: {_os_error(exc, args)}", file=sys.stderr)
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
    for note in [*deprecation_notes(args), *library_notes]:
        print(note, file=sys.stderr)
    return status


def _os_error(exc: OSError, args) -> str:
    """What an OSError means: the file and why; without a file (starting processes or threads
    under a limit), the reason, and fewer --jobs when the command has that option."""
    reason = _one_line(exc.strerror or exc)
    if getattr(exc, "filename", None):
        return f"cannot access {exc.filename!r}: {reason}"
    if exc.errno in (errno.EAGAIN, errno.ENOMEM):
        jobs = "; fewer --jobs may help" if args is not None and hasattr(args, "jobs") else ""
        return f"cannot start a process or thread (a process or memory limit of this machine): {reason}{jobs}"
    return reason


#: A setting as library messages spell it (Python / spec) -> the option of the commands that have
#: it: a message names an option only where the command has it, else the setting stays as spelled.
_SETTING_OPTIONS = (
    (re.compile(r"\bstability_check=False\b"), "--no-stability-check"),
    (re.compile(r"\block_fingers\b"), "--lock-fingers"),
    (re.compile(r"\block (?=[\w.-]+=)"), "--lock "),
    (re.compile(r"\blog_every(?= >=)"), "--log-every"),
    (re.compile(r"\bauto_gains\b"), "--auto-gains"),
    (re.compile(r"(?<!')\btorque_limit\b(?!')"), "--torque-limit"),
)


def _options(args) -> set[str]:
    """The option strings of the command that ``args`` was parsed for (empty when unknown)."""
    if args is None:
        return set()
    parser = build_parser()
    for word in (getattr(args, "command", None), getattr(args, "study", None)):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not word or not subs or word not in subs[0].choices:
            break
        parser = subs[0].choices[word]
    return {s for a in parser._actions for s in a.option_strings}


def _for_command(message: str, args) -> str:
    """``message`` with each setting (`_SETTING_OPTIONS`) spelled as the command's option, where it has one."""
    options = None
    for pattern, option in _SETTING_OPTIONS:
        if pattern.search(message):
            options = _options(args) if options is None else options
            if option.strip() in options:
                message = pattern.sub(option, message)
    return message


def _one_line(message) -> str:
    """A message on one line (what a library wrote over several lines, joined)."""
    return " ".join(str(message).split())


if __name__ == "__main__":
    sys.exit(main())
