"""``pidrobust analyze gamma|sampling|attenuation|montecarlo``: the four studies from the command line.

Each prints a short table (or one JSON object with ``--json``) and, with ``--out DIR``, writes its
CSV table(s), a JSON file and a PNG figure into DIR. Bad arguments exit with status 2 and a
one-line message; ``gamma --target-error`` exits 1 when no gamma meets the target.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np

from pidrobust.cli.common import (
    Outputs,
    Progress,
    add_armature_option,
    add_lock_options,
    add_output,
    count,
    float_list,
    format_table,
    gain_type,
    nonnegative_float,
    number_range,
    positive_float,
    terminal_width,
    torque_limit,
)
from pidrobust.cli.common import seed as seed_int
from pidrobust.io.spec_text import friction_help

__all__ = ["register"]


# ----------------------------------------------------------------------------- argument types
def _gammas(text: str):
    """``lo:hi:n`` (n log-spaced values), ``a,b,c``, or ``none``."""
    if text.strip().lower() == "none":
        return None
    if ":" in text:
        parts = text.split(":")
        try:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        except (ValueError, IndexError):
            raise argparse.ArgumentTypeError(f"{text!r}: write LO:HI:N, e.g. 0.01:0.3:8") from None
        if len(parts) != 3 or not (0 < lo < hi < math.inf and n >= 2):
            raise argparse.ArgumentTypeError(f"{text!r}: need 0 < LO < HI and N >= 2")
        from pidrobust.studies.analysis._common import MAX_GAMMAS

        if n > MAX_GAMMAS:
            raise argparse.ArgumentTypeError(f"{text!r}: N = {n} gammas, more than {MAX_GAMMAS}; each is a simulation")
        return [float(g) for g in np.geomspace(lo, hi, n)]
    values = float_list(text)
    if any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: gammas must be > 0")
    from pidrobust.studies.analysis._common import MAX_GAMMAS

    if len(values) > MAX_GAMMAS:
        raise argparse.ArgumentTypeError(
            f"{text!r}: {len(values)} gammas, more than {MAX_GAMMAS}; each is a simulation"
        )
    return values


# ----------------------------------------------------------------------------- output
def _emit(args, summary: dict, study, text: str) -> None:
    """Write the study's files into ``--out`` (if given), then print ``summary`` as JSON or ``text``
    (printed even when the files cannot be written; then the write's error is raised)."""
    outputs = Outputs()
    paths = (outputs.write(study.write, args.out) or []) if args.out else []
    if args.json:
        from pidrobust.studies.analysis._common import jsonable

        print(json.dumps(jsonable(summary)))
    else:
        print(text)
        for path in paths:
            print(f"wrote {path}")
    outputs.done()


def _v(x, fmt=".3g") -> str:
    """A per-joint value (or one for all joints) as ``'a,b,...'``."""
    arr = np.atleast_1d(np.asarray(x, dtype=float))
    return ",".join(format(v, fmt) for v in arr)


def _lock_keys(args: argparse.Namespace) -> dict:
    """The spec keys of ``--lock`` / ``--lock-fingers`` (empty without them)."""
    from pidrobust.io.spec_text import parse_locks

    keys = {}
    if getattr(args, "lock", None):
        keys["lock"] = parse_locks(args.lock)
    if getattr(args, "lock_fingers", False):
        keys["lock_fingers"] = True
    return keys


def _robot_arg(args: argparse.Namespace):
    """The ``--robot`` source, or with ``--armature`` / ``--model`` / ``--lock`` / ``--lock-fingers``
    the loaded Robot carrying that rotor inertia / identified model (its friction with ``--friction
    identified``) / those locked joints."""
    model = getattr(args, "model", None)
    locks = _lock_keys(args)
    if getattr(args, "armature", None) is None and model is None and not locks:
        return args.robot
    from pidrobust.studies.analysis._common import resolve_robot

    if locks:
        from pidrobust.model.loader import load_robot

        robot = load_robot(args.robot, lock=locks.get("lock"), lock_fingers=locks.get("lock_fingers", False))
    else:
        robot = resolve_robot(args.robot)
    if model is not None:
        from pidrobust.model.identified import apply_identified, read_identified

        robot = apply_identified(robot, read_identified(model))
    return robot if args.armature is None else robot.with_armature(args.armature)


# ----------------------------------------------------------------------------- commands
def cmd_gamma(args: argparse.Namespace) -> int:
    """Error and torque against gamma; with ``--target-error`` the largest gamma meeting it (exit 1 if none)."""
    from pidrobust.io.spec_text import parse_disturbance, parse_friction
    from pidrobust.plant.measurement import Measurement
    from pidrobust.studies.analysis._common import resolve_robot
    from pidrobust.studies.analysis.gamma import gamma_sweep
    from pidrobust.studies.analysis.selection import select_gamma

    robot = resolve_robot(_robot_arg(args))
    measurement = None
    if args.encoder_bits or args.v_noise:
        measurement = Measurement(
            q_resolution=2 * math.pi / 2**args.encoder_bits if args.encoder_bits else 0.0,
            v_noise=args.v_noise,
            seed=args.seed,
        )
    with Progress() as progress:
        sweep = gamma_sweep(
            robot,
            args.gammas,
            controller=args.controller,
            kp=args.kp,
            kv=args.kv,
            m_hat=args.m_hat,
            case=args.case,
            duration=args.duration,
            dt=args.dt,
            control_period=args.control_period,
            measurement=measurement,
            friction=None if args.friction is None else parse_friction(args.friction, robot),
            disturbance=None if args.disturbance is None else parse_disturbance(args.disturbance, robot.nv, args.seed),
            torque_limit=args.torque_limit,
            progress=progress,
        )
    selection = None
    if args.target_error is not None:
        selection = select_gamma(
            args.target_error, args.torque_limit, sweep=sweep, metric=args.metric, refine=args.refine
        )
    summary = sweep.summary()
    if selection is not None:
        summary["selection"] = selection.summary()
    rows = _gamma_rows(sweep)
    align = "rrlr" if len(sweep.joint_names) > 2 else "r"
    header = f"{robot.name}, {args.controller}: per joint, torque limit {_v(sweep.torque_limit)} N m"
    text = header + "\n" + format_table(rows, align=align, width=terminal_width(), keys=3 if align == "rrlr" else 1)
    if selection is not None:
        text += "\n" + selection.message
    _emit(args, summary, _WithSelection(sweep, selection), text)
    return 1 if selection is not None and not selection.found else 0


def _gamma_rows(sweep) -> list[tuple]:
    """The gamma table: one row per gamma with comma-joined per-joint values for two joints at most,
    else one row per gamma and joint (a 6-joint arm's cells would make it ~250 columns wide)."""
    head = ("max|e| [rad]", "L2 [rad s^.5]", "peak tau [N m]", "rms tau [N m]")
    names = sweep.joint_names
    split = len(names) > 2
    rows = [("gamma", "status", *(("joint",) if split else ()), *head, "h_max [ms]")]
    for p in sweep.points:
        values = (p.max_abs_error, p.l2, p.peak_torque, p.rms_torque)
        period = f"{p.predicted_period_s * 1e3:.3g}"
        if not split:
            rows.append((f"{p.gamma:.4g}", p.status, *(_v(x) for x in values), period))
            continue
        for j, name in enumerate(names):
            first = j == 0
            rows.append(
                (
                    f"{p.gamma:.4g}" if first else "",
                    p.status if first else "",
                    name,
                    *(f"{x[j]:.3g}" for x in values),
                    period if first else "",
                )
            )
    return rows


class _WithSelection:
    """A gamma sweep whose ``write(out)`` also writes the gamma selection."""

    def __init__(self, sweep, selection):
        self.sweep, self.selection = sweep, selection

    def write(self, out):
        return self.sweep.write(out, self.selection)


def cmd_sampling(args: argparse.Namespace) -> int:
    """The largest stable control period [s]: predicted, refined on the sampled loop, simulated."""
    from pidrobust.studies.analysis.sampling import sampling_study

    with Progress() as progress:
        study = sampling_study(
            _robot_arg(args),
            args.controller,
            gamma=args.gamma,
            gammas=args.gammas,
            kp=args.kp,
            kv=args.kv,
            m_hat=args.m_hat,
            duration=args.duration,
            periods=args.periods,
            substeps=args.substeps,
            rtol=args.rtol,
            delay=args.delay,
            progress=progress,
        )
    p = study.point
    rows = [("gamma", "predicted [ms]", "sampled loop [ms]", "simulated [ms]", "diff", "frozen unstable")]
    for q in study.curve.points if study.curve is not None else [p]:
        rows.append(
            (
                "-" if q.gamma is None else f"{q.gamma:.4g}",
                f"{q.predicted_period_s * 1e3:.4g}",
                f"{q.refined_period_s * 1e3:.4g}",
                f"[{q.simulated_period_s * 1e3:.4g}, {q.simulated_unstable_period_s * 1e3:.4g})",
                f"{q.relative_difference:+.1%}",
                f"{q.frozen_unstable_fraction:.0%}",
            )
        )
    text = (
        f"{study.robot}, {p.controller}: largest stable control period (zero-order hold, dt = period / {p.substeps}, "
        f"bisection to {p.rtol:.0%}); lambda_min(M) = {p.lambda_min_M:.4g} kg m^2 at t = {p.lambda_min_t_s:.3g} s\n"
        + format_table(rows, width=terminal_width())
    )
    _emit(args, study.summary(), study, text)
    return 0


def cmd_attenuation(args: argparse.Namespace) -> int:
    """The measured disturbance attenuation ||s||/||w|| against the bound gamma^2."""
    from pidrobust.studies.analysis.attenuation import attenuation_study

    with Progress() as progress:
        study = attenuation_study(
            _robot_arg(args),
            args.controller,
            gamma=args.gamma,
            kp=args.kp,
            kv=args.kv,
            m_hat=args.m_hat,
            signals=args.signals,
            search_starts=args.search_starts,
            search_steps=args.search_steps,
            power_iterations=args.power_steps,
            duration=args.duration,
            dt=args.dt,
            amplitude_range=args.amplitude,
            seed=args.seed,
            progress=progress,
        )
    s = study.summary()
    rows = [
        ("quantity", "value", "/ gamma^2"),
        ("bound gamma^2 = 1/k", f"{study.bound:.5g}", "1"),
        ("measured max ||s||/||w||", f"{study.measured_gain:.5g}", f"{study.measured_gain / study.bound:.5f}"),
        ("  random signals", f"{study.random_gain:.5g}", f"{study.random_gain / study.bound:.5f}"),
        ("  search", f"{study.search_gain:.5g}", f"{study.search_gain / study.bound:.5f}"),
        ("  linearized loop", f"{study.linear_gain:.5g}", f"{study.linear_gain / study.bound:.5f}"),
        (
            "max ||s(w)||/||w|| incl. s(0)" if study.exact_model else "max ||s||/||w + delta||",
            f"{s['a_posteriori_max']:.5g}",
            f"{s['a_posteriori_max'] / study.bound:.5f}",
        ),
        ("||s(0)|| (no disturbance)", f"{study.settings['baseline_s_norm']:.3g}", ""),
        ("gamma (the paper's 'L2 gain')", f"{study.gamma:.5g}", f"{study.gamma / study.bound:.4g}"),
    ]
    text = (
        f"{study.settings['robot']}, {study.controller}: {len(study.samples)} signals, "
        f"bound {'holds' if study.holds else 'VIOLATED'}\n"
        + format_table(rows, width=terminal_width())
        + "\n"
        + study.claim()
    )
    _emit(args, s, study, text)
    return 0


def _run_montecarlo(args: argparse.Namespace, work: int, study, *positional, **keywords):
    """``study(*positional, **keywords)`` with the shared Monte Carlo options (duration, dt, torque
    limit, seed) in a pool of ``--jobs`` workers (no more than ``work`` runs) and a progress line."""
    from pidrobust.batch.runner import process_pool

    limit = args.torque_limit
    if isinstance(limit, np.ndarray):  # the studies compare the limit with 'urdf': give it a list
        limit = limit.tolist()
    shared = {"duration": args.duration, "dt": args.dt, "torque_limit": limit, "seed": args.seed}
    with process_pool(args.jobs, work=work) as executor, Progress() as progress:
        return study(*positional, **keywords, **shared, executor=executor, progress=progress)


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """Percentiles of error and torque over payload, mass, friction and disturbance draws (with
    ``--model``: draws from the identification's standard errors, `_montecarlo_identified`)."""
    from pidrobust.studies.analysis.montecarlo import Distributions, monte_carlo

    if args.model is not None:
        return _montecarlo_identified(args)
    d = Distributions()
    changes = {}
    if args.payload_mass is not None:
        changes["payload_mass"] = args.payload_mass
    if args.mass_scale is not None:
        changes["mass_scale"] = args.mass_scale
    if args.friction_scale is not None:
        changes["friction_scale"] = args.friction_scale
    if args.friction_models is not None:
        changes["friction_models"] = tuple(x.strip() for x in args.friction_models.split(",") if x.strip())
    d = dataclasses.replace(d, **changes)
    controllers = tuple(x.strip() for x in args.controllers.split(",") if x.strip())
    work = args.samples * max(1, len(controllers))  # the runs: no more workers than them
    study = _run_montecarlo(
        args, work, monte_carlo, _robot_arg(args), args.samples, controllers, distributions=d, gamma=args.gamma
    )
    rows = [("controller", "ok", "diverged", "saturated", "max|e| p5/p50/p95 [rad]", "peak tau p5/p50/p95 [N m]")]
    for r in study.summary_rows():
        pct = study.percentiles

        def triple(metric, r=r, pct=pct):
            vals = [r.get(f"{metric}_p{p:g}") for p in pct]
            return "/".join("-" if v is None else f"{v:.3g}" for v in vals)

        rows.append(
            (
                r["controller"],
                f"{r['finished']}/{r['runs']}",
                f"{r['diverged_fraction']:.0%}",
                f"{r['saturated_fraction']:.0%}",
                triple("max_abs_error"),
                triple("peak_torque"),
            )
        )
    text = (
        f"{study.settings['robot']}: {len(study.samples)} samples, torque limit {study.torque_limit}\n"
        + format_table(rows, width=terminal_width())
    )
    _emit(args, study.summary(), study, text)
    return 0


def _montecarlo_identified(args: argparse.Namespace) -> int:
    """``analyze montecarlo --model``: draws from the identification's standard errors, the gains
    designed on the nominal identified model; per joint max|e| against the worst-corner prediction."""
    from pidrobust.exceptions import ParameterError
    from pidrobust.studies.analysis.montecarlo_identified import RATIO, identified_monte_carlo

    if args.armature is not None:
        raise ParameterError("--armature with --model: the Monte Carlo draws the armature from the model file")
    study = _run_montecarlo(
        args,
        args.samples,
        identified_monte_carlo,
        args.robot,
        args.model,
        args.samples,
        confidence=args.confidence,
        **_lock_keys(args),
    )
    m = study.settings["model"]
    rows = [("quantity", "per joint")]
    rows.append(("predicted max|e| nominal [rad]", _v(m["predicted_error"])))
    rows.append((f"predicted max|e| +-{m['confidence']:g} sigma [rad]", _v(m["predicted_error_box"])))
    if m["finished"]:
        rows.append(("actual max|e| over the draws [rad]", _v(m["actual_max_abs_error"])))
        rows.append(("worst actual / worst corner", _v(m["worst_ratio"])))
    rows.append((f"share of all draws with ratio <= {RATIO:g}", _v(m["share_within_1_5"], ".0%")))
    text = (
        f"{study.settings['robot']} on {m['file']}: {m['finished']}/{len(study.samples)} draws finished "
        f"({', '.join(f'{k} {n}' for k, n in m['statuses'].items())}), "
        f"covariance {m['covariance']}\n" + format_table(rows, width=terminal_width())
    )
    _emit(args, study.summary(), study, text)
    return 0


# ----------------------------------------------------------------------------- parsers
def _common_options(p, controllers, default_controller, seed=True) -> None:
    """The options of gamma, sampling and attenuation: robot, controller, its gains, seed and output."""
    p.add_argument("--robot", default="paper", help="'paper', an example-robot-data name (ur5, ...) or a URDF path")
    add_armature_option(p)
    p.add_argument("--controller", default=default_controller, choices=controllers, help="control law")
    p.add_argument("--kp", type=positive_float, default=None, help="reference-error gain kp [1/s^2] (paper: 100)")
    p.add_argument("--kv", type=positive_float, default=None, help="reference-error gain kv [1/s] (paper: 20)")
    p.add_argument(
        "--m-hat", type=gain_type("m_hat"), default=None, help="robust PID nominal inertias [kg m^2], one or per joint"
    )
    if seed:
        p.add_argument("--seed", type=seed_int, default=0, help="seed of the random parts, in [0, 2**64)")
    add_output(p, "--out", folder=True, default=None, help="directory for the CSV / JSON tables and the PNG figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def register(sub) -> None:
    """Add ``analyze`` and its four sub-commands to the ``pidrobust`` parser."""
    analyze = sub.add_parser("analyze", help="tuning gamma, sampling limits, attenuation check, Monte Carlo")
    studies = analyze.add_subparsers(dest="study", required=True, parser_class=type(analyze))

    for add in (_register_gamma, _register_sampling, _register_attenuation, _register_montecarlo):
        add(studies)


#: The laws of a gamma study (their gain is gamma).
GAMMA_LAWS = ("robust-pid", "nonlinear-hinf")


def _register_gamma(studies) -> None:
    p = studies.add_parser("gamma", help="error and torque against gamma; pick gamma for an error target")
    _common_options(p, GAMMA_LAWS, "robust-pid")
    p.add_argument("--gammas", type=_gammas, default="0.01:0.3:8", help="LO:HI:N (log-spaced) or a,b,c")
    p.add_argument("--case", default="case1", help="paper case of the setting (paper arm only)")
    p.add_argument("--duration", type=positive_float, default=3.0, help="horizon [s]")
    p.add_argument(
        "--dt", type=positive_float, default=None, help="physics step [s] (default: stable for the smallest gamma)"
    )
    p.add_argument(
        "--control-period", type=positive_float, default=None, help="fixed control period [s] (multiple of dt)"
    )
    p.add_argument("--encoder-bits", type=count(64, 0), default=16, help="encoder bits per turn, 0 to 64 (0: exact q)")
    p.add_argument("--v-noise", type=nonnegative_float, default=0.01, help="velocity noise std [rad/s] (0: exact v)")
    p.add_argument("--friction", default=None, help="replaces the case's friction: " + friction_help())
    p.add_argument("--disturbance", action="append", default=None, help="e.g. constant:-10,20 (replaces the case's)")
    p.add_argument("--torque-limit", type=torque_limit, default="urdf", help="'urdf', 'none' or values [N m]")
    p.add_argument(
        "--target-error", type=positive_float, default=None, help="select the largest gamma meeting this error [rad]"
    )
    p.add_argument(
        "--metric", default="max_abs_error", choices=("max_abs_error", "norm2", "l2"), help="error of --target-error"
    )
    p.add_argument("--refine", type=count(60, 0), default=4, help="bisection steps between grid gammas")
    p.set_defaults(func=cmd_gamma)


def _register_sampling(studies) -> None:
    from pidrobust.control.laws import CONTROLLERS

    p = studies.add_parser("sampling", help="largest stable control period: predicted, refined, simulated")
    _common_options(p, tuple(c for c in CONTROLLERS if c not in ("pid", "pd-gravity")), "robust-pid", seed=False)
    p.add_argument(
        "--gamma",
        type=positive_float,
        default=None,
        help="gamma of the headline numbers [dimensionless] (paper: 0.0275)",
    )
    p.add_argument("--gammas", type=_gammas, default="0.01,0.05,0.1,0.2", help="curve gammas (LO:HI:N, a,b,c or none)")
    p.add_argument("--duration", type=positive_float, default=1.0, help="shortest simulated horizon [s]")
    p.add_argument("--periods", type=count(10**6), default=2000, help="horizon at least this many predicted periods")
    p.add_argument("--substeps", type=count(10**4), default=10, help="physics steps per control period")
    p.add_argument(
        "--rtol", type=positive_float, default=0.01, help="bisection tolerance (relative bracket width, >= 1e-6)"
    )
    p.add_argument("--delay", action="store_true", help="apply each torque one period late")
    p.set_defaults(func=cmd_sampling)


def _register_attenuation(studies) -> None:
    p = studies.add_parser("attenuation", help="measured ||s||/||w|| against the bound gamma^2")
    _common_options(p, GAMMA_LAWS, "nonlinear-hinf")
    p.add_argument("--gamma", type=positive_float, default=None, help="gamma [dimensionless] (paper: 0.0275)")
    p.add_argument("--signals", type=count(10**4, 0), default=15, help="random signals")
    p.add_argument("--search-starts", type=count(10**3, 0), default=5, help="random starts of the multi-sine search")
    p.add_argument("--search-steps", type=count(10**3, 0), default=10, help="local refinement steps")
    p.add_argument("--power-steps", type=count(10**3, 0), default=6, help="block power steps on the linearized loop")
    p.add_argument("--duration", type=positive_float, default=1.0, help="horizon [s]")
    p.add_argument(
        "--dt", type=positive_float, default=None, help="physics step = control period [s] (default 1e-4, or stable)"
    )
    p.add_argument("--amplitude", type=number_range, default=(0.1, 50.0), help="RMS torque range LO,HI [N m]")
    p.set_defaults(func=cmd_attenuation)


def _register_montecarlo(studies) -> None:
    p = studies.add_parser("montecarlo", help="percentiles over payload, mass, friction and disturbance draws")
    p.add_argument("--robot", default="paper", help="'paper', an example-robot-data name or a URDF path")
    add_armature_option(p)
    add_lock_options(p)
    p.add_argument(
        "--controllers", default="robust-pid,nonlinear-hinf,computed-torque", help="control laws, comma-separated"
    )
    p.add_argument("--samples", type=count(10**5), default=8, help="number of draws")
    p.add_argument(
        "--gamma", type=positive_float, default=None, help="gamma of the gamma laws [dimensionless] (paper: 0.0275)"
    )
    p.add_argument("--duration", type=positive_float, default=2.0, help="horizon [s]")
    p.add_argument(
        "--dt", type=positive_float, default=None, help="physics step [s] (default: stable for every controller)"
    )
    p.add_argument(
        "--torque-limit", type=torque_limit, default="urdf", help="applied limit: 'urdf', 'none' or values [N m]"
    )
    p.add_argument("--payload-mass", type=number_range, default=None, help="LO,HI [kg] (default 0,1)")
    p.add_argument("--mass-scale", type=number_range, default=None, help="LO,HI factor on the masses (default 0.9,1.1)")
    p.add_argument("--friction-models", default=None, help="subset of none,static,dahl,lugre,stribeck (default: all)")
    p.add_argument(
        "--friction-scale", type=number_range, default=None, help="LO,HI factor on the friction (default 0.5,1.5)"
    )
    p.add_argument(
        "--confidence",
        type=positive_float,
        default=3.0,
        help="with --model: half-width of the design's box [standard errors] (draws: the model's se)",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the draws, in [0, 2**64)")
    p.add_argument("--jobs", type=count(1024), default=1, help="worker processes (1: in process)")
    add_output(p, "--out", folder=True, default=None, help="directory for the CSV / JSON tables and the PNG figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_montecarlo)
