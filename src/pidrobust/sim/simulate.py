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

from pidrobust._checks import integer, joint_vector, json_copy, per_joint, run_steps, scalar
from pidrobust._memo import once
from pidrobust.control.gains import softer_gains
from pidrobust.control.laws import Controller
from pidrobust.dynamics.forward import content_groups
from pidrobust.dynamics.stability import (
    damping_is_stable,
    mass_matrices_along,
    period_is_stable,
    stability_limit,
    stable_period,
)
from pidrobust.exceptions import (
    DimensionError,
    ParameterError,
    PidRobustError,
    UnstableSettingsError,
)
from pidrobust.model.robot import Robot
from pidrobust.model.trajectory import Trajectory
from pidrobust.plant.disturbance import Disturbance, NoDisturbance
from pidrobust.plant.friction import Friction, NoFriction
from pidrobust.plant.limits import parse_torque_limit
from pidrobust.plant.measurement import Measurement
from pidrobust.sim import kernel, loop
from pidrobust.sim.result import Result

_LOGGED_CHANNELS = 8  # q, v, q_ref, v_ref, a_ref, tau, tau_friction, tau_disturbance


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything one run needs.

    Attributes:
        plant: the simulated robot. The controller holds its own nominal model.
        controller: a `Controller`.
        trajectory: the reference; ``q(0) = q_ref(0)``, ``v(0) = v_ref(0)`` unless q0 / v0 given.
        duration: simulated time [s] > 0.
        dt: physics step [s] > 0.
        control_period: controller period [s], an integer multiple of dt (default dt).
        friction, disturbance: the plant's friction model and disturbance torque.
        q0, v0: initial state, shapes (nq,), (nv,).
        integral0: the controller's initial integral of the error [rad s], shape (nv,) (default
            0); `pidrobust.control.laws.bumpless_integral` gives the bumpless start.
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
    integral0: np.ndarray | None = None
    delay: bool = False
    measurement: Measurement | None = None
    torque_limit: object = None
    log_every: int = 1
    stability_check: bool = True
    max_log_bytes: float = 2e9
    divergence_bound: float = 1e4
    label: str = ""

    def describe(self, shared: dict | None = None) -> dict:
        """JSON-friendly settings of the scenario (kept in the Result).

        ``shared``: a memo of the descriptions of the plant and the reference by object, for the
        scenarios of one batch that share them (each description is worked out once, and every
        scenario gets a copy of its own: no two descriptions share a dict or a list); only for
        objects that nothing changes while the memo lives."""
        if shared is not None and not isinstance(shared, dict):
            raise ParameterError(
                f"Scenario.describe(shared): shared must be None or a dict the caller keeps for one batch, "
                f"got {type(shared).__name__}"
            )
        plant = _shared_description(shared, self.plant, _plant_description)
        return {
            "label": self.label,
            **plant,
            "controller": self.controller.describe(),
            "trajectory": _shared_description(shared, self.trajectory, lambda trajectory: trajectory.describe()),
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
            "integral0": None if self.integral0 is None else np.asarray(self.integral0, dtype=float).tolist(),
            "stability_check": self.stability_check,
            "divergence_bound": self.divergence_bound,
        }


def _plant_description(plant) -> dict:
    return {
        "plant": plant.name,
        "plant_source": plant.description.source,
        "locked_joints": [list(x) for x in plant.description.locked_joints],
        "armature": np.asarray(plant.armature, dtype=float).tolist(),
    }


def _shared_description(shared: dict | None, obj, describe) -> dict:
    """``describe(obj)``, worked out once per object in ``shared`` (`once`; None: every time), as a copy."""
    if shared is None:
        return describe(obj)
    # obj held with its description: its id stays its own while the memo lives
    return json_copy(once(shared, ("description", id(obj)), lambda: (obj, describe(obj)))[1])


def _positive(value, name: str) -> float:
    """A finite number > 0 (`pidrobust._checks.scalar`: bools and text are never numbers)."""
    return scalar(value, name, positive=True)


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
    steps = run_steps(duration, dt)  # refuses a run that cannot finish (more than MAX_STEPS steps)
    if steps < 1:
        raise ParameterError(f"duration {duration:g} s is shorter than one step dt = {dt:g} s")
    log_every = integer(s.log_every, "Scenario log_every (physics steps per logged sample)", minimum=1)
    samples = -(-steps // log_every)
    return _Timing(steps, ratio, ratio * dt, log_every, samples)


def _torque_limit(s: Scenario) -> np.ndarray | None:
    return parse_torque_limit(s.torque_limit, s.plant.nv, s.plant.effort_limit, robot_name=s.plant.name)


def check_stability(s: Scenario, period: float, memo: dict | None = None) -> None:
    """Raise UnstableSettingsError when the control period is too long for the gains, or the physics
    step too long for the friction's damping (`damping`); a
    ParameterError when the controller cannot say its velocity gain.
    ``memo``: the call's memo of fingerprints and reference keys (`pidrobust._memo.once`)."""
    law = type(s.controller)
    if all(
        getattr(law, m) is getattr(Controller, m) for m in ("damping_matrix", "damping_matrices", "linear_feedback")
    ):
        raise ParameterError(
            f"the stability check needs {law.__name__}'s velocity gain, and it defines neither damping_matrix(q) "
            "(N m s/rad, shape (nv, nv)) nor linear_feedback(q): define one, or pass stability_check=False"
        )
    damping = joint_vector(s.friction.damping(), s.plant.nv)
    D = np.diag(damping)[None]
    if np.any(damping > 0) and not damping_is_stable(s.plant, s.trajectory, s.duration, D, float(s.dt), memo=memo):
        M = mass_matrices_along(s.plant, s.trajectory, s.duration, 200, memo)
        friction_limit = stable_period(M, D, False)
        if float(s.dt) >= friction_limit:
            j = int(np.argmax(damping / np.diagonal(M, axis1=1, axis2=2).min(axis=0)))
            raise UnstableSettingsError(
                f"physics step dt = {float(s.dt) * 1e3:.4g} ms is too long for the friction's damping: an explicit "
                f"step holds a damper only while dt * lambda_max(M^-1 D) < 2, i.e. below {friction_limit * 1e3:.4g} ms "
                f"along the reference (stiffest at {s.plant.joint_names[j]!r}: {damping[j]:.3g} N m s/rad on "
                f"M_jj down to {np.diagonal(M, axis1=1, axis2=2)[:, j].min():.3g} kg m^2). Use dt below "
                f"{friction_limit * 1e3:.4g} ms, less viscous friction, or rotor inertia (armature) at that joint; "
                "stability_check=False runs it anyway.",
                friction_limit,
            )
    if not period_is_stable(s.plant, s.controller, s.trajectory, s.duration, period, s.delay, memo=memo):
        limit = stability_limit(s.plant, s.controller, s.trajectory, s.duration, s.delay, memo=memo)
        rule = "period * lambda_max(M^-1 D) < 1 (one-period delay)" if s.delay else "period * lambda_max(M^-1 D) < 2"
        raise UnstableSettingsError(
            f"control period {period * 1e3:.4g} ms is unstable for {s.controller.name} with these gains "
            f"({rule}; along the reference the largest stable period is {limit * 1e3:.4g} ms). "
            f"Use dt / control_period below {limit * 1e3:.4g} ms, or softer gains ({softer_gains(s.controller.name)}); "
            "stability_check=False runs it anyway.",
            limit,
        )


def simulate(s: Scenario, *, progress=None) -> Result:
    """Run one scenario and return its `Result` (a batch of one).

    ``progress``: called as ``progress(done, total)`` [physics steps] after each chunk of steps
    (e.g. a `pidrobust._text.Progress` bar).

    Raises:
        ParameterError / DimensionError: invalid settings (before any step is taken).
        UnstableSettingsError: the stability check failed (before any step is taken).
        SimulationDiverged: the state became non-finite or exceeded ``divergence_bound``; the
            exception carries the time and step of the first bad state (checked every step), the
            state and ``partial_result`` (the log so far).

    The scenario and its objects are not modified (built-in laws and friction models hold
    parameters only; the run's state lives in the compiled step): one Scenario can be simulated
    on several threads at once. A user's controller (a Python subclass of ``Controller``) is
    called once per control tick instead of the compiled law, and keeps its state on itself.
    """
    return simulate_batch([s], on_error="raise", progress=progress)[0]


def simulate_batch(
    scenarios: list[Scenario],
    *,
    on_error: str = "raise",
    threads: int | None = None,
    chunk_steps: int = 2048,
    return_state: bool = False,
    progress=None,
):
    """Advance many scenarios together; each gives the same Result as `simulate` alone.

    The scenarios must share dt, duration, control period, delay and log_every, the plant's joint
    structure, the controller class and the friction class; everything else may differ per scenario
    (plants and payloads, gains, friction parameters, disturbances and seeds, references, limits).
    Numeric parameters are stacked to shape (B, nv) and the same classes advance all rows.

    Args:
        scenarios: the B scenarios.
        on_error: ``"raise"`` (the first invalid or diverged scenario raises) or ``"return"``: a
            scenario refused before running gives its error (``UnstableSettingsError``,
            ``ParameterError``, ...) and a diverged one its `SimulationDiverged` (with
            ``partial_result``) as its entry; the others go on. Errors of the batch as a whole
            (members that cannot share a batch) raise either way.
        threads: C++ threads of Pinocchio's parallel dynamics.
        chunk_steps: physics steps whose references and disturbances are sampled at once.
        return_state: also return the final `State` of the rows that ran.
        progress: called as ``progress(done, total)`` [physics steps] after each chunk of steps.

    Returns:
        One entry per scenario: a Result, or (with ``on_error="return"``) the error that stopped it;
        with ``return_state``, the pair (that list, the State of the scenarios that ran).
    """
    if on_error not in ("raise", "return"):
        raise ParameterError(f"on_error must be 'raise' or 'return', got {on_error!r}")
    if isinstance(scenarios, Scenario) or not isinstance(scenarios, list | tuple):
        raise ParameterError(
            f"simulate_batch takes a list of Scenarios, got {type(scenarios).__name__}; simulate() takes one Scenario"
        )
    if not scenarios:
        raise ParameterError("simulate_batch needs at least one scenario")
    chunk_steps = integer(chunk_steps, "chunk_steps (physics steps whose inputs are sampled at once)", minimum=1)
    threads = None if threads is None else integer(threads, "threads (of Pinocchio's parallel calls)", minimum=1)
    return _simulate_batch(scenarios, on_error, threads, chunk_steps, return_state, progress)


def _simulate_batch(scenarios, on_error, threads, chunk_steps, return_state, progress):
    prepared, refused, memo = [], {}, {}
    for i, s in enumerate(scenarios):
        try:
            prepared.append(_prepare(s, memo))
        except PidRobustError as exc:
            if on_error == "raise":
                raise
            refused[i] = exc
    if not refused:
        return _run_batch(scenarios, prepared, on_error, threads, chunk_steps, return_state, progress, memo)
    kept = [s for i, s in enumerate(scenarios) if i not in refused]
    results, state = (
        _run_batch(kept, prepared, on_error, threads, chunk_steps, True, progress, memo) if kept else ([], None)
    )
    ran = iter(results)
    out = [refused[i] if i in refused else next(ran) for i in range(len(scenarios))]
    return (out, state) if return_state else out


#: Names of the entries of `batch_key`, for messages.
BATCH_KEY_FIELDS = (
    "timing (duration, control period, log_every)",
    "dt",
    "delay",
    "nq",
    "nv",
    "mimic joints",
    "measurement resolution",
    "controller class",
    "friction class and sticking",
)


def batch_key(s: Scenario, timing: _Timing | None = None) -> tuple:
    """What scenarios must share to run in one batch (the one rule; `pidrobust.batch` groups by it).

    A scenario whose timing is invalid gets a key of its own (it runs, and fails, alone).

    Timing (dt, steps, control period, log_every), the delay, the joint count, whether and at
    which resolution the state is measured, the law and friction kinds (their parameters may
    differ), and whether the plant has mimic joints. ``timing``: the scenario's timing when the
    caller has it (`_prepare`), else computed.
    """
    try:
        timing = _timing(s) if timing is None else timing
    except PidRobustError:
        return ("invalid", id(s))
    law = s.controller.kernel_parameters()
    friction = s.friction.kernel_parameters()
    m = s.measurement
    return (
        timing,
        float(s.dt),
        bool(s.delay),
        s.plant.nq,
        s.plant.nv,
        s.plant.has_mimic,
        None if m is None else (m.q_resolution, m.v_resolution),
        type(s.controller).__name__ if law is None else law[0],
        None if friction is None else (friction[0], getattr(s.friction, "sticking", "none")),
    )


def _validate_batch(scenarios: list[Scenario], prepared: list):
    """The batch's shared timing and each row's torque limit, after checking that the scenarios can
    share one batch (`batch_key`), integrate as vectors and fit the log budget."""
    B = len(scenarios)
    first = scenarios[0]
    nq, nv = first.plant.nq, first.plant.nv
    timings = [p[0] for p in prepared]
    limits = [p[1] for p in prepared]
    timing = timings[0]
    key = batch_key(first, timing)
    for i, s in enumerate(scenarios[1:], start=1):
        other = batch_key(s, timings[i])
        if other != key:
            fields = [name for name, a, b in zip(BATCH_KEY_FIELDS, key, other, strict=True) if a != b]
            hint = (
                "split the batch by class"
                if set(fields) <= {"controller class", "friction class and sticking"}
                else "split it into batches"
            )
            raise ParameterError(
                f"scenario {i} differs from scenario 0 in {', '.join(fields)}; a batch shares dt, duration, control "
                f"period, log_every, delay, joint count, mimic joints, measurement resolution and the controller and "
                f"friction classes ({hint})"
            )
    if nq != nv or not all(_is_vector_space(p) for p in {id(s.plant): s.plant for s in scenarios}.values()):
        raise ParameterError(
            f"plant {first.plant.name!r} has joints whose configuration is not a vector of angles / positions "
            f"(nq = {nq}, nv = {nv}); the step integrates q += v dt: load it with pidrobust.load_robot, which "
            "makes continuous joints unbounded revolute joints"
        )
    samples_total = timing.samples * B * (1 + _LOGGED_CHANNELS * nv) * 8
    budget = max(s.max_log_bytes for s in scenarios)
    if B > 1 and samples_total > budget:
        raise ParameterError(
            f"the batch's log would need {samples_total / 1e9:.3g} GB, more than max_log_bytes = {budget / 1e9:.3g} GB; "
            f"raise log_every (>= {math.ceil(timing.log_every * samples_total / budget)}) or split the batch"
        )

    return timing, limits


def _run_batch(
    scenarios: list[Scenario],
    prepared: list,
    on_error: str,
    threads,
    chunk_steps: int,
    return_state: bool = False,
    progress=None,
    memo: dict | None = None,
) -> list:
    """simulate_batch on validated scenarios (``prepared``: their (timing, torque limit) pairs):
    check that they share a batch, then pack, step and collect (`pidrobust.sim.loop`).

    The rows run grouped by plant (equal plants next to each other, `content_groups`), so that each
    group is one contiguous block, advanced over a segment of steps before the next one while its
    rows and Pinocchio Data are in cache (`loop.Stepper.blocked`); results come back in the
    caller's order."""
    timing, limits = _validate_batch(scenarios, prepared)
    B, nv = len(scenarios), scenarios[0].plant.nv
    order = [i for rows, _ in content_groups([s.plant for s in scenarios], memo) for i in rows]
    scenarios, limits = [scenarios[i] for i in order], [limits[i] for i in order]
    batch = loop.Batch(scenarios, timing, limits, on_error, order)
    chunk = loop.chunk_length(timing, B, nv, chunk_steps)
    ws = loop.workspace(batch, chunk)
    references = loop.rows_of([s.trajectory for s in scenarios], loop.reference_key)
    law, friction_kind = loop.pack(batch, ws, references)
    stepper = loop.Stepper(batch, ws, law, friction_kind, references, threads, memo)
    stepper.run(chunk, progress)
    out = [None] * B
    for row, result in zip(order, loop.collect(stepper), strict=True):
        out[row] = result
    return (out, State.from_array(ws.S[:, np.argsort(order)])) if return_state else out


@dataclass(frozen=True)
class State:
    """The state of a run after its last step, one row per scenario, each array (B, nv).

    Attributes:
        q [rad], v [rad/s]: the plant; z: the friction state (Dahl / LuGre); integral [rad s]: the
        controller's integral of the error; held [N m]: the delayed command; tau [N m]: the last
        applied torque.
    """

    q: np.ndarray
    v: np.ndarray
    z: np.ndarray
    integral: np.ndarray
    held: np.ndarray
    tau: np.ndarray

    @classmethod
    def from_array(cls, S: np.ndarray) -> State:
        return cls(
            *(S[slot].copy() for slot in (kernel.Q, kernel.V, kernel.Z, kernel.INTEGRAL, kernel.HELD, kernel.TAU))
        )


def _check_types(s: Scenario) -> None:
    """Refuse a Scenario field of the wrong type, naming the field and what it takes (before anything reads it)."""
    from pidrobust._checks import flag

    for name, cls, what in (
        ("plant", Robot, "a Robot, e.g. pidrobust.load_robot('paper')"),
        ("controller", Controller, "a Controller, e.g. pidrobust.make_controller('robust-pid')"),
        ("friction", Friction, "a Friction model (pidrobust.plant.friction), e.g. NoFriction()"),
        ("disturbance", Disturbance, "a Disturbance (pidrobust.plant.disturbance), e.g. NoDisturbance()"),
    ):
        value = getattr(s, name)
        if not isinstance(value, cls):
            raise ParameterError(f"Scenario {name} must be {what}, got {type(value).__name__} {value!r:.60}")
    if not (hasattr(s.trajectory, "sample") and hasattr(s.trajectory, "nq")) or isinstance(s.trajectory, str):
        raise ParameterError(
            f"Scenario trajectory must be a reference with sample(t) and nq (pidrobust.model.trajectory), "
            f"got {type(s.trajectory).__name__} {s.trajectory!r:.60}"
        )
    if s.measurement is not None and not isinstance(s.measurement, Measurement):
        raise ParameterError(f"Scenario measurement must be None or a Measurement, got {type(s.measurement).__name__}")
    for name in ("delay", "stability_check"):
        flag(getattr(s, name), f"Scenario {name}")
    for name in ("divergence_bound", "max_log_bytes"):
        _positive(getattr(s, name), f"Scenario {name}")
    for name, unit in (("q0", "rad or m"), ("v0", "rad/s or m/s"), ("integral0", "rad s")):
        if getattr(s, name) is not None:
            per_joint(getattr(s, name), f"Scenario {name} [{unit}]")  # finite numbers (shapes: when packed)


def _prepare(s: Scenario, memo: dict | None = None):
    """Validate one scenario (before any step); returns its timing and torque limit."""
    if not isinstance(s, Scenario):
        raise ParameterError(
            f"simulate takes a Scenario, got {type(s).__name__} {s!r:.60}; build one with "
            "Scenario(plant, controller, trajectory, ...) or pidrobust.io.scenario_spec.build_scenario(spec)"
        )
    _check_types(s)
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
            f"max_log_bytes = {s.max_log_bytes / 1e9:.3g} GB; use log_every >= {fit} or a shorter run"
        )
    if s.stability_check:
        check_stability(s, timing.control_period, memo)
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
