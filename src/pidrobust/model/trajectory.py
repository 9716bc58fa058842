"""Reference trajectories: ``sample(t) -> (q, v, a)`` for an array of times.

Shapes: ``t`` is (T,) [s]; ``q``, ``v``, ``a`` are (T, nq) [rad], [rad/s], [rad/s^2]. Sampling
the whole run up front keeps the simulation step free of trajectory code.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.interpolate

from pidrobust._checks import as_list, per_joint, scalar
from pidrobust.exceptions import DimensionError, ParameterError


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
            arrays[name] = np.atleast_2d(per_joint(getattr(self, name), f"trajectory {name}"))
        offset = np.atleast_1d(per_joint(self.offset, "trajectory offset"))
        shapes = {a.shape for a in arrays.values()}
        if len(shapes) != 1 or next(iter(shapes))[1] != offset.shape[0]:
            raise DimensionError(
                "amplitude, omega and phase must share shape (K, nq) with offset shape (nq,), got "
                f"{[a.shape for a in arrays.values()]} and {offset.shape}"
            )
        for name, arr in {**arrays, "offset": offset}.items():  # finite numbers: per_joint checked them
            object.__setattr__(self, name, arr)

    @property
    def nq(self) -> int:
        return self.offset.shape[0]

    def sample(self, t):
        t = np.asarray(t, dtype=float).reshape(-1, 1, 1)
        arg = self.omega * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        # the sums over the harmonics k as einsum: 2.3x faster than .sum(axis=1) for a few harmonics
        # (the simulator samples every chunk's references), the same numbers
        A = self.amplitude
        q = self.offset + np.einsum("tkj,kj->tj", s, A)
        v = np.einsum("tkj,kj->tj", c, A * self.omega)
        a = -np.einsum("tkj,kj->tj", s, A * self.omega**2)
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
        times = per_joint(self.times, "waypoint times [s]")
        positions = per_joint(self.positions, "waypoint positions [rad or m]")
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
        object.__setattr__(self, "position", np.atleast_1d(per_joint(self.position, "set point [rad or m]")))

    @property
    def nq(self) -> int:
        return self.position.shape[0]

    def sample(self, t):
        n = np.asarray(t).reshape(-1).shape[0]
        q = np.broadcast_to(self.position, (n, self.nq)).copy()
        return q, np.zeros_like(q), np.zeros_like(q)

    def describe(self) -> dict:
        return {"type": "constant", "position": as_list(self.position)}


@dataclass(frozen=True)
class FourierTrajectory:
    """A periodic excitation (Swevers et al.), with a quintic start from rest and end at rest.

    Over ``cycles`` periods starting at ``t = blend``, per joint j::

        q_j(t) = offset_j + sum_l a_lj / (w l) sin(w l s) - b_lj / (w l) cos(w l s),
        s = t - blend,  w = 2 pi / period,

    so that ``v_j = sum_l a_lj cos(w l s) + b_lj sin(w l s)``. The coefficients must make the
    series start at rest (``sum_l a_lj = 0`` and ``sum_l l b_lj = 0``): being periodic it then
    also ends at rest. Before it a rest-to-rest quintic moves from ``home`` to the series' first
    point in ``blend`` seconds, after it another one moves back; then the reference holds ``home``.

    Attributes:
        period: [s] > 0; blend: quintic time [s] > 0; cycles: whole periods >= 1.
        a, b: [rad/s], shape (L, nq) (L harmonics).
        offset: [rad], shape (nq,); home: start and end posture [rad], shape (nq,).
    """

    period: float
    a: np.ndarray
    b: np.ndarray
    offset: np.ndarray
    home: np.ndarray
    blend: float = 1.0
    cycles: int = 1

    def __post_init__(self):
        a, b = (np.atleast_2d(per_joint(getattr(self, n), f"Fourier trajectory {n}")) for n in ("a", "b"))
        offset, home = (
            np.atleast_1d(per_joint(getattr(self, n), f"Fourier trajectory {n}")) for n in ("offset", "home")
        )
        if a.shape != b.shape or a.shape[1:] != offset.shape or home.shape != offset.shape:
            raise DimensionError(
                f"a and b must be (L, nq) with offset and home (nq,), got {a.shape}, {b.shape}, {offset.shape}, "
                f"{home.shape}"
            )
        if not (float(self.period) > 0 and float(self.blend) > 0 and math.isfinite(self.period + self.blend)):
            raise ParameterError(f"period and blend must be finite and > 0 [s], got {self.period!r}, {self.blend!r}")
        if int(self.cycles) != self.cycles or self.cycles < 1:
            raise ParameterError(f"cycles must be a whole number >= 1, got {self.cycles!r}")
        harmonic = np.arange(1, a.shape[0] + 1)[:, None]
        scale = max(float(np.abs(a).max() + np.abs(harmonic * b).max()), 1.0)
        if np.abs(a.sum(axis=0)).max() > 1e-9 * scale or np.abs((harmonic * b).sum(axis=0)).max() > 1e-9 * scale:
            raise ParameterError(
                "a Fourier excitation must start at rest: sum_l a_l = 0 and sum_l l b_l = 0 per joint, got "
                f"{a.sum(axis=0).tolist()} and {(harmonic * b).sum(axis=0).tolist()}"
            )
        for name, arr in (("a", a), ("b", b), ("offset", offset), ("home", home)):
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "cycles", int(self.cycles))

    @property
    def nq(self) -> int:
        return self.offset.shape[0]

    @property
    def duration(self) -> float:
        """Start blend, the periods and the end blend [s]."""
        return 2.0 * float(self.blend) + self.cycles * float(self.period)

    def series(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Fourier series alone at times ``s`` [s] from its start, each shape (T, nq)."""
        s = np.asarray(s, dtype=float).reshape(-1, 1, 1)
        w = 2.0 * math.pi / float(self.period) * np.arange(1, self.a.shape[0] + 1)[:, None]  # (L, 1)
        sn, cs = np.sin(w * s), np.cos(w * s)
        q = self.offset + np.einsum("tlj,lj->tj", sn, self.a / w) - np.einsum("tlj,lj->tj", cs, self.b / w)
        v = np.einsum("tlj,lj->tj", cs, self.a) + np.einsum("tlj,lj->tj", sn, self.b)
        acc = np.einsum("tlj,lj->tj", cs, self.b * w) - np.einsum("tlj,lj->tj", sn, self.a * w)
        return q, v, acc

    def sample(self, t):
        t = np.asarray(t, dtype=float).reshape(-1)
        blend, end = float(self.blend), float(self.blend) + self.cycles * float(self.period)
        q, v, a = self.series(np.clip(t, blend, end) - blend)
        start = self.series(np.zeros(1))[0][0]
        # the quintic blends: home -> start before, start -> home after (rest to rest)
        ramp = QuinticSegments(np.array([0.0, blend]), np.stack([self.home, start]))
        before = t < blend
        after = t > end
        if before.any():
            q[before], v[before], a[before] = ramp.sample(t[before])
        if after.any():
            rq, rv, ra = ramp.sample(blend - np.minimum(t[after] - end, blend))
            q[after], v[after], a[after] = rq, -rv, ra
        return q, v, a

    def describe(self) -> dict:
        return {
            "type": "fourier",
            "period": float(self.period),
            "blend": float(self.blend),
            "cycles": self.cycles,
            "a": as_list(self.a),
            "b": as_list(self.b),
            "offset": as_list(self.offset),
            "home": as_list(self.home),
        }


# ----------------------------------------------------------------------------- limits and home
#: CHOICE: URDF gives no acceleration limit; by default a joint may reach its velocity limit in
#: this time [s], i.e. a_max = v_max / ACCELERATION_TIME (Panda: 10.9 rad/s^2, UR5: 15.8 rad/s^2).
ACCELERATION_TIME = 0.2
#: Fraction of the velocity and acceleration limits a default reference may use.
LIMIT_FRACTION = 0.8
#: URDF velocity limits at or above this [rad/s or m/s] are placeholders for "no limit".
_NO_VELOCITY_LIMIT = 1e3


def content_key(trajectory) -> str | None:
    """A text that equals another reference's exactly when both give the same samples: the
    ``describe()`` of a built-in reference (which holds all its data), as sorted JSON; None for any
    other (a user's class may keep data its ``describe()`` leaves out: never compare it by value)."""
    if type(trajectory).__module__ != __name__ or not hasattr(trajectory, "describe"):
        return None
    return json.dumps(trajectory.describe(), sort_keys=True)


def _finite_limits(robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, bounded) per coordinate. Limits are read as written: infinite or placeholder
    (a range of 1e6 or more) ones are none; equal ones are a range of zero (the reference holds the
    joint there; `pidrobust.load_robot` refuses them in a URDF); ``lower > upper`` is none."""
    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi >= lo) & (np.abs(hi - lo) < 1e6)
    return lo, hi, bounded


def velocity_limits(robot) -> np.ndarray:
    """The URDF velocity limits [rad/s or m/s], shape (nv,); ``inf`` where the URDF gives none
    (0, negative or a placeholder >= 1000)."""
    v = robot.velocity_limit
    return np.where((v > 0) & (v < _NO_VELOCITY_LIMIT), v, np.inf)


def acceleration_limits(robot, acceleration_limit=None) -> np.ndarray:
    """Acceleration limits [rad/s^2 or m/s^2], shape (nv,).

    Args:
        robot: the arm.
        acceleration_limit: given limits (scalar or (nv,)); default: the URDF has none, so
            ``velocity limit / ACCELERATION_TIME`` (``inf`` without a velocity limit).
    """
    if acceleration_limit is not None:
        a = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (robot.nv,)).copy()
        if not np.all(a > 0):
            raise ParameterError(f"acceleration_limit must be > 0 [rad/s^2], got {a.tolist()}")
        return a
    return velocity_limits(robot) / ACCELERATION_TIME


def reference_home(robot, margin: float = 0.1) -> np.ndarray:
    """A home configuration for a reference, shape (nq,): ``robot.q_home`` moved inside the joint
    limits by ``margin`` (a fraction of each joint's range) where it is at or beyond a limit.

    Example: Panda's fingers (home 0 m at their lower limit, range 0.04 m) move to 0.004 m;
    joints without limits keep their home value.
    """
    if not 0 <= margin < 0.5:
        raise ParameterError(f"margin must be in [0, 0.5) (a fraction of the joint range), got {margin!r}")
    if robot.nq != robot.nv:
        raise DimensionError(
            f"robot {robot.name!r} has nq = {robot.nq} != nv = {robot.nv} (continuous joints); load it with "
            "pidrobust.load_robot, which makes them unbounded revolute joints"
        )
    lo, hi, bounded = _finite_limits(robot)
    home = np.array(robot.q_home, dtype=float)
    span = np.where(bounded, hi - lo, 0.0)
    return np.where(bounded, np.clip(home, lo + margin * span, hi - margin * span), home)


def default_reference(
    robot,
    duration: float = 10.0,
    amplitude: float = 0.3,
    speed: float = 1.0,
    *,
    shape: str = "sines",
    acceleration_limit=None,
    home=None,
    margin: float = 0.1,
    conditioning: bool = True,
) -> SumOfSines | QuinticSegments:
    """A smooth reference for any arm, inside its position, velocity and acceleration limits.

    Starts at rest at the home configuration (`reference_home`, or ``home``) and moves each
    joint towards the side with more room:

    - ``shape="sines"``: like the paper's Eq. 9, per joint two sinusoids,
      ``q_j = home_j + d_j sum_k A_kj (1 - cos(w_kj t))`` (``d_j = +-1``), with frequencies
      ``speed * (0.5 .. 0.9)`` [rad/s] and 2.3 times that, amplitudes 0.6 and 0.4 of ``amplitude``;
    - ``shape="quintic"``: rest-to-rest quintic segments home -> home + d A -> home -> ... with
      one segment time for all joints.

    Guarantees (checked by the test suite): ``q`` stays within the limits minus 10 % of the room
    between home and the limit; peak |v| and |a| are at most `LIMIT_FRACTION` of the
    velocity limit and of `acceleration_limits` (frequencies or segment times are
    stretched per joint, or for all joints with quintic segments).

    Args:
        robot: the arm (its ``q_home`` and limits are used); nq must equal nv.
        duration: horizon [s] the quintic waypoints must cover (sinusoids go on for ever).
        amplitude: largest excursion scale [rad or m] > 0 (shrunk to fit the limits).
        speed: frequency scale > 0 (1: the slowest joint at 0.5 rad/s).
        shape: ``"sines"`` or ``"quintic"``.
        acceleration_limit: [rad/s^2], scalar or (nv,); default see `acceleration_limits`.
        home: start configuration [rad], shape (nq,); default `reference_home`.
        margin: fraction of each joint's range kept between ``home`` and the limits.
        conditioning: keep away from badly conditioned postures: where the largest condition
            number of M(q) along the reference exceeds `CONDITION_FACTOR` times the one at
            home, joints move towards their other side (greedily, one joint at a time) when that
            lowers it; if none brings it within the factor, a ``UserWarning`` says so (the arm's
            links impose it: rotor inertia lifts it). Kinova's default reference: 9.2e3 -> 1.3e3.
    """
    duration = scalar(duration, "duration [s]", positive=True)
    amplitude = scalar(amplitude, "amplitude [rad or m]", positive=True)
    speed = scalar(speed, "speed", positive=True)
    margin = scalar(margin, "margin", nonnegative=True)
    if acceleration_limit is not None:
        acceleration_limit = per_joint(acceleration_limit, "acceleration_limit [rad/s^2]", positive=True)
    if home is not None:
        home = per_joint(home, "home [rad or m]")
    reference = _default_reference(robot, duration, amplitude, speed, shape, acceleration_limit, home, margin, None)
    if not conditioning or robot.nq < 2:
        return reference
    return _well_conditioned(robot, reference, duration, amplitude, speed, shape, acceleration_limit, home, margin)


#: CHOICE: a default reference may reach this multiple of M(q)'s condition number at home.
CONDITION_FACTOR = 3.0


def _worst_condition(robot, reference, duration: float) -> float:
    """Largest condition number of M(q) along ``reference`` over [0, max(duration, 10 s)] (101 samples)."""
    q, _, _ = reference.sample(np.linspace(0.0, max(float(duration), 10.0), 101))
    ev = np.linalg.eigvalsh(np.stack([robot.mass_matrix(x) for x in q]))
    return float((ev[:, -1] / ev[:, 0]).max())


def _well_conditioned(robot, reference, duration, amplitude, speed, shape, acceleration_limit, home, margin):
    """The default reference with joint directions flipped where that keeps M(q) better conditioned."""
    import warnings

    start = np.asarray(reference.sample(np.zeros(1))[0][0])
    ev = np.linalg.eigvalsh(robot.mass_matrix(start))
    at_home = float(ev[-1] / ev[0])
    worst = _worst_condition(robot, reference, duration)
    if worst <= CONDITION_FACTOR * at_home:
        return reference
    flip = np.zeros(robot.nq, dtype=bool)
    lo, hi, bounded = _finite_limits(robot)
    room_up, room_down = np.where(bounded, hi - start, np.inf), np.where(bounded, start - lo, np.inf)
    for j in range(robot.nq):
        if min(room_up[j], room_down[j]) < 0.25 * max(room_up[j], room_down[j]):
            continue  # the other side has too little room: the joint would barely move
        trial = flip.copy()
        trial[j] = True
        candidate = _default_reference(
            robot, duration, amplitude, speed, shape, acceleration_limit, home, margin, trial
        )
        c = _worst_condition(robot, candidate, duration)
        if c < worst:
            flip, worst, reference = trial, c, candidate
        if worst <= CONDITION_FACTOR * at_home:
            return reference
    warnings.warn(
        f"default reference of {robot.name!r}: M(q)'s condition number reaches {worst:.3g} along it "
        f"({at_home:.3g} at home); no choice of joint directions keeps it within {CONDITION_FACTOR:g}x: "
        "the arm's link inertia makes these postures badly conditioned (rotor inertia, --armature, lifts it)",
        UserWarning,
        stacklevel=3,
    )
    return reference


def _default_reference(robot, duration, amplitude, speed, shape, acceleration_limit, home, margin, flip):
    """`default_reference` with the joints of ``flip`` (bool, (nq,) or None) moving towards
    their side with less room."""
    if not (amplitude > 0 and speed > 0 and math.isfinite(amplitude) and math.isfinite(speed)):
        raise ParameterError(f"amplitude and speed must be finite and > 0, got {amplitude!r} and {speed!r}")
    if shape not in ("sines", "quintic"):
        raise ParameterError(f"shape must be 'sines' or 'quintic', got {shape!r}")
    nq = robot.nq
    home = reference_home(robot, margin) if home is None else np.array(home, dtype=float)
    if home.shape != (nq,):
        raise DimensionError(f"home must have shape ({nq},), got {home.shape}")
    lo, hi, bounded = _finite_limits(robot)
    if np.any(bounded & ((home < lo) | (home > hi))):
        bad = [robot.joint_names[j] for j in np.flatnonzero(bounded & ((home < lo) | (home > hi)))]
        raise ParameterError(f"home is outside the joint limits of {bad}")
    up = np.where(bounded, (hi - home) >= (home - lo), True)
    if flip is not None:
        up = np.where(flip, ~up, up)
    room = np.where(bounded, np.where(up, hi - home, home - lo), np.inf) * 0.9
    direction = np.where(up, 1.0, -1.0)
    vmax = LIMIT_FRACTION * velocity_limits(robot)
    amax = LIMIT_FRACTION * acceleration_limits(robot, acceleration_limit)
    if shape == "quintic":
        excursion = np.minimum(amplitude, room)  # each segment moves by this much
        # rest-to-rest quintic over T: peak v = 1.875 d / T, peak a = 5.7735 d / T^2
        T = np.maximum.reduce(
            [
                np.full(nq, 1.0 / speed),
                1.875 * excursion / vmax,
                np.sqrt(10.0 / math.sqrt(3.0) * excursion / amax),
            ]
        ).max()
        n_seg = max(2, math.ceil(float(duration) / T))
        times = np.arange(n_seg + 1) * T
        targets = np.where(np.arange(n_seg + 1) % 2 == 1, 1.0, 0.0)[:, None]
        return QuinticSegments(times, home + targets * (direction * excursion))
    omega0 = speed * (np.linspace(0.5, 0.9, nq) if nq > 1 else np.array([0.7]))
    omega = np.stack([omega0, 2.3 * omega0])  # (2, nq)
    weights = np.array([[0.6], [0.4]])
    total = np.minimum(amplitude, room / 2.0)  # q - home spans [0, 2 * total]
    amp = weights * total  # (2, nq)
    # time-scale each joint so sum A w <= vmax and sum A w^2 <= amax
    v_peak = (amp * omega).sum(axis=0)
    a_peak = (amp * omega**2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.minimum.reduce(
            [np.ones(nq), np.where(v_peak > 0, vmax / v_peak, 1.0), np.sqrt(np.where(a_peak > 0, amax / a_peak, 1.0))]
        )
    omega = omega * scale
    amp = amp * direction
    return SumOfSines(
        amplitude=amp,
        omega=omega,
        phase=np.full((2, nq), -np.pi / 2),
        offset=home + amp.sum(axis=0),
    )


@dataclass(frozen=True)
class LimitReport:
    """How a reference uses the joint limits over a horizon (each shape (nq,)).

    Attributes:
        position_excess: how far the reference goes beyond the position limits [rad or m] (0 inside).
        velocity_ratio: peak |v| / velocity limit (0 where there is no limit).
        acceleration_ratio: peak |a| / acceleration limit (see `acceleration_limits`).
        joint_names: the joints.
    """

    position_excess: np.ndarray
    velocity_ratio: np.ndarray
    acceleration_ratio: np.ndarray
    joint_names: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """Inside every limit."""
        return bool(
            np.all(self.position_excess <= 1e-12)
            and np.all(self.velocity_ratio <= 1 + 1e-12)
            and np.all(self.acceleration_ratio <= 1 + 1e-12)
        )

    def problems(self) -> list[str]:
        """One line per violated limit, naming the joint."""
        out = []
        for j, name in enumerate(self.joint_names):
            if self.position_excess[j] > 1e-12:
                out.append(f"joint {name!r} goes {self.position_excess[j]:.4g} beyond its position limit")
            if self.velocity_ratio[j] > 1 + 1e-12:
                out.append(f"joint {name!r} peaks at {self.velocity_ratio[j]:.3g} x its velocity limit")
            if self.acceleration_ratio[j] > 1 + 1e-12:
                out.append(f"joint {name!r} peaks at {self.acceleration_ratio[j]:.3g} x its acceleration limit")
        return out


def check_limits(robot, trajectory: Trajectory, duration: float, samples: int = 4001, acceleration_limit=None):
    """A `LimitReport` of ``trajectory`` for 0 <= t <= duration [s] for ``robot``'s limits."""
    t = np.linspace(0.0, float(duration), int(samples))
    q, v, a = trajectory.sample(t)
    lo, hi, bounded = _finite_limits(robot)
    excess = np.where(bounded, np.maximum(np.maximum(q - hi, lo - q).max(axis=0), 0.0), 0.0)
    vlim = velocity_limits(robot)
    alim = acceleration_limits(robot, acceleration_limit)
    with np.errstate(divide="ignore", invalid="ignore"):
        vr = np.where(np.isfinite(vlim), np.abs(v).max(axis=0) / vlim, 0.0)
        ar = np.where(np.isfinite(alim), np.abs(a).max(axis=0) / alim, 0.0)
    return LimitReport(excess, vr, ar, tuple(robot.joint_names))


# ----------------------------------------------------------------------------- user trajectories
class _ThroughSamples:
    """What a reference through samples (``times``, ``positions`` and a ``_curve(t, order)``)
    shares: it holds the first and last sample at rest outside them."""

    @property
    def nq(self) -> int:
        return self.positions.shape[1]

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return float(self.times[-1])

    def sample(self, t):
        t = np.asarray(t, dtype=float).reshape(-1)
        x = self.times
        tc = np.clip(t, x[0], x[-1])
        q, v, a = self._curve(tc, 0), self._curve(tc, 1), self._curve(tc, 2)
        outside = ((t < x[0]) | (t > x[-1]))[:, None]
        return q, np.where(outside, 0.0, v), np.where(outside, 0.0, a)


@dataclass(frozen=True)
class CubicSpline(_ThroughSamples):
    """A C2 cubic spline through samples ``(times, positions)``, per joint (``scipy.interpolate.CubicSpline``).

    Position, velocity and acceleration are continuous (the acceleration is piecewise linear), and
    ``v``, ``a`` are the exact derivatives of ``q``. Before the first sample and after the last the
    reference holds that sample with zero velocity and acceleration (smooth with ``bc="clamped"``).

    Attributes:
        times: sample times [s], strictly increasing, shape (K,), K >= 2.
        positions: samples [rad or m], shape (K, nq).
        bc: ``"clamped"`` (zero velocity at both ends: rest to rest) or ``"natural"`` (zero
            acceleration at both ends).
        source: where the samples came from (a file name), kept in ``describe()``.
    """

    times: np.ndarray
    positions: np.ndarray
    bc: str = "clamped"
    source: str = ""
    _spline: scipy.interpolate.CubicSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        times = per_joint(self.times, "spline times [s]")
        positions = per_joint(self.positions, "spline positions [rad or m]")
        if positions.ndim == 1:
            positions = positions[:, None]
        if times.ndim != 1 or positions.ndim != 2 or positions.shape[0] != times.shape[0] or len(times) < 2:
            raise DimensionError(
                f"times must be (K,) and positions (K, nq) with K >= 2, got {times.shape} and {positions.shape}"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ParameterError("spline times and positions must be finite")
        bad = np.flatnonzero(np.diff(times) <= 0)
        if bad.size:
            raise ParameterError(
                f"spline times must be strictly increasing; sample {bad[0] + 1} (t = {times[bad[0] + 1]:g} s) "
                f"does not come after t = {times[bad[0]]:g} s"
            )
        if self.bc not in ("clamped", "natural"):
            raise ParameterError(f"bc must be 'clamped' or 'natural', got {self.bc!r}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "_spline", scipy.interpolate.CubicSpline(times, positions, axis=0, bc_type=self.bc))

    def _curve(self, t, order: int) -> np.ndarray:
        return self._spline(t, order)

    def describe(self) -> dict:
        return {
            "type": "cubic_spline",
            "bc": self.bc,
            "source": self.source,
            "times": as_list(self.times),
            "positions": as_list(self.positions),
        }


@dataclass(frozen=True)
class HermiteSamples(_ThroughSamples):
    """A reference through samples of position, velocity and acceleration: per interval the
    quintic that matches all three at both ends (``scipy.interpolate.BPoly.from_derivatives``).

    Position, velocity and acceleration are continuous and pass through every sample exactly, so a
    file written at the control rate plays back as it was computed. Before the first and after the
    last sample the reference holds that sample at rest.

    Attributes:
        times: [s], strictly increasing, shape (K,), K >= 2.
        positions [rad or m], velocities [rad/s], accelerations [rad/s^2]: shape (K, nq).
        source: where the samples came from (a file name), kept in ``describe()``.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    source: str = ""
    _poly: scipy.interpolate.BPoly = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        times = np.array(self.times, dtype=float)
        arrays = [np.array(getattr(self, n), dtype=float) for n in ("positions", "velocities", "accelerations")]
        if times.ndim != 1 or len(times) < 2 or any(x.ndim != 2 or x.shape != arrays[0].shape for x in arrays):
            raise DimensionError(
                f"times must be (K,) with K >= 2 and positions, velocities, accelerations (K, nq), got {times.shape}, "
                f"{[x.shape for x in arrays]}"
            )
        if arrays[0].shape[0] != times.shape[0]:
            raise DimensionError(f"{times.shape[0]} times for {arrays[0].shape[0]} samples")
        if not all(np.all(np.isfinite(x)) for x in (times, *arrays)):
            raise ParameterError("sample times, positions, velocities and accelerations must be finite")
        bad = np.flatnonzero(np.diff(times) <= 0)
        if bad.size:
            raise ParameterError(
                f"sample times must be strictly increasing; sample {bad[0] + 1} (t = {times[bad[0] + 1]:g} s) "
                f"does not come after t = {times[bad[0]]:g} s"
            )
        object.__setattr__(self, "times", times)
        for name, x in zip(("positions", "velocities", "accelerations"), arrays, strict=True):
            object.__setattr__(self, name, x)
        poly = scipy.interpolate.BPoly.from_derivatives(times, np.stack(arrays, axis=1))
        object.__setattr__(self, "_poly", poly)

    def _curve(self, t, order: int) -> np.ndarray:
        return self._poly(t, order)

    def describe(self) -> dict:
        return {
            "type": "hermite_samples",
            "source": self.source,
            "times": as_list(self.times),
            "positions": as_list(self.positions),
            "velocities": as_list(self.velocities),
            "accelerations": as_list(self.accelerations),
        }


#: Header prefixes of the velocity and acceleration columns of a trajectory CSV: ``v[JOINT]``, ``a[JOINT]``.
_DERIVATIVE_COLUMNS = ("v", "a")


def _csv_rows(path: Path) -> tuple[list[str] | None, np.ndarray]:
    """(header or None, the numbers (K, width)) of a trajectory CSV; comment lines skipped."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"cannot read trajectory file {str(path)!r}: {exc}") from None
    rows = [
        (n, row)
        for n, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and not row[0].lstrip().startswith("#") and any(c.strip() for c in row)
    ]
    if not rows:
        raise ParameterError(f"{path}: no samples; write rows of t, q_1, ..., q_n")
    header = None
    try:
        [float(c) for c in rows[0][1]]
    except ValueError:
        header = [c.strip() for c in rows[0][1]]
        rows = rows[1:]
    values = []
    width = len(header) if header else len(rows[0][1]) if rows else 0
    for line, row in rows:
        if len(row) != width:
            raise ParameterError(f"{path}, line {line}: {len(row)} columns, expected {width} (t and one per joint)")
        try:
            values.append([float(c) for c in row])
        except ValueError:
            raise ParameterError(f"{path}, line {line}: {row!r} is not all numbers") from None
    if len(values) < 2:
        raise ParameterError(f"{path}: needs at least 2 samples, got {len(values)}")
    if width < 2:
        raise ParameterError(f"{path}: needs a time column and at least one joint column")
    table = np.array(values)
    bad = np.flatnonzero(~np.all(np.isfinite(table), axis=1))
    if bad.size:
        raise ParameterError(f"{path}: sample {bad[0] + 1} has a non-finite value")
    return header, table


def _split_columns(path: Path, header: list[str] | None, width: int) -> dict[str, list[int]]:
    """Column indices of the positions (``"q"``), velocities (``"v"``) and accelerations (``"a"``);
    names (or None) per group under ``"names"``: positions are ``JOINT`` or ``q[JOINT]``."""
    groups: dict = {"q": [], "v": [], "a": [], "names": {"q": [], "v": [], "a": []}}
    for k, name in enumerate(header[1:] if header else [None] * (width - 1), start=1):
        group, joint = "q", name
        if name is not None and name.endswith("]") and "[" in name:
            prefix, joint = name[:-1].split("[", 1)
            group = prefix if prefix in (*_DERIVATIVE_COLUMNS, "q") else "q"
            joint = joint if group != "q" or prefix == "q" else name
        groups[group].append(k)
        groups["names"][group].append(joint)
    if groups["v"] or groups["a"]:
        if groups["names"]["v"] != groups["names"]["q"] or groups["names"]["a"] != groups["names"]["q"]:
            raise ParameterError(
                f"{path}: velocity and acceleration columns must come together, one v[JOINT] and one a[JOINT] for "
                f"each position column {groups['names']['q']}, got {groups['names']['v']} and {groups['names']['a']}"
            )
    return groups


def _joint_order(path: Path, names: list[str] | None, robot) -> list[int] | None:
    """The position columns' order that gives ``robot``'s joint order (None: the file's order)."""
    joints = list(robot.joint_names)
    if names is None or not set(names) & set(joints):
        return None
    missing = [n for n in joints if n not in names]
    unknown = [n for n in names if n not in joints]
    if missing or unknown:
        raise ParameterError(
            f"{path}: header columns {unknown} are not joints of {robot.name!r} and/or joints {missing} "
            f"have no column; valid joint names: {joints}"
        )
    return [names.index(n) for n in joints]


def _check_derivatives(path: Path, times, q, v, a, joint_names) -> None:
    """Refuse velocity columns that do not integrate to the positions (a unit or column mix-up):
    per step the quintic Hermite rule ``dq = h (v0 + v1) / 2 + h^2 (a0 - a1) / 12`` must hold
    within 1e-4 rad plus 5 % of the step."""
    h = np.diff(times)[:, None]
    dq = np.diff(q, axis=0)
    rule = h * (v[1:] + v[:-1]) / 2 + h**2 * (a[:-1] - a[1:]) / 12
    off = np.abs(dq - rule) > 1e-4 + 0.05 * np.abs(dq)
    if off.any():
        k, j = np.argwhere(off)[0]
        raise ParameterError(
            f"{path}: joint {joint_names[j]!r}: from t = {times[k]:g} s to {times[k + 1]:g} s the velocity columns "
            f"integrate to {rule[k, j]:.6g} but the positions move {dq[k, j]:.6g}; velocities must be the "
            "positions' derivative [rad/s] (not degrees, not another joint's column)"
        )


def load_trajectory_csv(
    path: str | os.PathLike, robot=None, *, bc: str = "clamped", check: bool = True
) -> CubicSpline | HermiteSamples:
    """A user trajectory from a CSV file of ``t, q_1, ..., q_nq`` rows, interpolated by a
    `CubicSpline`, or of ``t, q..., v..., a...`` rows, interpolated by `HermiteSamples`.

    Format: comma-separated numbers, one sample per row, time [s] first, then one position
    [rad or m] per joint; lines starting with ``#`` are comments. An optional header row names
    the columns: if every position column is a joint name of ``robot`` the columns are matched
    by name (any order); otherwise they are taken in the robot's joint order. A header may also
    name a velocity ``v[JOINT]`` [rad/s] and an acceleration ``a[JOINT]`` [rad/s^2] column for
    every position column (``JOINT`` or ``q[JOINT]``; `save_trajectory_csv` writes them): then
    the reference passes through all three exactly (``pidrobust excite`` writes such files).

    Args:
        path: the CSV file.
        robot: the arm; when given, the column count (or names) must fit it and, with ``check``,
            the interpolated reference must stay within its position limits.
        bc: spline end condition, ``"clamped"`` (start and end at rest) or ``"natural"``
            (positions only).
        check: refuse a reference that leaves the position limits.

    Raises:
        ParameterError: unreadable file, a bad row (its line number is given), times not strictly
            increasing, wrong column count or names, velocities that do not integrate to the
            positions, a position-limit violation (joint named).
    """
    path = Path(path)
    header, table = _csv_rows(path)
    groups = _split_columns(path, header, table.shape[1])
    times = table[:, 0]
    if abs(times[0]) > 1e-12:
        raise ParameterError(
            f"{path}: the time column starts at {table[0, 0]:g} s; a reference starts at t = 0 s "
            f"(subtract {table[0, 0]:g} s from every time, or add a first sample at 0)"
        )
    names = groups["names"]["q"] if header is not None else None
    columns = {g: table[:, groups[g]] for g in ("q", "v", "a")}
    if robot is not None:
        order = _joint_order(path, names, robot)
        if order is not None:
            columns = {g: x[:, order] if x.shape[1] else x for g, x in columns.items()}
            names = list(robot.joint_names)
        if columns["q"].shape[1] != robot.nq:
            raise ParameterError(
                f"{path}: {columns['q'].shape[1]} position columns, robot {robot.name!r} has nq = {robot.nq} "
                f"({', '.join(robot.joint_names)})"
            )
    try:
        if columns["v"].shape[1]:
            reference = HermiteSamples(times, columns["q"], columns["v"], columns["a"], source=str(path))
        else:
            reference = CubicSpline(times, columns["q"], bc=bc, source=str(path))
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
    if columns["v"].shape[1]:
        joints = names or [f"q{j + 1}" for j in range(columns["q"].shape[1])]
        _check_derivatives(path, times, columns["q"], columns["v"], columns["a"], joints)
    if robot is not None and check:
        t1 = float(times[-1])
        report = check_limits(robot, reference, t1, samples=max(4001, 10 * len(times)))
        over = [p for p in report.problems() if "position" in p]
        if over:
            raise ParameterError(
                f"{path}: the interpolated reference leaves the position limits of {robot.name!r}: {'; '.join(over)}"
            )
    return reference


def save_trajectory_csv(
    path: str | os.PathLike, times, positions, joint_names=None, velocities=None, accelerations=None
) -> Path:
    """Write ``t, q_1..q_nq`` rows (exact float text, header ``t,<joint names>``), and with
    ``velocities`` and ``accelerations`` also ``v[<joint>]`` and ``a[<joint>]`` columns (read back
    by `load_trajectory_csv` as `HermiteSamples`). Returns the path.

    Args:
        path: the file; times: [s], shape (K,); positions: [rad or m], shape (K, nq);
        joint_names: nq column names (default ``q1 .. qn``);
        velocities [rad/s], accelerations [rad/s^2]: shape (K, nq), both or neither.
    """
    from pidrobust._files import atomic_write

    times = np.asarray(times, dtype=float).reshape(-1)
    positions = np.asarray(positions, dtype=float)
    if positions.ndim != 2 or positions.shape[0] != times.shape[0]:
        raise DimensionError(f"positions must have shape ({times.shape[0]}, nq), got {positions.shape}")
    names = list(joint_names) if joint_names is not None else [f"q{j + 1}" for j in range(positions.shape[1])]
    if len(names) != positions.shape[1]:
        raise DimensionError(f"{len(names)} joint names for {positions.shape[1]} position columns")
    header, blocks = ["t", *names], [positions]
    if (velocities is None) != (accelerations is None):
        raise ParameterError("give velocities and accelerations together, or neither")
    if velocities is not None:
        for prefix, x in zip(_DERIVATIVE_COLUMNS, (velocities, accelerations), strict=True):
            x = np.asarray(x, dtype=float)
            if x.shape != positions.shape:
                raise DimensionError(f"{prefix} columns must have shape {positions.shape}, got {x.shape}")
            header += [f"{prefix}[{n}]" for n in names]
            blocks.append(x)
    table = np.column_stack([times, *blocks])

    def write(f):
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows([list(map(repr, row)) for row in table.tolist()])

    path = Path(path)
    atomic_write(path, write)
    return path


def registry_reference(entry) -> SumOfSines | None:
    """The reference motion a registry entry carries (the paper arm's Eq. 9), or None.

    Args:
        entry: an `ArmEntry` or None.
    """
    if entry is None or entry.reference is None:
        return None
    return SumOfSines(**entry.reference)
