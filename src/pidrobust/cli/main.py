"""Command line: ``pidrobust <command> ...``.

Each command is a function ``cmd_<name>(args) -> int`` registered with its argument parser in
:func:`build_parser`. Bad arguments exit with status 2 and a one-line reason.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from pidrobust.exceptions import ParameterError, PidRobustError


def _at_least_one(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, status 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def cmd_check(args) -> int:
    """Cross-check the paper URDF's Pinocchio dynamics against the paper's closed forms."""
    from pidrobust.model.loader import load_robot
    from pidrobust.studies import paper

    robot = load_robot("paper")
    rng = np.random.default_rng(args.seed)
    worst = 0.0
    for _ in range(args.samples):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        worst = max(
            worst,
            np.abs(robot.mass_matrix(q) - paper.mass_matrix(q)).max(),
            np.abs(robot.coriolis_matrix(q, v) - paper.coriolis_matrix(q, v)).max(),
            np.abs(robot.gravity(q) - paper.gravity(q)).max(),
        )
    print(f"{robot}: max |Pinocchio - paper closed form| over {args.samples} states = {worst:.3e}")
    return 0 if worst < 1e-9 else 1


def cmd_simulate(args) -> int:
    """Simulate one scenario; print metrics (text or JSON), optionally save the result."""
    import json

    from pidrobust.cli import arms as arms_cli
    from pidrobust.control.gains import GAINS
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.io.spec_text import parse_locks
    from pidrobust.model.trajectory import check_limits
    from pidrobust.sim.simulate import simulate

    gains = {
        "kp": args.kp,
        "kv": args.kv,
        "gamma": args.gamma,
        "m_hat": args.m_hat,
        "Kp": args.Kp,
        "Ki": args.Ki,
        "Kd": args.Kd,
    }
    accepted = GAINS.get(args.controller, ())
    given = {k for k, v in gains.items() if v is not None}
    if given - set(accepted):
        raise ParameterError(
            f"controller {args.controller!r} takes {', '.join('--' + k.replace('_', '-') for k in accepted)}; "
            f"got {', '.join('--' + k.replace('_', '-') for k in sorted(given - set(accepted)))}"
        )
    if args.auto_gains and args.controller != "robust-pid":
        raise ParameterError(f"--auto-gains designs robust-pid gains; controller {args.controller!r} takes its own")
    spec = {
        "robot": args.robot,
        "controller": args.controller,
        "lock": parse_locks(args.lock) or None,
        "lock_fingers": args.lock_fingers,
        "trajectory": args.trajectory,
        "reference": args.reference,
        "auto_gains": args.auto_gains,
        "friction": args.friction or "none",
        "disturbance": args.disturbance,
        "payload": args.payload,
        "duration": args.duration,
        "dt": args.dt,
        "control_dt": args.control_dt,
        "log_every": args.log_every,
        "seed": args.seed,
        "noise": args.noise or 0.0,
        "resolution": args.resolution or 0.0,
        "delay": args.delay,
        "stability_check": not args.no_stability_check,
        "torque_limit": None
        if args.torque_limit is None
        else ("urdf" if args.torque_limit == "urdf" else _joint_values(args.torque_limit)),
        **{k: _joint_values(gains[k]) for k in given},
    }
    scenario, design = build_scenario(spec, with_design=True)
    if args.trajectory is not None:
        for problem in check_limits(scenario.plant, scenario.trajectory, scenario.duration).problems():
            print(f"pidrobust simulate: warning: {args.trajectory}: {problem}", file=sys.stderr)
    robot, duration, dt = scenario.plant, scenario.duration, scenario.dt
    result = simulate(scenario)
    metrics = result.metrics()
    if args.out:
        path = result.save(args.out)
        if not args.json:
            print(f"saved {path}")
    if args.csv:
        result.to_csv(args.csv)
    if args.json:
        print(
            json.dumps(
                {
                    "settings": result.settings,
                    "joint_names": list(result.joint_names),
                    "metrics": metrics.to_dict(),
                    "design": None if design is None else design.to_dict(),
                }
            )
        )
    else:
        print(f"{robot.name}, {args.controller}, {duration:g} s at dt = {dt:g} s (log every {result.log_interval:g} s)")
        print(_metrics_table(result.joint_names, metrics))
        for line in arms_cli.report_lines(result, design):
            print(line)
    return 0


def _joint_values(text):
    """'1,2' -> array([1., 2.]); '3' -> 3.0."""
    if isinstance(text, float | int):
        return float(text)
    try:
        values = [float(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"{text!r} is not a number or comma-separated numbers") from None
    if not values:
        raise ParameterError(f"{text!r} has no number")
    return values[0] if len(values) == 1 else np.array(values)


def _metrics_table(joint_names, metrics) -> str:
    rows = [("joint", "max|e| [rad]", "2-norm [rad]", "L2 [rad s^.5]", "peak tau [N m]", "rms tau [N m]", "saturated")]
    for j, name in enumerate(joint_names):
        rows.append(
            (
                name,
                f"{metrics.max_abs_error[j]:.4g}",
                f"{metrics.norm2[j]:.4g}",
                f"{metrics.l2[j]:.4g}",
                f"{metrics.peak_torque[j]:.4g}",
                f"{metrics.rms_torque[j]:.4g}",
                f"{metrics.saturated_fraction[j]:.1%}",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join(
        "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))) for r in rows
    )


def _add_simulate(sub) -> None:
    from pidrobust.control.laws import CONTROLLERS

    p = sub.add_parser("simulate", help="simulate one arm, controller, friction, disturbance and payload")
    p.add_argument("--robot", default="paper", help="'paper', an example-robot-data name or a URDF path")
    p.add_argument("--controller", default="robust-pid", choices=CONTROLLERS)
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (20, or the --trajectory length)")
    p.add_argument("--dt", type=float, default=1e-4, help="physics step [s]")
    p.add_argument("--control-dt", type=float, default=None, help="control period [s], a multiple of --dt")
    p.add_argument("--delay", action="store_true", help="apply each torque one control period late")
    for name, text in (
        ("kp", "reference-error gain kp [1/s^2]"),
        ("kv", "reference-error gain kv [1/s]"),
        ("gamma", "L2-gain parameter gamma"),
        ("m-hat", "robust PID nominal inertias [kg m^2]"),
        ("Kp", "PID proportional gain"),
        ("Ki", "PID integral gain"),
        ("Kd", "PID derivative gain"),
    ):
        p.add_argument(f"--{name}", default=None, help=f"{text}; one value or one per joint, comma-separated")
    p.add_argument("--friction", default=None, help="none|static|stribeck|dahl|lugre|typical[:key=values,...]")
    p.add_argument(
        "--disturbance",
        action="append",
        default=None,
        help="e.g. constant:-10,20 or random:amp=1,2,hold=0.05 (repeat or join with + to sum)",
    )
    p.add_argument(
        "--payload", default=None, help="LINK:+10%%, LINK:KG or LINK:KG@x,y,z (plant only; LINK 'flange' ok)"
    )
    p.add_argument("--torque-limit", default=None, help="'urdf' (effort limits) or values [N m]")
    p.add_argument("--noise", type=float, default=None, help="position measurement noise std [rad]")
    p.add_argument("--resolution", type=float, default=None, help="encoder resolution [rad]")
    p.add_argument("--seed", type=int, default=0, help="seed of random disturbances and noise")
    p.add_argument("--log-every", type=int, default=None, help="log every N-th step (default: every 10 ms)")
    p.add_argument("--no-stability-check", action="store_true", help="run even if the gains are too stiff for the step")
    p.add_argument("--out", default=None, help="save the result (.npz, lossless)")
    p.add_argument("--csv", default=None, help="export the logged signals as CSV")
    p.add_argument("--json", action="store_true", help="print one JSON object (settings and per-joint metrics)")
    p.set_defaults(func=cmd_simulate)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pidrobust", description="Robust PID tracking control of robot arms on Pinocchio.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("check", help="cross-check the paper arm's URDF dynamics against the paper")
    p.add_argument("--samples", type=_at_least_one, default=1000, help="random states to compare (>= 1)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_check)
    _add_simulate(sub)
    # Each feature module adds its own commands: register(sub) -> None.
    for module in _COMMAND_MODULES:
        import importlib

        importlib.import_module(module).register(sub)
    return parser


# Modules that define register(subparsers); one line each.
_COMMAND_MODULES: list[str] = [
    "pidrobust.cli.reproduce",
    "pidrobust.cli.sweep",
    "pidrobust.cli.view",
    "pidrobust.cli.arms",
    "pidrobust.cli.analyze",
]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except PidRobustError as exc:
        print(f"pidrobust {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an unwritable --out: say which file and why, no traceback
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"pidrobust {args.command}: error: cannot access{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pidrobust {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
