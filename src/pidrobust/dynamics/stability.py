"""The stability rule of an explicit / zero-order-hold loop with velocity feedback, and every
query of the largest stable period built on it (one home: the simulator's pre-check, the
design, the analyses all ask here).

The rule: a loop whose velocity feedback is ``tau = -D v + ...``, sampled with period ``h`` and
integrated explicitly, is stable while ``h * lambda_max(M(q)^-1 D) < 2`` (``< 1`` with a
one-period delay: ``z^2 - z + h lambda`` has its roots inside the unit circle only then).

Caches of model-derived values (the mass matrices along a reference, the limits) are keyed by
the robot's content (:meth:`pidrobust.model.robot.Robot.fingerprint`) and the reference's value,
never by object identity: a model changed in place is never answered from a stale entry.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pinocchio as pin

from pidrobust.exceptions import DimensionError
from pidrobust.model.trajectory import content_key

__all__ = [
    "diagonal_lambda_max",
    "mass_matrices",
    "mass_matrices_along",
    "max_stable_period",
    "rule",
    "stability_limit",
    "stable_period",
]


def rule(delay: bool = False) -> float:
    """The bound on ``h * lambda_max(M^-1 D)``: 2, or 1 with a one-period delay."""
    return 1.0 if delay else 2.0


def stable_period(M: np.ndarray, D: np.ndarray, delay: bool = False) -> float:
    """The explicit / zero-order-hold stability rule: ``(1 or 2) / max lambda(M^-1 D)`` [s].

    Args:
        M: mass matrices [kg m^2], shape (S, nv, nv); D: velocity gains [N m s/rad], shape (S, nv, nv)
            or (1, nv, nv); delay: a one-period delay (limit 1 / lambda instead of 2 / lambda).
    """
    M, D = np.asarray(M, dtype=float), np.asarray(D, dtype=float)
    if np.array_equal(D, np.swapaxes(D, -1, -2)):
        # symmetric D (every decentralized law): lambda(M^-1 D) = lambda(L^-1 D L^-T) with M = L L^T,
        # a symmetric eigenproblem (real eigenvalues, cheaper than the general one)
        try:
            L = np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            L = None
        if L is not None:
            X = np.linalg.solve(L, np.broadcast_to(D, M.shape))
            A = np.linalg.solve(L, np.swapaxes(X, -1, -2))
            lam = float(np.max(np.linalg.eigvalsh(0.5 * (A + np.swapaxes(A, -1, -2)))))
            return math.inf if lam <= 0 else rule(delay) / lam
    lam = float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, D)))))
    if lam <= 0:
        return math.inf
    return rule(delay) / lam


def diagonal_lambda_max(M: np.ndarray, d: np.ndarray) -> float:
    """max over the stack M (S, nv, nv) [kg m^2] of lambda_max(M^-1 diag(d)), d (nv,) > 0
    [N m s/rad], via the symmetric form ``sqrt(d) M^-1 sqrt(d)`` (the design's budget)."""
    s = np.sqrt(d)
    sym = s[:, None] * np.linalg.inv(M) * s[None, :]
    return float(np.linalg.eigvalsh(sym)[:, -1].max())


def mass_matrices(robot, configurations) -> np.ndarray:
    """M(q) [kg m^2] by CRBA at configurations (S, nq), shape (S, nv, nv), symmetric.

    Computed on a ``Data`` of its own (never the Robot's): safe on several threads at once."""
    Q = np.atleast_2d(np.asarray(configurations, dtype=float))
    if Q.ndim != 2 or Q.shape[1] != robot.nq:
        raise DimensionError(f"configurations must have shape (S, {robot.nq}), got {Q.shape}")
    model = robot.model
    data = model.createData()
    out = np.empty((len(Q), robot.nv, robot.nv))
    for i, q in enumerate(Q):
        M = pin.crba(model, data, q)
        out[i] = np.triu(M) + np.triu(M, 1).T
    return out


_MASS_CACHE: dict = {}
_LIMIT_CACHE: dict = {}
_LOCK = threading.Lock()  # guards the two dictionaries (the values are computed outside it)


def _bounded_put(cache: dict, key, value, size: int):
    with _LOCK:
        if key not in cache and len(cache) >= size:
            cache.pop(next(iter(cache)))
        cache[key] = value
    return value


def _along_key(robot, trajectory, duration: float, samples: int):
    """The cache key of M along a reference: the robot's content and the reference's value (None:
    a reference whose value is not known by content, a user's class, which is never cached)."""
    value = content_key(trajectory)
    return None if value is None else (robot.fingerprint(), value, float(duration), int(samples))


def mass_matrices_along(robot, trajectory, duration: float, samples: int = 200) -> np.ndarray:
    """M(q_ref(t)) [kg m^2] at ``samples`` times evenly spaced over [0, duration] [s], shape
    (samples, nv, nv). Cached by the robot's fingerprint and the reference's value (a batch
    re-uses them); a read-only array."""
    key = _along_key(robot, trajectory, duration, samples)
    hit = None if key is None else _MASS_CACHE.get(key)
    if hit is not None:
        return hit
    q_ref, _, _ = trajectory.sample(np.linspace(0.0, duration, samples))
    M = mass_matrices(robot, q_ref)
    M.flags.writeable = False
    return M if key is None else _bounded_put(_MASS_CACHE, key, M, 64)


def stability_limit(
    plant,
    controller,
    trajectory,
    duration: float,
    delay: bool = False,
    samples: int = 200,
) -> float:
    """The largest stable control period [s] for this plant, controller and reference.

    Along ``samples`` points of the reference, ``lambda = max eig(M(q)^-1 D(q))`` with ``D`` the
    controller's velocity gain (``controller.damping_matrix`` / ``damping_matrices``; a
    model-based law's D comes from its nominal model's M); the limit is :func:`stable_period`.
    Cached by the plant's and the nominal model's fingerprints, the reference's value and D.
    """
    M = mass_matrices_along(plant, trajectory, duration, samples)
    nominal = None
    if controller.constant_damping:
        D = controller.damping_matrix(plant.q_home)[None]
    else:
        q_ref, _, _ = trajectory.sample(np.linspace(0.0, duration, samples))
        nominal = getattr(controller, "nominal", None)  # a model-based law: its model's M, cached too
        nominal_mass = None if nominal is None else mass_matrices_along(nominal, trajectory, duration, samples)
        D = controller.damping_matrices(q_ref, nominal_mass)
    mass_key = _along_key(plant, trajectory, duration, samples)
    key = None if mass_key is None else (mass_key, D.shape, D.tobytes(), bool(delay))
    hit = None if key is None else _LIMIT_CACHE.get(key)
    if hit is not None:
        return hit
    limit = stable_period(M, D, delay)
    return limit if key is None else _bounded_put(_LIMIT_CACHE, key, limit, 1024)


def max_stable_period(robot, controller, configurations, delay: bool = False) -> float:
    """Largest stable control period [s] of ``controller`` on ``robot`` over ``configurations``
    (S, nq): ``(1 or 2) / max_q lambda_max(M(q)^-1 D(q))`` with ``D`` the controller's velocity
    gain (:func:`stable_period`; not cached)."""
    Q = np.atleast_2d(np.asarray(configurations, dtype=float))
    return stable_period(mass_matrices(robot, Q), np.stack([controller.damping_matrix(q) for q in Q]), delay)
