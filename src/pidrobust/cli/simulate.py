"""``pidrobust simulate``: one arm, controller, friction, disturbance and payload; prints the
per-joint metrics (a table, or one JSON object with ``--json``), optionally saves the result.

The options become a scenario spec (`spec_from_args`) that
`pidrobust.io.scenario_spec.build_scenario` turns into a scenario.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING

import numpy as np

from pidrobust._checks import MAX_STEPS
from pidrobust.cli.common import (
    Outputs,
    Progress,
    add_armature_option,
    add_deprecated_alias,
    add_lock_options,
    add_output,
    add_removed_option,
    count,
    gain_type,
    joint_metrics_table,
    nonnegative_float,
    positive_float,
    seed,
    terminal_width,
    torque_limit,
)
from pidrobust.exceptions import ParameterError
from pidrobust.io.log_writer import DRAWS
from pidrobust.io.spec_text import friction_help

if TYPE_CHECKING:
    from pidrobust.control.design import RobustPIDDesign
    from pidrobust.sim.result import Result

__all__ = [
    "GAIN_OPTIONS",
    "REMOVED_GAIN_OPTIONS",
    "add_arm_options",
    "add_gain_options",
    "add_scenario_options",
    "refuse_foreign_gains",
    "register",
    "report_lines",
    "spec_from_args",
]

#: Gain key of the scenario spec -> (its option, help). Each option takes one value or one per joint,
#: comma-separated. The paper's symbols stay the library's (Eq. 5's kp, kv; Eq. 8's Kp, Ki, Kd), but no
#: two options differ by case only: the PID's gains are --pid-kp, --pid-ki, --pid-kd.
GAIN_OPTIONS: dict[str, tuple[str, str]] = {
    "kp": ("--kp", "reference-error gain kp [1/s^2]"),
    "kv": ("--kv", "reference-error gain kv [1/s]"),
    "gamma": ("--gamma", "L2-gain parameter gamma [dimensionless, > 0]"),
    "m_hat": ("--m-hat", "robust PID nominal inertias [kg m^2]"),
    "Kp": ("--pid-kp", "PID proportional gain Kp [N m/rad]"),
    "Ki": ("--pid-ki", "PID integral gain Ki [N m/(rad s)]"),
    "Kd": ("--pid-kd", "PID derivative gain Kd [N m s/rad]"),
}
#: The former case-only spellings of the PID's gains (deprecated in 0.1.0, now removed): refused with
#: a message naming the gain and its case twin, each with its option and unit.
REMOVED_GAIN_OPTIONS = {"--Kp": "Kp", "--Ki": "Ki", "--Kd": "Kd"}


def add_gain_options(p: argparse.ArgumentParser) -> None:
    """The gain options of `GAIN_OPTIONS` (``simulate``'s, ``tune``'s and ``export``'s), and the
    refusal of `REMOVED_GAIN_OPTIONS`."""
    from pidrobust.control.records import gain_text

    for key, (option, text) in GAIN_OPTIONS.items():
        p.add_argument(
            option,
            dest=key,
            type=gain_type(key),
            default=None,
            help=f"{text}; one value or one per joint, comma-separated",
        )
    for old, key in REMOVED_GAIN_OPTIONS.items():
        twins = sorted((k for k in GAIN_OPTIONS if k.lower() == key.lower()), key=lambda k: k != key)  # key first
        meant = "; ".join(f"{gain_text(k)} is {GAIN_OPTIONS[k][0]}" for k in twins)
        add_removed_option(p, old, f"{old} was removed (no two options differ by case only): {meant}")


def refuse_foreign_gains(controller: str, gains: dict) -> None:
    """ParameterError naming the gain options given (not None in ``gains``) that ``controller`` does
    not take (`pidrobust.control.gains.foreign_gains`, the one rule, and its message: a case twin
    named with the option meant), with the options it takes."""
    from pidrobust.control.gains import foreign_gains, foreign_gains_message

    foreign = foreign_gains(controller, [k for k, v in gains.items() if v is not None])
    if foreign:
        raise ParameterError(foreign_gains_message(controller, foreign, lambda k: GAIN_OPTIONS[k][0]))


def spec_from_args(args: argparse.Namespace) -> dict:
    """The scenario spec (``build_scenario``'s dict) of parsed scenario options
    (`add_scenario_options`): with ``--spec FILE``, the file's keys overridden by the options given
    (those that differ from their defaults). Raises `ParameterError` when a gain does not belong
    to the controller."""
    spec = _options_spec(args)
    if getattr(args, "spec", None):
        from pidrobust.io.spec_file import load_scenario_spec

        defaults = _options_spec(argparse.Namespace(**{**vars(args), **args.scenario_defaults}))
        given = {k: v for k, v in spec.items() if k not in defaults or not _is_default(v, defaults[k])}
        spec = {**load_scenario_spec(args.spec), **given}
    controller = spec.get("controller", "robust-pid")
    refuse_foreign_gains(controller, {k: spec.get(k) for k in GAIN_OPTIONS})
    if spec.get("auto_gains"):
        from pidrobust.io.scenario_spec import check_auto_gains

        check_auto_gains(controller, "--auto-gains")
    return spec


def _is_default(value, default) -> bool:
    """Whether an option's value is its default (lists and arrays compared by value)."""
    if value is None or default is None:
        return value is default
    try:
        return bool(np.array_equal(np.asarray(value, dtype=object), np.asarray(default, dtype=object)))
    except (TypeError, ValueError):
        return False


def _options_spec(args: argparse.Namespace) -> dict:
    """The spec keys of the scenario options as parsed (gains only where given)."""
    from pidrobust.io.spec_text import parse_locks

    gains = {key: getattr(args, key) for key in GAIN_OPTIONS}
    return {
        "robot": args.robot,
        "controller": args.controller,
        "lock": parse_locks(args.lock) or None,
        "lock_fingers": args.lock_fingers,
        "armature": args.armature,
        "model": args.model,
        "trajectory": args.trajectory,
        "reference": args.reference,
        "auto_gains": args.auto_gains,
        "friction": args.friction or ("identified" if args.model else "none"),
        "disturbance": args.disturbance,
        "payload": args.payload,
        "duration": args.duration,
        "dt": args.dt,
        "control_period": args.control_period,
        "log_every": args.log_every,
        "seed": args.seed,
        "noise": args.noise or 0.0,
        "resolution": args.resolution or 0.0,
        "delay": args.delay,
        "stability_check": not args.no_stability_check,
        "torque_limit": args.torque_limit,
        "tolerance": args.tolerance,
        "confidence": args.confidence,
        "bumpless": args.bumpless,
        **(
            {"ros_distro": args.ros_distro, "antiwindup_strategy": args.antiwindup_strategy}
            if args.controller == "ros2-pid"
            else {}
        ),
        **{k: v for k, v in gains.items() if v is not None},
    }


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate one scenario; print metrics (text or JSON), optionally save the result."""
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.sim.no_effect import run_warnings
    from pidrobust.sim.simulate import simulate

    if getattr(args, "torque_noise", None) and not args.log:
        raise ParameterError("--torque-noise is the noise of the --log file's torque: give --log FILE too")
    if getattr(args, "log_noise", None) and not args.log:
        raise ParameterError("--log-noise says whose noise draws the --log file's q holds: give --log FILE too")
    spec = spec_from_args(args)
    scenario, design = build_scenario(spec, with_design=True)
    for warning in run_warnings(scenario, spec.get("trajectory")):  # before the run: what the settings will not do
        print(f"pidrobust simulate: warning: {warning}", file=sys.stderr)
    robot, duration, dt = scenario.plant, scenario.duration, scenario.dt
    if args.metrics_after and args.metrics_after >= duration:  # refused before the run, not after it
        raise ParameterError(
            f"--metrics-after {args.metrics_after:g} s is not shorter than the run ({duration:g} s); "
            "give a start-up window shorter than --duration"
        )
    with Progress() as progress:  # a bar on a terminal, silent otherwise
        result = simulate(scenario, progress=lambda done, total: progress(done, total, "physics steps"))
    metrics = result.metrics(after=args.metrics_after)
    outputs = Outputs()  # the files first; the metrics are printed even when one fails
    path = outputs.write(result.save, args.out) if args.out else None
    if args.csv:
        outputs.write(result.to_csv, args.csv)
    if args.log:
        from pidrobust.io.log_writer import sensor_log, write_log

        draws = args.log_noise or "independent"
        log = sensor_log(result, scenario.measurement, args.torque_noise or 0.0, args.seed, draws=draws)
        logged = outputs.write(lambda target: write_log(target, *log), args.log)
        if logged is not None and not args.json:
            print(f"logged {logged} (t, q, v, tau as the sensors see them; read by pidrobust identify)")
    if path is not None and not args.json:
        print(f"saved {path}")
    if args.json:
        print(
            json.dumps(
                {
                    "settings": result.settings,
                    "joint_names": list(result.joint_names),
                    "metrics": metrics.to_dict(),
                    "design": None if design is None else design.to_dict(),
                    "warnings": list(result.warnings),
                }
            )
        )
    else:
        window = f"; metrics from t = {args.metrics_after:g} s" if args.metrics_after else ""
        print(
            f"{robot.name}, {scenario.controller.name}, {duration:g} s at dt = {dt:g} s (log every {result.log_interval:g} s)"
            f"{window}"
        )
        print(joint_metrics_table(result.joint_names, metrics))
        for line in report_lines(result, design):
            print(line)
    outputs.done()
    return 0


def report_lines(result: Result, design: RobustPIDDesign | None = None) -> list[str]:
    """Text lines printed after the metrics table: the design table (when gains were designed)
    and how often the torque limit [N m] was hit (when one was applied)."""
    lines = [design.table(width=terminal_width())] if design is not None else []
    m = result.metrics()
    names = list(result.joint_names)
    if np.all(np.isfinite(result.torque_limit)):
        j = int(np.argmax(m.saturated_fraction))
        lines.append(
            f"torque limit {np.round(result.torque_limit, 4).tolist()} N m: saturated on "
            f"{m.saturated_fraction[j]:.1%} of the samples at worst ({names[j]})"
        )
    return lines


def register(sub) -> None:
    """Add ``pidrobust simulate`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("simulate", help="simulate one arm, controller, friction, disturbance and payload")
    add_scenario_options(p)
    add_output(p, "--out", example="run.npz", suffix=".npz", default=None, help="save the result (.npz, lossless)")
    add_output(p, "--csv", example="run.csv", default=None, help="export the logged signals as CSV")
    add_output(
        p,
        "--log",
        example="log.csv",
        default=None,
        help="write what the robot would log: t, q, v with the measurement noise and quantization, and tau "
        "(.npz, else CSV), a log for pidrobust identify",
    )
    p.add_argument(
        "--torque-noise", type=nonnegative_float, default=None, help="torque sensor noise std in the --log file [N m]"
    )
    p.add_argument(
        "--log-noise",
        choices=DRAWS,
        default=None,
        help="the --log file's q noise: its own draws (independent, the default) or the ones the controller saw "
        "(controller: a robot logging its controller's measurements)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (settings and per-joint metrics)")
    p.set_defaults(func=cmd_simulate)


def add_scenario_options(p: argparse.ArgumentParser, *, metrics_after: bool = True) -> None:
    """The options of one scenario, read by `spec_from_args` (``pidrobust simulate``'s and
    ``pidrobust tune``'s): ``--spec FILE`` and the spec grammar's keys (`add_arm_options`
    included; ``metrics_after``: with ``--metrics-after``)."""
    from pidrobust.control.laws import ANTIWINDUP_STRATEGIES, CONTROLLERS, ROS_DISTROS

    first = len(p._actions)
    p.add_argument(
        "--spec",
        default=None,
        metavar="FILE.toml",
        help="a scenario spec file (TOML: its keys, or a sweep's [base]; Tuner.save_spec writes one); "
        "the options given here override its keys",
    )
    p.add_argument("--robot", default="paper", help="'paper', an example-robot-data name or a URDF path")
    p.add_argument("--controller", default="robust-pid", choices=CONTROLLERS, help="control law")
    p.add_argument(
        "--ros-distro",
        default="jazzy",
        choices=ROS_DISTROS,
        help="ros2-pid: the ROS 2 release whose pid_controller to run (rolling: upstream master)",
    )
    p.add_argument(
        "--antiwindup-strategy",
        default=None,
        choices=sorted({s for v in ANTIWINDUP_STRATEGIES.values() for s in v}),
        help="ros2-pid: pid_controller's anti-windup strategy (jazzy and later; default conditional_integration)",
    )
    p.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        help="simulated time [s] (default: 20, or the --trajectory length)",
    )
    p.add_argument("--dt", type=positive_float, default=1e-4, help="physics step [s]")
    period = p.add_argument(
        "--control-period", type=positive_float, default=None, help="control period [s], a multiple of --dt"
    )
    add_deprecated_alias(p, "--control-dt", period)
    p.add_argument("--delay", action="store_true", help="apply each torque one control period late")
    add_gain_options(p)
    p.add_argument(
        "--friction",
        default=None,
        help="friction model and its keys (values: one or one per joint): " + friction_help(),
    )
    p.add_argument(
        "--disturbance",
        action="append",
        default=None,
        help="e.g. constant:-10,20 or random:amp=1,2,hold=0.05 (repeat or join with + to sum)",
    )
    p.add_argument(
        "--payload", default=None, help="LINK:+10%%, LINK:KG or LINK:KG@x,y,z (plant only; LINK 'flange' ok)"
    )
    p.add_argument(
        "--torque-limit", type=torque_limit, default=None, help="'urdf' (effort limits), 'none' or values [N m]"
    )
    p.add_argument("--noise", type=nonnegative_float, default=None, help="position measurement noise std [rad]")
    p.add_argument("--resolution", type=nonnegative_float, default=None, help="encoder resolution [rad]")
    p.add_argument("--seed", type=seed, default=0, help="seed of random disturbances and noise, in [0, 2**64)")
    p.add_argument(
        "--log-every", type=count(MAX_STEPS), default=None, help="log every N-th step (default: every 10 ms)"
    )
    p.add_argument("--no-stability-check", action="store_true", help="run even if the gains are too stiff for the step")
    add_arm_options(p, metrics_after=metrics_after)
    added = p._actions[first:]
    p.set_defaults(scenario_defaults={a.dest: a.default for a in added if a.default is not argparse.SUPPRESS})


def add_arm_options(p: argparse.ArgumentParser, *, metrics_after: bool = True) -> None:
    """The options for arms other than the paper's: locked joints, a CSV reference, designed gains
    (also ``pidrobust export``'s), and with ``metrics_after`` the start-up window of the metrics."""
    add_lock_options(p)
    add_armature_option(p)
    p.add_argument(
        "--bumpless",
        action="store_true",
        help="start the integral at the torque holding q(0) against gravity (from the arm's model)",
    )
    if metrics_after:
        p.add_argument(
            "--metrics-after",
            type=nonnegative_float,
            default=0.0,
            metavar="SECONDS",
            help="report the metrics of t >= SECONDS only (a start-up window)",
        )
    p.add_argument(
        "--tolerance",
        type=positive_float,
        default=None,
        help="[rad] designed joints predicted to track worse are flagged, with what would help (default 1e-3)",
    )
    p.add_argument(
        "--confidence",
        type=positive_float,
        default=None,
        metavar="SIGMAS",
        help="with a model file: predict the designed error at the worst corner of the identified friction, "
        "armature and payload +- this many standard errors too, and flag by it (default 3 with a model file)",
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
