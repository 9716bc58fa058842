"""Excitation trajectories for identification: a `FourierTrajectory` per joint whose base
regressor is well conditioned, inside the joint position, velocity, acceleration and torque limits.

The trajectory (Swevers et al. 1997) is a Fourier series per joint with a quintic start from rest
and end at rest; its positions, velocities and accelerations are linear in the coefficients
``x_j = [offset_j, z_j]`` (``z_j`` spans the coefficients that start the series at rest). The
criterion is the identification's own base regressor (`pidrobust.identify.regressor`: inertial,
armature and linear friction columns) stacked over a coarse time grid:
``f = log tr(G) + log tr(G^-1)`` with ``G = Wb^T Wb``, a smooth bound of the condition number
(``cond(G) <= tr(G) tr(G^-1) <= r^2 cond(G)``), plus a quadratic penalty on every limit
(torque by the nominal model: ``tau = W theta``). L-BFGS-B from several seeded starts, the
gradient by the per-sample derivatives of the regressor (finite differences in q and v, exact in
a). At the end the motion is scaled towards ``home`` until every limit holds on the control-rate
grid, so the result is inside the limits whatever the optimiser reached.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from pidrobust.exceptions import ParameterError
from pidrobust.identify.regressor import base_regressor, inertial_parameters, regressor
from pidrobust.model.trajectory import (
    FourierTrajectory,
    acceleration_limits,
    default_reference,
    reference_home,
    velocity_limits,
)

__all__ = ["EXCITATION_FRACTION", "Excitation", "condition_number", "design_excitation"]

#: CHOICE: fraction of every limit (velocity, acceleration, torque; the position range less a
#: 5 % margin at each end) an excitation may use, so that a robot playing it keeps some headroom.
EXCITATION_FRACTION = 0.9
#: Margin kept from each position limit, as a fraction of the joint's range.
POSITION_MARGIN = 0.05
#: Where the URDF has no velocity limit, the excitation keeps below this [rad/s].
FALLBACK_VELOCITY = math.pi
#: Samples of the coarse grid the optimiser evaluates the criterion on, per harmonic and period.
SAMPLES_PER_HARMONIC = 12
#: The condition numbers are computed on at most this many of the returned samples, evenly spread.
CONDITION_SAMPLES = 4001
_PENALTY = 300.0


@dataclass(frozen=True)
class Excitation:
    """An optimised excitation and what it achieves.

    Attributes:
        trajectory: the `FourierTrajectory` (all of the robot's joints; unselected ones hold home).
        times: the control-rate grid [s], shape (T,); q, v, a: the trajectory on it, (T, nq).
        tau: the nominal model's torque along it [N m], (T, nv).
        condition: the base regressor's condition number on ``times``.
        reference_condition: the same of `default_reference` of the same duration and grid.
        worst: the least excited base parameters, (name, standard error per 1 N m of torque
            noise), largest first.
        binding: the limits that bind, one line each (``"panda_joint4: velocity at 0.90 of its limit"``).
        elapsed: wall time of the design [s]; starts: optimiser starts run.
        stopped_by_time: the time limit cut a start short (then the same seed may give another result).
    """

    trajectory: FourierTrajectory
    times: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    condition: float
    reference_condition: float
    worst: tuple[tuple[str, float], ...]
    binding: tuple[str, ...]
    elapsed: float
    starts: int
    stopped_by_time: bool = False


def condition_number(robot, q, v, a, base=None) -> float:
    """Condition number of the base regressor (`pidrobust.identify.regressor.base_regressor`,
    armature and friction included) stacked over the samples q [rad], v [rad/s], a [rad/s^2] (N, nv)."""
    base = base_regressor(robot) if base is None else base
    return float(np.linalg.cond(base.columns(regressor(robot, q, v, a, base.layout))))


@dataclass(frozen=True)
class _Limits:
    """The limits an excitation keeps (each (nq,)): position window, velocity, acceleration, torque
    (``inf``: none)."""

    lo: np.ndarray
    hi: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray

    @classmethod
    def of(cls, robot, fraction: float) -> _Limits:
        lo, hi = robot.lower_position_limit, robot.upper_position_limit
        bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo) & (hi - lo < 1e6)
        span = np.where(bounded, hi - lo, 0.0)
        lo = np.where(bounded, lo + POSITION_MARGIN * span, -np.inf)
        hi = np.where(bounded, hi - POSITION_MARGIN * span, np.inf)
        vlim = velocity_limits(robot)
        vlim = np.where(np.isfinite(vlim), vlim, FALLBACK_VELOCITY)
        alim = acceleration_limits(robot)
        alim = np.where(np.isfinite(alim), alim, vlim / 0.2)
        effort = robot.effort_limit
        effort = np.where(effort > 0, effort, np.inf)
        return cls(lo, hi, fraction * vlim, fraction * alim, fraction * effort)


class _Problem:
    """The criterion and its gradient on the coarse grid, for the moving joints' variables."""

    def __init__(self, robot, base, times, basis, home, moving, limits, theta):
        self.robot, self.base, self.home, self.moving, self.limits = robot, base, home, moving, limits
        self.Bq, self.Bv, self.Ba, self.H = basis  # (S, P) each, H (S,): the home part of q
        self.theta = theta
        self.S = len(times)

    def states(self, X):
        """q, v, a on the grid (S, nq) for variables X (P, m)."""
        q = self.H[:, None] * self.home  # the quintic blends' home part; the rest is linear in X
        v = np.zeros_like(q)
        a = np.zeros_like(q)
        q[:, self.moving] += self.Bq @ X
        v[:, self.moving] = self.Bv @ X
        a[:, self.moving] = self.Ba @ X
        return q, v, a

    def value(self, x, gradient: bool = True):
        X = x.reshape(self.Bq.shape[1], -1)
        q, v, a = self.states(X)
        W = regressor(self.robot, q, v, a, self.base.layout)
        f, dW = self._criterion(W)
        pen, gq, gv, ga, gtau = self._penalty(q, v, a, (W @ self.theta).reshape(self.S, -1))
        if not gradient:
            return f + pen
        Gq, Gv, Ga = gq, gv, ga
        layout, coulomb = self.base.layout, self.base.layout.block("coulomb")
        for j in self.moving:
            for G, which, h in ((Gq, 0, 1e-6), (Gv, 1, 1e-6), (Ga, 2, 1.0)):  # W is linear in a: h = 1 exact
                shifted = [q, v, a]
                shifted[which] = shifted[which].copy()
                shifted[which][:, j] += h
                dWj = (regressor(self.robot, *shifted, layout) - W) / h
                if which == 1:
                    dWj[:, coulomb] = 0.0  # sgn(v) has no gradient
                G[:, j] += np.einsum("rc,rc->r", dW, dWj).reshape(self.S, -1).sum(axis=1)
                G[:, j] += ((dWj @ self.theta).reshape(self.S, -1) * gtau).sum(axis=1)
        m = self.moving
        grad = self.Bq.T @ Gq[:, m] + self.Bv.T @ Gv[:, m] + self.Ba.T @ Ga[:, m]
        return f + pen, grad.ravel()

    def _criterion(self, W):
        """log tr(G) + log tr(G^-1) of the base columns and its derivative with respect to W."""
        Wb = self.base.columns(W)
        G = Wb.T @ Wb
        try:
            Gi = np.linalg.inv(G)
        except np.linalg.LinAlgError:
            return 1e3, np.zeros_like(W)
        tr, tri = np.trace(G), np.trace(Gi)
        if not (tr > 0 and tri > 0 and np.isfinite(tri)):
            return 1e3, np.zeros_like(W)
        dWb = 2.0 * Wb / tr - 2.0 * Wb @ (Gi @ Gi) / tri
        dW = np.zeros_like(W)
        dW[:, self.base.independent] = dWb
        return math.log(tr) + math.log(tri), dW

    def _penalty(self, q, v, a, tau):
        """The limits' quadratic penalty and its derivatives with respect to q, v, a and tau."""
        lim = self.limits
        total = 0.0
        grads = []
        for x, bound in ((v, lim.v), (a, lim.a), (tau, lim.tau)):
            r = np.where(np.isfinite(bound), x / np.where(np.isfinite(bound), bound, 1.0), 0.0)
            over = np.maximum(np.abs(r) - 1.0, 0.0)
            total += _PENALTY * float((over**2).sum())
            grads.append(_PENALTY * 2.0 * over * np.sign(r) / np.where(np.isfinite(bound), bound, 1.0))
        span = np.where(np.isfinite(lim.hi - lim.lo), lim.hi - lim.lo, 1.0)
        above = np.maximum(np.where(np.isfinite(lim.hi), (q - lim.hi) / span, 0.0), 0.0)
        below = np.maximum(np.where(np.isfinite(lim.lo), (lim.lo - q) / span, 0.0), 0.0)
        total += _PENALTY * float((above**2 + below**2).sum())
        gq = _PENALTY * 2.0 * (above - below) / span
        return total, gq, grads[0], grads[1], grads[2]


def _basis(times, period, harmonics, blend, cycles):
    """Bq, Bv, Ba (S, P) and the home part H (S,) of one joint's q, v, a in its variables
    ``[offset, z]`` (P = 2 harmonics - 1), by sampling `FourierTrajectory` with unit variables."""
    C = np.zeros((2, 2 * harmonics))
    C[0, :harmonics] = 1.0  # sum_l a_l = 0: at rest
    C[1, harmonics:] = np.arange(1, harmonics + 1)  # sum_l l b_l = 0: no acceleration
    N = scipy.linalg.null_space(C)  # (2L, 2L - 2)
    P = 1 + N.shape[1]
    coefficients = np.zeros((2 * harmonics, P))
    coefficients[:, 1:] = N
    offset = np.zeros(P)
    offset[0] = 1.0
    unit = FourierTrajectory(
        period, coefficients[:harmonics], coefficients[harmonics:], offset, np.zeros(P), blend=blend, cycles=cycles
    )
    Bq, Bv, Ba = unit.sample(times)
    home_part = FourierTrajectory(
        period, np.zeros((harmonics, 1)), np.zeros((harmonics, 1)), [0.0], [1.0], blend, cycles
    )
    return Bq, Bv, Ba, home_part.sample(times)[0][:, 0], N


def _timing(duration: float, period: float | None) -> tuple[float, float, int]:
    """(period, blend, cycles) of an excitation of ``duration`` [s]."""
    if not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be a finite number > 0 [s], got {duration!r}")
    if period is None:
        blend = min(max(0.1 * duration, 0.5), 2.0)
        if duration <= 2 * blend + 1.0:
            raise ParameterError(f"duration {duration:g} s is too short for an excitation: give at least 2 s")
        return duration - 2 * blend, blend, 1
    if not (math.isfinite(period) and period > 0):
        raise ParameterError(f"period must be a finite number > 0 [s], got {period!r}")
    cycles = int((duration - 1.0) // period)
    if cycles < 1:
        raise ParameterError(
            f"period {period:g} s does not fit in duration {duration:g} s with 0.5 s at rest at each end; "
            f"give a duration of at least {period + 1.0:g} s or a shorter period"
        )
    return period, (duration - cycles * period) / 2, cycles


def _moving_joints(robot, joints) -> np.ndarray:
    names = list(robot.joint_names)
    if joints is None:
        return np.arange(robot.nv)
    unknown = [j for j in joints if j not in names]
    if unknown or not joints:
        raise ParameterError(f"joints {unknown or joints} are not joints of {robot.name!r}; valid names: {names}")
    return np.array(sorted(names.index(j) for j in joints))


def _start(rng, problem, limits, P) -> np.ndarray:
    """A random start: the coefficients scaled per joint to half the velocity and acceleration limits."""
    m = problem.moving
    X = np.zeros((P, len(m)))
    X[1:] = rng.standard_normal((P - 1, len(m)))
    X[0] = problem.home[m]
    _, v, a = problem.states(X)
    scale = np.minimum(0.5 * limits.v[m] / np.abs(v[:, m]).max(axis=0), 0.5 * limits.a[m] / np.abs(a[:, m]).max(axis=0))
    X[1:] *= scale
    q, _, _ = problem.states(X)
    room = np.minimum(limits.hi[m] - problem.home[m], problem.home[m] - limits.lo[m])
    excursion = np.abs(q[:, m] - problem.home[m]).max(axis=0)
    X[1:] *= np.minimum(1.0, 0.8 * room / np.maximum(excursion, 1e-12))
    return X.ravel()


def _scaled_inside(robot, trajectory: FourierTrajectory, times, limits):
    """The trajectory moved towards home until every limit holds on ``times``: its deviations from
    home times the largest alpha <= 1 (q - home, v and a are linear in alpha: closed form; the
    torque by bisection, RNEA on every sample). Returns (trajectory, q, v, a, tau)."""
    import pinocchio as pin

    q1, v1, a1 = trajectory.sample(times)
    home = trajectory.home
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = [
            np.where(q1 > home, (limits.hi - home) / (q1 - home), np.inf),
            np.where(q1 < home, (limits.lo - home) / (q1 - home), np.inf),
            limits.v / np.abs(v1),
            limits.a / np.abs(a1),
        ]
    alpha = min(1.0, *(float(np.nanmin(r)) for r in ratios))
    if alpha < 0:
        raise ParameterError(
            f"home {home.tolist()} is outside the joint limits less their {POSITION_MARGIN:.0%} margin"
        )
    model, data = robot.model, robot.model.createData()

    def torque(alpha):
        q, v, a = home + alpha * (q1 - home), alpha * v1, alpha * a1
        tau = np.stack([pin.rnea(model, data, q[i], v[i], a[i]) for i in range(len(times))])
        return (q, v, a, tau), bool(np.all(np.abs(tau) <= limits.tau))

    states, ok = torque(alpha)
    if not ok:
        at_rest, ok0 = torque(0.0)
        if not ok0:
            names = [robot.joint_names[j] for j in np.flatnonzero(np.abs(at_rest[3]).max(axis=0) > limits.tau)]
            raise ParameterError(
                f"robot {robot.name!r} at rest at its home posture needs more than {EXCITATION_FRACTION:g} of the "
                f"effort limit on {names}: no excitation can start there"
            )
        low, high, states = 0.0, alpha, at_rest
        for _ in range(10):
            mid = 0.5 * (low + high)
            candidate, ok = torque(mid)
            low, high, states = (mid, high, candidate) if ok else (low, mid, states)
        alpha = low
    scaled = FourierTrajectory(
        trajectory.period,
        alpha * trajectory.a,
        alpha * trajectory.b,
        home + alpha * (trajectory.offset - home),
        home,
        trajectory.blend,
        trajectory.cycles,
    )
    return (scaled, *states)


def design_excitation(
    robot,
    *,
    duration: float = 20.0,
    harmonics: int = 5,
    period: float | None = None,
    joints=None,
    seed: int = 0,
    control_period: float = 1e-3,
    time_limit: float = 60.0,
    starts: int = 4,
    iterations: int = 200,
    home=None,
) -> Excitation:
    """An excitation trajectory for identifying ``robot``: its base regressor well conditioned,
    inside its limits (`EXCITATION_FRACTION` of them), starting and ending at rest at ``home``.

    Args:
        robot: the nominal model (its limits, its inertias for the torque); nq == nv.
        duration: the whole motion [s], rest to rest.
        harmonics: Fourier harmonics per joint (>= 2).
        period: the series' period [s]; default one period filling the motion between the blends.
        joints: names of the joints to move (default all); the others hold home and their
            parameters are left out of the criterion (the regressor of the arm with them locked).
        seed: seed of the random starts.
        control_period: spacing of the returned samples [s] (the file's rate).
        time_limit: wall time [s] after which the optimiser stops and keeps the best so far.
        starts: optimiser starts (each from a random seeded point).
        iterations: L-BFGS-B iterations per start at most. The same seed gives the same
            trajectory when no start is cut short by ``time_limit`` (``Excitation.stopped_by_time``).
        home: start and end posture [rad], shape (nq,); default `reference_home`.

    Returns:
        An `Excitation`.

    Raises:
        ParameterError: a bad duration, period, harmonics, joint name, or a home posture whose
            gravity torque at rest already exceeds the limits.
    """
    from threadpoolctl import threadpool_limits

    # one BLAS thread: the criterion's small matrix products ran 6.5x slower with OpenBLAS's
    # threads on a busy two-core machine (Panda, 15 iterations: 17.0 s -> 2.6 s), and no faster on an idle one
    with threadpool_limits(limits=1, user_api="blas"):
        return _design(
            robot, duration, harmonics, period, joints, seed, control_period, time_limit, starts, iterations, home
        )


def _design(robot, duration, harmonics, period, joints, seed, control_period, time_limit, starts, iterations, home):
    """`design_excitation` with its arguments."""
    t0 = time.perf_counter()
    if int(starts) < 1 or int(iterations) < 1:
        raise ParameterError(f"starts and iterations must be >= 1, got {starts!r} and {iterations!r}")
    if int(harmonics) != harmonics or harmonics < 2:
        raise ParameterError(f"harmonics must be a whole number >= 2, got {harmonics!r}")
    if not (math.isfinite(control_period) and 0 < control_period <= duration / 10):
        raise ParameterError(
            f"control_period must be > 0 and at most a tenth of the duration [s], got {control_period!r}"
        )
    period, blend, cycles = _timing(float(duration), period)
    moving = _moving_joints(robot, joints)
    home = reference_home(robot) if home is None else np.array(home, dtype=float)
    limits = _Limits.of(robot, EXCITATION_FRACTION)
    model = robot
    if len(moving) < robot.nv:
        model = robot.with_locked_joints(
            {robot.joint_names[j]: float(home[j]) for j in range(robot.nv) if j not in set(moving.tolist())}
        )
    base = base_regressor(model, seed=seed)
    S = max(60, SAMPLES_PER_HARMONIC * harmonics * cycles)
    grid = np.linspace(0.0, float(duration), S)
    Bq, Bv, Ba, H, N = _basis(grid, period, harmonics, blend, cycles)
    theta = np.concatenate([inertial_parameters(model), model.armature, np.zeros(3 * model.nv)])
    sub_home = home[moving] if model is not robot else home
    sub_limits = _sub_limits(limits, moving) if model is not robot else limits
    problem = _Problem(model, base, grid, (Bq, Bv, Ba, H), sub_home, np.arange(model.nv), sub_limits, theta)
    P = Bq.shape[1]
    rng = np.random.default_rng(seed)
    times = np.arange(int(round(duration / control_period)) + 1) * control_period
    deadline = t0 + float(time_limit) - _reserve(problem, P, len(times), float(time_limit))
    best, best_f, runs, cut = None, np.inf, 0, False
    for k in range(int(starts)):
        now = time.perf_counter()
        if now > deadline and best is not None:
            cut = True
            break
        x, f, stopped = _minimize(
            problem, _start(rng, problem, sub_limits, P), now + (deadline - now) / (int(starts) - k), int(iterations)
        )
        cut, runs = cut or stopped, runs + 1
        if f < best_f:
            best, best_f = x, f
    X = best.reshape(P, -1)
    trajectory = _trajectory(X, N, period, blend, cycles, home, moving, harmonics)
    trajectory, q, v, a, tau = _scaled_inside(robot, trajectory, times, limits)
    return _report(robot, model, base, trajectory, times, (q, v, a, tau), limits, moving, duration, t0, (runs, cut))


def _reserve(problem, P: int, samples: int, time_limit: float) -> float:
    """Wall time [s] to keep for the work after the optimiser: twice the regressor on twice
    `CONDITION_SAMPLES` rows and RNEA on every returned sample (a few times), from the time one
    regressor call on the coarse grid takes now, plus 5 % of the time limit."""
    X = np.zeros((P, len(problem.moving)))
    X[0] = problem.home[problem.moving]
    q, v, a = problem.states(X)
    start = time.perf_counter()
    regressor(problem.robot, q, v, a, problem.base.layout)
    per_sample = (time.perf_counter() - start) / problem.S
    return 2.0 * per_sample * (2 * min(samples, CONDITION_SAMPLES) + 0.5 * samples) + 0.05 * time_limit


def _sub_limits(limits: _Limits, moving) -> _Limits:
    return _Limits(*(getattr(limits, n)[moving] for n in ("lo", "hi", "v", "a", "tau")))


class _OutOfTime(Exception):
    """The optimiser's deadline passed (raised from the objective, caught by `_minimize`)."""


def _minimize(problem, x0, deadline, iterations):
    """L-BFGS-B from ``x0`` for at most ``iterations`` until it converges or the deadline
    [perf_counter s] passes (checked before every evaluation); (best x, its f, whether the
    deadline stopped it)."""
    best = {"x": x0, "f": problem.value(x0, gradient=False), "cut": False}

    def objective(x):
        if time.perf_counter() > deadline:
            best["cut"] = True
            raise _OutOfTime
        f, g = problem.value(x)
        if f < best["f"]:
            best["x"], best["f"] = x.copy(), float(f)
        return f, g

    try:
        scipy.optimize.minimize(objective, x0, jac=True, method="L-BFGS-B", options={"maxiter": iterations})
    except _OutOfTime:
        pass
    return best["x"], best["f"], best["cut"]


def _trajectory(X, N, period, blend, cycles, home, moving, harmonics) -> FourierTrajectory:
    """The `FourierTrajectory` of the variables X (P, m) of the moving joints; the others hold home."""
    nq = len(home)
    a = np.zeros((harmonics, nq))
    b = np.zeros((harmonics, nq))
    offset = np.array(home, dtype=float)
    coefficients = N @ X[1:]  # (2L, m)
    a[:, moving] = coefficients[:harmonics]
    b[:, moving] = coefficients[harmonics:]
    offset[moving] = X[0]
    return FourierTrajectory(period, a, b, offset, home, blend=blend, cycles=cycles)


def _report(robot, model, base, trajectory, times, states, limits, moving, duration, t0, runs) -> Excitation:
    runs, cut = runs
    """The `Excitation` of the final trajectory: conditions, least excited parameters, binding limits."""
    q, v, a, tau = states
    m = moving
    rows = np.unique(np.linspace(0, len(times) - 1, min(len(times), CONDITION_SAMPLES)).round().astype(int))
    Wb = base.columns(regressor(model, q[rows][:, m], v[rows][:, m], a[rows][:, m], base.layout))
    condition = float(np.linalg.cond(Wb))
    se = np.sqrt(np.diag(np.linalg.pinv(Wb.T @ Wb)))
    order = np.argsort(se)[::-1][:3]
    worst = tuple((base.names[k], float(se[k])) for k in order)
    ref = default_reference(robot, float(duration))
    rq, rv, ra = ref.sample(times[rows])
    reference_condition = condition_number(model, rq[:, m], rv[:, m], ra[:, m], base)
    binding = []
    lim = limits
    for j in m:
        name = robot.joint_names[j]
        for what, used, bound in (
            ("velocity", np.abs(v[:, j]).max(), lim.v[j]),
            ("acceleration", np.abs(a[:, j]).max(), lim.a[j]),
            ("torque", np.abs(tau[:, j]).max(), lim.tau[j]),
        ):
            if np.isfinite(bound) and used >= 0.98 * bound:
                binding.append(f"{name}: {what} at {used / bound * EXCITATION_FRACTION:.2f} of its limit")
        if np.isfinite(lim.hi[j]) and (q[:, j].max() >= lim.hi[j] - 0.02 * (lim.hi[j] - lim.lo[j])):
            binding.append(f"{name}: upper position limit (within {POSITION_MARGIN:.0%} of the range)")
        if np.isfinite(lim.lo[j]) and (q[:, j].min() <= lim.lo[j] + 0.02 * (lim.hi[j] - lim.lo[j])):
            binding.append(f"{name}: lower position limit (within {POSITION_MARGIN:.0%} of the range)")
    return Excitation(
        trajectory,
        times,
        q,
        v,
        a,
        tau,
        condition,
        reference_condition,
        worst,
        tuple(binding),
        time.perf_counter() - t0,
        runs,
        cut,
    )
