"""``pidrobust excite``: an excitation trajectory for identification (`pidrobust.identify.excitation`),
written as a ``--trajectory`` CSV of t, q, v, a at the control rate; prints its base regressor's
condition number beside the default reference's, the least excited parameters and the limits that bind.
"""

from __future__ import annotations

import argparse
import json

from pidrobust.cli.common import add_armature_option, add_lock_options, add_output, count, positive_float, seed

__all__ = ["register"]


def cmd_excite(args: argparse.Namespace) -> int:
    """Design the excitation, write the CSV, print what it achieves."""
    from pidrobust.identify.excitation import design_excitation
    from pidrobust.io.spec_text import parse_locks
    from pidrobust.model.loader import load_robot
    from pidrobust.model.trajectory import save_trajectory_csv

    robot = load_robot(
        args.robot,
        lock=parse_locks(args.lock) or None,
        lock_fingers=args.lock_fingers,
        armature=args.armature,
        model=args.model,
    )
    joints = [j.strip() for j in args.joints.split(",") if j.strip()] if args.joints else None
    ex = design_excitation(
        robot,
        duration=args.duration,
        harmonics=args.harmonics,
        period=args.period,
        joints=joints,
        seed=args.seed,
        control_period=args.control_period,
        time_limit=args.time_limit,
        starts=args.starts,
        iterations=args.iterations,
    )
    path = save_trajectory_csv(args.out, ex.times, ex.q, robot.joint_names, ex.v, ex.a)
    summary = {
        "robot": robot.name,
        "out": str(path),
        "duration": float(ex.times[-1]),
        "samples": len(ex.times),
        "condition_number": ex.condition,
        "default_reference_condition_number": ex.reference_condition,
        "least_excited": [{"parameter": name, "standard_error": se} for name, se in ex.worst],
        "binding_limits": list(ex.binding),
        "seconds": ex.elapsed,
        "starts": ex.starts,
        "stopped_by_time": ex.stopped_by_time,
        "trajectory": ex.trajectory.describe(),
    }
    if args.json:
        print(json.dumps(summary))
        return 0
    print(
        f"{robot.name}: excitation of {summary['duration']:g} s ({ex.trajectory.cycles} x {ex.trajectory.period:g} s "
        f"period, {ex.trajectory.a.shape[0]} harmonics), {ex.starts} starts in {ex.elapsed:.1f} s"
    )
    print(
        f"base regressor condition number {ex.condition:.4g} (default reference of the same duration: "
        f"{ex.reference_condition:.4g}, {ex.reference_condition / ex.condition:.3g}x higher)"
    )
    print("least excited base parameters (standard error per 1 N m of torque noise):")
    for name, se in ex.worst:
        print(f"  {se:.3g}  {name}")
    if ex.stopped_by_time:
        print(f"the time limit ({args.time_limit:g} s) stopped the optimiser: the same seed may give another result")
    print("limits that bind: " + ("; ".join(ex.binding) if ex.binding else "none"))
    print(f"wrote {path} ({len(ex.times)} samples of t, q, v, a; use it as --trajectory)")
    return 0


def register(sub) -> None:
    """Add ``pidrobust excite`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("excite", help="design an excitation trajectory for identification (a --trajectory CSV)")
    p.add_argument("--robot", required=True, help="a registry or example-robot-data name or a URDF path")
    p.add_argument("--duration", type=positive_float, default=20.0, help="the whole motion, rest to rest [s]")
    p.add_argument("--harmonics", type=count(50, 2), default=5, help="Fourier harmonics per joint")
    p.add_argument(
        "--period",
        type=positive_float,
        default=None,
        help="period of the Fourier series [s] (default: one period filling the motion between the rests)",
    )
    p.add_argument("--joints", default=None, metavar="J1,J2,...", help="joints to move (default all; others hold home)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the optimiser's random starts, in [0, 2**64)")
    p.add_argument("--starts", type=count(100), default=4, help="optimiser starts")
    p.add_argument("--iterations", type=count(10**5), default=200, help="optimiser iterations per start at most")
    p.add_argument(
        "--time-limit", type=positive_float, default=60.0, help="wall time after which the best so far is kept [s]"
    )
    p.add_argument("--control-period", type=positive_float, default=1e-3, help="spacing of the file's samples [s]")
    add_lock_options(p)
    add_armature_option(p)
    add_output(p, "--out", example="excitation.csv", default="excitation.csv", help="the trajectory CSV to write")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_excite)
