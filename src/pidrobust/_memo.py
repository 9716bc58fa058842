"""The per-call memo: values worked out at most once during one call (a batch's setup, a study's
descriptions), in a dict the caller makes for that call and drops after it.

A batch's scenarios share plant and reference objects; nothing changes them while the call runs,
so their fingerprints, reference keys and descriptions are keyed by ``id`` in the call's memo. It
is no cache: it holds nothing between calls (the caches of model-derived values that do are one
object, `pidrobust.dynamics.stability.CACHE`).
"""

from __future__ import annotations

__all__ = ["fingerprint", "kinematic_fingerprint", "once"]

_MISSING = object()


def once(memo: dict | None, key, compute):
    """``compute()``, at most once per ``key`` in ``memo``: a dict that lives for one call only
    (a batch's scenarios share plant and reference objects, keyed by their ids; nothing changes
    them during the call). ``memo`` None: computed every time."""
    if memo is None:
        return compute()
    value = memo.get(key, _MISSING)
    if value is _MISSING:
        value = memo[key] = compute()
    return value


def fingerprint(robot, memo: dict | None = None) -> str:
    """``robot.fingerprint()`` (`pidrobust.model.robot.Robot.fingerprints`, its content), once per
    object in a call's ``memo`` (`once`)."""
    return once(memo, ("fingerprints", id(robot)), robot.fingerprints)[0]


def kinematic_fingerprint(robot, memo: dict | None = None) -> str:
    """``robot.kinematic_fingerprint()`` (its kinematics alone), once per object in ``memo``."""
    return once(memo, ("fingerprints", id(robot)), robot.fingerprints)[1]
