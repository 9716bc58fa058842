"""Issue 35, "logged in closed loop": what identifying from a log recorded under the toolkit's own
robust PID does to the identified parameters, and what the closed-loop refinement (DIDIM,
``identify(..., refine="closed-loop")``) does about it.

UR5 (or ``--robot panda``, fingers locked) tracks a ``design_excitation`` trajectory (seeded) on
a "true" plant (viscous + Coulomb friction and armature different per joint, `truth_of`) under
the robust PID designed on the URDF (10 kHz control), logged at 1 kHz with the position
measurement ``--noise`` [rad] (then a 2^-16 rad encoder) and 0.05 N m of torque-sensor noise. Per
seed, three logs of the same motion:

- ``open``: the noise is not fed back (the controller measures exactly), the log's q has it;
- ``closed``: the controller measures q with the noise, the log holds the controller's own draws
  (``sensor_log(draws="controller")``: a robot logging what its controller saw);
- ``closed, independent``: the toolkit's default log of that run (the log's own draws, same
  statistics);

each identified (armature and viscous-Coulomb friction, physically consistent) with v from the
differences of the logged q (the log's velocity left out: an encoder-only robot) and, for the closed
loop, refined (``refine="closed-loop"`` with the run's spec). Prints per parameter family the mean
and the spread over the seeds of the relative error: viscous and Coulomb per joint (worst joint's
mean), armature where the data see it alone, and the inertial base parameters as
``||b - b_true|| / ||b_true||``.

Run: ``python benchmarks/closed_loop_bias.py [--robot ur5] [--seeds 6] [--noise 1e-5] [--duration 9]``
(minutes; ``--save FILE.json`` keeps every seed's errors).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import pidrobust
from pidrobust.identify.excitation import design_excitation
from pidrobust.identify.regressor import inertial_parameters
from pidrobust.io.log_writer import sensor_log
from pidrobust.io.logs import JointLog
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.model.trajectory import save_trajectory_csv

ARMATURE = np.array([0.05, 0.04, 0.03, 0.02, 0.015, 0.01])
VISCOUS = np.array([1.5, 1.4, 1.2, 0.3, 0.28, 0.26])
COULOMB = np.array([2.2, 2.4, 2.0, 0.45, 0.5, 0.55])
#: How each arm loads (Panda: fingers locked).
ARMS = {"ur5": {}, "panda": {"lock_fingers": True}}
RESOLUTION, TORQUE_NOISE, DEAD_BAND = 2.0**-16, 0.05, 0.05


def _values(x) -> str:
    return ",".join(repr(float(v)) for v in x)


def truth_of(robot) -> dict:
    """The hidden plant's armature [kg m^2], viscous [N m s/rad] and Coulomb [N m] per joint: UR5's
    as in docs/workflow.md; another arm's 0.05-0.01 kg m^2 and, as tests/identify/_logs.py's
    ``known_friction``, 1-0.6 % (viscous) and 1.5-2.5 % (Coulomb) of its effort limits."""
    if robot.name == "ur5":
        return {"armature": ARMATURE, "viscous": VISCOUS, "coulomb": COULOMB}
    j, effort = np.arange(robot.nv), robot.effort_limit
    return {
        "armature": np.linspace(0.05, 0.01, robot.nv),
        "viscous": 0.01 * effort * (1 - 0.06 * j),
        "coulomb": 0.015 * effort * (1 + 0.1 * j),
    }


def true_spec(robot, trajectory: str, duration: float, noise: float, seed: int) -> dict:
    """The run's scenario spec: the true plant, the robust PID designed on the URDF with the armature."""
    truth = truth_of(robot)
    return {
        "robot": robot.name,
        **ARMS.get(robot.name, {}),
        "trajectory": trajectory,
        "duration": duration,
        "dt": 1e-4,
        "log_every": 10,
        "armature": _values(truth["armature"]),
        "friction": f"static:viscous={_values(truth['viscous'])},coulomb={_values(truth['coulomb'])},smoothing=0.01",
        "noise": noise,
        "resolution": RESOLUTION,
        "seed": seed,
    }


def relative_errors(fitted, robot) -> dict:
    """Per family: relative errors of a `Fitted` of ``robot`` against the true plant (see the module doc)."""
    values = truth_of(robot)
    truth = robot.with_armature(values["armature"])
    layout = fitted.layout
    theta = np.zeros(layout.size)
    theta[layout.block("inertial")] = inertial_parameters(truth)
    for block in ("armature", "viscous", "coulomb"):
        theta[layout.block(block)] = values[block]
    true_base, base = fitted.base.base_parameters(theta), fitted.base_values
    heads = [n.split(" ")[0] for n in fitted.base.names]
    inertial = [i for i, h in enumerate(heads) if h.split(".")[-1] not in ("armature", "viscous", "coulomb", "offset")]
    alone = np.array([f"{joint}.armature" in fitted.base.names for joint in layout.joints])
    return {
        "viscous": fitted.friction[:, 0] / values["viscous"] - 1,
        "coulomb": fitted.friction[:, 1] / values["coulomb"] - 1,
        "armature": np.where(alone, fitted.armature / values["armature"] - 1, np.nan),
        "inertial": np.array(
            [np.linalg.norm(base[inertial] - true_base[inertial]) / np.linalg.norm(true_base[inertial])]
        ),
    }


def logs_of(spec: dict, seed: int):
    """{case: (JointLog without v, the spec it was run with)} for one seed."""
    out = {}
    closed = build_scenario(spec)
    open_spec = {**spec, "noise": 0.0, "resolution": 0.0}
    run_closed = pidrobust.simulate(closed)
    run_open = pidrobust.simulate(build_scenario(open_spec))
    for case, run, draws in (
        ("open", run_open, "independent"),
        ("closed", run_closed, "controller"),
        ("closed, independent", run_closed, "independent"),
    ):
        t, q, _, tau, names = sensor_log(run, closed.measurement, TORQUE_NOISE, seed, draws=draws)
        out[case] = (JointLog(t, q, None, tau, names, case), spec if case != "open" else open_spec)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=ARMS, default="ur5")
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--noise", type=float, default=1e-5, help="position measurement noise std [rad]")
    parser.add_argument("--duration", type=float, default=9.0, help="the excitation's length [s]")
    parser.add_argument("--save", default=None, metavar="FILE.json", help="write every seed's errors here")
    parser.add_argument("--iterations", type=int, default=200, help="the excitation optimiser's iterations (one start)")
    args = parser.parse_args()
    arm = pidrobust.load_robot(args.robot, **ARMS[args.robot])
    excite = design_excitation(
        arm, duration=args.duration, starts=1, iterations=args.iterations, seed=0, time_limit=600
    )
    print(f"excitation: {args.duration:g} s, condition number {excite.condition:.4g}")
    errors: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        trajectory = str(Path(tmp) / "excite.csv")
        save_trajectory_csv(trajectory, excite.times, excite.q, arm.joint_names, excite.v, excite.a)
        for seed in range(args.seeds):
            start = time.perf_counter()
            spec = true_spec(arm, trajectory, args.duration, args.noise, seed)
            for case, (log, run_spec) in logs_of(spec, seed).items():
                ident = pidrobust.identify(log, arm, armature=True, dead_band=DEAD_BAND)
                errors.setdefault(case, []).append(relative_errors(ident.fitted, arm))
                if case == "open":
                    continue
                refined = pidrobust.identify(
                    log, arm, armature=True, dead_band=DEAD_BAND, refine="closed-loop", spec=run_spec
                )
                r = refined.refinement
                if any("cannot be simulated" in n for n in refined.notes):
                    print(
                        f"seed {seed} {case}: the least-squares model's loop cannot be simulated: started from the design model"
                    )
                errors.setdefault(f"{case} + refine", []).append(relative_errors(refined.fitted, arm))
                print(
                    f"seed {seed} {case}: {r.iterations} refinement iterations, torque output error "
                    f"{r.torque_error[0]:.4g} -> {np.sqrt(np.mean(r.torque_error_after**2)):.4g} N m ({r.stopped})"
                )
            print(f"seed {seed}: {time.perf_counter() - start:.0f} s")
    report(errors, args.robot, args.noise, args.seeds)
    if args.save:
        plain = {
            case: [{k: np.asarray(v).tolist() for k, v in r.items()} for r in rows] for case, rows in errors.items()
        }
        Path(args.save).write_text(json.dumps({"noise": args.noise, "errors": plain}), encoding="utf-8")


def report(errors: dict, arm: str, noise: float, seeds: int) -> None:
    """Per case and family: the RMS relative error over the seeds and joints (the joints' median, and
    the worst joint), and the mean error of the joint whose mean is the most significant (mean / its
    standard error over the seeds). A joint whose armature the data never see alone is nan on every
    seed and left out (numpy's empty-slice warnings for it are not printed)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        _report(errors, arm, noise, seeds)


def _report(errors: dict, arm: str, noise: float, seeds: int) -> None:
    print(
        f"\n{arm}, noise {noise:g} rad, {seeds} seeds: relative error [%], RMS over seeds: median over joints / worst"
    )
    print(f"{'case':<30}" + "".join(f"{f:>18}" for f in ("viscous", "Coulomb", "armature", "inertial base")))
    for case, rows in errors.items():
        cells = []
        for family in ("viscous", "coulomb", "armature", "inertial"):
            rms = np.sqrt(np.nanmean(np.array([r[family] for r in rows]) ** 2, axis=0))
            cells.append(f"{100 * np.nanmedian(rms):.1f} / {100 * np.nanmax(rms):.1f}")
        print(f"{case:<30}" + "".join(f"{c:>18}" for c in cells))
    print("mean error [%] +- its standard error over the seeds, the joint whose mean is the most significant")
    for case, rows in errors.items():
        cells = []
        for family in ("viscous", "coulomb", "armature", "inertial"):
            x = np.array([r[family] for r in rows])
            mean, se = np.nanmean(x, axis=0), np.nanstd(x, axis=0, ddof=1) / np.sqrt(len(x))
            j = int(np.nanargmax(np.abs(mean) / np.where(se > 0, se, np.inf))) if np.any(se > 0) else 0
            cells.append(f"{100 * mean[j]:+.1f}+-{100 * se[j]:.1f}" + (f" j{j + 1}" if x.shape[1] > 1 else ""))
        print(f"{case:<30}" + "".join(f"{c:>18}" for c in cells))


if __name__ == "__main__":
    main()
