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

from pidrobust._checks import joint_vector
from pidrobust._memo import once
from pidrobust.control.laws import Controller
from pidrobust.control.records import KERNEL_MODEL_TERMS
from pidrobust.dynamics.forward import InverseInertia, NominalTerms, PlantOutputs
from pidrobust.exceptions import DimensionError, ParameterError, SimulationDiverged
from pidrobust.model.trajectory import content_key
from pidrobust.plant.disturbance import NoDisturbance
from pidrobust.sim import kernel
from pidrobust.sim.no_effect import scenario_warnings
from pidrobust.sim.result import Result
from pidrobust.sim.stacking import stack

#: The kernel kinds whose model terms come from the nominal model each control tick, and which
#: terms (`pidrobust.dynamics.forward.NOMINAL_TERMS`): a view of the laws' records.
MODEL_TERMS = KERNEL_MODEL_TERMS


@dataclass
class Batch:
    """A batch's validated inputs: the scenarios, their shared timing (``_Timing`` of
    `pidrobust.sim.simulate`), each row's torque limit [N m] (or None), ``on_error`` and each
    row's position in the caller's list (``index``; the rows are ordered by plant group)."""

    scenarios: list
    timing: object
    limits: list
    on_error: str
    index: list | None = None

    def __post_init__(self):
        if self.index is None:
            self.index = list(range(len(self.scenarios)))

    @property
    def B(self) -> int:
        return len(self.scenarios)


def chunk_length(timing, B: int, nv: int, chunk_steps: int) -> int:
    """Physics steps per chunk: at most ``chunk_steps`` and about 2**20 numbers per channel (8 MB)
    of references and disturbances, never longer than the run; a multiple of the control ratio."""
    chunk = min(int(chunk_steps), max(1, 2**20 // (B * nv)), timing.steps)
    return timing.ratio * max(1, -(-chunk // timing.ratio))


#: Physics steps between two refreshes of the sticking rule's M(q)^-1 (rounded up to a multiple of
#: the control ratio): a fixed schedule, so that a run gives the same numbers alone, in a batch of
#: any size and with any ``chunk_steps`` (the chunks only say how much input is sampled at once).
MINV_REFRESH_STEPS = 2048


def refresh_period(timing) -> int:
    """Steps between the M(q)^-1 refreshes of a run (`MINV_REFRESH_STEPS` as a multiple of the ratio)."""
    return timing.ratio * -(-MINV_REFRESH_STEPS // timing.ratio)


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
        if friction_kind == "python":  # a user's model: the sticking rule's holding level
            ws.P[kernel.F0, b] = joint_vector(s.friction.holding_level(), nv)
    for column, (_, rows) in enumerate(references.values()):
        ws.ref_col[rows] = column
    _initial_state(batch, ws, references)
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


def _initial_state(batch: Batch, ws: kernel.Workspace, references: dict) -> None:
    """q, v (the reference at t = 0 unless q0 / v0 given) and the integral's start, per row."""
    S = ws.S
    nq = nv = S.shape[2]
    q_start, v_start, _ = sample_rows(references, np.zeros(1), np.empty((3, 1, len(references), nq)))[:, 0]
    for i, s in enumerate(batch.scenarios):
        column = ws.ref_col[i]
        qi = q_start[column] if s.q0 is None else np.asarray(s.q0, dtype=float)
        vi = v_start[column] if s.v0 is None else np.asarray(s.v0, dtype=float)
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
    ``command`` with the run's integral), the rows' errors and log lengths. The loop variant is
    chosen once: `fused` (one compiled call and the plant's call per step), `fused_two_calls` (a
    mimic row's CRBA and nonLinearEffects, bound), `blocked` (several plant groups, one after the
    other over a segment of steps), `split` (the kernel's halves around Python or nominal terms).
    """

    def __init__(self, batch: Batch, ws, law: str, friction_kind: str, references: dict, threads, memo=None):
        self.batch, self.ws, self.references = batch, ws, references
        self.joint_names: dict = {}  # id(plant) -> its joint names, for the Results (one list per plant)
        self.shared: dict = {}  # what the Results share: time axes, descriptions (`result`)
        scenarios, S, timing = batch.scenarios, ws.S, batch.timing
        B, nv = batch.B, S.shape[2]
        self.dt = float(scenarios[0].dt)
        self.errors: list = [None] * B
        self.reasons: dict = {}  # row -> why it diverged, when not its state (`non_finite_torque`)
        self.reference_keys = [None] * B  # row -> its reference's key in ``references``
        for key, (_, rows) in references.items():
            for b in rows:
                self.reference_keys[b] = key
        self.logged = np.full(B, timing.samples, dtype=np.int64)
        # when every logged step is a control step, the Results' references come from the chunks' samples
        self.logged_refs = None
        if timing.log_every % timing.ratio == 0:
            self.logged_refs = {key: np.empty((3, timing.samples, nv)) for key in references}
        self.plant = PlantOutputs(
            [s.plant for s in scenarios], S[kernel.Q], S[kernel.V], S[kernel.TOTAL], threads, memo
        )
        ws.K[kernel.K_DYN] = self.plant.kind
        # the sticking rule's M(q)^-1, refreshed every refresh_period(timing) steps
        self.sticking = ws.K[kernel.K_STICKING] != kernel.STICK_NONE
        self.inverse_inertia = None
        if self.sticking:  # on the plant groups' Data (CRBA leaves the ABA output the step reads alone)
            base = self.plant.base
            datas = {id(robot.model): data for (_, robot, _), data in zip(base.groups, base.data, strict=True)}
            self.inverse_inertia = InverseInertia([s.plant for s in scenarios], datas)
        self.refresh = refresh_period(timing)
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
            # a law that keeps Controller's protocol runs statelessly: its integral is the run's
            # (S[INTEGRAL], which finish() leaves as written), and `reset` writes the run's period and
            # limit on a copy of it (never on the caller's object); one that overrides __call__ keeps its own
            self.stateless_law = type(scenarios[0].controller).__call__ is Controller.__call__
            self.python_law = stack([s.controller for s in scenarios], nv, "controller", own=self.stateless_law)
            limited = ws.K[kernel.K_LIMITED] != 0
            self.python_law.reset((B, nv), timing.control_period, np.stack(ws.P[kernel.LIMIT]) if limited else None)
        measuring = scenarios[0].measurement is not None
        self.noise_rngs = [np.random.default_rng(s.measurement.seed) for s in scenarios] if measuring else None
        self.disturbances = rows_of([s.disturbance for s in scenarios], disturbance_key)
        for column, (_, rows) in enumerate(self.disturbances.values()):
            ws.dist_col[rows] = column
        fused = self.nominal is None and self.python_law is None and self.python_friction is None
        segments = self.plant.segments
        one = len(segments) == 1 and len(segments[0][2]) in (1, 2)  # one group of one or two calls
        variant = {1: Stepper.fused, 2: Stepper.fused_two_calls}[len(segments[0][2])] if one else Stepper.blocked
        # the function, not a bound method: a Stepper holds no reference to itself, so that its
        # workspace is freed (or recycled, `pidrobust.sim.memory`) with the run's last Result
        self.variant = variant if fused else Stepper.split

    def run(self, chunk: int, progress=None) -> None:
        """All physics steps, then the last step's finish (its state, divergence). Python's garbage
        collector is left as the caller has it (a switch for the whole process would change what
        other threads' runs, a tuner's for one, do)."""
        steps = self.batch.timing.steps
        n0 = last_k = 0
        for n0 in range(0, steps, chunk):
            if progress is not None:
                progress(n0, steps)
            n1 = min(n0 + chunk, steps)
            last_k = self.chunk_inputs(n0, n1)
            a = n0
            while a < n1:  # segments that start at the chunk or at a refresh of M^-1
                if self.inverse_inertia is not None and a % self.refresh == 0:  # M^-1 at q(t_a - dt)
                    self.inverse_inertia(self.ws.S[kernel.Q], self.ws.MINV)
                b = min(n1, (a // self.refresh + 1) * self.refresh)
                self.variant(self, n0, a, b)
                a = b
        if self.python_friction is not None and self.python_friction.state_size > 0:
            self.ws.S[kernel.Z][:] = self.python_friction.advance(self.ws.S[kernel.V], self.ws.S[kernel.Z], self.dt)
        if progress is not None:
            progress(steps, steps)
        if kernel.start(steps, n0, 0, self.batch.B, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS, False):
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
        if self.noise_rngs is not None:
            nv, T = ws.S.shape[2], len(t_ctrl)
            for i, (s, rng) in enumerate(zip(self.batch.scenarios, self.noise_rngs, strict=True)):
                ws.NZ[0, :T, i], ws.NZ[1, :T, i] = s.measurement.draw(rng, T, nv, nv)
        return len(t_ctrl) - 1

    def fused(self, n0: int, a: int, b: int) -> None:
        """Steps a .. b - 1 of the chunk that starts at n0: one compiled call and the plant's one
        Pinocchio call per step (one plant group)."""
        step, KI, G, MS, HS = kernel.step, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS
        ((b0, b1, (plant_step,)),) = self.plant.segments
        ratio = self.batch.timing.ratio
        for n in range(a, b):
            if step(n, n0, b0, b1, KI, G, MS, HS):
                self.diverged(n, (n - n0) // ratio)
            plant_step()

    def fused_two_calls(self, n0: int, a: int, b: int) -> None:
        """As `fused`, with the segment's two calls made without a loop: a mimic row's CRBA and
        nonLinearEffects, or the ABA of two rows on plants of their own."""
        step, KI, G, MS, HS = kernel.step, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS
        ((b0, b1, (first, second)),) = self.plant.segments
        ratio = self.batch.timing.ratio
        for n in range(a, b):
            if step(n, n0, b0, b1, KI, G, MS, HS):
                self.diverged(n, (n - n0) // ratio)
            first()
            second()

    def blocked(self, n0: int, a: int, b: int) -> None:
        """As `fused`, one plant group (`PlantOutputs.segments`) at a time: a group's rows advanced over
        all steps a .. b - 1 (stepped, then its calls made, step after step) before the next group's,
        so that its rows of the workspace and its Pinocchio Data stay in cache across the steps; step
        by step, every group's would pass through the cache at each step (a 1000-row paper-arm
        batch, a Data per row, ran 2x slower so). Rows are independent: the numbers are the same bit
        for bit. A divergence is recorded when its group meets it; on_error="raise" raises, after the
        groups, the error a step-by-step run meets first (the earliest step, then the first scenario)."""
        step, KI, G, MS, HS = kernel.step, self.ws.KI, self.ws.G, self.plant.MS, self.plant.HS
        segments, ratio = self.plant.segments, self.batch.timing.ratio
        first = None  # (step, scenario index, row) of the earliest divergence
        for b0, b1, calls in segments:
            for n in range(a, b):
                if step(n, n0, b0, b1, KI, G, MS, HS):
                    for row in self.record_divergences(n, (n - n0) // ratio, b0, b1):
                        candidate = (n, self.batch.index[row], row)
                        first = candidate if first is None or candidate < first else first
                for call in calls:
                    call()
        if first is not None and self.batch.on_error == "raise":
            self.raise_divergence(first[2])

    def split(self, n0: int, a: int, b: int) -> None:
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
        calls, ratio, B = self.plant.calls, self.batch.timing.ratio, self.batch.B
        ref_col = self.ws.ref_col  # a Python law reads each row's reference: R's columns by row
        for n in range(a, b):
            if friction_state and n > 0:
                S_Z[:] = python_friction.advance(S_V, S_Z, dt)  # with the v of step n - 1, as the kernel
            newly = start(n, n0, 0, B, KI, G, MS, HS, True)
            local = n - n0
            if local % ratio == 0:
                k = local // ratio
                if command is not None:
                    q_r, v_r, a_r = R[:, k, ref_col]
                    S_MODEL[:], S_INTEGRAL[:] = command(n * dt, S_QM, S_VM, q_r, v_r, a_r, S_INTEGRAL)
                elif python_law is not None:
                    q_r, v_r, a_r = R[:, k, ref_col]
                    S_MODEL[:] = python_law(n * dt, S_QM, S_VM, q_r, v_r, a_r)
                elif nominal_call is not None:
                    nominal_call()
                if python_law is not None and not np.isfinite(S_MODEL).all():  # before finish() saturates it
                    newly += self.non_finite_torque(n)
            if python_friction is not None:
                S_FRICTION[:] = python_friction.torque(S_V, S_Z)
                if sticking:
                    S_FSTICK[:] = python_friction.sticking_torque(S_V, S_Z)
            finish(n, n0, 0, B, KI, G, MT, MC)
            if newly:
                self.diverged(n, (n - n0) // ratio)
            for call in calls:
                call()

    def non_finite_torque(self, n: int) -> int:
        """Mark the live rows whose Python law returned a non-finite torque at step n as diverged there
        (their error names the law, the joints and the torque: `record_divergences`); returns their count."""
        S, ws = self.ws.S, self.ws
        bad = np.flatnonzero((ws.alive != 0) & ~np.isfinite(S[kernel.MODEL]).all(axis=-1))
        law = type(self.batch.scenarios[0].controller).__name__
        for i in bad:
            tau = S[kernel.MODEL, i]
            joints = [self.batch.scenarios[i].plant.joint_names[j] for j in np.flatnonzero(~np.isfinite(tau))]
            self.reasons[i] = (
                f"the controller {law} returned a non-finite torque {tau.tolist()} N m (joints {', '.join(joints)}): "
                "a law must return finite torques, which the torque limit then clips"
            )
        ws.alive[bad] = 0
        ws.died[bad] = n
        return len(bad)

    def diverged(self, n: int, k: int) -> None:
        """Record the rows that diverged at step n (`record_divergences`); on_error="raise": raise the
        first scenario's error."""
        rows = self.record_divergences(n, k)
        if rows and self.batch.on_error == "raise":
            self.raise_divergence(rows[0])

    def record_divergences(self, n: int, k: int, b0: int = 0, b1: int | None = None) -> list:
        """The rows of b0 .. b1 - 1 that diverged at step n (control sample k of the chunk), in scenario
        order: each one's error (its state as it diverged) and log length recorded, then parked at rest
        on the reference (finite numbers; its log ends here)."""
        S, P, timing, batch = self.ws.S, self.ws.P, self.batch.timing, self.batch
        rows = sorted(b0 + np.flatnonzero(self.ws.died[b0:b1] == n), key=lambda row: batch.index[row])
        for i in rows:
            q_i, v_i = S[kernel.Q, i].copy(), S[kernel.V, i].copy()
            finite = bool(np.all(np.isfinite(q_i)) and np.all(np.isfinite(v_i)))
            bound = P[kernel.BOUND, i, 0]
            reason = "non-finite state" if not finite else f"|q| or |v| exceeded divergence_bound = {bound:g}"
            reason = self.reasons.pop(i, reason)
            self.errors[i] = SimulationDiverged(n * self.dt, n, reason, q_i, v_i)
            self.logged[i] = (n - 1) // timing.log_every + 1
            S[kernel.Q, i] = self.ws.R[0, k, self.ws.ref_col[i]]
            S[kernel.V, i] = 0.0
            S[kernel.Z, i] = 0.0
            S[kernel.TOTAL, i] = 0.0
        return [int(i) for i in rows]

    def raise_divergence(self, row: int) -> None:
        """Raise row ``row``'s recorded divergence, with its Result so far."""
        self.errors[row].partial_result = self.partial_result(row)
        raise self.errors[row]

    def partial_result(self, row: int) -> Result:
        """Row ``row``'s Result so far, marked with its divergence (`Result.diverged`)."""
        error = self.errors[row]
        return self.result(row).with_divergence(error.time, error.step, error.reason)

    def result(self, row: int) -> Result:
        """Row ``row``'s Result from its log so far."""
        batch = self.batch
        s = batch.scenarios[row]
        key = self.reference_keys[row]
        names = self.joint_names.get(id(s.plant))
        if names is None:  # the batch's scenarios hold their plants meanwhile: the ids stay theirs
            names = self.joint_names[id(s.plant)] = tuple(s.plant.joint_names)
        return result(
            s,
            batch.timing,
            batch.limits[row],
            row,
            self.logged[row],
            self.ws.LOG,
            self.logged_refs,
            key,
            names,
            self.shared,
        )


def collect(stepper: Stepper) -> list:
    """One entry per row: its Result, or the error that stopped it (carrying the Result so far)."""
    out = []
    for i in range(stepper.batch.B):
        if stepper.errors[i] is not None:
            stepper.errors[i].partial_result = stepper.partial_result(i)
            out.append(stepper.errors[i])
        else:
            out.append(stepper.result(i))
    return out


def rows_of(objects, key=id) -> dict:
    """key -> (an object, the rows holding it), in first-row order: shared objects are sampled once.
    ``key``: what makes two objects one (`reference_key`, `disturbance_key`; default identity)."""
    groups: dict = {}
    keys: dict = {}  # id -> key: each distinct object's key computed once (they are alive meanwhile)
    for i, x in enumerate(objects):
        k = keys.get(id(x))
        if k is None:
            k = keys[id(x)] = key(x)
        groups.setdefault(k, (x, []))[1].append(i)
    return groups


def disturbance_key(disturbance) -> int | str:
    """``NoDisturbance`` instances share a key (all are zero, and each Scenario has its own by
    default); any other disturbance its identity (a key for the objects of one run only)."""
    return "none" if type(disturbance) is NoDisturbance else id(disturbance)


def reference_key(trajectory) -> int | str:
    """Equal built-in references (their ``describe()`` holds all their data) share a key; others
    the object's identity (a key for the objects of one run, never kept past it)."""
    key = content_key(trajectory)
    return id(trajectory) if key is None else key


def sample_rows(groups: dict, t, out: np.ndarray, logged: dict | None = None, log_slice=None) -> np.ndarray:
    """References at times t (T,) of the groups of ``groups`` (`rows_of`): q_ref, v_ref, a_ref of
    group g (in the dict's order) written into ``out[:, :T, g]``, shape (3, >= T, >= groups, nq):
    a shared reference once, whatever the number of its rows (`Workspace.ref_col` maps rows to it).

    With ``logged`` (group key -> (3, samples, nq)) and ``log_slice = (first, step, i0)``, the
    samples ``first::step`` (the logged steps, which are control steps) also go to the Results'
    references from log sample i0 on: each reference is sampled once per run.
    """
    T = t.shape[0]
    for g, (key, (traj, _)) in enumerate(groups.items()):
        for c, x in enumerate(traj.sample(t)):
            out[c, :T, g] = x
            if logged is not None:
                first, step, i0 = log_slice
                part = x[first::step]
                logged[key][c, i0 : i0 + len(part)] = part
    return out


def disturbance_rows(groups: dict, t, nv, out: np.ndarray) -> None:
    """Disturbance torques of the groups of ``groups`` (`rows_of` of the disturbances) at times t
    (T,): group g's into ``out[:T, g]`` (>= T, >= groups, nv) (`Workspace.dist_col` maps rows to it)."""
    T = t.shape[0]
    for g, (d, _) in enumerate(groups.values()):
        values = d.values(t)
        if values.shape[-1] not in (1, nv):
            raise DimensionError(f"the disturbance has {values.shape[-1]} torques per step, the plant has nv = {nv}")
        values = np.broadcast_to(values, (T, nv))
        if not np.all(np.isfinite(values)):
            raise ParameterError("the disturbance is not finite on the simulated horizon")
        out[:T, g] = values


def result(
    s, timing, limit, row, n, LOG, references: dict | None = None, key=None, names=None, shared: dict | None = None
) -> Result:
    """The Result of row ``row`` from its first n log samples. ``references``: the references the
    run logged (reference key -> (3, samples, nq)); a reference not in it is sampled here.
    ``key``: the row's reference key (`reference_key`, computed when None); ``names``: the plant's
    joint names (read from it when None); ``shared``: the batch's memo of what its Results share
    (the time axis of each log length, the plants' and references' descriptions; None: none).

    The Result's logged arrays are read-only views of the run's log (and of the shared logged
    references and time axis), not copies: fresh memory is slow to touch, and a copy of every
    log doubled it.
    """
    nv = s.plant.nv
    names = tuple(s.plant.joint_names) if names is None else names
    # the rows of a batch share dt and log_every, so a log length has one time axis
    t = once(shared, ("t", n), lambda: _read_only(np.arange(n) * timing.log_every * float(s.dt)))
    key = reference_key(s.trajectory) if key is None else key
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
        joint_names=names,
        settings=s.describe(shared),
        log_interval=timing.log_every * float(s.dt),
        warnings=scenario_warnings(s, names),
    )


def _read_only(x: np.ndarray) -> np.ndarray:
    """A read-only view of x."""
    view = x.view()
    view.flags.writeable = False
    return view
