"""The stability rule of an explicit / zero-order-hold loop with velocity feedback, and every
query of the largest stable period built on it (one home: the simulator's pre-check, the
design, the analyses all ask here).

The rule: a loop whose velocity feedback is ``tau = -D v + ...``, sampled with period ``h`` and
integrated explicitly, is stable while ``h * lambda_max(M(q)^-1 D) < 2`` (``< 1`` with a
one-period delay: ``z^2 - z + h lambda`` has its roots inside the unit circle only then).

Caches of model-derived values (the mass matrices along a reference, the limits) live in one
object, `CACHE` (a `ModelCache`: bounded, one lock, ``clear()``), keyed by the robot's content
(`pidrobust.model.robot.Robot.fingerprint`) and the reference's value, never by object identity:
a model changed in place is never answered from a stale entry. The per-call memo (`once`,
`fingerprint`) is `pidrobust._memo`'s.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pinocchio as pin

from pidrobust._checks import scalar
from pidrobust._jit import njit
from pidrobust._memo import fingerprint, kinematic_fingerprint, once
from pidrobust.exceptions import DimensionError
from pidrobust.model.solve import mirror_upper
from pidrobust.model.trajectory import content_key

__all__ = [
    "CACHE",
    "ModelCache",
    "certified_along",
    "certified_stable",
    "diagonal_lambda_max",
    "inverse_dynamics_along",
    "mass_matrices",
    "mass_matrices_along",
    "max_stable_period",
    "period_is_stable",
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
    model, crba = robot.model, pin.crba
    data = model.createData()
    M = np.empty((len(Q), robot.nv, robot.nv))
    for i, q in enumerate(Q):
        M[i] = crba(model, data, q)
    return mirror_upper(M)


class ModelCache:
    """The model-derived values the stability queries keep between calls, in one place: bounded
    tables (oldest entry out first), one lock, `clear`.

    Tables (``SIZES``): ``"mass"`` M along a reference (read-only (S, nv, nv) arrays), by the
    robot's fingerprint and the reference's value; ``"rnea"`` RNEA along a reference (`inverse_dynamics_along`); ``"samples"`` the reference's q at those times;
    ``"limit"`` stability limits [s] by those and D; ``"certified"`` the largest period [s] a
    certificate showed stable, by the same key; ``"families"`` the last `FAMILY_MEMBERS` robots of
    each kinematic family with their inertias, armature and M (what `_lighter_along` reads). Keys
    are contents, never object ids: a model changed in place is never answered from a stale entry.
    The values are computed outside the lock; two threads may both compute one, and store the same.
    """

    SIZES = {"mass": 64, "rnea": 16, "samples": 64, "limit": 1024, "certified": 1024, "families": 64}
    FAMILY_MEMBERS = 4

    def __init__(self, sizes: dict | None = None):
        self.sizes = {**self.SIZES, **(sizes or {})}
        self._tables: dict[str, dict] = {name: {} for name in self.sizes}
        self._lock = threading.Lock()

    def get(self, table: str, key, default=None):
        """The entry of ``key`` in ``table``, or ``default``."""
        with self._lock:
            return self._tables[table].get(key, default)

    def __contains__(self, item: tuple) -> bool:
        """``(table, key) in cache``."""
        table, key = item
        with self._lock:
            return key in self._tables[table]

    def put(self, table: str, key, value):
        """Store ``value`` under ``key`` (the table's oldest entry out when it is full); returns it."""
        with self._lock:
            self._put(self._tables[table], key, value, self.sizes[table])
        return value

    @staticmethod
    def _put(entries: dict, key, value, size: int) -> None:
        if key not in entries and len(entries) >= size:
            entries.pop(next(iter(entries)))
        entries[key] = value

    def raise_to(self, table: str, key, value: float) -> None:
        """Store ``max(value, the entry)`` (a number) under ``key``."""
        with self._lock:
            entries = self._tables[table]
            self._put(entries, key, max(float(value), entries.get(key, 0.0)), self.sizes[table])

    def add_member(self, family, member: tuple) -> None:
        """Append ``member`` to ``family``'s list, keeping the newest `FAMILY_MEMBERS` (a Monte Carlo
        study's plants come one after another)."""
        with self._lock:
            entries = self._tables["families"]
            members = entries.get(family)
            if members is None:
                members = []
                self._put(entries, family, members, self.sizes["families"])
            members.append(member)
            del members[: -self.FAMILY_MEMBERS]

    def members(self, family) -> list:
        """A copy of ``family``'s members, oldest first."""
        with self._lock:
            return list(self._tables["families"].get(family, ()))

    def clear(self) -> None:
        """Empty every table."""
        with self._lock:
            for entries in self._tables.values():
                entries.clear()

    def lengths(self) -> dict[str, int]:
        """The number of entries in each table."""
        with self._lock:
            return {name: len(entries) for name, entries in self._tables.items()}


#: The one cache of model-derived values (`ModelCache`); ``CACHE.clear()`` empties it.
CACHE = ModelCache()


def _along_key(robot, trajectory, duration: float, samples: int, memo: dict | None = None):
    """The cache key of M along a reference: the robot's content and the reference's value (None:
    a reference whose value is not known by content, a user's class, which is never cached)."""
    value = once(memo, ("reference", id(trajectory)), lambda: content_key(trajectory))
    return None if value is None else (fingerprint(robot, memo), value, float(duration), int(samples))


def _reference_samples(trajectory, duration: float, samples: int, key) -> np.ndarray:
    """q_ref at ``samples`` times over [0, duration] [s], (samples, nq); cached by value with a key."""
    key = None if key is None else key[1:]
    hit = None if key is None else CACHE.get("samples", key)
    if hit is not None:
        return hit
    q_ref = trajectory.sample(np.linspace(0.0, duration, samples))[0]
    q_ref.flags.writeable = False
    return q_ref if key is None else CACHE.put("samples", key, q_ref)


def _along(robot, trajectory, duration: float, samples: int, key, memo: dict | None = None) -> np.ndarray:
    hit = None if key is None else CACHE.get("mass", key)
    if hit is not None:
        return hit
    M = mass_matrices(robot, _reference_samples(trajectory, duration, samples, key))
    M.flags.writeable = False
    if key is None:
        return M
    CACHE.add_member(_family_key(robot, key, memo), (robot.spatial_inertias(), robot.armature, M))
    return CACHE.put("mass", key, M)


def inverse_dynamics_along(robot, trajectory, times, *, at_rest: bool = False) -> np.ndarray:
    """RNEA(q_ref(t), v_ref(t), a_ref(t)) [N m] at ``times`` (T,) [s], shape (T, nv), read-only;
    with ``at_rest`` the velocity is 0 (M(q_ref) a_ref + G(q_ref)). Cached by the robot's content and
    the reference's value (a design's prediction along the same reference, at each tuner update);
    a reference not known by content (a user's class) is computed each time. On a ``Data`` of its own."""
    t = np.asarray(times, dtype=float)
    value = content_key(trajectory)
    key = None if value is None else (fingerprint(robot), value, t.tobytes(), bool(at_rest))
    hit = None if key is None else CACHE.get("rnea", key)
    if hit is not None:
        return hit
    q, v, a = trajectory.sample(t)
    if at_rest:
        v = np.zeros_like(v)
    model, rnea = robot.model, pin.rnea
    data = model.createData()
    tau = np.stack([np.array(rnea(model, data, qi, vi, ai)) for qi, vi, ai in zip(q, v, a, strict=True)])
    tau.flags.writeable = False
    return tau if key is None else CACHE.put("rnea", key, tau)


def _family_key(robot, key, memo: dict | None = None):
    """A kinematic family's key (equal `Robot.kinematic_fingerprint`) along one reference."""
    return (kinematic_fingerprint(robot, memo), *key[1:])


def _lighter_along(robot, key, memo: dict | None = None) -> np.ndarray | None:
    """M along the reference of a robot of the same kinematics that ``robot`` is at least as heavy
    as, or None: every body inertia of ``robot`` minus that robot's is positive semidefinite (a payload
    or heavier link only adds mass) and its armature no smaller. Then ``M_robot(q) - M_that(q) =
    sum_i J_i^T dY_i J_i + diag(d armature)`` is positive semidefinite at every q (the body Jacobians
    are the same), so ``lambda_max(M^-1 D)`` of ``robot`` is at most that robot's for every D >= 0,
    and what certifies that robot's period certifies this one's (the certificate's margin covers
    the inertias' round-off)."""
    return once(memo, ("lighter", id(robot), *key[1:]), lambda: _find_lighter(robot, key, memo))


def _find_lighter(robot, key, memo: dict | None) -> np.ndarray | None:
    members = CACHE.members(_family_key(robot, key, memo))
    if not members:
        return None
    Y, armature = robot.spatial_inertias(), robot.armature
    tolerance = 1e-12 * max(1.0, float(np.abs(Y).max()))
    for Y_other, armature_other, M in reversed(members):
        if np.all(armature >= armature_other) and np.linalg.eigvalsh(Y - Y_other)[:, 0].min() >= -tolerance:
            return M
    return None


def certified_along(
    plant, trajectory, duration: float, D: np.ndarray, period: float, delay: bool = False, samples: int = 200, memo=None
) -> bool:
    """`certified_stable` along the reference (``samples`` points over ``duration`` [s]) for the
    velocity gain D [N m s/rad], (1 or samples, nv, nv): with the plant's own mass matrices when
    they are cached, else first with those of a lighter robot of the same kinematics
    (`_lighter_along`: a Monte Carlo study's payloads need no CRBA of their own when the lightest
    already certifies), else with the plant's own, computed and cached. ``memo``: see `once`."""
    key = _along_key(plant, trajectory, duration, samples, memo)
    if key is not None and ("mass", key) not in CACHE:
        lighter = _lighter_along(plant, key, memo)
        if lighter is not None and certified_stable(lighter, D, period, delay):
            return True
    return certified_stable(_along(plant, trajectory, duration, samples, key, memo), D, period, delay)


def mass_matrices_along(robot, trajectory, duration: float, samples: int = 200, memo: dict | None = None) -> np.ndarray:
    """M(q_ref(t)) [kg m^2] at ``samples`` times evenly spaced over [0, duration] [s], shape
    (samples, nv, nv). Cached by the robot's fingerprint and the reference's value (a batch
    re-uses them); a read-only array. ``memo``: see `once`."""
    return _along(robot, trajectory, duration, samples, _along_key(robot, trajectory, duration, samples, memo), memo)


def _damping(plant, controller, trajectory, duration: float, samples: int, mass_key, memo=None) -> np.ndarray:
    """The controller's velocity gain D [N m s/rad] along the reference, (1 or samples, nv, nv)."""
    if controller.constant_damping:
        return controller.damping_matrix(plant.q_home)[None]
    q_ref = _reference_samples(trajectory, duration, samples, mass_key)
    nominal = getattr(controller, "nominal", None)  # a model-based law: its model's M, cached too
    nominal_mass = None if nominal is None else mass_matrices_along(nominal, trajectory, duration, samples, memo)
    return controller.damping_matrices(q_ref, nominal_mass)


def stability_limit(
    plant,
    controller,
    trajectory,
    duration: float,
    delay: bool = False,
    samples: int = 200,
    memo: dict | None = None,
) -> float:
    """The largest stable control period [s] for this plant, controller and reference.

    Along ``samples`` points of the reference, ``lambda = max eig(M(q)^-1 D(q))`` with ``D`` the
    controller's velocity gain (``controller.damping_matrix`` / ``damping_matrices``; a
    model-based law's D comes from its nominal model's M); the limit is `stable_period`.
    Cached by the plant's and the nominal model's fingerprints, the reference's value and D
    (``memo``: see `once`).
    """
    mass_key = _along_key(plant, trajectory, duration, samples, memo)
    D = _damping(plant, controller, trajectory, duration, samples, mass_key, memo)
    key = None if mass_key is None else (mass_key, D.shape, D.tobytes(), bool(delay))
    hit = None if key is None else CACHE.get("limit", key)
    if hit is not None:
        return hit
    limit = stable_period(_along(plant, trajectory, duration, samples, mass_key, memo), D, delay)
    return limit if key is None else CACHE.put("limit", key, limit)


#: The relative margin of `period_is_stable`'s certificate: a period it certifies is at least
#: this much below the limit, far beyond the eigenvalue solver's round-off.
CERTIFICATE_MARGIN = 1e-9


def certified_stable(M: np.ndarray, D: np.ndarray, period: float, delay: bool = False) -> bool:
    """True when ``period < stable_period(M, D, delay)`` is certain without the eigenvalues: D
    symmetric and ``(rule / h) M - D`` positive definite at every sample (one Cholesky each; the
    period raised by `CERTIFICATE_MARGIN`). False means "not certified", not "unstable"."""
    M, D = np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(D, dtype=float)
    S, nv = M.shape[0], M.shape[-1]
    if D.ndim != 3 or D.shape[1:] != (nv, nv) or D.shape[0] not in (1, S):  # the compiled pass reads D by M's shape
        raise DimensionError(
            f"the velocity gain D [N m s/rad] must have shape (1, {nv}, {nv}) (one for the whole reference) or "
            f"({S}, {nv}, {nv}) (one per sample), got {D.shape}"
        )
    if not np.array_equal(D, np.swapaxes(D, -1, -2)):
        return False
    c = rule(delay) / (float(period) * (1.0 + CERTIFICATE_MARGIN))
    return _all_positive_definite(c, M, D)


@njit(cache=True, error_model="numpy")
def _all_positive_definite(c, M, D):
    """True when ``c M[s] - D[s]`` (D (1, nv, nv) broadcast) has a Cholesky factor with positive
    pivots at every sample s (M (S, nv, nv), D symmetric): one compiled pass over the stack."""
    S, nv = M.shape[0], M.shape[1]
    L = np.empty((nv, nv))
    for s in range(S):
        d = 0 if D.shape[0] == 1 else s
        for i in range(nv):
            for j in range(i + 1):
                x = c * M[s, i, j] - D[d, i, j]
                for k in range(j):
                    x -= L[i, k] * L[j, k]
                if i == j:
                    if not x > 0.0:  # a pivot <= 0 or nan: not positive definite
                        return False
                    L[i, i] = math.sqrt(x)
                else:
                    L[i, j] = x / L[j, j]
    return True


def period_is_stable(
    plant,
    controller,
    trajectory,
    duration: float,
    period: float,
    delay: bool = False,
    samples: int = 200,
    memo: dict | None = None,
) -> bool:
    """``period < stability_limit(...)`` [s], decided without the eigenvalues where it can.

    For a symmetric D, ``h lambda_max(M^-1 D) < rule`` holds exactly when ``(rule / h) M - D`` is
    positive definite (congruence with ``M = L L^T``): one Cholesky factorization per sample (5x
    cheaper than the eigenvalues), with the period raised by `CERTIFICATE_MARGIN` so that a
    certified period is below the limit beyond round-off. Uncertified periods (and non-symmetric
    D) are compared with `stability_limit` itself: the answer is always that comparison.
    """
    mass_key = _along_key(plant, trajectory, duration, samples, memo)
    D = _damping(plant, controller, trajectory, duration, samples, mass_key, memo)
    return _below_limit(plant, trajectory, duration, D, period, delay, samples, mass_key, memo)


def damping_is_stable(
    plant, trajectory, duration: float, D: np.ndarray, period: float, delay: bool = False, samples: int = 200, memo=None
) -> bool:
    """``period < stable_period(M along the reference, D, delay)`` [s] for a given velocity gain D
    [N m s/rad], (1 or samples, nv, nv): `period_is_stable` for a damper that is no controller's (the
    friction's viscous term), with the same certificate and the same caches (a batch's rows that
    share plant, reference, D and period are decided once).

    Raises:
        ParameterError: period not a positive number; DimensionError: D of another shape.
    """
    period = scalar(period, "period [s]", positive=True)
    mass_key = _along_key(plant, trajectory, duration, samples, memo)
    return _below_limit(plant, trajectory, duration, D, period, delay, samples, mass_key, memo)


def _below_limit(plant, trajectory, duration, D, period, delay, samples, mass_key, memo) -> bool:
    """``period`` below the limit of D along the reference: a cached limit, a period certified before,
    a new certificate (remembered), else the limit itself (computed and cached)."""
    key = None if mass_key is None else (mass_key, D.shape, D.tobytes(), bool(delay))
    hit = None if key is None else CACHE.get("limit", key)
    if hit is not None:
        return period < hit
    if key is not None and period <= CACHE.get("certified", key, 0.0):
        return True
    if certified_along(plant, trajectory, duration, D, period, delay, samples, memo):
        if key is not None:
            CACHE.raise_to("certified", key, period)
        return True
    limit = stable_period(_along(plant, trajectory, duration, samples, mass_key, memo), D, delay)
    return period < (limit if key is None else CACHE.put("limit", key, limit))


def max_stable_period(robot, controller, configurations, delay: bool = False) -> float:
    """Largest stable control period [s] of ``controller`` on ``robot`` over ``configurations``
    (S, nq): ``(1 or 2) / max_q lambda_max(M(q)^-1 D(q))`` with ``D`` the controller's velocity
    gain (`stable_period`; not cached)."""
    Q = np.atleast_2d(np.asarray(configurations, dtype=float))
    return stable_period(mass_matrices(robot, Q), np.stack([controller.damping_matrix(q) for q in Q]), delay)
