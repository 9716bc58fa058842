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

from pidrobust.control.laws import Controller
from pidrobust.dynamics.forward import BatchDynamics
from pidrobust.dynamics.stability import stable_period
from pidrobust.exceptions import (
    DimensionError,
    ParameterError,
    PidRobustError,
    SimulationDiverged,
    UnstableSettingsError,
)
from pidrobust.model.robot import Robot
from pidrobust.model.trajectory import Trajectory
from pidrobust.plant.disturbance import Disturbance, NoDisturbance
from pidrobust.plant.friction import Friction, NoFriction
from pidrobust.plant.measurement import Measurement
from pidrobust.sim.result import Result
from pidrobust.sim.stacking import stack

_LOGGED_CHANNELS = 8  # q, v, q_ref, v_ref, a_ref, tau, tau_friction, tau_disturbance
_DIVERGENCE_CHECK_EVERY = 100


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything one run needs.

    Attributes:
        plant: the simulated robot. The controller holds its own nominal model.
        controller: a :class:`~pidrobust.control.laws.Controller`.
        trajectory: the reference; ``q(0) = q_ref(0)``, ``v(0) = v_ref(0)`` unless q0 / v0 given.
        duration: simulated time [s] > 0.
        dt: physics step [s] > 0.
        control_period: controller period [s], an integer multiple of dt (default dt).
        friction, disturbance: the plant's friction model and disturbance torque.
        q0, v0: initial state, shapes (nq,), (nv,).
        delay: apply each control torque one period late (the first period applies the first
            command: there is no earlier one).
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
            "plant_source": self.plant.description.source,
            "locked_joints": [list(x) for x in self.plant.description.locked_joints],
            "controller": self.controller.describe(),
            "trajectory": self.trajectory.describe(),
            "friction": self.friction.describe(),
            "disturbance": self.disturbance.describe(),
            "duration": self.duration,
            "dt": self.dt,
            "control_period": self.control_period or self.dt,
            "delay": self.delay,
            "measurement": None if self.measurement is None else dict(vars(self.measurement)),
            "torque_limit": self.torque_limit
            if isinstance(self.torque_limit, str | type(None))
            else np.asarray(self.torque_limit).tolist(),
            "log_every": self.log_every,
            "q0": None if self.q0 is None else np.asarray(self.q0, dtype=float).tolist(),
            "v0": None if self.v0 is None else np.asarray(self.v0, dtype=float).tolist(),
            "stability_check": self.stability_check,
            "divergence_bound": self.divergence_bound,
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
    return parse_torque_limit(s.torque_limit, s.plant.nv, s.plant.effort_limit, robot_name=s.plant.name)


def parse_torque_limit(
    value, nv: int, effort_limit, *, robot_name: str = "the robot", no_effort_limit_is_unlimited: bool = False
) -> np.ndarray | None:
    """A torque-limit setting as per-joint limits [N m], shape (nv,), or None for no limit.

    Args:
        value: None, ``"urdf"`` (the URDF effort limits ``effort_limit``) or one / nv values > 0.
        no_effort_limit_is_unlimited: with ``"urdf"``, a joint without a positive effort limit is
            unlimited (inf) instead of an error.
    """
    if value is None:
        return None
    if isinstance(value, str):
        if value != "urdf":
            raise ParameterError(f"torque_limit must be None, 'urdf' or per-joint values [N m], got {value!r}")
        limit = np.asarray(effort_limit, dtype=float)
        if not np.all(limit > 0):
            if no_effort_limit_is_unlimited:
                return np.where(limit > 0, limit, np.inf)
            raise ParameterError(
                f"the URDF of {robot_name!r} gives no positive effort limit for every joint: {limit.tolist()}"
            )
        return limit.copy()
    try:
        limit = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"torque_limit must be numbers [N m], got {value!r}") from None
    if limit.ndim > 1 or limit.size not in (1, nv):
        raise DimensionError(f"torque_limit must be one value or nv = {nv} values [N m], got shape {limit.shape}")
    limit = np.broadcast_to(limit, (nv,)).copy()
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
    M = _mass_matrices(plant, trajectory, duration, samples)
    if controller.constant_damping:
        D = controller.damping_matrix(plant.q_home)[None]
    else:
        q_ref, _, _ = trajectory.sample(np.linspace(0.0, duration, samples))
        D = np.stack([controller.damping_matrix(q) for q in q_ref])
    return stable_period(M, D, delay)


_MASS_CACHE: dict = {}


def _mass_matrices(plant: Robot, trajectory: Trajectory, duration: float, samples: int) -> np.ndarray:
    """M(q) [kg m^2] along ``samples`` points of the reference, shape (samples, nv, nv).

    Cached by plant object and reference value (a batch re-uses them)."""
    import json

    key = (id(plant), json.dumps(trajectory.describe(), sort_keys=True), float(duration), samples)
    if key not in _MASS_CACHE:
        if len(_MASS_CACHE) >= 64:
            _MASS_CACHE.pop(next(iter(_MASS_CACHE)))
        q_ref, _, _ = trajectory.sample(np.linspace(0.0, duration, samples))
        _MASS_CACHE[key] = (plant, np.stack([plant.mass_matrix(q) for q in q_ref]))
    return _MASS_CACHE[key][1]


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
    """Run one scenario and return its :class:`~pidrobust.sim.result.Result` (a batch of one).

    Raises:
        ParameterError / DimensionError: invalid settings (before any step is taken).
        UnstableSettingsError: the stability check failed (before any step is taken).
        SimulationDiverged: the state became non-finite or exceeded ``divergence_bound``; the
            exception carries the time, step, state and ``partial_result`` (the log so far). The
            state is checked every 100 steps, so the reported time is that of the check that found
            it, at most 99 steps after the first bad step.
    """
    return simulate_batch([s], on_error="raise")[0]


def simulate_batch(
    scenarios: list[Scenario], *, on_error: str = "raise", threads: int | None = None, chunk_steps: int = 2048
) -> list:
    """Advance many scenarios together; each gives the same Result as :func:`simulate` alone.

    The scenarios must share dt, duration, control period, delay and log_every, the plant's joint
    structure, the controller class and the friction class; everything else may differ per scenario
    (plants and payloads, gains, friction parameters, disturbances and seeds, references, limits).
    Numeric parameters are stacked to shape (B, nv) and the same classes advance all rows.

    Args:
        scenarios: the B scenarios.
        on_error: ``"raise"`` (the first invalid or diverged scenario raises) or ``"return"``: a
            scenario refused before running gives its error (``UnstableSettingsError``,
            ``ParameterError``, ...) and a diverged one its :class:`SimulationDiverged` (with
            ``partial_result``) as its entry; the others go on. Errors of the batch as a whole
            (members that cannot share a batch) raise either way.
        threads: C++ threads of Pinocchio's parallel dynamics.
        chunk_steps: physics steps whose references and disturbances are sampled at once.

    Returns:
        One entry per scenario: a Result, or (with ``on_error="return"``) the error that stopped it.
    """
    if on_error not in ("raise", "return"):
        raise ParameterError(f"on_error must be 'raise' or 'return', got {on_error!r}")
    if not scenarios:
        raise ParameterError("simulate_batch needs at least one scenario")
    prepared, refused = [], {}
    for i, s in enumerate(scenarios):
        try:
            prepared.append(_prepare(s))
        except PidRobustError as exc:
            if on_error == "raise":
                raise
            refused[i] = exc
    if not refused:
        return _run_batch(scenarios, prepared, on_error, threads, chunk_steps)
    kept = [s for i, s in enumerate(scenarios) if i not in refused]
    ran = iter(_run_batch(kept, prepared, on_error, threads, chunk_steps) if kept else ())
    return [refused[i] if i in refused else next(ran) for i in range(len(scenarios))]


def _run_batch(scenarios: list[Scenario], prepared: list, on_error: str, threads, chunk_steps: int) -> list:
    """simulate_batch on validated scenarios (``prepared``: their (timing, torque limit) pairs)."""
    B = len(scenarios)
    first = scenarios[0]
    nq, nv = first.plant.nq, first.plant.nv
    timings = [p[0] for p in prepared]
    limits = [p[1] for p in prepared]
    timing = timings[0]
    dt = float(first.dt)
    for i, s in enumerate(scenarios[1:], start=1):
        same = (
            timings[i] == timing
            and float(s.dt) == dt
            and s.delay == first.delay
            and s.plant.nq == nq
            and s.plant.nv == nv
            and (s.measurement is None) == (first.measurement is None)
            and (
                s.measurement is None
                or (s.measurement.q_resolution, s.measurement.v_resolution)
                == (first.measurement.q_resolution, first.measurement.v_resolution)
            )
        )
        if not same:
            raise ParameterError(
                f"scenario {i} differs from scenario 0 in dt, duration, control period, log_every, delay, joint "
                "count or measurement resolution; a batch shares these (split it into batches)"
            )
    samples_total = timing.samples * B * (1 + _LOGGED_CHANNELS * nv) * 8
    budget = max(s.max_log_bytes for s in scenarios)
    if B > 1 and samples_total > budget:
        raise ParameterError(
            f"the batch's log would need {samples_total / 1e9:.3g} GB, more than max_log_bytes = {budget / 1e9:.3g} GB; "
            f"raise log_every (>= {math.ceil(timing.log_every * samples_total / budget)}) or split the batch"
        )

    controller = stack([s.controller for s in scenarios], nv, "controller")
    friction = stack([s.friction for s in scenarios], nv, "friction")
    dynamics = BatchDynamics([s.plant for s in scenarios], threads)
    any_limit = any(limit is not None for limit in limits)
    limit = np.stack([np.full(nv, np.inf) if x is None else x for x in limits]) if any_limit else None
    controller.reset((B, nv), timing.control_period, limit)

    q = np.empty((B, nq))
    v = np.empty((B, nv))
    q_start, v_start, _ = _sample_rows([s.trajectory for s in scenarios], np.zeros(1))
    for i, s in enumerate(scenarios):
        qi = q_start[0, i] if s.q0 is None else np.asarray(s.q0, dtype=float)
        vi = v_start[0, i] if s.v0 is None else np.asarray(s.v0, dtype=float)
        if qi.shape != (nq,) or vi.shape != (nv,):
            raise DimensionError(f"q0 must have shape ({nq},) and v0 ({nv},), got {qi.shape} and {vi.shape}")
        q[i], v[i] = qi, vi
    z = friction.initial_state((B, nv))
    measuring = first.measurement is not None
    noise_rngs = [np.random.default_rng(s.measurement.seed) for s in scenarios] if measuring else None

    log_q = np.empty((timing.samples, B, nq))
    log_v = np.empty((timing.samples, B, nv))
    log_tau = np.empty((timing.samples, B, nv))
    log_fric = np.empty((timing.samples, B, nv))
    log_dist = np.empty((timing.samples, B, nv))

    vector_space = all(_is_vector_space(s.plant) for s in scenarios)
    has_friction = not isinstance(friction, NoFriction)
    stateful = friction.state_size > 0
    zero = np.zeros((B, nv))
    ratio, log_every, bound = timing.ratio, timing.log_every, np.array([s.divergence_bound for s in scenarios])
    chunk = ratio * max(1, -(-chunk_steps // ratio))
    alive = np.ones(B, dtype=bool)
    died_at = np.full(B, -1)
    errors: list = [None] * B
    tau = held = zero
    i_log = 0
    delay, last_step, check_every = first.delay, timing.steps - 1, _DIVERGENCE_CHECK_EVERY
    for n0 in range(0, timing.steps, chunk):
        n1 = min(n0 + chunk, timing.steps)
        t_chunk = np.arange(n0, n1) * dt
        t_ctrl = t_chunk[::ratio]
        q_ref, v_ref, a_ref = _sample_rows([s.trajectory for s in scenarios], t_ctrl)
        dist = _disturbance_rows([s.disturbance for s in scenarios], t_chunk, nv)
        if measuring:
            noise = [s.measurement.draw(rng, len(t_ctrl), nq, nv) for s, rng in zip(scenarios, noise_rngs, strict=True)]
            q_noise = np.stack([x[0] for x in noise], axis=1)
            v_noise = np.stack([x[1] for x in noise], axis=1)
        for n in range(n0, n1):
            local = n - n0
            if local % ratio == 0:
                k = local // ratio
                if measuring:
                    qm, vm = first.measurement.quantize(q + q_noise[k], v + v_noise[k])
                else:
                    qm, vm = q, v
                command = controller(n * dt, qm, vm, q_ref[k], v_ref[k], a_ref[k])
                if delay:
                    tau, held = (command if n == 0 else held), command
                else:
                    tau = command
            F = friction.torque(v, z) if has_friction else zero
            d = dist[local]
            if n % log_every == 0:
                log_q[i_log] = q
                log_v[i_log] = v
                log_tau[i_log] = tau
                log_fric[i_log] = F
                log_dist[i_log] = d
                i_log += 1
            a = dynamics(q, v, (tau - F - d) if has_friction else (tau - d))
            if stateful:
                z = friction.advance(v, z, dt)
            v = v + dt * a
            if vector_space:
                q = q + dt * v
            else:
                q = np.stack([pin.integrate(s.plant.model, q[i], v[i] * dt) for i, s in enumerate(scenarios)])
            if n % check_every == 0 or n == last_step:
                ok = (np.abs(v).max(axis=1) < bound) & (np.abs(q).max(axis=1) < bound)
                bad = alive & ~ok
                if bad.any():
                    for i in np.flatnonzero(bad):
                        finite = bool(np.all(np.isfinite(q[i])) and np.all(np.isfinite(v[i])))
                        reason = (
                            "non-finite state" if not finite else f"|q| or |v| exceeded divergence_bound = {bound[i]:g}"
                        )
                        exc = SimulationDiverged((n + 1) * dt, n + 1, reason, q[i], v[i])
                        errors[i] = exc
                        died_at[i] = i_log
                    if on_error == "raise":
                        i = int(np.flatnonzero(bad)[0])
                        errors[i].partial_result = _result(
                            scenarios[i], timing, limits[i], i, i_log, log_q, log_v, log_tau, log_fric, log_dist
                        )
                        raise errors[i]
                    alive &= ok
                    q[bad] = q_ref[-1][bad]  # park diverged rows at a finite state; their log ends here
                    v[bad] = 0.0
                    if stateful:
                        z[bad] = 0.0
    out = []
    for i, s in enumerate(scenarios):
        if errors[i] is not None:
            errors[i].partial_result = _result(
                s, timing, limits[i], i, died_at[i], log_q, log_v, log_tau, log_fric, log_dist
            )
            out.append(errors[i])
        else:
            out.append(_result(s, timing, limits[i], i, i_log, log_q, log_v, log_tau, log_fric, log_dist))
    return out


def _prepare(s: Scenario):
    """Validate one scenario (before any step); returns its timing and torque limit."""
    plant = s.plant
    timing = _timing(s)
    if s.trajectory.nq != plant.nq:
        raise DimensionError(
            f"the trajectory has {s.trajectory.nq} joints, the plant {plant.name!r} has nq = {plant.nq}"
        )
    if not isinstance(s.controller, Controller):
        raise ParameterError(f"controller must be a pidrobust Controller, got {type(s.controller).__name__}")
    s.controller.check_joints(plant.nv)
    s.friction.check_joints(plant.nv)
    limit = _torque_limit(s)
    bytes_needed = timing.samples * (1 + _LOGGED_CHANNELS * plant.nv) * 8
    if bytes_needed > s.max_log_bytes:
        fit = math.ceil(timing.steps / max(1, s.max_log_bytes // ((1 + _LOGGED_CHANNELS * plant.nv) * 8)))
        raise ParameterError(
            f"the log would need {bytes_needed / 1e9:.3g} GB ({timing.samples} samples), more than "
            f"max_log_bytes = {s.max_log_bytes / 1e9:.3g} GB; use log_every >= {fit}"
        )
    if s.stability_check:
        check_stability(s, timing.control_period)
    return timing, limit


_VECTOR_JOINTS = {
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelPrismaticUnaligned",
    "JointModelMimic",
}


def _is_vector_space(robot: Robot) -> bool:
    """True when q + v dt is the exact configuration update (1-dof revolute / prismatic joints)."""
    model = robot.model
    return model.nq == model.nv and all(j.shortname() in _VECTOR_JOINTS for j in list(model.joints)[1:])


def _sample_rows(trajectories, t):
    """References of B scenarios at times t (T,): three arrays (T, B, nq); shared objects sampled once."""
    cache: dict[int, tuple] = {}
    parts = []
    for traj in trajectories:
        if id(traj) not in cache:
            cache[id(traj)] = traj.sample(t)
        parts.append(cache[id(traj)])
    return tuple(np.stack([p[c] for p in parts], axis=1) for c in range(3))


def _disturbance_rows(disturbances, t, nv):
    """Disturbance torques of B scenarios at times t (T,): (T, B, nv); shared objects sampled once."""
    cache: dict[int, np.ndarray] = {}
    parts = []
    for d in disturbances:
        if id(d) not in cache:
            values = d.values(t)
            if values.shape[-1] not in (1, nv):
                raise DimensionError(
                    f"the disturbance has {values.shape[-1]} torques per step, the plant has nv = {nv}"
                )
            values = np.broadcast_to(values, (t.shape[0], nv))
            if not np.all(np.isfinite(values)):
                raise ParameterError("the disturbance is not finite on the simulated horizon")
            cache[id(d)] = values
        parts.append(cache[id(d)])
    return np.stack(parts, axis=1)


def _result(s, timing, limit, row, n, log_q, log_v, log_tau, log_fric, log_dist):
    nv = s.plant.nv
    t = np.arange(n) * timing.log_every * float(s.dt)
    q_ref, v_ref, a_ref = s.trajectory.sample(t)
    return Result(
        t=t,
        q=log_q[:n, row].copy(),
        v=log_v[:n, row].copy(),
        q_ref=q_ref,
        v_ref=v_ref,
        a_ref=a_ref,
        tau=log_tau[:n, row].copy(),
        tau_friction=log_fric[:n, row].copy(),
        tau_disturbance=log_dist[:n, row].copy(),
        torque_limit=np.full(nv, np.inf) if limit is None else limit.copy(),
        joint_names=tuple(s.plant.joint_names),
        settings=s.describe(),
        log_interval=timing.log_every * float(s.dt),
    )
