"""What a scenario says it does but will not: settings that resolve to nothing on some joints
(this module was `pidrobust.sim.warnings`, a name that shadowed the standard module).

Each warning is one line naming the joints and what to use instead; `scenario_warnings` is
what `Result` carries (``Result.warnings``) and what the command line
prints on stderr (and ``--json`` lists under ``"warnings"``). `run_warnings` adds what a reference
read from a file does beyond the joint limits: what ``pidrobust simulate`` warns with before a run,
and ``pidrobust export`` with its gains.
"""

from __future__ import annotations

import numpy as np

from pidrobust._checks import joint_vector
from pidrobust.plant.disturbance import NoDisturbance
from pidrobust.plant.friction import NoFriction

__all__ = ["run_warnings", "scenario_warnings"]


def run_warnings(s, trajectory_file: str | None = None) -> tuple[str, ...]:
    """`scenario_warnings` of ``s``, then, when its reference was read from ``trajectory_file``,
    each place it leaves the plant's joint limits (`pidrobust.model.trajectory.check_limits`),
    as ``"<file>: <problem>"``."""
    from pidrobust.model.trajectory import check_limits

    out = scenario_warnings(s)
    if trajectory_file is not None:
        problems = check_limits(s.plant, s.trajectory, s.duration).problems()
        out += tuple(f"{trajectory_file}: {problem}" for problem in problems)
    return out


def _joints(names, mask) -> str:
    return ", ".join(n for n, m in zip(names, mask, strict=True) if m)


def scenario_warnings(s, names: tuple[str, ...] | None = None) -> tuple[str, ...]:
    """One line per setting of the scenario ``s`` that silently does nothing on some joints
    (``names``: the plant's joint names, read from it when None):

    - a friction model (not "none") with neither a friction level nor damping on a joint (e.g.
      ``static`` read from a URDF without ``<dynamics friction damping>``);
    - a disturbance (not "none") whose bound is zero on a joint.
    """
    names = tuple(s.plant.joint_names) if names is None else names
    nv = len(names)
    out = []
    friction = s.friction
    if not isinstance(friction, NoFriction) and type(friction).__name__ != "Friction":
        level = joint_vector(friction.level(), nv)
        damping = joint_vector(friction.damping(), nv)
        idle = (level == 0) & (damping == 0)
        if idle.any():
            every = "every joint" if idle.all() else f"joints {_joints(names, idle)}"
            out.append(
                f"friction {friction.name!r} is zero on {every} of {s.plant.name!r} (its URDF gives no "
                "<dynamics friction damping> there, or the values are 0), so those joints run without friction; "
                "use friction 'typical' (2 % Coulomb, 1 % viscous of each joint's effort limit) or explicit values, "
                "e.g. 'static:coulomb=1,viscous=0.5'"
            )
    disturbance = s.disturbance
    if not isinstance(disturbance, NoDisturbance) and type(disturbance).__name__ != "Disturbance":
        bound = joint_vector(disturbance.bound(), nv)
        if np.any(bound == 0):
            every = "every joint" if np.all(bound == 0) else f"joints {_joints(names, bound == 0)}"
            out.append(
                f"disturbance {disturbance.name!r} is zero on {every}: those joints feel no disturbance; give a "
                "non-zero value per joint, e.g. 'constant:-10,20'"
            )
    return tuple(out)
