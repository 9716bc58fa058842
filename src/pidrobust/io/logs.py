"""STAND-IN for the identify-readers branch's log readers (issue 34): the interface
``read_log(path, *, robot=None, columns=None, drive_gains=None) -> JointLog`` that the
identification codes against. It reads ``.npz`` files with ``t``, ``q``, ``dq`` or ``v`` and
``tau`` only; on merge, take the identify-readers version of this file.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pidrobust.exceptions import ParameterError

__all__ = ["JointLog", "read_log"]


@dataclass(frozen=True)
class JointLog:
    """A joint log: ``t`` (N,) [s], ``q`` (N, nv) [rad], ``v`` (N, nv) [rad/s] or None, ``tau``
    (N, nv) [N m], the joint names, where it came from and its SHA-256, notes on how it was read."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray | None
    tau: np.ndarray
    joint_names: tuple[str, ...]
    source: str = ""
    sha256: str = ""
    notes: tuple[str, ...] = ()


def read_log(path, *, robot=None, columns=None, drive_gains=None) -> JointLog:
    """The log in ``path`` (stand-in: ``.npz`` with t, q, dq | v, tau)."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read log {str(path)!r}: {exc}") from None
    v = data["dq"] if "dq" in data else (data["v"] if "v" in data else None)
    names = tuple(robot.joint_names) if robot is not None else tuple(f"j{i + 1}" for i in range(data["q"].shape[1]))
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return JointLog(
        np.asarray(data["t"], float),
        np.asarray(data["q"], float),
        v,
        np.asarray(data["tau"], float),
        names,
        str(path),
        digest,
    )
