"""``pidrobust identify LOG... --robot SRC``: identify a real arm's friction, armature, payload and
inertial parameters from its logs (`pidrobust.identify`); ``--out DIR`` writes model.toml (load it
with ``--model DIR/model.toml`` on every command), robot.urdf and report.html. ``--refine
closed-loop --spec RUN.toml`` refines the fit of a log recorded in closed loop by the output error
of the simulated loop (`pidrobust.identify.closed_loop`)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from pidrobust.cli.common import (
    Progress,
    add_output,
    count,
    format_table,
    joint_numbers,
    nonnegative_float,
    positive_float,
    terminal_width,
)

__all__ = ["register"]


def cmd_identify(args: argparse.Namespace) -> int:
    """Fit, print the per-joint table (or one JSON object), write the folder."""
    from pidrobust.identify import identify
    from pidrobust.model.loader import load_robot

    robot = load_robot(args.robot, lock=_locks(args.lock), lock_fingers=args.lock_fingers, model=args.model)
    with Progress() as progress:
        ident = identify(
            args.logs,
            robot,
            friction=args.friction,
            armature=args.armature,
            payload=args.payload,
            validate=args.validate or (),
            constrained=not args.unconstrained,
            weighted=not args.unweighted,
            regularization=args.regularization,
            dead_band=args.dead_band,
            cutoff=args.cutoff,
            rate=args.rate,
            decimate=args.decimate,
            columns=args.columns,
            drive_gains=args.drive_gains,
            progress=lambda done, total: progress(done, total, "regressor"),
            refine=args.refine,
            spec=args.spec,
            refine_iterations=args.refine_iterations,
        )
    if args.out is not None:
        _write(ident, args.out)
    if args.json:
        print(json.dumps({**ident.to_dict(), "out": args.out}))
    else:
        print(_table(ident))
        if args.out is not None:
            print(f"model: {args.out}/model.toml (--model), report: {args.out}/report.html")
    return 0


def _locks(texts):
    if not texts:
        return None
    from pidrobust.io.spec_text import parse_locks

    return parse_locks(texts)


def _write(ident, out: str) -> None:
    """model.toml, robot.urdf, report.html + PNGs and identification.json into ``out``, atomically
    (the command's ``--out`` lock is held by ``main``)."""
    from pidrobust._files import write_folder
    from pidrobust.identify.model_file import identified_urdf, model_toml
    from pidrobust.identify.report import write_report

    def fill(tmp):
        (tmp / "model.toml").write_text(model_toml(ident), encoding="utf-8")
        (tmp / "robot.urdf").write_text(identified_urdf(ident), encoding="utf-8")
        (tmp / "identification.json").write_text(json.dumps(ident.to_dict(), indent=1), encoding="utf-8")
        write_report(ident, tmp)

    write_folder(out, fill)


def _table(ident) -> str:
    f = ident.fitted
    names = {"viscous-coulomb": ("Fv", "Fc"), "stribeck": ("Fc", "Fs", "vs", "Fv"), "sigmoid": ("phi1", "phi2", "phi3")}
    head = ["joint", *names[f.settings.friction], "offset", "armature"] + [f"rms {k} [N m]" for k in ident.residuals]
    rows = [tuple(head)]
    for j, joint in enumerate(f.layout.joints):
        arm = f"{f.armature[j]:.4g}" if f.layout.armature else "-"
        res = [f"{r['rms'][j]:.4g} ({r['relative'][j]:.1%})" for r in ident.residuals.values()]
        rows.append((joint, *[f"{x:.4g}" for x in f.friction[j]], f"{f.offset[j]:.3g}", arm, *res))
    text = format_table(rows, align="l" + "r" * (len(head) - 1), width=terminal_width())
    extra = f"condition number {f.condition_number:.4g}; active constraints: {', '.join(f.active) or 'none'}"
    if f.payload is not None:
        p = f.payload
        extra += (
            f"\npayload on {p['link']}: {p['mass']:.4g} kg (se {p['se'][0]:.2g}) at {np.round(p['com'], 4).tolist()} m"
        )
    r = ident.refinement
    if r is not None:
        extra += (
            f"\nclosed-loop refinement: {r.iterations} iteration(s) kept; torque output error (low-passed) "
            f"{np.sqrt(np.mean(r.torque_error_before**2)):.4g} -> {np.sqrt(np.mean(r.torque_error_after**2)):.4g} N m, "
            f"q output error {np.sqrt(np.mean(r.position_error_before**2)):.3g} -> "
            f"{np.sqrt(np.mean(r.position_error_after**2)):.3g} rad; {r.stopped}"
        )
    return f"{text}\n{extra}"


def register(sub) -> None:
    """Add ``pidrobust identify`` to the sub-command parsers ``sub``."""
    from pidrobust.identify.closed_loop import REFINEMENTS
    from pidrobust.identify.friction_fit import FORMS

    p = sub.add_parser("identify", help="identify friction, armature, payload and inertias from an arm's logs")
    p.add_argument("logs", nargs="+", metavar="LOG", help="logs to fit (joint positions, velocities, torques)")
    p.add_argument("--robot", required=True, help="the arm: a registry name, an example-robot-data name or a URDF")
    p.add_argument("--lock-fingers", action="store_true", help="lock finger / gripper joints (Panda's fingers)")
    p.add_argument("--lock", action="append", default=None, metavar="JOINT=VALUE,...", help="lock joints at values")
    p.add_argument(
        "--model",
        default=None,
        metavar="DIR/model.toml",
        help="start from an identified model (with --payload: the arm frozen at it)",
    )
    p.add_argument("--friction", choices=FORMS, default="viscous-coulomb", help="the friction form fitted per joint")
    p.add_argument("--armature", action="store_true", help="fit one rotor inertia per joint [kg m^2]")
    p.add_argument("--payload", default=None, metavar="LINK", help="fit a payload on LINK, the arm's inertias frozen")
    p.add_argument("--validate", nargs="+", default=None, metavar="LOG", help="logs to check the model on (not fitted)")
    p.add_argument("--unconstrained", action="store_true", help="plain least squares (not physically consistent)")
    p.add_argument(
        "--unweighted", action="store_true", help="every row alike (default: each joint's weighted by 1 / its noise)"
    )
    p.add_argument(
        "--regularization", type=nonnegative_float, default=1e-6, help="pull towards the URDF inertias, relative"
    )
    p.add_argument(
        "--dead-band", type=nonnegative_float, default=0.01, help="[rad/s] rows slower than this are left out"
    )
    p.add_argument("--cutoff", type=positive_float, default=10.0, help="low-pass cut-off [Hz] of velocity and torque")
    p.add_argument("--rate", type=positive_float, default=None, help="resampling rate [Hz] (default: the log's median)")
    p.add_argument("--decimate", type=count(10**6), default=1, help="keep every N-th resampled sample")
    p.add_argument(
        "--columns", default=None, help="the logs' column layout ('t,q:6,dq:6,tau:6') or map ('t=stamp,q=pos_{joint}')"
    )
    p.add_argument(
        "--drive-gains",
        type=joint_numbers,
        default=None,
        metavar="GAIN[,...]",
        help="torque per motor current [N m/A], one or one per joint: the logs hold current",
    )
    p.add_argument(
        "--refine",
        choices=REFINEMENTS,
        default=None,
        help="closed-loop: refit on the simulated closed loop of the identified model (output error, DIDIM); "
        "needs --spec",
    )
    p.add_argument(
        "--spec",
        default=None,
        metavar="RUN.toml",
        help="with --refine: the scenario spec of the run the log was recorded in (law, gains, reference, timing)",
    )
    p.add_argument(
        "--refine-iterations", type=count(100), default=10, help="with --refine: fits on simulated motion at most"
    )
    add_output(p, "--out", folder=True, default=None, help="write model.toml, robot.urdf and report.html here")
    p.add_argument("--json", action="store_true", help="print one JSON object (per-joint residuals, parameters)")
    p.set_defaults(func=cmd_identify)
