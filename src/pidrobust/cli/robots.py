"""``pidrobust robots``: the bundled and example-robot-data arms that ``simulate --robot`` takes;
with ``--check`` each is loaded, given designed gains and simulated for a short smoke run."""

from __future__ import annotations

import argparse
import json

import numpy as np

from pidrobust.cli.common import Progress, format_table, terminal_width
from pidrobust.exceptions import ParameterError

__all__ = ["check_arm", "register"]


#: The payload ``robots --check`` puts at each arm's flange [kg] (``--payload flange:0.1``).
CHECK_PAYLOAD_KG = 0.1


def check_arm(name: str, duration: float = 0.5, dt: float = 5e-4, payload: float = CHECK_PAYLOAD_KG) -> dict:
    """Load ``name`` (fingers locked when it has them), design robust-pid gains along its default
    reference, put ``payload`` [kg] at its flange the way ``--payload flange:KG`` does, and simulate
    ``duration`` [s] at step ``dt`` [s]; returns ``{"name", "nv", "payload_kg", "max_error" [rad], "ok"}``.

    A short smoke run: the proof that the arm loads, takes a flange payload, designs and tracks,
    not a benchmark.
    """
    from pidrobust.control.design import design_robust_pid
    from pidrobust.io.spec_text import apply_payload
    from pidrobust.model.loader import load_robot
    from pidrobust.model.trajectory import default_reference
    from pidrobust.sim.simulate import Scenario, simulate

    try:
        robot = load_robot(name, lock_fingers=True)
    except ParameterError:  # no finger or gripper joint
        robot = load_robot(name)
    trajectory = default_reference(robot, duration)
    design = design_robust_pid(robot, dt, trajectory=trajectory, duration=duration)
    plant = apply_payload(robot, f"flange:{payload!r}") if payload else robot
    result = simulate(Scenario(plant, design.controller(), trajectory, duration=duration, dt=dt, log_every=10))
    err = float(np.abs(result.error).max())
    return {
        "name": name,
        "nv": robot.nv,
        "payload_kg": float(payload),
        "max_error": err,
        "ok": bool(np.isfinite(err) and err < 0.05),
    }


def cmd_robots(args: argparse.Namespace) -> int:
    """List the bundled and example-robot-data arms that ``pidrobust simulate --robot`` takes."""
    from pidrobust.model.arms import list_arms

    arms = list_arms()
    checks = {}
    if args.check:
        with Progress() as progress:  # a bar on a terminal, silent otherwise
            for i, a in enumerate(arms):
                progress(i, len(arms), f"checking {a.name}")
                checks[a.name] = check_arm(a.name)
            progress(len(arms), len(arms), "checked")
    if args.json:
        out = [{**a.to_dict(), **({"check": checks[a.name]} if checks else {})} for a in arms]
        print(json.dumps(out))
        return 0 if all(c["ok"] for c in checks.values()) else 1
    rows = [
        (
            "robot",
            "source",
            "nq",
            "nv",
            "dof",
            "locked",
            "serial",
            "effort",
            "rotor",
            "flange",
            *(("check",) if checks else ()),
        )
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
            f"{a.armature:g}" if a.armature > 0 else "no",
            a.flange,
        )
        if checks:
            c = checks[a.name]
            row = (*row, f"{'ok' if c['ok'] else 'FAIL'} {c['max_error']:.1e} rad")
        rows.append(row)
    print(format_table(rows, align="l", width=terminal_width()))
    print(
        "\ndof: joints simulated by `pidrobust simulate --robot NAME` (continuous joints become unbounded "
        "revolute ones); locked: with --lock-fingers; rotor: the largest rotor inertia reflected at a joint "
        "[kg m^2] the arm carries (SRDF rotor data), 'no' for link inertia only (add --armature). Notes:"
    )
    for a in arms:
        if a.note:
            print(f"  {a.name}: {a.note}")
    print("A URDF file works too: pidrobust simulate --robot path/to/arm.urdf")
    return 0 if all(c["ok"] for c in checks.values()) else 1


def register(sub) -> None:
    """Add ``pidrobust robots`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("robots", help="list the arms that can be simulated (bundled and example-robot-data)")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.add_argument(
        "--check",
        action="store_true",
        help=f"also load each arm, put {CHECK_PAYLOAD_KG:g} kg at its flange, design and simulate 0.5 s",
    )
    p.set_defaults(func=cmd_robots)
