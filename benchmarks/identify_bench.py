"""The identification figures of ``benchmarks/bench.py --only identify``.

- ``identify_linear_seconds``: ``pidrobust.identify`` on 20 000 prepared samples x 7 joints (Panda,
  fingers locked: a multi-sine per joint, torques from RNEA + armature + viscous / Coulomb friction
  + 1 % noise), viscous + Coulomb friction and armature, plain least squares: the regressor, the
  fit, the standard errors and the residuals;
- ``identify_consistent_seconds``: the same, physically consistent (the default);
  ``identify_cpu_seconds``: the CPU time of both (this VM's wall time runs 2-5x its CPU time when
  the other agents load both cores: BLAS threads wait);
- ``real_panda``: on the real Panda log of Gaz et al. (2019, RA-L 4(4); ``../shared/data``, or
  ``PIDROBUST_DATA``), fitted on the first 60 % by time, the RMS residual per joint [N m] on the last
  40 % of: ours (consistent), ours with the sigmoid friction, plain least squares (ours, computed
  here), and the published model (its DH inertias and sigmoid friction, `panda_gaz`).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

import pidrobust
from pidrobust.identify.preprocess import Samples

HERE = Path(__file__).resolve().parent
DATA = Path(os.environ.get("PIDROBUST_DATA", HERE.parents[0].parent / "shared" / "data")) / "panda-gaz-2019"


def synthetic_samples(robot, n: int = 20000, seed: int = 0) -> Samples:
    """n samples at 1 kHz of a multi-sine per joint with torques from the model + friction + 1 % noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    w = 2 * np.pi * np.array([0.1, 0.3, 0.5])[:, None] * (1 + 0.05 * np.arange(robot.nv))
    amp, phase = 0.4 / np.array([1, 3, 5])[:, None] * np.ones(robot.nv), rng.uniform(0, 6.28, (3, robot.nv))
    arg = w[None] * t[:, None, None] + phase[None]
    q = np.asarray(robot.q_home) + 0.5 * np.sum(amp * np.sin(arg), axis=1)
    v = 0.5 * np.sum(amp * w * np.cos(arg), axis=1)
    a = -0.5 * np.sum(amp * w**2 * np.sin(arg), axis=1)
    armed = robot.with_armature(0.03)
    tau = np.array([armed.inverse_dynamics(*s) for s in zip(q, v, a, strict=True)]) + 0.1 * v + 0.3 * np.sign(v)
    tau += 0.01 * np.sqrt(np.mean(tau**2, axis=0)) * rng.standard_normal(tau.shape)
    return Samples(t, q, v, a, tau, tau)


def timed(samples, robot, **kwargs) -> tuple[float, float]:
    """(wall, CPU) seconds of one identification."""
    start, cpu = time.perf_counter(), time.process_time()
    pidrobust.identify(samples, robot, armature=True, **kwargs)
    return time.perf_counter() - start, time.process_time() - cpu


def real_panda() -> dict | None:
    """The held-out RMS per joint of the four models, or None without the data."""
    log_path = DATA / "exciting_traj_1.npz"
    if not log_path.is_file():
        return None
    sys.path.insert(0, str(HERE))
    from panda_gaz import published_torque

    from pidrobust.identify.preprocess import prepare, split_by_time
    from pidrobust.io.logs import read_log

    robot = pidrobust.load_robot("panda", lock_fingers=True)
    fit_log, check_log = split_by_time(read_log(log_path, robot=robot), 0.6)
    out = {}
    variants = (
        ("ours", {}),
        ("ours_sigmoid", {"friction": "sigmoid"}),
        ("ours_unweighted", {"weighted": False}),
        ("plain_ls", {"constrained": False, "weighted": False}),
    )
    for name, kwargs in variants:
        ident = pidrobust.identify(fit_log, robot, validate=check_log, armature=True, **kwargs)
        out[name] = ident.residuals["validation"]["rms"].tolist()
    check = prepare(check_log)
    res = check.tau_raw - published_torque(DATA / "published_model.json", check)
    out["published"] = np.sqrt(np.mean(res**2, axis=0)).tolist()
    return out


def measure_identify(repeat: int = 3) -> dict:
    """The identification figures (module doc); timings are medians over ``repeat`` runs."""
    robot = pidrobust.load_robot("panda", lock_fingers=True)
    samples = synthetic_samples(robot)
    timed(samples, robot, constrained=False)  # warm-up: imports, caches
    linear = sorted(timed(samples, robot, constrained=False) for _ in range(repeat))[repeat // 2]
    consistent = sorted(timed(samples, robot) for _ in range(repeat))[repeat // 2]
    return {
        "identify_linear_seconds": linear[0],
        "identify_consistent_seconds": consistent[0],
        "identify_cpu_seconds": {"linear": linear[1], "consistent": consistent[1]},
        "real_panda": real_panda(),
    }
