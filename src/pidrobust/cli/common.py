"""Helpers shared by the ``pidrobust`` commands: the parser, argument types, deprecated option
aliases, and the table renderer and progress reporter of `pidrobust._text` (rich).

Every command module builds its options from these, so that one option is spelled, parsed and
reported the same way in every command.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from pidrobust._checks import MAX_SEED
from pidrobust._text import Progress, format_table, terminal_width

__all__ = [
    "HelpFormatter",
    "Outputs",
    "Parser",
    "Progress",
    "add_armature_option",
    "add_lock_options",
    "add_output",
    "check_outputs",
    "output_locks",
    "add_deprecated_alias",
    "add_removed_option",
    "armature",
    "count",
    "deprecation_notes",
    "library_deprecations",
    "finite_float",
    "float_list",
    "format_table",
    "gain_type",
    "joint_metrics_table",
    "joint_numbers",
    "nonnegative_float",
    "nonnegative_joint_numbers",
    "number_range",
    "positive_float",
    "positive_joint_numbers",
    "terminal_width",
    "seed",
    "torque_limit",
]


# ----------------------------------------------------------------------------- the parser
class HelpFormatter(argparse.HelpFormatter):
    """``--help`` shows every option's default: ``(default: 0.0001)``, ``(default: none)`` for an
    unset value, ``(default: off)`` for a flag; help that already says its default is left as is."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not action.option_strings or action.default is argparse.SUPPRESS or "default" in text.lower():
            return text
        if action.nargs == 0:  # a flag
            return f"{text} (default: off)".strip() if action.const is True else text
        if action.default is None:
            return f"{text} (default: none)".strip()
        return f"{text} (default: %(default)s)".strip()


class Parser(argparse.ArgumentParser):
    """An `argparse.ArgumentParser` whose errors are one line on stderr and exit status 2
    (``pidrobust simulate: error: argument --dt: ...``), without the usage dump; its ``--help``
    shows every option's default (`HelpFormatter`)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


# ----------------------------------------------------------------------------- argument types
def finite_float(text: str) -> float:
    """argparse type: a finite number (``nan``, ``inf`` and ``1e400`` are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = finite_float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return value


def seed(text: str) -> int:
    """argparse type: a random seed, an integer in [0, 2**64)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text!r}: a seed is an integer in [0, 2**64)")
    return value


def count(maximum: int, minimum: int = 1):
    """argparse type factory: an integer in [minimum, maximum] (a number of samples, signals,
    steps: work that must finish). The returned type's name shows in error messages."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"{text!r} must be an integer in [{minimum}, {maximum:g}]")
        return value

    parse.__name__ = "count"
    parse.minimum, parse.maximum = minimum, maximum  # its range, for what reads the parser (tests, help)
    return parse


def float_list(text: str) -> list[float]:
    """argparse type: ``'1,2.5'`` -> ``[1.0, 2.5]``; at least one number, all finite."""
    try:
        values = [float(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} needs finite numbers")
    return values


def joint_numbers(text: str) -> float | np.ndarray:
    """argparse type of a per-joint quantity: one value for every joint (``'3'`` -> ``3.0``) or one
    per joint (``'1,2'`` -> ``array([1., 2.])``, shape (nv,)); the unit is the option's."""
    values = float_list(text)
    return values[0] if len(values) == 1 else np.array(values)


def positive_joint_numbers(text: str) -> float | np.ndarray:
    """`joint_numbers`, each > 0 (a gain such as kp, gamma, m_hat)."""
    values = joint_numbers(text)
    if np.any(np.asarray(values) <= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: every value must be > 0")
    return values


def nonnegative_joint_numbers(text: str) -> float | np.ndarray:
    """`joint_numbers`, each >= 0 (a gain such as a PID's Kp, Ki, Kd)."""
    values = joint_numbers(text)
    if np.any(np.asarray(values) < 0):
        raise argparse.ArgumentTypeError(f"{text!r}: every value must be >= 0")
    return values


#: A gain's range (`pidrobust.control.gains.GAIN_RANGES`) -> the argparse type of its option.
GAIN_TYPES = {"positive": positive_joint_numbers, "nonnegative": nonnegative_joint_numbers}


def gain_type(key: str):
    """The argparse type of the option of gain ``key`` (its range, as the laws check it)."""
    from pidrobust.control.gains import GAIN_RANGES

    return GAIN_TYPES[GAIN_RANGES[key]]


def number_range(text: str) -> tuple[float, float]:
    """argparse type: ``'LO,HI'`` with LO <= HI -> ``(LO, HI)``."""
    values = float_list(text)
    if len(values) != 2 or values[0] > values[1]:
        raise argparse.ArgumentTypeError(f"{text!r}: write LO,HI with LO <= HI")
    return values[0], values[1]


def torque_limit(text: str) -> str | float | np.ndarray | None:
    """argparse type of a torque limit: ``'urdf'`` (the URDF effort limits), ``'none'`` (no limit,
    None) or positive values [N m], one for every joint (a float) or one per joint (shape (nv,))."""
    word = text.strip().lower()
    if word == "none":
        return None
    if word == "urdf":
        return "urdf"
    values = joint_numbers(text)
    if np.any(np.asarray(values) <= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: torque limits must be > 0 [N m]")
    return values


def armature(text: str) -> float | np.ndarray | dict[str, float]:
    """argparse type of ``--armature``: rotor inertia at the joints [kg m^2], ``'0.02'`` (every
    joint), ``'0.02,0.01,...'`` (one per joint) or ``'JOINT=VALUE,...'`` (the joints named)."""
    from pidrobust.exceptions import ParameterError
    from pidrobust.io.spec_text import parse_armature

    try:
        return parse_armature(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_armature_option(parser: argparse.ArgumentParser) -> None:
    """The shared robot options ``--armature`` (``args.armature``, None: the arm's own rotor data)
    and ``--model`` (``args.model``: an identified model file, None: the URDF's values)."""
    parser.add_argument(
        "--model",
        default=None,
        metavar="DIR/model.toml",
        help="an identified model (pidrobust identify --out DIR): its inertias, armature and payload for the "
        "plant and the model, its friction unless --friction is given",
    )
    parser.add_argument(
        "--armature",
        type=armature,
        default=None,
        metavar="VALUE | JOINT=VALUE,...",
        help="rotor inertia reflected at the joints [kg m^2] (plant and model): one value, one per joint "
        "or JOINT=VALUE,...; default the arm's own (SRDF rotor data) or none",
    )


def add_lock_options(parser: argparse.ArgumentParser) -> None:
    """The shared robot options ``--lock JOINT=VALUE,...`` (``args.lock``, a list of texts for
    `pidrobust.io.spec_text.parse_locks`) and ``--lock-fingers`` (``args.lock_fingers``)."""
    parser.add_argument(
        "--lock",
        action="append",
        default=None,
        metavar="JOINT=VALUE,...",
        help="lock joints at values [rad or m] (Pinocchio reduced model); repeatable",
    )
    parser.add_argument(
        "--lock-fingers", action="store_true", help="lock finger / gripper joints at their home (Panda's fingers)"
    )


# ----------------------------------------------------------------------------- output paths
#: Attribute of the parsed arguments listing the output options: (dest, option, folder) triples.
_OUTPUTS = "output_paths"
#: An output value meaning standard output where `add_output` says so (``export --out -``):
#: neither checked nor locked.
STDOUT = "-"


def add_output(
    parser: argparse.ArgumentParser,
    *flags: str,
    folder: bool = False,
    example: str = "out",
    stdout: bool = False,
    suffix: str = "",
    **kwargs,
) -> argparse.Action:
    """``parser.add_argument(*flags, **kwargs)`` for an option naming a file (or, with ``folder``,
    a folder) the command writes: ``main`` checks it (`check_outputs`) before any work and locks
    it (`output_locks`) while the command runs. ``example``: the file name a message suggests when
    a directory is given for a file; ``stdout``: the value `STDOUT` (``-``) means standard output;
    ``suffix``: what the writer appends to a name without it (``.npz`` of `Result.save`), so that
    ``run`` and ``run.npz`` take one lock."""
    action = parser.add_argument(*flags, **kwargs)
    outputs = tuple(parser.get_default(_OUTPUTS) or ())
    entry = (action.dest, max(action.option_strings, key=len), folder, example, stdout, suffix)
    parser.set_defaults(**{_OUTPUTS: (*outputs, entry)})
    return action


def _output_paths(args: argparse.Namespace):
    """(value, option, folder, example, the path written) of each output path given in ``args``
    (`add_output`), not standard output."""
    for dest, option, folder, example, stdout, suffix in getattr(args, _OUTPUTS, None) or ():
        value = getattr(args, dest, None)
        if value is not None and not (stdout and value == STDOUT):
            written = value if str(value).endswith(suffix) else f"{value}{suffix}"
            yield value, option, folder, example, written


def check_outputs(args: argparse.Namespace) -> None:
    """Check every output path of the parsed ``args`` (`add_output`, defaults included) with
    `pidrobust._files.check_output`, before the command does any work.

    Raises:
        ParameterError: a path that cannot be written, naming the option.
    """
    from pidrobust._files import check_output

    for value, option, folder, example, _ in _output_paths(args):
        check_output(value, folder=folder, option=option, example=example)


@contextlib.contextmanager
def output_locks(args: argparse.Namespace):
    """Hold the lock of every output path of the parsed ``args`` (`add_output`) while the command
    runs (`pidrobust._files.output_lock` on `pidrobust._files.lock_path`): a second run writing to
    the same ``--out`` at the same time is refused (exit 2 naming the other run's pid), never
    allowed to replace the first one's files. The lock file, ``.NAME.lock`` beside the output,
    is removed when the command ends; the output's parent folder is made first if needed."""
    from pidrobust._files import lock_path, output_lock

    with contextlib.ExitStack() as stack:
        locked = set()
        for *_, written in _output_paths(args):
            path = lock_path(written)
            if path not in locked:
                locked.add(path)
                path.parent.mkdir(parents=True, exist_ok=True)  # the output's folder, made as writing would
                stack.enter_context(output_lock(path))
        yield


class Outputs:
    """The files a command writes, written before it prints, and what it computed printed
    whatever happens to them: `write` tries each file and keeps an ``OSError`` (a full disk, a
    folder gone read-only) instead of raising it; `done`, called after the command has printed,
    raises the first one, so that ``main`` exits 2 with one line naming the file that failed.

    Usage::

        outputs = Outputs()
        path = outputs.write(result.save, args.out)   # None when it failed
        print(table)
        outputs.done()
    """

    def __init__(self):
        self.failed: list[OSError] = []

    def write(self, save, *args, **kwargs):
        """``save(*args, **kwargs)``'s value, or None when it raised an OSError (kept for `done`)."""
        try:
            return save(*args, **kwargs)
        except OSError as exc:
            self.failed.append(exc)
            return None

    def done(self) -> None:
        """Raise the first write that failed (an OSError naming the file), if any."""
        if self.failed:
            raise self.failed[0]


# ----------------------------------------------------------------------------- renamed options
#: Attribute of the parsed arguments that collects the deprecation notes.
_NOTES = "deprecation_notes"


class _DeprecatedAlias(argparse.Action):
    """Stores like the option it stands for and records a one-line deprecation note."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        note = f"{parser.prog}: warning: {option_string} is deprecated and will be removed; use {self.new}"
        notes = list(getattr(namespace, _NOTES, None) or [])
        setattr(namespace, _NOTES, notes if note in notes else [*notes, note])
        setattr(namespace, self.dest, values)


def deprecation_notes(args: argparse.Namespace) -> list[str]:
    """The one-line notes of the deprecated option spellings used in ``args``. ``main`` prints them
    on stderr after the command has run, so that a failing command still prints one line only."""
    return list(getattr(args, _NOTES, None) or [])


def add_deprecated_alias(parser: argparse.ArgumentParser, old: str, action: argparse.Action) -> None:
    """Accept ``old`` as a hidden, deprecated spelling of the value-taking option ``action`` (what
    ``parser.add_argument`` returned): same destination, type and choices; using it records a
    one-line note naming the new spelling (`deprecation_notes`). Kept for one release."""
    parser.add_argument(
        old,
        dest=action.dest,
        type=action.type,
        choices=action.choices,
        metavar=action.metavar,
        default=argparse.SUPPRESS,  # the new option's default stands
        help=argparse.SUPPRESS,  # hidden from --help
        action=_DeprecatedAlias,
        new=max(action.option_strings, key=len),
    )


class _Removed(argparse.Action):
    """A removed option spelling: hidden, accepts nothing, refused with its message."""

    def __init__(self, option_strings, dest, message: str, **kwargs):
        super().__init__(
            option_strings, argparse.SUPPRESS, nargs="?", default=argparse.SUPPRESS, help=argparse.SUPPRESS
        )
        self.message = message

    def __call__(self, parser, namespace, values, option_string=None):
        raise argparse.ArgumentError(None, self.message)


def add_removed_option(parser: argparse.ArgumentParser, old: str, message: str) -> None:
    """Refuse ``old``, a removed spelling, with ``message`` (what to give instead): the command
    exits 2 with that one line. It is no option: hidden from ``--help``, it takes nothing."""
    parser.add_argument(old, action=_Removed, message=message)


@contextlib.contextmanager
def library_deprecations(prog: str):
    """``with library_deprecations(prog) as notes``: a DeprecationWarning that pidrobust raises
    within the block for a spelling the command was given (a renamed spec key such as
    ``stribeck:static=``) becomes one line in ``notes``, ``<prog>: warning: <message>``, which
    ``main`` prints on stderr after the command ran, as a deprecated option's note; other warnings
    are shown as usual."""
    show = warnings.showwarning
    notes: list[str] = []

    def note(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, DeprecationWarning) and str(Path(filename).resolve()).startswith(_PACKAGE_DIR):
            text = f"{prog}: warning: {message}"
            if text not in notes:
                notes.append(text)
        else:
            show(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.filterwarnings("default", category=DeprecationWarning, module=r"pidrobust(\.|$)")
        warnings.showwarning = note
        yield notes


#: The folder of the pidrobust package: warnings attributed to a file under it are the toolkit's.
_PACKAGE_DIR = str(Path(__file__).resolve().parents[1])


# ----------------------------------------------------------------------------- output
def joint_metrics_table(joint_names: Sequence[str], metrics) -> str:
    """A `Metrics` as one row per joint: max |e| [rad], the sampled
    2-norm [rad], L2 [rad s^0.5], peak and RMS torque [N m] and the fraction of saturated samples;
    led by a ``DIVERGED at t = ...`` line when the metrics are those of a run that diverged."""
    rows = [("joint", "max|e| [rad]", "2-norm [rad]", "L2 [rad s^.5]", "peak tau [N m]", "rms tau [N m]", "saturated")]
    for j, name in enumerate(joint_names):
        rows.append(
            (
                name,
                f"{metrics.max_abs_error[j]:.4g}",
                f"{metrics.norm2[j]:.4g}",
                f"{metrics.l2[j]:.4g}",
                f"{metrics.peak_torque[j]:.4g}",
                f"{metrics.rms_torque[j]:.4g}",
                f"{metrics.saturated_fraction[j]:.1%}",
            )
        )
    table = format_table(rows, align="lr", width=terminal_width())
    if getattr(metrics, "diverged", None) is not None:
        from pidrobust.sim.result import divergence_note

        table = f"{divergence_note(metrics.diverged)}\n{table}"
    return table
