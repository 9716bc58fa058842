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

# The façade's names are imported on first use (PEP 562): ``import pidrobust.cli.main`` stays light,
# so that the command installs its Ctrl-C / SIGTERM handlers before the heavy imports (Pinocchio,
# numba, the studies), and a signal during them is handled like any other (issue 23).
_LAZY = {
    "sweep": "pidrobust.batch.sweep",
    "CONTROLLERS": "pidrobust.control.laws",
    "Controller": "pidrobust.control.laws",
    "make_controller": "pidrobust.control.laws",
    "DimensionError": "pidrobust.exceptions",
    "ParameterError": "pidrobust.exceptions",
    "PidRobustError": "pidrobust.exceptions",
    "ResultFileError": "pidrobust.exceptions",
    "RobotLoadError": "pidrobust.exceptions",
    "SimulationDiverged": "pidrobust.exceptions",
    "UnstableSettingsError": "pidrobust.exceptions",
    "ViewerError": "pidrobust.exceptions",
    "load_robot": "pidrobust.model.loader",
    "Robot": "pidrobust.model.robot",
    "Result": "pidrobust.sim.result",
    "Scenario": "pidrobust.sim.simulate",
    "simulate": "pidrobust.sim.simulate",
    "simulate_batch": "pidrobust.sim.simulate",
}
#: Sub-packages the façade names.
_MODULES = {"analysis": "pidrobust.studies.analysis", "paper": "pidrobust.studies.paper"}


def __getattr__(name: str):
    import importlib

    if name in _LAZY or name in _MODULES:
        value = importlib.import_module(_MODULES[name]) if name in _MODULES else None
        value = getattr(importlib.import_module(_LAZY[name]), name) if value is None else value
        globals()[name] = value
        return value
    try:  # a sub-package used as an attribute (pidrobust.studies.paper.cases) before its import
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_MODULES))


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
