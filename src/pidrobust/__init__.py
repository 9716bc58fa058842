"""pidrobust: joint-space tracking of robot arms under friction, disturbances and payload
uncertainty, with the decentralized robust H-infinity PID of the paper, on Pinocchio.

The package is layered; each folder imports only from those below it (checked in CI):

    cli       one module per command (nothing imports it)
    studies   the paper (constants, closed forms, cases, reproduction) and the analyses
    viz       Meshcat and matplotlib            batch   many scenarios: executors, sweeps
    io        the spec grammar (text, TOML, dict) and files
    sim       Scenario, the step loop, results
    control   laws, gain schema, design         plant   friction, disturbances, measurement
    dynamics  forward dynamics of many rows, the stability rule
    model     Robot, the one loader and its registry, URDF checks, references

This module is the public façade: what the README's examples need.
"""

import os as _os
import sys as _sys

# Pinocchio's parallel dynamics (abaInParallel / rneaInParallel) use OpenMP (GNU libgomp). With
# the default active wait its idle threads spin between calls for a long time and starve the
# Python thread that runs the rest of the batch step (43k vs 123k scenario-steps/s on 2 cores,
# measured with the NumPy step); with a passive wait and no spinning at all, each of a step's
# parallel calls pays a thread wake-up (1000 Panda scenarios in 10 groups: 0.30 M/s). A passive
# wait after a short spin (GOMP_SPINCOUNT = 1e5 iterations, well under a millisecond) bridges the
# calls within a step and sleeps between steps: 0.42 M/s. libgomp reads these once, when it is
# loaded (at ``import pinocchio``, which the line below the block triggers): they cannot be set
# later where batches start, hence here. Only what the user did not set, only when Pinocchio is
# not loaded yet (afterwards they would change nothing in this process), and not at all with
# PIDROBUST_OPENMP_DEFAULTS=0 in the environment.
if _os.environ.get("PIDROBUST_OPENMP_DEFAULTS", "1") != "0" and "pinocchio" not in _sys.modules:
    _os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    _os.environ.setdefault("GOMP_SPINCOUNT", "100000")

from pidrobust.batch.sweep import sweep  # noqa: E402
from pidrobust.control.laws import CONTROLLERS, Controller, make_controller  # noqa: E402
from pidrobust.exceptions import (  # noqa: E402
    DimensionError,
    ParameterError,
    PidRobustError,
    ResultFileError,
    RobotLoadError,
    SimulationDiverged,
    UnstableSettingsError,
    ViewerError,
)
from pidrobust.model.loader import load_robot  # noqa: E402
from pidrobust.model.robot import Robot  # noqa: E402
from pidrobust.sim.result import Result  # noqa: E402
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch  # noqa: E402
from pidrobust.studies import analysis, paper  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "CONTROLLERS",
    "Controller",
    "DimensionError",
    "ParameterError",
    "PidRobustError",
    "Result",
    "ResultFileError",
    "Robot",
    "RobotLoadError",
    "Scenario",
    "SimulationDiverged",
    "UnstableSettingsError",
    "ViewerError",
    "analysis",
    "load_robot",
    "make_controller",
    "paper",
    "simulate",
    "simulate_batch",
    "sweep",
]
