"""pidrobust: joint-space tracking of robot arms under friction, disturbances and payload
uncertainty, with the decentralized robust H-infinity PID of the paper, on Pinocchio."""

import os as _os

# Pinocchio's parallel dynamics (abaInParallel / rneaInParallel) use OpenMP. With the default
# active wait, its idle threads spin between calls and starve the Python thread that runs the
# rest of the batch step: measured 43k vs 123k scenario-steps/s on 2 cores. The runtime reads
# this when Pinocchio is first imported; set OMP_WAIT_POLICY yourself to override.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from . import paper  # noqa: E402
from .exceptions import (
    DimensionError,
    ParameterError,
    PidRobustError,
    ResultFileError,
    RobotLoadError,
    SimulationDiverged,
    UnstableSettingsError,
    ViewerError,
)
from .robot import Robot, load_robot

__version__ = "0.1.0"

__all__ = [
    "DimensionError",
    "ParameterError",
    "PidRobustError",
    "ResultFileError",
    "Robot",
    "RobotLoadError",
    "SimulationDiverged",
    "UnstableSettingsError",
    "ViewerError",
    "load_robot",
    "paper",
]
