"""Command-line pieces for arms: ``pidrobust robots`` and the arm options of ``pidrobust simulate``
(``--lock``, ``--lock-fingers``, ``--trajectory``, ``--reference``, ``--auto-gains``).

:func:`register` adds the ``robots`` command and the options; ``cli.cmd_simulate`` turns them
into a scenario spec (:func:`pidrobust.io.scenario_spec.build_scenario`, with :func:`parse_locks`)
and prints :func:`report_lines` after the metrics.
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

import numpy as np

from pidrobust.exceptions import ParameterError

if TYPE_CHECKING:
    from pidrobust.control.design import RobustPIDDesign
    from pidrobust.sim.result import Result


# ---------------------------------------------------------------------------------- simulate
def add_simulate_options(p: argparse.ArgumentParser) -> None:
    """The arm options of ``pidrobust simulate``."""
    p.add_argument(
        "--lock",
        action="append",
        default=None,
        metavar="JOINT=VALUE,...",
        help="lock joints at values [rad or m] (Pinocchio reduced model); repeatable",
    )
    p.add_argument(
        "--lock-fingers", action="store_true", help="lock finger / gripper joints at their home (Panda's fingers)"
    )
    p.add_argument(
        "--trajectory", default=None, metavar="FILE.csv", help="reference from a CSV of t, q1..qn (cubic spline)"
    )
    p.add_argument(
        "--reference",
        choices=("sines", "quintic"),
        default=None,
        help="default reference shape for arms (sines; the paper arm uses its Eq. 9 unless given)",
    )
    p.add_argument(
        "--auto-gains",
        action="store_true",
        help="design robust-pid gains from the arm's M(q) for the control period (default on arms other "
        "than 'paper' unless --gamma and --m-hat are both given)",
    )


def report_lines(result: Result, design: RobustPIDDesign | None = None) -> list[str]:
    """Text lines printed after ``pidrobust simulate``'s metrics table: the design table (when
    gains were designed) and how often the torque limit was hit (when one was applied)."""
    lines = [design.table()] if design is not None else []
    m = result.metrics()
    names = list(result.joint_names)
    if np.all(np.isfinite(result.torque_limit)):
        j = int(np.argmax(m.saturated_fraction))
        lines.append(
            f"torque limit {np.round(result.torque_limit, 4).tolist()} N m: saturated on "
            f"{m.saturated_fraction[j]:.1%} of the samples at worst ({names[j]})"
        )
    return lines


# ---------------------------------------------------------------------------------- robots
def check_arm(name: str, duration: float = 0.5, dt: float = 5e-4) -> dict:
    """Load ``name`` (fingers locked when it has them), design robust-pid gains along its default
    reference and simulate ``duration`` [s]; returns ``{"name", "nv", "max_error", "ok"}``.

    A short smoke run: the proof that the arm loads, designs and tracks, not a benchmark.
    """
    from pidrobust.control.design import design_robust_pid
    from pidrobust.model.loader import load_robot
    from pidrobust.model.trajectory import default_reference
    from pidrobust.sim.simulate import Scenario, simulate

    try:
        robot = load_robot(name, lock_fingers=True)
    except ParameterError:  # no finger or gripper joint
        robot = load_robot(name)
    trajectory = default_reference(robot, duration)
    design = design_robust_pid(robot, dt, trajectory=trajectory, duration=duration)
    result = simulate(Scenario(robot, design.controller(), trajectory, duration=duration, dt=dt, log_every=10))
    err = float(np.abs(result.error).max())
    return {"name": name, "nv": robot.nv, "max_error": err, "ok": bool(np.isfinite(err) and err < 0.05)}


def cmd_robots(args: argparse.Namespace) -> int:
    """List the bundled and example-robot-data arms that ``pidrobust simulate --robot`` takes."""
    from pidrobust.model.arms import list_arms

    arms = list_arms()
    checks = {a.name: check_arm(a.name) for a in arms} if args.check else {}
    if args.json:
        out = [{**a.to_dict(), **({"check": checks[a.name]} if checks else {})} for a in arms]
        print(json.dumps(out))
        return 0 if all(c["ok"] for c in checks.values()) else 1
    rows = [
        ("robot", "source", "nq", "nv", "dof", "locked", "serial", "effort", "flange", *(("check",) if checks else ()))
    ]
    for a in arms:
        row = (
            a.name,
            a.source,
            str(a.nq),
            str(a.nv),
            str(a.dof),
            str(a.dof_locked),
            "yes" if a.serial else "no",
            "yes" if a.effort_limits else "no",
            a.flange,
        )
        if checks:
            c = checks[a.name]
            row = (*row, f"{'ok' if c['ok'] else 'FAIL'} {c['max_error']:.1e} rad")
        rows.append(row)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    print(
        "\ndof: joints simulated by `pidrobust simulate --robot NAME` (continuous joints become unbounded "
        "revolute ones); locked: with --lock-fingers. Notes:"
    )
    for a in arms:
        if a.note:
            print(f"  {a.name}: {a.note}")
    print("A URDF file works too: pidrobust simulate --robot path/to/arm.urdf")
    return 0 if all(c["ok"] for c in checks.values()) else 1


def register(sub) -> None:
    """Add ``pidrobust robots`` and the arm options of ``pidrobust simulate``."""
    p = sub.add_parser("robots", help="list the arms that can be simulated (bundled and example-robot-data)")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.add_argument("--check", action="store_true", help="also load, design and simulate each arm for 0.5 s")
    p.set_defaults(func=cmd_robots)
    simulate = sub.choices.get("simulate")
    if simulate is not None:
        add_simulate_options(simulate)
