"""``pidrobust export``: designed gains out of pidrobust, for a robot controller or as data.

``--format ros2-control`` writes a parameter file for ros2_controllers' ``pid_controller`` of
one ROS 2 release (``--ros-distro``); ``json`` / ``yaml`` the whole design with units. The gains
are those ``pidrobust simulate`` would use with the same options
(`pidrobust.io.gain_files.export_from_spec`), at the control period ``--control-period``
(default 1 ms, a 1 kHz controller manager). Finger / gripper joints are left out unless
``--include-fingers``. The scenario runs with the exported controller (``simulate --controller
ros2-pid``) and with the full law, and both max |e| per joint are printed and written.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from pidrobust.cli.common import (
    STDOUT,
    Outputs,
    add_output,
    format_table,
    positive_float,
    torque_limit,
)
from pidrobust.cli.simulate import GAIN_OPTIONS, add_arm_options, add_gain_options, refuse_foreign_gains

__all__ = ["default_out", "gain_table", "register"]

#: CHOICE: the control period exported for when none is given [s] (ros2_control's usual 1 kHz).
DEFAULT_PERIOD = 1e-3


def default_out(robot: str, fmt: str) -> Path:
    """``<robot>-<format><suffix>`` in the working directory (a URDF path gives its stem)."""
    from pidrobust.io.gain_files import FORMATS

    stem = Path(robot).stem if robot.lower().endswith(".urdf") else robot
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem) or "robot"
    return Path(f"{stem}-{fmt}{FORMATS[fmt]}")


def gain_table(export) -> str:
    """The exported per-joint gains as a text table: p, i, d, the clamp and the simulated max |e|
    as exported and with the full law, each in its joint's unit (revolute: N m/rad, N m/(rad s),
    N m s/rad, N m, rad; prismatic: N/m, N/(m s), N s/m, N, m)."""
    humble = export.distro == "humble"
    rows = [
        (
            "joint",
            "p",
            "i",
            "d",
            "clamp" + (" (hardware)" if humble else ""),
            f"max|e| as exported ({export.distro})",
            f"max|e| full {export.controller}",
        )
    ]
    for j, name in enumerate(export.joint_names):
        u = {key: export.unit(key, j) for key in ("p", "i", "d", "effort_limit", "max_abs_error")}.get
        limit = None if export.effort_limit is None else export.effort_limit[j]
        clamp = "none" if limit is None or not np.isfinite(limit) else f"{limit:.4g} {u('effort_limit')}"
        errors = [
            "-" if x is None else ("diverged" if not np.isfinite(x[j]) else f"{x[j]:.3g} {u('max_abs_error')}")
            for x in (export.as_exported, export.full_law)
        ]
        rows.append(
            (
                name,
                f"{export.p[j]:.6g} {u('p')}",
                f"{export.i[j]:.6g} {u('i')}",
                f"{export.d[j]:.6g} {u('d')}",
                clamp,
                *errors,
            )
        )
    return format_table(rows, align="lr")


def cmd_export(args: argparse.Namespace) -> int:
    """Design (or take) the gains, write them in the requested format, say what was left out."""
    from pidrobust.io.spec_text import parse_locks

    gains = {key: getattr(args, key) for key in GAIN_OPTIONS if getattr(args, key) is not None}
    refuse_foreign_gains(args.controller, gains)
    spec = {
        "robot": args.robot,
        "controller": args.controller,
        "lock": parse_locks(args.lock) or None,
        "lock_fingers": args.lock_fingers and not args.include_fingers,
        "model": args.model,
        "trajectory": args.trajectory,
        "reference": args.reference,
        "auto_gains": args.auto_gains,
        "duration": args.duration,
        "dt": args.control_period,
        "delay": args.delay,
        "torque_limit": args.torque_limit,
        "tolerance": args.tolerance,
        "confidence": args.confidence,
        **gains,
    }
    if args.out is not None:  # checked and locked by `main`
        return _export(args, spec, args.out)
    from pidrobust._files import check_output, lock_path, output_lock

    out = default_out(args.robot, args.format)  # checked and locked as --out is, before the design and the runs
    check_output(out, option="the export's file (default of --out)", example=str(out))
    with output_lock(lock_path(out)):
        return _export(args, spec, out)


def _export(args: argparse.Namespace, spec: dict, out) -> int:
    """Design (or take) the gains of ``spec``, write them to ``out`` (or stdout for ``-``), print what was left out."""
    from pidrobust.io.gain_files import export_from_spec, render, write_gains

    export = export_from_spec(
        spec,
        distro=args.ros_distro,
        antiwindup_strategy=args.antiwindup_strategy,
        include_fingers=args.include_fingers,
        simulate=not args.no_simulate,
    )
    options = {"controller_name": args.controller_name}
    if args.out == STDOUT:
        for line in _warning_lines(export):
            print(f"pidrobust export: {line}", file=sys.stderr)
        sys.stdout.write(render(export, args.format, **options))
        for line in export.notes():
            print(f"pidrobust export: {line}", file=sys.stderr)
        return 0
    outputs = Outputs()  # the file first; the table is printed even when it cannot be written
    path = outputs.write(write_gains, export, out, args.format, **options)
    for line in _warning_lines(export):
        print(line)
    if path is not None:
        print(
            f"wrote {path}: {export.controller} gains for {export.robot} ({', '.join(export.joint_names)}), "
            f"pid_controller of ROS 2 {export.distro}"
        )
    print(gain_table(export))
    for line in export.notes():
        print(line)
    outputs.done()
    return 0


def _warning_lines(export) -> list[str]:
    """The export's warnings as ``pidrobust simulate`` prints them: the design's ``FLAG`` lines as
    they are, the others after ``WARNING``."""
    return [line if line in export.flags else f"WARNING {line}" for line in export.warnings()]


def _add_release_options(p) -> None:
    """``--ros-distro`` and ``--antiwindup-strategy``: the pid_controller release the file is for."""
    from pidrobust.control.laws import ANTIWINDUP_STRATEGIES, ROS_DISTROS

    p.add_argument(
        "--ros-distro",
        default="jazzy",
        choices=ROS_DISTROS,
        help="the ROS 2 release whose pid_controller parameters and semantics to write and simulate "
        "(rolling: upstream master)",
    )
    p.add_argument(
        "--antiwindup-strategy",
        default=None,
        choices=sorted({s for v in ANTIWINDUP_STRATEGIES.values() for s in v}),
        help="pid_controller's anti-windup strategy (jazzy and later; default conditional_integration; "
        "legacy: jazzy only)",
    )


def register(sub) -> None:
    """Add ``pidrobust export`` to the sub-command parsers ``sub``."""
    from pidrobust.control.laws import CONTROLLERS
    from pidrobust.io.gain_files import FORMATS

    p = sub.add_parser(
        "export",
        help="write designed gains for ros2_control's pid_controller, or as JSON / YAML",
        description="Write the gains that `pidrobust simulate` would use (designed for the control period on "
        "arms other than the paper's) as a ros2_controllers pid_controller parameter file or as JSON / YAML.",
    )
    p.add_argument("--robot", default="paper", help="'paper', an example-robot-data name or a URDF path")
    p.add_argument("--controller", default="robust-pid", choices=CONTROLLERS, help="control law whose gains to export")
    p.add_argument("--format", default="ros2-control", choices=tuple(FORMATS), help="the file format")
    add_output(
        p,
        "--out",
        example="arm-ros2-control.yaml",
        stdout=True,
        default=None,
        help="the file to write ('-': standard output; default ROBOT-FORMAT.yaml)",
    )
    p.add_argument(
        "--control-period",
        type=positive_float,
        default=DEFAULT_PERIOD,
        help=f"the robot controller's period [s] the gains are designed for (default {DEFAULT_PERIOD:g})",
    )
    p.add_argument("--delay", action="store_true", help="design for a one-period torque delay")
    p.add_argument(
        "--duration", type=positive_float, default=None, help="length of the reference the design holds along [s]"
    )
    p.add_argument(
        "--torque-limit",
        type=torque_limit,
        default="urdf",
        help="output clamp: 'urdf' (effort limits, default; unlimited where none), 'none' or values [N m]",
    )
    _add_release_options(p)
    p.add_argument(
        "--include-fingers",
        action="store_true",
        help="export finger / gripper joints too (left out by default: they belong to a gripper controller)",
    )
    p.add_argument(
        "--no-simulate",
        action="store_true",
        help="do not run the scenario with the exported controller and with the full law",
    )
    p.add_argument("--controller-name", default="pid_controller", help="the controller's name in the file")
    add_gain_options(p)
    add_arm_options(p)
    p.set_defaults(func=cmd_export)
