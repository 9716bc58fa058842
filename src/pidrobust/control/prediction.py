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
    """

    worst: np.ndarray
    terms: np.ndarray
    dominant: tuple[str, ...]
    t: np.ndarray
    e: np.ndarray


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
    if friction is not None:
        fric = np.broadcast_to(friction.steady_torque(v), (len(t), nv))
    else:
        fric = np.broadcast_to(np.asarray(friction_level, dtype=float), (nv,)) * np.sign(v)
    if disturbance is not None:
        dist = np.broadcast_to(disturbance.values(t), (len(t), nv))
    else:
        dist = np.broadcast_to(np.asarray(disturbance_level, dtype=float), (len(t), nv))
    u = np.stack([np.broadcast_to(delta[0] - Ki_I0, delta.shape), delta - delta[0], fric, dist]) / k
    M_jj = np.stack([np.diag(plant.mass_matrix(qi)) for qi in q[:: max(1, len(q) // 64)]]).mean(axis=0)
    lag = M_jj / k + float(control_period) * (0.5 + float(bool(delay)))
    terms = _filter(_shift(u, lag, h), kp, kv, h)
    e = terms.sum(axis=0)
    term_max = np.abs(terms).max(axis=1)
    dominant = tuple(TERMS[i] for i in np.argmax(term_max, axis=0))
    return ErrorPrediction(np.abs(e).max(axis=0), term_max, dominant, t, e)
