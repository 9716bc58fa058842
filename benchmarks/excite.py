"""``pidrobust excite`` at its defaults (20 s, 5 harmonics, 4 starts, 60 s time limit) on UR5 and
Panda (fingers locked): wall and CPU time, the base regressor's condition number against the default
reference's of the same duration, and whether the file's motion is inside every limit.

Run: ``python benchmarks/excite.py [--json]`` (about two minutes). Issue 35's criterion: ratio >= 10,
wall time <= 60 s each.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pinocchio as pin

import pidrobust
from pidrobust.identify.excitation import design_excitation
from pidrobust.model.trajectory import acceleration_limits, velocity_limits


def inside_limits(robot, ex) -> bool:
    """Positions, velocities, accelerations and RNEA torque of every returned sample within the URDF limits."""
    model, data = robot.model, robot.model.createData()
    tau = np.stack([pin.rnea(model, data, q, v, a) for q, v, a in zip(ex.q, ex.v, ex.a, strict=True)])
    return bool(
        np.all(ex.q >= robot.lower_position_limit)
        and np.all(ex.q <= robot.upper_position_limit)
        and np.all(np.abs(ex.v) <= velocity_limits(robot))
        and np.all(np.abs(ex.a) <= acceleration_limits(robot))
        and np.all(np.abs(tau) <= robot.effort_limit)
    )


def measure(name: str, lock_fingers: bool, seed: int) -> dict:
    robot = pidrobust.load_robot(name, lock_fingers=lock_fingers)
    wall, cpu = time.perf_counter(), time.process_time()
    ex = design_excitation(robot, seed=seed)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {
        "robot": name + (" (fingers locked)" if lock_fingers else ""),
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "condition": round(ex.condition, 1),
        "default_reference_condition": round(ex.reference_condition, 1),
        "ratio": round(ex.reference_condition / ex.condition, 2),
        "inside_limits": inside_limits(robot, ex),
        "stopped_by_time": ex.stopped_by_time,
        "binding": list(ex.binding),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = [measure("ur5", False, args.seed), measure("panda", True, args.seed)]
    if args.json:
        print(json.dumps(rows))
        return
    for row in rows:
        print(
            f"{row['robot']}: cond {row['condition']:g} vs default reference {row['default_reference_condition']:g} "
            f"({row['ratio']:g}x), {row['wall_s']:g} s wall ({row['cpu_s']:g} s CPU), inside limits: "
            f"{row['inside_limits']}, cut by the time limit: {row['stopped_by_time']}"
        )


if __name__ == "__main__":
    main()
