"""The fixed-step semi-implicit Euler simulator.

One physics step of length ``dt`` [s]:

    F   = friction.torque(v, z)                      (friction torque, state z)
    a   = FD(q, v, tau - F - Td(t))                  (plant forward dynamics, Pinocchio)
    z   = friction.advance(v, z, dt)
    v  += dt * a
    q   = integrate(q, v * dt)                       (semi-implicit: the new v moves q)

The controller runs every ``control_period`` (an integer multiple of ``dt``) and its torque is
held in between (zero-order hold); optionally delayed by one period and fed measurements with
noise and encoder quantization. Before running, a stability check refuses gains that an
explicit loop cannot hold (``period * lambda_max(M(q)^-1 D) < 2``, ``< 1`` with the delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .controllers import Controller
from .disturbance import Disturbance, NoDisturbance
from .exceptions import DimensionError, ParameterError, SimulationDiverged, UnstableSettingsError
from .friction import Friction, NoFriction
from .result import Result
from .robot import Robot
from .trajectory import Trajectory

_LOGGED_CHANNELS = 8  # q, v, q_ref, v_ref, a_ref, tau, tau_friction, tau_disturbance
_DIVERGENCE_CHECK_EVERY = 100


@dataclass(frozen=True)
class Measurement:
    """What the controller sees: ``q + noise`` rounded to ``q_resolution``, same for ``v``.

    Attributes:
        q_noise: standard deviation of the position noise [rad] (>= 0).
        v_noise: standard deviation of the velocity noise [rad/s] (>= 0).
        q_resolution: encoder step [rad] (0: none); v_resolution: velocity step [rad/s].
        seed: seed of the noise (the same seed gives the same noise).
    """

    q_noise: float = 0.0
    v_noise: float = 0.0
    q_resolution: float = 0.0
    v_resolution: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in ("q_noise", "v_noise", "q_resolution", "v_resolution"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0:
                raise ParameterError(f"measurement {name} must be a finite number >= 0, got {value!r}")

    def apply(self, q: np.ndarray, v: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Measured (q, v) arrays of the same shape as the true ones."""
        if self.q_noise:
            q = q + rng.normal(0.0, self.q_noise, q.shape)
        if self.v_noise:
            v = v + rng.normal(0.0, self.v_noise, v.shape)
        if self.q_resolution:
            q = np.round(q / self.q_resolution) * self.q_resolution
        if self.v_resolution:
            v = np.round(v / self.v_resolution) * self.v_resolution
        return q, v


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything one run needs.

    Attributes:
        plant: the simulated robot. The controller holds its own nominal model.
        controller: a :class:`~pidrobust.controllers.Controller`.
        trajectory: the reference; ``q(0) = q_ref(0)``, ``v(0) = v_ref(0)`` unless q0 / v0 given.
        duration: simulated time [s] > 0.
        dt: physics step [s] > 0.
        control_period: controller period [s], an integer multiple of dt (default dt).
        friction, disturbance: the plant's friction model and disturbance torque.
        q0, v0: initial state, shapes (nq,), (nv,).
        delay: apply each control torque one period late.
        measurement: noise / quantization of what the controller sees (None: exact).
        torque_limit: None, ``"urdf"`` (the plant's effort limits) or per-joint limits [N m].
        log_every: log every N-th physics step.
        stability_check: refuse unstable gain / period pairs before running.
        max_log_bytes: refuse runs whose log would exceed this size.
        divergence_bound: |q| [rad] or |v| [rad/s] beyond which the run has diverged.
        label: free text kept in the result's settings.
    """

    plant: Robot
    controller: Controller
    trajectory: Trajectory
    duration: float = 20.0
    dt: float = 1e-4
    control_period: float | None = None
    friction: Friction = field(default_factory=NoFriction)
    disturbance: Disturbance = field(default_factory=NoDisturbance)
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    delay: bool = False
    measurement: Measurement | None = None
    torque_limit: object = None
    log_every: int = 1
    stability_check: bool = True
    max_log_bytes: float = 2e9
    divergence_bound: float = 1e4
    label: str = ""

    def describe(self) -> dict:
        """JSON-friendly settings of the scenario (kept in the Result)."""
        return {
            "label": self.label,
            "plant": self.plant.name,
            "controller": self.controller.describe(),
            "trajectory": self.trajectory.describe(),
            "friction": self.friction.describe(),
            "disturbance": self.disturbance.describe(),
            "duration": self.duration,
            "dt": self.dt,
            "control_period": self.control_period or self.dt,
            "delay": self.delay,
            "measurement": None if self.measurement is None else vars(self.measurement),
            "torque_limit": self.torque_limit
            if isinstance(self.torque_limit, str | type(None))
            else np.asarray(self.torque_limit).tolist(),
            "log_every": self.log_every,
        }


def _positive(value, name: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return value


@dataclass(frozen=True)
class _Timing:
    steps: int
    ratio: int
    control_period: float
    log_every: int
    samples: int


def _timing(s: Scenario) -> _Timing:
    duration = _positive(s.duration, "duration [s]")
    dt = _positive(s.dt, "dt [s]")
    period = dt if s.control_period is None else _positive(s.control_period, "control_period [s]")
    ratio = round(period / dt)
    if ratio < 1 or abs(ratio * dt - period) > 1e-9 * period:
        raise ParameterError(
            f"control_period {period:g} s must be an integer multiple of dt {dt:g} s (e.g. {max(ratio, 1) * dt:g})"
        )
    steps = round(duration / dt)
    if steps < 1:
        raise ParameterError(f"duration {duration:g} s is shorter than one step dt = {dt:g} s")
    if not isinstance(s.log_every, int | np.integer) or s.log_every < 1:
        raise ParameterError(f"log_every must be an integer >= 1, got {s.log_every!r}")
    samples = -(-steps // int(s.log_every))
    return _Timing(steps, ratio, ratio * dt, int(s.log_every), samples)


def _torque_limit(s: Scenario) -> np.ndarray | None:
    if s.torque_limit is None:
        return None
    if isinstance(s.torque_limit, str):
        if s.torque_limit != "urdf":
            raise ParameterError(f"torque_limit must be None, 'urdf' or per-joint values [N m], got {s.torque_limit!r}")
        limit = s.plant.effort_limit
        if not np.all(limit > 0):
            raise ParameterError(
                f"the URDF of {s.plant.name!r} gives no positive effort limit for every joint: {limit.tolist()}"
            )
        return limit
    limit = np.asarray(s.torque_limit, dtype=float)
    if limit.ndim > 1 or limit.size not in (1, s.plant.nv):
        raise DimensionError(
            f"torque_limit must be one value or nv = {s.plant.nv} values [N m], got shape {limit.shape}"
        )
    limit = np.broadcast_to(limit, (s.plant.nv,)).copy()
    if not np.all(limit > 0):
        raise ParameterError(f"torque_limit must be > 0 [N m], got {limit.tolist()}")
    return limit


def stability_limit(
    plant: Robot,
    controller: Controller,
    trajectory: Trajectory,
    duration: float,
    delay: bool = False,
    samples: int = 200,
) -> float:
    """The largest stable control period [s] for this plant, controller and reference.

    Along ``samples`` points of the reference, ``lambda = max eig(M(q)^-1 D(q))`` with ``D`` the
    controller's velocity gain; an explicit / zero-order-hold loop needs ``period * lambda < 2``
    (``< 1`` with a one-period delay: ``z^2 - z + h lambda`` has its roots inside the unit circle
    only then).
    """
    t = np.linspace(0.0, duration, samples)
    q_ref, _, _ = trajectory.sample(t)
    lam = 0.0
    for q in q_ref:
        M = plant.mass_matrix(q)
        D = controller.damping_matrix(q)
        lam = max(lam, float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, D))))))
    if lam <= 0:
        return math.inf
    return (1.0 if delay else 2.0) / lam


def check_stability(s: Scenario, period: float) -> None:
    """Raise UnstableSettingsError when the control period is too long for the gains."""
    limit = stability_limit(s.plant, s.controller, s.trajectory, s.duration, s.delay)
    if period >= limit:
        rule = "period * lambda_max(M^-1 D) < 1 (one-period delay)" if s.delay else "period * lambda_max(M^-1 D) < 2"
        raise UnstableSettingsError(
            f"control period {period * 1e3:.4g} ms is unstable for {s.controller.name} with these gains "
            f"({rule}; along the reference the largest stable period is {limit * 1e3:.4g} ms). "
            f"Use dt / control_period below {limit * 1e3:.4g} ms, or softer gains (a larger gamma); "
            "stability_check=False (--no-stability-check) runs it anyway.",
            limit,
        )


def simulate(s: Scenario) -> Result:
    """Run one scenario and return its :class:`~pidrobust.result.Result`.

    Raises:
        ParameterError / DimensionError: invalid settings (before any step is taken).
        UnstableSettingsError: the stability check failed (before any step is taken).
        SimulationDiverged: the state became non-finite or exceeded ``divergence_bound``; the
            exception carries the time, step, state and ``partial_result`` (the log so far).
    """
    plant = s.plant
    nq, nv = plant.nq, plant.nv
    timing = _timing(s)
    dt = float(s.dt)
    if s.trajectory.nq != nq:
        raise DimensionError(f"the trajectory has {s.trajectory.nq} joints, the plant {plant.name!r} has nq = {nq}")
    if s.controller is None or not isinstance(s.controller, Controller):
        raise ParameterError(f"controller must be a pidrobust Controller, got {type(s.controller).__name__}")
    s.controller.check_joints(nv)
    s.friction.check_joints(nv)
    limit = _torque_limit(s)
    bytes_needed = timing.samples * (1 + _LOGGED_CHANNELS * nv) * 8
    if bytes_needed > s.max_log_bytes:
        fit = math.ceil(timing.steps / max(1, s.max_log_bytes // ((1 + _LOGGED_CHANNELS * nv) * 8)))
        raise ParameterError(
            f"the log would need {bytes_needed / 1e9:.3g} GB ({timing.samples} samples), more than "
            f"max_log_bytes = {s.max_log_bytes / 1e9:.3g} GB; use log_every >= {fit}"
        )
    if s.stability_check:
        check_stability(s, timing.control_period)

    # ---- everything that does not depend on the state, computed up front (vectorized)
    t_control = np.arange(0, timing.steps, timing.ratio) * dt
    q_ref_c, v_ref_c, a_ref_c = s.trajectory.sample(t_control)
    t_steps = np.arange(timing.steps) * dt
    disturbance = s.disturbance.values(t_steps)
    if disturbance.shape[-1] not in (1, nv):
        raise DimensionError(f"the disturbance has {disturbance.shape[-1]} torques per step, the plant has nv = {nv}")
    disturbance = np.broadcast_to(disturbance, (timing.steps, nv))
    if not np.all(np.isfinite(disturbance)):
        raise ParameterError("the disturbance is not finite on the simulated horizon")
    log_steps = np.arange(0, timing.steps, timing.log_every)
    t_log = log_steps * dt
    q_ref_log, v_ref_log, a_ref_log = s.trajectory.sample(t_log)

    q = np.array(q_ref_c[0] if s.q0 is None else s.q0, dtype=float)
    v = np.array(v_ref_c[0] if s.v0 is None else s.v0, dtype=float)
    if q.shape != (nq,) or v.shape != (nv,):
        raise DimensionError(f"q0 must have shape ({nq},) and v0 ({nv},), got {q.shape} and {v.shape}")
    z = s.friction.initial_state((nv,))
    controller = s.controller
    controller.reset((nv,), timing.control_period, limit)
    measure = s.measurement
    noise_rng = np.random.default_rng(measure.seed) if measure is not None else None

    log_q = np.empty((timing.samples, nq))
    log_v = np.empty((timing.samples, nv))
    log_tau = np.empty((timing.samples, nv))
    log_fric = np.empty((timing.samples, nv))

    fd = plant._forward_dynamics_unchecked
    vector_space = plant.model.nq == plant.model.nv and all(
        j.shortname()
        in (
            "JointModelRX",
            "JointModelRY",
            "JointModelRZ",
            "JointModelRevoluteUnaligned",
            "JointModelPX",
            "JointModelPY",
            "JointModelPZ",
            "JointModelPrismaticUnaligned",
            "JointModelMimic",
        )
        for j in list(plant.model.joints)[1:]
    )
    model = plant.model
    friction = s.friction
    has_friction = not isinstance(friction, NoFriction)
    stateful = friction.state_size > 0
    zero = np.zeros(nv)
    ratio, log_every, bound = timing.ratio, timing.log_every, s.divergence_bound
    tau = held = zero
    k = 0
    i_log = 0
    for n in range(timing.steps):
        if n % ratio == 0:
            qm, vm = (q, v) if measure is None else measure.apply(q, v, noise_rng)
            command = controller(n * dt, qm, vm, q_ref_c[k], v_ref_c[k], a_ref_c[k])
            k += 1
            if s.delay:
                tau, held = (command if n == 0 else held), command
            else:
                tau = command
        F = friction.torque(v, z) if has_friction else zero
        if n % log_every == 0:
            log_q[i_log] = q
            log_v[i_log] = v
            log_tau[i_log] = tau
            log_fric[i_log] = F
            i_log += 1
        a = fd(q, v, tau - F - disturbance[n])
        if stateful:
            z = friction.advance(v, z, dt)
        v = v + dt * a
        q = q + dt * v if vector_space else pin.integrate(model, q, v * dt)
        if n % _DIVERGENCE_CHECK_EVERY == 0 or n == timing.steps - 1:
            if not (np.abs(v).max() < bound and np.abs(q).max() < bound):
                reason = (
                    "non-finite state"
                    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)))
                    else (f"|q| or |v| exceeded divergence_bound = {bound:g}")
                )
                partial = _result(
                    s,
                    timing,
                    limit,
                    log_steps[:i_log],
                    q_ref_log,
                    v_ref_log,
                    a_ref_log,
                    log_q,
                    log_v,
                    log_tau,
                    log_fric,
                    disturbance,
                    i_log,
                )
                exc = SimulationDiverged((n + 1) * dt, n + 1, reason, q, v)
                exc.partial_result = partial
                raise exc
    return _result(
        s,
        timing,
        limit,
        log_steps,
        q_ref_log,
        v_ref_log,
        a_ref_log,
        log_q,
        log_v,
        log_tau,
        log_fric,
        disturbance,
        i_log,
    )


def _result(s, timing, limit, log_steps, q_ref, v_ref, a_ref, log_q, log_v, log_tau, log_fric, disturbance, n):
    nv = s.plant.nv
    return Result(
        t=log_steps[:n] * float(s.dt),
        q=log_q[:n].copy(),
        v=log_v[:n].copy(),
        q_ref=q_ref[:n].copy(),
        v_ref=v_ref[:n].copy(),
        a_ref=a_ref[:n].copy(),
        tau=log_tau[:n].copy(),
        tau_friction=log_fric[:n].copy(),
        tau_disturbance=np.array(disturbance[log_steps[:n]]),
        torque_limit=np.full(nv, np.inf) if limit is None else limit.copy(),
        joint_names=tuple(s.plant.joint_names),
        settings=s.describe(),
        log_interval=timing.log_every * float(s.dt),
    )
