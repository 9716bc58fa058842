"""Input validation shared by the models: per-joint parameters, finiteness, signs."""

from __future__ import annotations

import numpy as np

from pidrobust.exceptions import DimensionError, ParameterError


def per_joint(value, name: str, *, nonnegative: bool = False, positive: bool = False) -> np.ndarray:
    """A per-joint parameter as a float array: a scalar or shape (nv,) (or (batch, nv)).

    Raises:
        ParameterError: a non-finite, negative (``nonnegative``) or non-positive (``positive``) entry.
        DimensionError: more than two dimensions.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if arr.ndim > 2:
        raise DimensionError(f"{name} must be a scalar, shape (nv,) or (batch, nv), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0):
        raise ParameterError(f"{name} must be > 0, got {arr.tolist()}")
    if nonnegative and np.any(arr < 0):
        raise ParameterError(f"{name} must be >= 0, got {arr.tolist()}")
    return arr


def scalar(value, name: str, **checks) -> float:
    """A single-number parameter as a float, with the checks of :func:`per_joint`.

    Raises:
        ParameterError: as :func:`per_joint`; DimensionError: more than one number.
    """
    arr = per_joint(value, name, **checks)
    if arr.size != 1:
        raise DimensionError(f"{name} must be a single number, got shape {arr.shape}")
    return float(arr.reshape(-1)[0])


def check_joint_count(arr: np.ndarray, nv: int, name: str) -> None:
    """Check that a per-joint parameter broadcasts to nv joints (scalar, (nv,) or (batch, nv))."""
    if arr.ndim >= 1 and arr.shape[-1] not in (1, nv):
        raise DimensionError(f"{name} has {arr.shape[-1]} entries per row, the robot has nv = {nv} joints")


def as_list(arr) -> float | list:
    """A JSON-friendly version of a parameter (float or nested list)."""
    arr = np.asarray(arr)
    return float(arr) if arr.ndim == 0 else arr.tolist()
