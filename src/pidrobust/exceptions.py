"""pidrobust's errors: one small hierarchy, each also a built-in exception type.

Every message names what was wrong (the argument, link or joint), the expected and the
received value, and what to do about it.
"""

from __future__ import annotations

import numpy as np


class PidRobustError(Exception):
    """Base class of every error raised on purpose by pidrobust."""


class RobotLoadError(PidRobustError, ValueError):
    """A robot description could not be loaded or is physically invalid."""


class DimensionError(PidRobustError, ValueError):
    """An array has the wrong shape for the robot or the setting it belongs to."""


class ParameterError(PidRobustError, ValueError):
    """A gain, coefficient or setting is out of its valid range."""


class UnstableSettingsError(PidRobustError, ValueError):
    """The requested gains and step / control period would make the simulation unstable.

    Attributes:
        max_stable_period: the largest stable control period [s] for these gains.
    """

    def __init__(self, message: str, max_stable_period: float):
        super().__init__(message)
        self.max_stable_period = float(max_stable_period)


class SimulationDiverged(PidRobustError, RuntimeError):
    """The simulated state became non-finite or left its sane bound.

    Attributes:
        time: simulation time [s] of the first bad step.
        step: index of that physics step.
        reason: what was detected.
        q, v: the state at that step, shape (..., nq) and (..., nv).
    """

    def __init__(self, time: float, step: int, reason: str, q=None, v=None):
        self.time = float(time)
        self.step = int(step)
        self.reason = reason
        self.q = None if q is None else np.array(q)
        self.v = None if v is None else np.array(v)
        super().__init__(f"simulation diverged at t = {self.time:.6g} s (step {self.step}): {reason}")


class ResultFileError(PidRobustError, ValueError):
    """A saved result file is missing, unreadable or not a pidrobust result."""


class LogFileError(ParameterError):
    """A robot's log (CSV, npz, result file, ROS 2 bag) cannot be read, or its data cannot be
    identified from: the message names the file, the column or joint, and what to do."""


class ViewerError(PidRobustError, RuntimeError):
    """The Meshcat viewer cannot work: meshcat is missing, or its server did not start or answer."""
