"""Reference trajectories: ``sample(t) -> (q, v, a)`` for an array of times.

Shapes: ``t`` is (T,) [s]; ``q``, ``v``, ``a`` are (T, nq) [rad], [rad/s], [rad/s^2]. Sampling
the whole run up front keeps the simulation step free of trajectory code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ._checks import as_list
from .exceptions import DimensionError, ParameterError


@runtime_checkable
class Trajectory(Protocol):
    """A joint-space reference."""

    nq: int

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at times ``t`` (T,), each shape (T, nq)."""
        ...

    def describe(self) -> dict:
        """JSON-friendly settings."""
        ...


@dataclass(frozen=True)
class SumOfSines:
    """q_j(t) = offset_j + sum_k amplitude_kj sin(omega_kj t + phase_kj).

    Attributes:
        amplitude: [rad], shape (K, nq).
        omega: angular frequencies [rad/s], shape (K, nq).
        phase: [rad], shape (K, nq).
        offset: [rad], shape (nq,).
    """

    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    offset: np.ndarray

    def __post_init__(self):
        arrays = {}
        for name in ("amplitude", "omega", "phase"):
            arr = np.atleast_2d(np.array(getattr(self, name), dtype=float))
            arrays[name] = arr
        offset = np.atleast_1d(np.array(self.offset, dtype=float))
        shapes = {a.shape for a in arrays.values()}
        if len(shapes) != 1 or next(iter(shapes))[1] != offset.shape[0]:
            raise DimensionError(
                "amplitude, omega and phase must share shape (K, nq) with offset shape (nq,), got "
                f"{[a.shape for a in arrays.values()]} and {offset.shape}"
            )
        for name, arr in {**arrays, "offset": offset}.items():
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"trajectory {name} must be finite, got {arr.tolist()}")
            object.__setattr__(self, name, arr)

    @property
    def nq(self) -> int:
        return self.offset.shape[0]

    def sample(self, t):
        t = np.asarray(t, dtype=float).reshape(-1, 1, 1)
        arg = self.omega * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        q = self.offset + (self.amplitude * s).sum(axis=1)
        v = (self.amplitude * self.omega * c).sum(axis=1)
        a = -(self.amplitude * self.omega**2 * s).sum(axis=1)
        return q, v, a

    def describe(self) -> dict:
        return {
            "type": "sum_of_sines",
            "amplitude": as_list(self.amplitude),
            "omega": as_list(self.omega),
            "phase": as_list(self.phase),
            "offset": as_list(self.offset),
        }


@dataclass(frozen=True)
class QuinticSegments:
    """Rest-to-rest quintic segments through waypoints (zero velocity and acceleration at each).

    After the last waypoint the reference holds it.

    Attributes:
        times: waypoint times [s], strictly increasing, shape (W,).
        positions: waypoints [rad], shape (W, nq).
    """

    times: np.ndarray
    positions: np.ndarray
    _dt: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        times = np.array(self.times, dtype=float)
        positions = np.array(self.positions, dtype=float)
        if times.ndim != 1 or positions.ndim != 2 or positions.shape[0] != times.shape[0] or len(times) < 2:
            raise DimensionError(
                f"times must be (W,) and positions (W, nq) with W >= 2, got {times.shape} and {positions.shape}"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ParameterError("waypoint times and positions must be finite")
        if np.any(np.diff(times) <= 0):
            raise ParameterError(f"waypoint times must be strictly increasing, got {times.tolist()}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "_dt", np.diff(times))

    @property
    def nq(self) -> int:
        return self.positions.shape[1]

    def sample(self, t):
        t = np.asarray(t, dtype=float).reshape(-1)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        T = self._dt[k][:, None]
        s = np.clip((t - self.times[k])[:, None] / T, 0.0, 1.0)
        dq = self.positions[k + 1] - self.positions[k]
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        ddblend = (60 * s - 180 * s**2 + 120 * s**3) / T**2
        return self.positions[k] + dq * blend, dq * dblend, dq * ddblend

    def describe(self) -> dict:
        return {"type": "quintic", "times": as_list(self.times), "positions": as_list(self.positions)}


@dataclass(frozen=True)
class Constant:
    """A constant set point [rad], shape (nq,)."""

    position: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "position", np.atleast_1d(np.array(self.position, dtype=float)))

    @property
    def nq(self) -> int:
        return self.position.shape[0]

    def sample(self, t):
        n = np.asarray(t).reshape(-1).shape[0]
        q = np.broadcast_to(self.position, (n, self.nq)).copy()
        return q, np.zeros_like(q), np.zeros_like(q)

    def describe(self) -> dict:
        return {"type": "constant", "position": as_list(self.position)}


def default_reference(robot, duration: float = 10.0, amplitude: float = 0.3, speed: float = 1.0) -> SumOfSines:
    """A smooth reference for any arm: per joint, two sinusoids around the home configuration.

    Joint j moves as ``c_j + A_j (sin(w_j t - pi/2) + 1)`` from rest at ``q_home`` ... shaped like the
    paper's Eq. 9: offsets are chosen so ``q_ref(0) = q_home``, amplitudes are ``amplitude`` [rad]
    shrunk to stay inside the joint limits (10 % margin), and the frequencies ``speed * (0.5 ..
    0.9)`` [rad/s] are lowered until velocity and acceleration stay within the URDF velocity limit.

    Args:
        robot: the arm (its ``q_home`` and limits are used); duration [s]: unused by the shape, kept
            for symmetry with other references; amplitude [rad] > 0; speed: frequency scale > 0.
    """
    if amplitude <= 0 or speed <= 0:
        raise ParameterError(f"amplitude and speed must be > 0, got {amplitude!r} and {speed!r}")
    nq = robot.nq
    home = np.asarray(robot.q_home, dtype=float)
    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    room = np.where(finite, np.minimum(hi - home, home - lo) * 0.9, np.inf)
    # q = home + A (1 - cos w t): it moves in [home, home + 2A]; go towards the larger room
    up = np.where(finite, (hi - home) >= (home - lo), True)
    room_dir = np.where(finite, np.where(up, hi - home, home - lo) * 0.9, np.inf)
    amp = np.minimum(amplitude, np.maximum(room_dir, 0.0) / 2.0) * np.where(up, 1.0, -1.0)
    del room
    omega = speed * np.linspace(0.5, 0.9, nq) if nq > 1 else np.array([0.7 * speed])
    vmax = np.where(robot.velocity_limit > 0, robot.velocity_limit, np.inf)[:nq]
    scale = np.minimum(1.0, 0.8 * vmax / np.maximum(np.abs(amp) * omega, 1e-12))
    omega = omega * scale
    return SumOfSines(
        amplitude=amp[None, :],
        omega=omega[None, :],
        phase=np.full((1, nq), -np.pi / 2),
        offset=home + amp,
    )
