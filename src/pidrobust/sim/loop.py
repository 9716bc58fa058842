"""The step loop of a batch, in parts a reader can hold.

`pidrobust.sim.simulate.simulate_batch` validates and times the scenarios, then:

1. `pack` fills a `Workspace`: the stacked parameters (the
   kernel's named slots), the initial state, the integer and float settings;
2. a `Stepper` advances it chunk by chunk, with one method per loop variant (the fused
   compiled step, the same with a mimic plant's two Pinocchio calls, the kernel's halves around
   a Python law / friction or the nominal model terms);
3. `collect` makes each row's Result (or its error).

Per physics step the loop makes one compiled call (`pidrobust.sim.kernel.step`, or
``start`` and ``finish`` around the model terms) and the plant's Pinocchio calls
(`PlantOutputs`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidrobust.control.laws import Controller
from pidrobust.dynamics.forward import InverseInertia, NominalTerms, PlantOutputs
from pidrobust.exceptions import DimensionError, ParameterError, SimulationDiverged
from pidrobust.model.trajectory import content_key
from pidrobust.sim import kernel
from pidrobust.sim.result import Result
from pidrobust.sim.stacking import stack
from pidrobust.sim.warnings import scenario_warnings

#: The laws whose model terms come from the nominal model each control tick, and which terms
#: (`pidrobust.dynamics.forward.NOMINAL_TERMS`).
MODEL_TERMS = {"pd-gravity": "gravity", "computed-torque": "rnea", "paper-eq5": "rnea+coriolis"}


@dataclass
class Batch:
    """A batch's validated inputs: the scenarios, their shared timing (``_Timing`` of
    `pidrobust.sim.simulate`), each row's torque limit [N m] (or None) and ``on_error``."""

    scenarios: list
    timing: object
    limits: list
    on_error: str

    @property
    def B(self) -> int:
        return len(self.scenarios)


def chunk_length(timing, B: int, nv: int, chunk_steps: int) -> int:
    """Physics steps per chunk: at most ``chunk_steps`` and about 2**20 numbers per channel (8 MB)
    of references and disturbances, never longer than the run; a multiple of the control ratio."""
    chunk = min(int(chunk_steps), max(1, 2**20 // (B * nv)), timing.steps)
    return timing.ratio * max(1, -(-chunk // timing.ratio))


def workspace(batch: Batch, chunk: int) -> kernel.Workspace:
    """The run's arrays for ``batch`` with chunks of ``chunk`` steps."""
    first, timing = batch.scenarios[0], batch.timing
    nv = first.plant.nv
    return kernel.Workspace(batch.B, nv, chunk // timing.ratio, chunk, timing.samples, first.measurement is not None)


def pack(batch: Batch, ws: kernel.Workspace, references: dict) -> tuple[str, str]:
    """Fill ``ws``: parameters, initial state (``references``: `rows_of` of the references),
    integer and float settings. Returns (law kind, friction kind)."""
    law, friction_kind = kernel.pack_parameters(
        [s.controller for s in batch.scenarios], [s.friction for s in batch.scenarios], ws.P
    )
    nv = ws.P.shape[2]
    for b, s in enumerate(batch.scenarios):
        ws.P[kernel.LIMIT, b] = np.inf if batch.limits[b] is None else batch.limits[b]
        ws.P[kernel.BOUND, b] = float(s.divergence_bound)
        if friction_kind == "python":  # a user's model: the sticking rule's static level
            ws.P[kernel.F0, b] = np.broadcast_to(np.asarray(s.friction.static_level(), dtype=float), (nv,))
    _initial_state(batch, ws.S, references)
    first, timing = batch.scenarios[0], batch.timing
    K, m0 = ws.K, first.measurement
    K[kernel.K_LAW] = kernel.LAW_KINDS.index(law)
    K[kernel.K_FRICTION] = kernel.FRICTION_KINDS.index(friction_kind)
    K[kernel.K_STICKING] = kernel.STICKING_KINDS.index(getattr(first.friction, "sticking", "none"))
    K[kernel.K_RATIO] = timing.ratio
    K[kernel.K_LOG_EVERY] = timing.log_every
    K[kernel.K_DELAY] = int(bool(first.delay))
    K[kernel.K_LIMITED] = int(any(limit is not None for limit in batch.limits))
    K[kernel.K_MEASURING] = int(m0 is not None)
    K[kernel.K_USES_INTEGRAL] = int(bool(getattr(first.controller, "uses_integral", True)))
    resolutions = (0.0, 0.0) if m0 is None else (m0.q_resolution, m0.v_resolution)
    ws.set_settings(float(first.dt), timing.control_period, *resolutions)
    return law, friction_kind


def _initial_state(batch: Batch, S: np.ndarray, references: dict) -> None:
    """q, v (the reference at t = 0 unless q0 / v0 given) and the integral's start, per row."""
    nq = nv = S.shape[2]
    q_start, v_start, _ = sample_rows(references, np.zeros(1), np.empty((3, 1, batch.B, nq)))[:, 0]
    for i, s in enumerate(batch.scenarios):
        qi = q_start[i] if s.q0 is None else np.asarray(s.q0, dtype=float)
        vi = v_start[i] if s.v0 is None else np.asarray(s.v0, dtype=float)
        if qi.shape != (nq,) or vi.shape != (nv,):
            raise DimensionError(f"q0 must have shape ({nq},) and v0 ({nv},), got {qi.shape} and {vi.shape}")
        S[kernel.Q, i], S[kernel.V, i] = qi, vi
        if s.integral0 is not None:
            integral0 = np.asarray(s.integral0, dtype=float)
            if integral0.shape != (nv,) or not np.all(np.isfinite(integral0)):
                raise DimensionError(f"integral0 must be {nv} finite numbers [rad s], got {integral0!r}")
            S[kernel.INTEGRAL, i] = integral0


class Stepper:
    """Advances a packed workspace over the run, chunk by chunk (`run`).

    Holds the plant's Pinocchio calls, the nominal model terms of a model-based law, the generic
    adapters of a user's controller or friction model (stacked over the rows; a controller that
    keeps `Controller`'s ``__call__`` runs through its stateless
    ``command`` with the run's integral), the rows' errors and log lengths. The loop variant is chosen once: `fused` (one compiled call and the
    plant's call per step), `fused_two_calls` (a mimic row's CRBA and nonLinearEffects, bound),
    `split` (the kernel's halves around Python or nominal terms).
    """

    def __init__(self, batch: Batch, ws, law: str, friction_kind: str, references: dict, threads, memo=None):
        self.batch, self.ws, self.references = batch, ws, references
        scenarios, S, timing = batch.scenarios, ws.S, batch.timing
        B, nv = batch.B, S.shape[2]
        self.dt = float(scenarios[0].dt)
        self.errors: list = [None] * B
        self.logged = np.full(B, timing.samples, dtype=np.int64)
        # when every logged step is a control step, the Results' references come from the chunks' samples
        self.logged_refs = None
        if timing.log_every % timing.ratio == 0:
            self.logged_refs = {key: np.empty((3, timing.samples, nv)) for key in references}
        self.plant = PlantOutputs(
            [s.plant for s in scenarios], S[kernel.Q], S[kernel.V], S[kernel.TOTAL], threads, memo
        )
        ws.K[kernel.K_DYN] = self.plant.kind
        # the sticking rule's M(q)^-1, refreshed at each chunk's start
        self.sticking = ws.K[kernel.K_STICKING] != kernel.STICK_NONE
        self.inverse_inertia = InverseInertia([s.plant for s in scenarios]) if self.sticking else None
        self.nominal = None
        self.MT, self.MC = S[kernel.MODEL], np.zeros((1, 1, 1))  # a Python law's torque ...
        if law in MODEL_TERMS:
            nominals = [s.controller.nominal for s in scenarios]
            self.nominal = NominalTerms(
                nominals, MODEL_TERMS[law], S[kernel.QM], S[kernel.VM], S[kernel.PRE], threads, memo
            )
            self.MT, self.MC = self.nominal.MT, self.nominal.MC  # ... or the nominal model's, read in place
        self.python_friction = self.python_law = None
        if friction_kind == "python":  # a user's friction model: the generic path, two Python calls per step
            self.python_friction = stack([s.friction for s in scenarios], nv, "friction")
        if law == "python":  # a user's controller: the generic path, one Python call per control tick
            self.python_law = stack([s.controller for s in scenarios], nv, "controller")
            limited = ws.K[kernel.K_LIMITED] != 0
            self.python_law.reset((B, nv), timing.control_period, np.stack(ws.P[kernel.LIMIT]) if limited else None)
            # a law that keeps Controller's protocol runs statelessly: its integral is the run's
            # (S[INTEGRAL], which finish() leaves as written); one that overrides __call__ keeps its own
            self.stateless_law = type(self.python_law).__call__ is Controller.__call__
        measuring = scenarios[0].measurement is not None
        self.noise_rngs = [np.random.default_rng(s.measurement.seed) for s in scenarios] if measuring else None
        self.disturbances = [s.disturbance for s in scenarios]
        fused = self.nominal is None and self.python_law is None and self.python_friction is None
        two = len(self.plant.calls) == 2
        self.variant = (self.fused_two_calls if two else self.fused) if fused else self.split

    def run(self, chunk: int, progress=None) -> None:
        """All physics steps, then the last step's finish (its state, divergence)."""
        steps = self.batch.timing.steps
        n0 = last_k = 0
        for n0 in range(0, steps, chunk):
            if progress is not None:
                progress(n0, steps)
            n1 = min(n0 + chunk, steps)
            last_k = self.chunk_inputs(n0, n1)
            self.variant(n0, n1)
        if self.python_friction is not None and self.python_friction.state_size > 0:
            self.ws.S[kernel.Z][:] = self.python_friction.advance(self.ws.S[kernel.V], self.ws.S[kernel.Z], self.dt)
        if progress is not None:
            progress(steps, steps)
        if kernel.start(steps, n0, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS, False):
            self.diverged(steps, last_k)

    def chunk_inputs(self, n0: int, n1: int) -> int:
        """The chunk's references, disturbances and noise, written into the workspace; returns the
        index of its last control sample."""
        ws, timing, dt = self.ws, self.batch.timing, self.dt
        ratio, log_every = timing.ratio, timing.log_every
        t_chunk = np.arange(n0, n1) * dt
        t_ctrl = t_chunk[::ratio]
        log_slice = None
        if self.logged_refs is not None:
            first_logged = -(-n0 // log_every) * log_every
            log_slice = ((first_logged - n0) // ratio, log_every // ratio, first_logged // log_every)
        sample_rows(self.references, t_ctrl, ws.R, self.logged_refs, log_slice)
        disturbance_rows(self.disturbances, t_chunk, ws.S.shape[2], ws.DIST)
        if self.inverse_inertia is not None:
            self.inverse_inertia(ws.S[kernel.Q], ws.MINV)
        if self.noise_rngs is not None:
            nv, T = ws.S.shape[2], len(t_ctrl)
            for i, (s, rng) in enumerate(zip(self.batch.scenarios, self.noise_rngs, strict=True)):
                ws.NZ[0, :T, i], ws.NZ[1, :T, i] = s.measurement.draw(rng, T, nv, nv)
        return len(t_ctrl) - 1

    def fused(self, n0: int, n1: int) -> None:
        """One compiled call and the plant's Pinocchio call per step."""
        step, KI, G, MS, HS = kernel.step, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS
        (plant_step,) = self.plant.calls
        ratio = self.batch.timing.ratio
        for n in range(n0, n1):
            if step(n, n0, KI, G, MS, HS):
                self.diverged(n, (n - n0) // ratio)
            plant_step()

    def fused_two_calls(self, n0: int, n1: int) -> None:
        """As `fused`, a mimic row's two calls (CRBA, nonLinearEffects) made without a Python frame."""
        step, KI, G, MS, HS = kernel.step, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS
        crba, nle = self.plant.calls
        ratio = self.batch.timing.ratio
        for n in range(n0, n1):
            if step(n, n0, KI, G, MS, HS):
                self.diverged(n, (n - n0) // ratio)
            crba()
            nle()

    def split(self, n0: int, n1: int) -> None:
        """The kernel's halves around the Python law / friction or the nominal model terms."""
        start, finish, KI, G, MS, HS = kernel.start, kernel.finish, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS
        S, R, MT, MC, dt = self.ws.S, self.ws.R, self.MT, self.MC, self.dt
        S_V, S_Z, S_FRICTION, S_QM, S_VM, S_MODEL = (
            S[x] for x in (kernel.V, kernel.Z, kernel.FRICTION, kernel.QM, kernel.VM, kernel.MODEL)
        )
        python_law, python_friction = self.python_law, self.python_friction
        command = python_law.command if python_law is not None and self.stateless_law else None
        sticking, S_FSTICK = self.sticking, S[kernel.FSTICK]
        S_INTEGRAL = S[kernel.INTEGRAL]
        friction_state = python_friction is not None and python_friction.state_size > 0
        nominal_call = self.nominal.call if self.nominal is not None else None
        calls, ratio = self.plant.calls, self.batch.timing.ratio
        for n in range(n0, n1):
            if friction_state and n > 0:
                S_Z[:] = python_friction.advance(S_V, S_Z, dt)  # with the v of step n - 1, as the kernel
            newly = start(n, n0, KI, G, MS, HS, True)
            local = n - n0
            if local % ratio == 0:
                k = local // ratio
                if command is not None:
                    S_MODEL[:], S_INTEGRAL[:] = command(n * dt, S_QM, S_VM, R[0, k], R[1, k], R[2, k], S_INTEGRAL)
                elif python_law is not None:
                    S_MODEL[:] = python_law(n * dt, S_QM, S_VM, R[0, k], R[1, k], R[2, k])
                elif nominal_call is not None:
                    nominal_call()
            if python_friction is not None:
                S_FRICTION[:] = python_friction.torque(S_V, S_Z)
                if sticking:
                    S_FSTICK[:] = python_friction.sticking_torque(S_V, S_Z)
            finish(n, n0, KI, G, MT, MC)
            if newly:
                self.diverged(n, (n - n0) // ratio)
            for call in calls:
                call()

    def diverged(self, n: int, k: int) -> None:
        """Record the rows that diverged at step n; raise (on_error="raise") or park them at rest on
        the reference (finite numbers; their log ends here)."""
        S, P, timing, batch = self.ws.S, self.ws.P, self.batch.timing, self.batch
        for i in np.flatnonzero(self.ws.died == n):
            q_i, v_i = S[kernel.Q, i].copy(), S[kernel.V, i].copy()
            finite = bool(np.all(np.isfinite(q_i)) and np.all(np.isfinite(v_i)))
            bound = P[kernel.BOUND, i, 0]
            reason = "non-finite state" if not finite else f"|q| or |v| exceeded divergence_bound = {bound:g}"
            self.errors[i] = SimulationDiverged(n * self.dt, n, reason, q_i, v_i)
            self.logged[i] = (n - 1) // timing.log_every + 1
            if batch.on_error == "raise":
                self.errors[i].partial_result = self.result(i)
                raise self.errors[i]
            S[kernel.Q, i] = self.ws.R[0, k, i]
            S[kernel.V, i] = 0.0
            S[kernel.Z, i] = 0.0
            S[kernel.TOTAL, i] = 0.0

    def result(self, row: int) -> Result:
        """Row ``row``'s Result from its log so far."""
        batch = self.batch
        s = batch.scenarios[row]
        return result(s, batch.timing, batch.limits[row], row, self.logged[row], self.ws.LOG, self.logged_refs)


def collect(stepper: Stepper) -> list:
    """One entry per row: its Result, or the error that stopped it (carrying the Result so far)."""
    out = []
    for i in range(stepper.batch.B):
        res = stepper.result(i)
        if stepper.errors[i] is not None:
            stepper.errors[i].partial_result = res
            out.append(stepper.errors[i])
        else:
            out.append(res)
    return out


def rows_of(objects, by_value: bool = False) -> dict:
    """key -> (an object, the rows holding it): shared objects are sampled once. ``by_value``: the
    built-in references (whose ``describe()`` holds all their data) are shared when equal."""
    groups: dict = {}
    for i, x in enumerate(objects):
        groups.setdefault(reference_key(x) if by_value else id(x), (x, []))[1].append(i)
    return groups


def reference_key(trajectory) -> int | str:
    """Equal built-in references (their ``describe()`` holds all their data) share a key; others
    the object's identity (a key for the objects of one run, never kept past it)."""
    key = content_key(trajectory)
    return id(trajectory) if key is None else key


def sample_rows(groups: dict, t, out: np.ndarray, logged: dict | None = None, log_slice=None) -> np.ndarray:
    """References at times t (T,) of the rows of ``groups`` (`rows_of`): q_ref, v_ref, a_ref
    written into ``out[:, :T]``, shape (3, >= T, B, nq).

    With ``logged`` (group key -> (3, samples, nq)) and ``log_slice = (first, step, i0)``, the
    samples ``first::step`` (the logged steps, which are control steps) also go to the Results'
    references from log sample i0 on: each reference is sampled once per run.
    """
    T = t.shape[0]
    for key, (traj, rows) in groups.items():
        for c, x in enumerate(traj.sample(t)):
            out[c, :T][:, rows] = x[:, None, :]
            if logged is not None:
                first, step, i0 = log_slice
                part = x[first::step]
                logged[key][c, i0 : i0 + len(part)] = part
    return out


def disturbance_rows(disturbances, t, nv, out: np.ndarray) -> None:
    """Disturbance torques of B scenarios at times t (T,) into ``out[:T]`` (>= T, B, nv)."""
    T = t.shape[0]
    for d, rows in rows_of(disturbances).values():
        values = d.values(t)
        if values.shape[-1] not in (1, nv):
            raise DimensionError(f"the disturbance has {values.shape[-1]} torques per step, the plant has nv = {nv}")
        values = np.broadcast_to(values, (T, nv))
        if not np.all(np.isfinite(values)):
            raise ParameterError("the disturbance is not finite on the simulated horizon")
        out[:T][:, rows] = values[:, None, :]


def result(s, timing, limit, row, n, LOG, references: dict | None = None) -> Result:
    """The Result of row ``row`` from its first n log samples. ``references``: the references the
    run logged (reference key -> (3, samples, nq)); a reference not in it is sampled here.

    The Result's logged arrays are read-only views of the run's log (and of the shared logged
    references), not copies: fresh memory is slow to touch, and a copy of every log doubled it.
    """
    nv = s.plant.nv
    t = np.arange(n) * timing.log_every * float(s.dt)
    key = reference_key(s.trajectory)
    if references is not None and key in references:
        q_ref, v_ref, a_ref = (_read_only(x[:n]) for x in references[key])
    else:
        q_ref, v_ref, a_ref = s.trajectory.sample(t)
    q, v, tau, tau_friction, tau_disturbance = (
        _read_only(LOG[channel, :n, row])
        for channel in (kernel.LOG_Q, kernel.LOG_V, kernel.LOG_TAU, kernel.LOG_FRICTION, kernel.LOG_DISTURBANCE)
    )
    return Result(
        t=t,
        q=q,
        v=v,
        q_ref=q_ref,
        v_ref=v_ref,
        a_ref=a_ref,
        tau=tau,
        tau_friction=tau_friction,
        tau_disturbance=tau_disturbance,
        torque_limit=np.full(nv, np.inf) if limit is None else limit.copy(),
        joint_names=tuple(s.plant.joint_names),
        settings=s.describe(),
        log_interval=timing.log_every * float(s.dt),
        warnings=scenario_warnings(s),
    )


def _read_only(x: np.ndarray) -> np.ndarray:
    """A read-only view of x."""
    view = x.view()
    view.flags.writeable = False
    return view
