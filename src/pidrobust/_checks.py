"""Input validation shared by the models: per-joint parameters, finiteness, signs."""

from __future__ import annotations

import math

import numpy as np

from pidrobust.exceptions import DimensionError, ParameterError


def per_joint(value, name: str, *, nonnegative: bool = False, positive: bool = False) -> np.ndarray:
    """A per-joint parameter as a float array: a scalar or shape (nv,) (or (batch, nv)).

    A bool, text or None is never a number (``True`` is not 1, ``"2"`` is not 2), alone or inside a
    list or array: refused, never converted.

    Raises:
        ParameterError: a non-number, a non-finite, negative (``nonnegative``) or non-positive
            (``positive``) entry.
        DimensionError: more than two dimensions.
    """
    if not_numbers(value):
        raise ParameterError(f"{name} must be a number or an array of numbers, got {value!r:.80}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a number or an array of numbers, got {value!r:.80}") from None
    if arr.ndim > 2:
        raise DimensionError(f"{name} must be a scalar, shape (nv,) or (batch, nv), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0):
        raise ParameterError(f"{name} must be > 0, got {arr.tolist()}")
    if nonnegative and np.any(arr < 0):
        raise ParameterError(f"{name} must be >= 0, got {arr.tolist()}")
    return arr


#: Types that are never a number, whatever numpy would make of them (``float(True)`` is 1.0,
#: ``np.array("2", dtype=float)`` is 2.0, ``np.array(None, dtype=float)`` is nan).
_NOT_NUMBERS = (bool, np.bool_, str, bytes, type(None))


def not_numbers(value) -> bool:
    """True when ``value`` is, or holds in a list, tuple or array, a bool, text or None: what
    `per_joint` refuses before numpy converts it (an array's dtype tells at once)."""
    if isinstance(value, np.ndarray):
        kind = value.dtype.kind
        return kind in "bUSV" or (kind == "O" and any(not_numbers(x) for x in value.ravel()))
    if isinstance(value, list | tuple):
        return any(not_numbers(x) for x in value)
    return isinstance(value, _NOT_NUMBERS)


def scalar(value, name: str, **checks) -> float:
    """A single-number parameter as a float, with the checks of `per_joint`.

    Raises:
        ParameterError: as `per_joint`; DimensionError: more than one number.
    """
    if type(value) is float or type(value) is int:  # the common case, without numpy (errors: below)
        x = float(value)
        if math.isfinite(x) and not (checks.get("positive") and x <= 0) and not (checks.get("nonnegative") and x < 0):
            return x
    arr = per_joint(value, name, **checks)
    if arr.size != 1:
        raise DimensionError(f"{name} must be a single number, got shape {arr.shape}")
    return float(arr.reshape(-1)[0])


def joint_vector(value, nv: int) -> np.ndarray:
    """``value`` (a number or shape (nv,)) as floats of shape (nv,), to read only (it may be
    ``value`` itself): ``np.broadcast_to(np.asarray(value, dtype=float), (nv,))`` without its few
    microseconds, paid several times per scenario of a batch. Other shapes: broadcast_to's error."""
    arr = np.asarray(value, dtype=float)
    if arr.shape == (nv,):
        return arr
    if arr.ndim == 0:
        return np.full(nv, arr)
    return np.broadcast_to(arr, (nv,))


def check_joint_count(arr: np.ndarray, nv: int, name: str) -> None:
    """Check that a per-joint parameter broadcasts to nv joints (scalar, (nv,) or (batch, nv))."""
    if arr.ndim >= 1 and arr.shape[-1] not in (1, nv):
        raise DimensionError(f"{name} has {arr.shape[-1]} entries per row, the robot has nv = {nv} joints")


def as_list(arr) -> float | list:
    """A JSON-friendly version of a parameter (float or nested list)."""
    if type(arr) is float:  # the common cases without np.asarray (a batch describes every scenario)
        return arr
    if type(arr) is not np.ndarray:
        arr = np.asarray(arr)
    return float(arr) if arr.ndim == 0 else arr.tolist()


def json_copy(value):
    """A copy of a JSON-friendly value (dicts and lists of numbers, text, None) that shares no dict
    or list with it: what a description cached once per object hands to each of its readers."""
    kind = type(value)
    if kind is dict:
        return {key: json_copy(item) for key, item in value.items()}
    if kind is list:
        return [json_copy(item) if type(item) in _CONTAINERS else item for item in value]
    return value


_CONTAINERS = (dict, list)


# ----------------------------------------------------------------------------- integers, seeds, flags
#: Largest seed accepted [0, 2**64): numpy's generators take any non-negative integer, 64 bits is enough.
MAX_SEED = 2**64 - 1


def integer(value, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """A whole number (an int, or a float with no fraction) within [minimum, maximum].

    Bools, text and fractions are refused, never truncated (``1.9`` is not ``1``).

    Raises:
        ParameterError: not a whole number, or out of range.
    """
    whole = isinstance(value, int | np.integer) or (
        isinstance(value, float | np.floating) and np.isfinite(value) and float(value).is_integer()
    )
    if isinstance(value, bool | np.bool_) or not whole:
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ParameterError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ParameterError(f"{name} must be <= {maximum}, got {value}")
    return value


def seed(value, name: str = "seed") -> int:
    """A random seed: an integer in [0, 2**64)."""
    return integer(value, name, minimum=0, maximum=MAX_SEED)


def flag(value, name: str) -> bool:
    """A boolean: true / false (or 0 / 1); text such as ``"yes"`` or ``"false"`` is refused, never read as True."""
    if isinstance(value, bool | np.bool_) or (isinstance(value, int | np.integer) and value in (0, 1)):
        return bool(value)
    raise ParameterError(f"{name} must be true or false, got {value!r}")


def known_keys(given, valid, what: str) -> None:
    """Refuse keys not in ``valid``; the message lists the valid ones (and a close match, if any).

    Args:
        given: the keys received; valid: the accepted keys; what: e.g. ``"scenario key"``.

    Raises:
        ParameterError: an unknown key.
    """
    import difflib

    unknown = sorted(set(given) - set(valid), key=str)
    if not unknown:
        return
    hints = [repr(m[0]) for k in unknown if (m := difflib.get_close_matches(str(k), list(valid), n=1))]
    hint = f" (did you mean {', '.join(hints)}?)" if hints else ""
    listed = ", ".join(repr(v) for v in sorted(valid))
    raise ParameterError(f"unknown {what}(s) {', '.join(repr(k) for k in unknown)}{hint}; valid: {listed}")


# ----------------------------------------------------------------------------- work size
#: Largest number of physics steps one run may take (about an hour at a few microseconds per step).
MAX_STEPS = 10**9
#: Largest number of points (runs) in one sweep or study.
MAX_RUNS = 10**6
#: Largest total of physics steps of a sweep or study (all its runs together).
MAX_TOTAL_STEPS = 10**11


def work_size(amount: float, limit: float, what: str, hint: str = "") -> None:
    """Refuse work that cannot finish: ``amount`` (e.g. physics steps) above ``limit``.

    The message says how much was asked, the limit and ``hint`` (what to change).

    Raises:
        ParameterError: ``amount`` is not a finite number <= ``limit``.
    """
    if not (np.isfinite(float(amount)) and amount <= limit):
        more = f"; {hint}" if hint else ""
        raise ParameterError(f"{what} would be {float(amount):.3g}, more than the limit {float(limit):.3g}{more}")


def run_steps(duration, dt, what: str = "the run", hint: str = "use a larger dt or a shorter run") -> int:
    """Physics steps of a run of ``duration`` [s] at step ``dt`` [s] (both checked finite and > 0),
    refused beyond `MAX_STEPS` (the message ends with ``hint``)."""
    duration = scalar(duration, "duration [s]", positive=True)
    dt = scalar(dt, "dt [s]", positive=True)
    steps = duration / dt
    work_size(steps, MAX_STEPS, f"{what}: {duration:g} s at dt = {dt:g} s: physics steps", hint)
    return round(steps)


def control_ratio(period: float, dt: float) -> int:
    """Physics steps per control period, ``period / dt`` (both [s], > 0), when it is an integer >= 1
    (to 1e-9 relative): the one rule of "the control period is a multiple of dt".

    Raises:
        ParameterError: naming both and the nearest valid period."""
    ratio = round(min(period / dt, 2.0**62))
    if ratio < 1 or abs(ratio * dt - period) > 1e-9 * period:
        raise ParameterError(
            f"control_period {period:g} s must be an integer multiple of dt {dt:g} s (e.g. {max(ratio, 1) * dt:g})"
        )
    return ratio


def available_memory() -> float:
    """Memory [bytes] this machine can give a new allocation now: Linux's MemAvailable, else the
    physical memory (sysconf), else infinity (not known)."""
    import contextlib
    import os

    with contextlib.suppress(OSError, ValueError, IndexError):
        with open("/proc/meminfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    with contextlib.suppress(OSError, ValueError, AttributeError):
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    return float("inf")


def size_text(nbytes: float) -> str:
    """A byte count for people: ``'2.9 TiB'``."""
    value = float(nbytes)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if value < 1024 or unit == "PiB":
            return f"{value:.3g} {unit}"
        value /= 1024
    return f"{value:.3g} PiB"


def memory(nbytes: float, what: str, hint: str = "") -> None:
    """Refuse, before allocating, what would not fit in this machine's memory (`available_memory`).

    The message names ``what``, the size asked, the memory there is and ``hint`` (what to change).

    Raises:
        ParameterError: ``nbytes`` is not finite or exceeds the available memory.
    """
    free = available_memory()
    if not (np.isfinite(float(nbytes)) and nbytes <= free):
        more = f"; {hint}" if hint else ""
        raise ParameterError(
            f"{what} would need {size_text(nbytes)} of memory, more than this machine has free ({size_text(free)}){more}"
        )
