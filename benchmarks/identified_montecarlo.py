"""Issue 35's Monte Carlo check of the design on an identified model: does the worst-corner
prediction of the +-3 sigma box cover true plants drawn from the identification's uncertainty?

Per arm (UR5, Panda with its fingers locked): excite (``design_excitation``), run the excitation on a
"true" plant (viscous + Coulomb friction, armature, 1 kg at the flange) under the robust PID designed
on the URDF, log it as sensors would (``sensor_log``: 2^-16 rad encoder, torque noise), identify
(armature and friction), design on the identified model (``box_prediction`` at +-3 sigma), then draw
``--draws`` true plants from the identification's standard errors (armature, viscous, Coulomb:
independent normals, truncated at 0; the inertias stay the identified ones: the model file holds
no covariance of them) and simulate each with the designed gains. Prints, per arm, in how many draws
the simulated max|e| / worst-corner prediction is <= 1.5 on every joint above 1e-5 rad (the issue:
at least 95 of 100).

Run: ``python benchmarks/identified_montecarlo.py [--draws 100] [--duration 8]`` (minutes).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import pidrobust
from pidrobust.identify.excitation import design_excitation
from pidrobust.identify.model_file import model_toml
from pidrobust.io.log_writer import sensor_log
from pidrobust.io.logs import JointLog
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.model.trajectory import save_trajectory_csv
from pidrobust.studies.analysis.montecarlo_identified import identified_monte_carlo

ARMS = {"ur5": {}, "panda": {"lock_fingers": True}}


def _values(x) -> str:
    return ",".join(repr(float(v)) for v in x)


def measure(name: str, draws: int, duration: float, folder: Path, seed: int = 0) -> dict:
    t0 = time.perf_counter()
    robot = pidrobust.load_robot(name, **ARMS[name])
    effort, j = robot.effort_limit, np.arange(robot.nv)
    fv, fc = 0.01 * effort * (1 - 0.06 * j), 0.015 * effort * (1 + 0.1 * j)
    armature = np.linspace(0.05, 0.01, robot.nv)
    ex = design_excitation(robot, duration=duration, starts=1, iterations=60, seed=seed)
    traj = str(save_trajectory_csv(folder / f"{name}.csv", ex.times, ex.q, robot.joint_names, ex.v, ex.a))
    run = {"robot": name, "lock_fingers": bool(ARMS[name]), "trajectory": traj, "duration": duration, "dt": 1e-4}
    truth = {
        "armature": armature.tolist(),
        "friction": f"static:viscous={_values(fv)},coulomb={_values(fc)},smoothing=0.01",
        "payload": f"{robot.entry.flange}:1.0@0,0,0.05",
    }
    scenario = build_scenario({**run, **truth, "resolution": 2.0**-16, "log_every": 10})
    result = pidrobust.simulate(scenario)
    t, q, v, tau, names = sensor_log(result, scenario.measurement, torque_noise=0.002 * effort.max(), seed=seed)
    ident = pidrobust.identify(JointLog(t, q, v, tau, names, "simulated"), robot, armature=True)
    model_path = folder / f"{name}.toml"
    model_path.write_text(model_toml(ident))
    study = identified_monte_carlo(
        name,
        str(model_path),
        draws,
        duration=duration,
        dt=1e-4,
        seed=seed,
        lock_fingers=bool(ARMS[name]),
        trajectory=traj,
    )
    m = study.settings["model"]
    ratio = np.array([r.metrics.max_abs_error for r in study.records["robust-pid"] if r.ok]) / m["predicted_error_box"]
    return {
        "robot": name,
        "excitation_condition": ex.condition,
        "draws": draws,
        "statuses": m["statuses"],
        "within_1_5": m["draws_within_1_5_every_joint"],
        "worst_ratio_per_joint": np.round(ratio.max(axis=0), 3).tolist(),
        "median_ratio_per_joint": np.round(np.median(ratio, axis=0), 3).tolist(),
        "box_over_nominal": np.round(np.divide(m["predicted_error_box"], m["predicted_error"]), 3).tolist(),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=100)
    parser.add_argument("--duration", type=float, default=8.0)
    parser.add_argument("--robots", default="ur5,panda")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        for name in args.robots.split(","):
            print(measure(name.strip(), args.draws, args.duration, Path(folder)), flush=True)


if __name__ == "__main__":
    main()
