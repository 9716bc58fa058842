"""Torque limits: the one home of the setting's grammar and of what it resolves to.

A torque-limit setting is None (no limit), ``"urdf"`` (the plant's URDF effort limits) or one /
nv values > 0 [N m]. `torque_limit_setting` checks a setting where it enters (a spec, a
CLI option); `parse_torque_limit` resolves it for a plant to per-joint limits (the
simulator, the design, the analyses and the gain files all ask here).
"""

from __future__ import annotations

import numpy as np

from pidrobust._checks import not_numbers, per_joint
from pidrobust.exceptions import DimensionError, ParameterError

__all__ = ["design_torque_limit", "parse_torque_limit", "torque_limit_setting"]


def torque_limit_setting(value, what: str = "torque_limit"):
    """A checked setting: None (also the text ``"none"``), ``"urdf"``, or positive finite limits [N m]
    (a float, or an array per joint). Raises ParameterError naming ``what`` and the valid forms."""
    if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
        return None
    if isinstance(value, str):
        if value.strip().lower() != "urdf":
            raise ParameterError(f"{what} must be 'urdf', 'none' or numbers [N m], got {value!r}")
        return "urdf"
    arr = per_joint(value, f"{what} [N m]", positive=True)
    if arr.ndim > 1:
        raise ParameterError(f"{what} must be a number or a flat list, one per joint, got {value!r}")
    return float(arr) if arr.ndim == 0 else arr


def parse_torque_limit(
    value, nv: int, effort_limit, *, robot_name: str = "the robot", no_effort_limit_is_unlimited: bool = False
) -> np.ndarray | None:
    """A torque-limit setting as per-joint limits [N m], shape (nv,), or None for no limit.

    Args:
        value: None, ``"urdf"`` (the URDF effort limits ``effort_limit``) or one / nv values > 0.
        no_effort_limit_is_unlimited: with ``"urdf"``, a joint without a positive effort limit is
            unlimited (inf) instead of an error.
    """
    if value is None:
        return None
    if isinstance(value, str):
        if value != "urdf":
            raise ParameterError(f"torque_limit must be None, 'urdf' or per-joint values [N m], got {value!r}")
        limit = np.asarray(effort_limit, dtype=float)
        if not np.all(limit > 0):
            if no_effort_limit_is_unlimited:
                return np.where(limit > 0, limit, np.inf)
            missing = np.flatnonzero(~(limit > 0)).tolist()
            raise ParameterError(
                f"torque_limit 'urdf': the URDF of {robot_name!r} gives no positive effort limit for joints "
                f"{missing} (0-based; effort limits {limit.tolist()} N m): give torque_limit values [N m] (one, or "
                "one per joint) or none"
            )
        return limit.copy()
    try:  # numbers > 0, never bools or text; inf: that joint unlimited (what "urdf" gives a joint without a limit)
        limit = None if not_numbers(value) else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        limit = None
    if limit is None:
        raise ParameterError(f"torque_limit must be None, 'urdf' or per-joint values [N m], got {value!r:.80}")
    if limit.ndim > 1 or limit.size not in (1, nv):
        raise DimensionError(f"torque_limit must be one value or nv = {nv} values [N m], got shape {limit.shape}")
    limit = np.broadcast_to(limit, (nv,)).copy()
    if not np.all(limit > 0):
        raise ParameterError(f"torque_limit must be > 0 [N m] (inf: that joint unlimited), got {limit.tolist()}")
    return limit


def design_torque_limit(value, robot) -> np.ndarray | None:
    """The limits [N m] a design checks the reference against, shape (nv,), or None: no limit, or
    a setting the scenario's own checks will refuse (the design does not raise for it)."""
    if value is None:
        return None
    try:
        limit = parse_torque_limit(value, robot.nv, robot.effort_limit, robot_name=robot.name)
    except (ParameterError, DimensionError):
        return None
    return limit if np.all(np.isfinite(limit)) else None
