"""The robust PID's predicted tracking error: a linear, decoupled error model along the reference.

Why it works: with the law ``tau = m_hat qdd_r + k s`` (Eq. 8 written with ``s = de + kv e + kp I``,
``qd_r = qd_ref + kv e + kp I``, ``qdd_r`` its derivative, ``k = 1/gamma^2``), the plant
``M qdd + C qd + G + F + Td = tau`` (Eq. 1) becomes exactly

    M(q) ds/dt + (C + k) s = delta + F + Td,   delta = (M - m_hat) qdd_r + C qd_r + G

so the model mismatch ``delta`` enters like a disturbance (the attenuation analysis' ``w + delta``).
Because ``k`` is large, ``s`` settles within ``M / k`` (milliseconds) to ``w / k`` per joint, and
``e`` follows ``s`` through ``de/dt = s - kv e - kp J`` (``J = integral of e since t = 0``). The
prediction therefore filters, per joint and from the model along the reference (no simulation of
the arm),

    u(t) = (delta(t) + F(t) + Td(t) - Ki I0) / k,   e = u filtered by p / (p^2 + kv p + kp)

where ``delta`` is the plant's RNEA along the reference minus ``m_hat a_ref`` (gravity, the inertia
the feed-forward misses, Coriolis), ``F`` the friction model's steady torque at the reference
velocity, ``Td`` the scenario's disturbance, and ``I0`` the initial integral (0, or the bumpless
``G(q0) / Ki``). The filter is the exact zero-order-hold discretization at the sample spacing. The
fast ``s`` loop is taken as a lag of ``m / k`` plus the hold (half a control period) and the
optional one-period delay, a shift of ``u``.

By linearity the error is the sum of four terms, reported per joint with the largest one:
``"start-up"`` (the step ``delta(0) - Ki I0`` at t = 0: gravity at q(0) from a zero integral),
``"model"`` (``delta(t) - delta(0)``), ``"friction"``, ``"disturbance"``. The prediction is the
max over time of |sum| [rad]: an estimate, not a bound. It leaves out torque saturation,
measurement noise and the joints' coupling during the millisecond transients of ``s``. Measured on
UR5, Panda, Kinova, xArm7, z1 and SO-100 (3 s, designed gains; tests/control/test_prediction.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidrobust._jit import njit
from pidrobust.dynamics.stability import inverse_dynamics_along
from pidrobust.model.robot import Robot
from pidrobust.model.trajectory import Trajectory

__all__ = ["TERMS", "ErrorPrediction", "predict_error"]

#: The terms of the prediction, in the order of `ErrorPrediction.terms`.
TERMS = ("start-up", "model", "friction", "disturbance")

#: CHOICE: the sample spacing of the prediction [s]: the control period, or coarser for long runs.
MAX_SAMPLES = 20000
SPACING = 5e-4
#: CHOICE: the model mismatch's RNEA is evaluated at most at this many times, interpolated between.
RNEA_SAMPLES = 2000


@dataclass(frozen=True)
class ErrorPrediction:
    """The predicted tracking error per joint; arrays (nv,) unless noted.

    Attributes:
        worst: max over time of |e| [rad].
        terms: max over time of |e| of each term alone [rad], shape (len(TERMS), nv).
        dominant: per joint, the name of the largest term (one of TERMS).
        t: the sample times [s], shape (T,); e: the predicted error [rad], shape (T, nv).
        stick_slip: per joint, True where the friction holds the joint at rest for more than
            STICK_FRACTION of the time its reference moves (`friction_along`): a friction-dominated
            joint, whose figure comes from the stick-slip model, bool (nv,).
    """

    worst: np.ndarray
    terms: np.ndarray
    dominant: tuple[str, ...]
    t: np.ndarray
    e: np.ndarray
    stick_slip: np.ndarray | None = None


def _error_filter(kp: float, kv: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad (2, 2), Bd (2,)): the exact zero-order-hold step of x = (J, e), dx/dt = (e, u - kv e - kp J)."""
    from scipy.linalg import expm

    A = np.array([[0.0, 1.0], [-kp, -kv]])
    Ad = expm(A * h)
    Bd = np.linalg.solve(A, (Ad - np.eye(2)) @ np.array([0.0, 1.0]))
    return Ad, Bd


def _filter(u: np.ndarray, kp: np.ndarray, kv: np.ndarray, h: float) -> np.ndarray:
    """e [rad] of inputs u (..., T, nv) from a zero state: each joint's second-order filter."""
    from scipy.signal import lfilter

    out = np.empty_like(u)
    for j in range(u.shape[-1]):
        Ad, Bd = _error_filter(float(kp[j]), float(kv[j]), h)
        # e_n = c (zI - Ad)^-1 Bd u: numerator c adj(zI - Ad) Bd, denominator det(zI - Ad)
        den = np.array([1.0, -np.trace(Ad), np.linalg.det(Ad)])
        num = np.array([0.0, Bd[1], Ad[1, 0] * Bd[0] - Ad[0, 0] * Bd[1]])
        out[..., j] = lfilter(num, den, u[..., j], axis=-1)
    return out


def _mismatch(plant: Robot, trajectory: Trajectory, t: np.ndarray, m_hat: np.ndarray) -> np.ndarray:
    """delta = RNEA(q_ref, v_ref, a_ref) - m_hat a_ref [N m] at times t (T,), shape (T, nv): computed at
    most at RNEA_SAMPLES times and interpolated linearly between them (it is as smooth as the reference)."""
    coarse = t if len(t) <= RNEA_SAMPLES else np.linspace(t[0], t[-1], RNEA_SAMPLES)
    a = trajectory.sample(coarse)[2]
    delta = inverse_dynamics_along(plant, trajectory, coarse) - m_hat * a  # cached: the same at each gain
    if coarse is t:
        return delta
    return np.stack([np.interp(t, coarse, delta[:, j]) for j in range(delta.shape[1])], axis=1)


def _shift(u: np.ndarray, lag: np.ndarray, h: float) -> np.ndarray:
    """u (..., T, nv) delayed by lag [s] per joint (linear interpolation, the first sample held)."""
    out = np.empty_like(u)
    n = np.arange(u.shape[-2], dtype=float)
    for j in range(u.shape[-1]):
        x = np.maximum(n - lag[j] / h, 0.0)
        i = np.minimum(np.floor(x).astype(int), u.shape[-2] - 1)
        i1 = np.minimum(i + 1, u.shape[-2] - 1)
        f = x - i
        out[..., j] = u[..., i, j] * (1.0 - f) + u[..., i1, j] * f
    return out


#: CHOICE: a joint is friction-dominated (`ErrorPrediction.stick_slip`) when the friction holds it at
#: rest for more than this fraction of the time its reference moves.
STICK_FRACTION = 0.01
#: Points of the velocity grid on which the friction's steady torque is inverted (`friction_along`).
GRID_POINTS = 512


def _velocity_table(friction, level, k, vmax):
    """(grid (P, nv), phi (P, nv)): ``phi = k v + F(v)`` for v >= 0 on a grid to ``vmax`` [rad/s] per joint
    (its first point just above rest, so ``phi[0]`` is the friction's level there), made non-decreasing
    so that it inverts."""
    grid = np.linspace(0.0, 1.0, GRID_POINTS)[:, None] * vmax
    grid[0] = 1e-12 * vmax
    F = (
        np.broadcast_to(level, grid.shape)
        if friction is None
        else np.asarray(friction.steady_torque(grid), dtype=float)
    )
    return grid, np.maximum.accumulate(k * grid + F, axis=0)


def friction_along(friction, level, v_ref, load, kp, kv, k, h):
    """The friction torque [N m] the run meets, (T, nv), and the friction-dominated joints, bool (nv,).

    The law holds ``k s = load + F(v)`` per joint (module notes; ``s`` settles within ``M / k``), with
    ``v = qd_r - s`` and ``qd_r = v_ref + kv e + kp J``: so ``k v + F(v) = k qd_r - load =: U``. Where
    ``|U|`` is within the friction's level just above rest, the joint is held (``v = 0``, the friction
    takes ``F = U``); elsewhere ``v`` solves it with the sign of U (the friction's steady torque, odd
    in v, inverted on a grid). ``e`` and ``J`` follow ``de/dt = v_ref - v`` (semi-implicit steps of
    ``h``). Where nothing sticks this is the friction at the joint's own velocity, close to the
    reference's; where the friction is large against ``k`` times the reference's speed it is the
    stick-slip that the friction at the reference velocity misses: the integral winding up while the
    joint is held, then the slip.

    Args: friction (a `Friction`, or None with ``level`` [N m] (nv,): Coulomb friction at that level),
        v_ref [rad/s] (T, nv), load [N m] (T, nv): every other torque the law rejects (model mismatch,
        disturbance, minus the initial integral's), kp [1/s^2], kv [1/s], k [N m s/rad] (nv,), h [s].
    """
    T, nv = v_ref.shape
    if friction is None and not np.any(level):
        return np.zeros((T, nv)), np.zeros(nv, dtype=bool)
    vmax = 4.0 * (np.abs(v_ref).max(axis=0) + np.abs(load).max(axis=0) / k) + 1e-9
    grid, phi = _velocity_table(friction, level, k, vmax)
    F = np.empty((T, nv))
    arrays = (v_ref, load, kp, kv, k, grid.T, phi.T)
    held = _stick_slip(*(np.ascontiguousarray(x, dtype=float) for x in arrays), float(h), F)
    moving = (v_ref != 0.0).sum(axis=0)
    return F, held > STICK_FRACTION * np.maximum(moving, 1)


@njit(cache=True)
def _stick_slip(v_ref, load, kp, kv, k, grid, phi, h, F):
    """`friction_along`'s steps, compiled: F (T, nv) [N m] written in place; returns the number of
    samples each joint is held at rest while its reference moves, (nv,). ``grid``, ``phi``: (nv, P)."""
    T, nv = v_ref.shape
    P = grid.shape[1]
    held = np.zeros(nv)
    e = np.zeros(nv)
    J = np.zeros(nv)
    for n in range(T):
        for j in range(nv):
            U = k[j] * (v_ref[n, j] + kv[j] * e[j] + kp[j] * J[j]) - load[n, j]
            a = abs(U)
            if a <= phi[j, 0]:  # held at rest: the friction takes the whole load
                v = 0.0
                F[n, j] = U
                if v_ref[n, j] != 0.0:
                    held[j] += 1.0
            else:
                if a >= phi[j, P - 1]:  # beyond the table: the slope k
                    speed = grid[j, P - 1] + (a - phi[j, P - 1]) / k[j]
                else:
                    lo, hi = 0, P - 1
                    while hi - lo > 1:
                        mid = (lo + hi) // 2
                        if phi[j, mid] <= a:
                            lo = mid
                        else:
                            hi = mid
                    span = phi[j, hi] - phi[j, lo]
                    f = 0.0 if span <= 0.0 else (a - phi[j, lo]) / span
                    speed = grid[j, lo] + f * (grid[j, hi] - grid[j, lo])
                v = speed if U > 0.0 else -speed
                F[n, j] = U - k[j] * v
            e[j] += h * (v_ref[n, j] - v)
            J[j] += h * e[j]
    return held


def predict_error(
    plant: Robot,
    trajectory: Trajectory,
    duration: float,
    *,
    kp,
    kv,
    m_hat,
    k,
    control_period: float,
    delay: bool = False,
    integral0=None,
    friction=None,
    disturbance=None,
    friction_level=0.0,
    disturbance_level=0.0,
) -> ErrorPrediction:
    """The robust PID's predicted tracking error along ``trajectory`` on ``plant`` (module notes).

    Args:
        plant: the arm the run simulates (its RNEA gives delta; a payload belongs here).
        trajectory, duration: the reference on 0 <= t <= duration [s].
        kp [1/s^2], kv [1/s], m_hat [kg m^2], k [N m s/rad]: the law's parameters, (nv,) or scalars.
        control_period: [s]; delay: the one-period torque delay.
        integral0: the initial integral [rad s], (nv,) (None: 0).
        friction: a `Friction` evaluated along the reference velocity,
            or None; friction_level: a torque [N m] per joint acting as the worst-case constant
            (used where ``friction`` is None).
        disturbance: a `Disturbance` sampled along the run, or
            None; disturbance_level: its bound [N m] per joint where ``disturbance`` is None.
    """
    nv = plant.nv
    kp, kv, m_hat, k = (np.broadcast_to(np.asarray(x, dtype=float), (nv,)) for x in (kp, kv, m_hat, k))
    h = max(float(control_period), SPACING, float(duration) / MAX_SAMPLES)
    t = np.arange(0.0, float(duration) + 0.5 * h, h)
    q, v, a = trajectory.sample(t)
    delta = _mismatch(plant, trajectory, t, m_hat)
    Ki_I0 = np.zeros(nv) if integral0 is None else kp * k * np.asarray(integral0, dtype=float)
    if disturbance is not None:
        dist = np.broadcast_to(disturbance.values(t), (len(t), nv))
    else:
        dist = np.broadcast_to(np.asarray(disturbance_level, dtype=float), (len(t), nv))
    level = None if friction is not None else np.broadcast_to(np.asarray(friction_level, dtype=float), (nv,))
    fric, stick_slip = friction_along(friction, level, v, delta + dist - Ki_I0, kp, kv, k, h)
    u = np.stack([np.broadcast_to(delta[0] - Ki_I0, delta.shape), delta - delta[0], fric, dist]) / k
    M_jj = np.stack([np.diag(plant.mass_matrix(qi)) for qi in q[:: max(1, len(q) // 64)]]).mean(axis=0)
    lag = M_jj / k + float(control_period) * (0.5 + float(bool(delay)))
    terms = _filter(_shift(u, lag, h), kp, kv, h)
    e = terms.sum(axis=0)
    term_max = np.abs(terms).max(axis=1)
    dominant = tuple(TERMS[i] for i in np.argmax(term_max, axis=0))
    return ErrorPrediction(np.abs(e).max(axis=0), term_max, dominant, t, e, stick_slip)
