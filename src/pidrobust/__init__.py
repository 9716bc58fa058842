"""pidrobust: joint-space tracking of robot arms under friction, disturbances and payload
uncertainty, with the decentralized robust H-infinity PID of the paper, on Pinocchio."""

from . import paper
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
