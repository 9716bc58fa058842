"""The identification model's regressor: ``tau = W(q, v, a) theta`` and its base parameters.

``theta`` (shape (p,)) stacks, in this order:

- the inertial parameters of every moving body, 10 per body in Pinocchio's order
  (``Inertia.toDynamicParameters``: ``m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz``, the
  rotational inertia about the joint frame's origin, in that frame) [kg, kg m, kg m^2];
- with ``armature``, one rotor inertia per joint [kg m^2] (Pinocchio's regressor has none);
- with ``friction``, per joint the viscous Fv [N m s/rad] and Coulomb Fc [N m] columns: ``v_j``
  and ``sgn(v_j)`` (0 inside the dead band, see `sign_columns`);
- with ``offset``, per joint an offset [N m] column of ones.

Rows are sample-major: row ``i * nv + j`` is joint ``j`` at sample ``i``, so
``(W @ theta).reshape(N, nv)`` is the torque per sample.

`base_regressor` reduces ``W`` to its base parameters (the combinations the motion of *any* data
can show: QR of the regressor on random states, see its doc) and names them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pidrobust.exceptions import DimensionError, ParameterError

__all__ = [
    "INERTIAL_NAMES",
    "BaseRegressor",
    "Layout",
    "base_regressor",
    "body_names",
    "inertial_parameters",
    "joint_torque_regressor",
    "regressor",
    "sign_columns",
]

#: The 10 inertial parameters of a body, Pinocchio's order.
INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: The linear friction columns per joint, in this order.
FRICTION_NAMES = ("viscous", "coulomb", "offset")


def body_names(robot) -> list[str]:
    """The link name of each moving body (the first link Pinocchio attaches to each joint), in joint order."""
    model = robot.model
    names = []
    for j in range(1, model.njoints):
        links = [f.name for f in model.frames if f.parentJoint == j and f.type == pin.FrameType.BODY]
        names.append(links[0] if links else model.names[j])
    return names


def inertial_parameters(robot) -> np.ndarray:
    """The robot's inertial parameters, 10 per moving body in Pinocchio's order, shape (10 nb,)."""
    return np.concatenate([robot.model.inertias[j].toDynamicParameters() for j in range(1, robot.model.njoints)])


@dataclass(frozen=True)
class Layout:
    """Which columns ``theta`` holds and their names.

    Attributes:
        bodies: link names, one per moving body (10 parameters each).
        joints: joint names (nv).
        armature: one armature column per joint.
        friction: the viscous and Coulomb columns per joint.
        offset: the offset column per joint (a torque sensor's bias).
    """

    bodies: tuple[str, ...]
    joints: tuple[str, ...]
    armature: bool = True
    friction: bool = True
    offset: bool = True

    @classmethod
    def of(cls, robot, *, armature: bool = True, friction: bool = True, offset: bool = True) -> Layout:
        return cls(tuple(body_names(robot)), tuple(robot.joint_names), bool(armature), bool(friction), bool(offset))

    def _blocks(self) -> list[str]:
        return ["armature"] * self.armature + ["viscous", "coulomb"] * self.friction + ["offset"] * self.offset

    @property
    def n_inertial(self) -> int:
        return 10 * len(self.bodies)

    @property
    def size(self) -> int:
        return self.n_inertial + len(self.joints) * len(self._blocks())

    def names(self) -> list[str]:
        """Every column's name: ``link3.Ixx``, ``joint2.armature``, ``joint2.viscous``, ..."""
        out = [f"{b}.{p}" for b in self.bodies for p in INERTIAL_NAMES]
        return out + [f"{j}.{p}" for p in self._blocks() for j in self.joints]

    def block(self, what: str) -> slice:
        """The columns of ``"inertial"``, ``"armature"``, ``"viscous"``, ``"coulomb"`` or ``"offset"``."""
        nv, start = len(self.joints), self.n_inertial
        if what == "inertial":
            return slice(0, start)
        blocks = self._blocks()
        if what not in blocks:
            return slice(start, start)
        k = blocks.index(what)
        return slice(start + k * nv, start + (k + 1) * nv)


def _samples(robot, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q, v, a = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, v, a))
    if q.shape[1:] != (robot.nq,) or v.shape != (q.shape[0], robot.nv) or a.shape != v.shape:
        raise DimensionError(
            f"q, v, a must be (N, {robot.nq}), (N, {robot.nv}), (N, {robot.nv}) for robot {robot.name!r}, "
            f"got {q.shape}, {v.shape}, {a.shape}"
        )
    return q, v, a


def joint_torque_regressor(robot, q, v, a) -> np.ndarray:
    """Pinocchio's joint-torque regressor stacked over samples, shape (N nv, 10 nb).

    Args:
        q [rad], v [rad/s], a [rad/s^2]: shape (N, nq), (N, nv), (N, nv).
    """
    q, v, a = _samples(robot, q, v, a)
    model, data = robot.model, robot.data
    n, nv = q.shape[0], robot.nv
    out = np.empty((n * nv, 10 * (model.njoints - 1)))
    for i in range(n):
        out[i * nv : (i + 1) * nv] = pin.computeJointTorqueRegressor(model, data, q[i], v[i], a[i])
    return out


def sign_columns(v: np.ndarray, dead_band: float | np.ndarray = 0.0) -> np.ndarray:
    """``sgn(v)`` per sample and joint, 0 where ``|v| <= dead_band`` [rad/s], shape of ``v`` (N, nv).

    Inside the dead band a logged velocity is mostly noise: its sign would turn that noise into a
    full +-Fc (the fit leaves these rows out of the Coulomb column; see `pidrobust.identify.fit`)."""
    v = np.asarray(v, dtype=float)
    return np.where(np.abs(v) > dead_band, np.sign(v), 0.0)


def regressor(robot, q, v, a, layout: Layout, *, dead_band: float | np.ndarray = 0.0) -> np.ndarray:
    """The full regressor ``W`` of ``layout``, shape (N nv, layout.size); rows sample-major.

    Args:
        q [rad], v [rad/s], a [rad/s^2]: samples, shape (N, nq), (N, nv), (N, nv).
        dead_band: |v| [rad/s] at or below which the Coulomb column is 0 (scalar or (nv,)).
    """
    q, v, a = _samples(robot, q, v, a)
    n, nv = v.shape
    W = np.zeros((n * nv, layout.size))
    W[:, layout.block("inertial")] = joint_torque_regressor(robot, q, v, a)
    rows = np.arange(n * nv)
    joint = rows % nv
    if layout.armature:
        W[rows, layout.block("armature").start + joint] = a.ravel()
    if layout.friction:
        W[rows, layout.block("viscous").start + joint] = v.ravel()
        W[rows, layout.block("coulomb").start + joint] = sign_columns(v, dead_band).ravel()
    if layout.offset:
        W[rows, layout.block("offset").start + joint] = 1.0
    return W


@dataclass(frozen=True)
class BaseRegressor:
    """The base parameters of a regressor: ``W theta = W[:, independent] theta_base`` with
    ``theta_base = theta[independent] + K theta[dependent]``.

    Attributes:
        layout: the full parameters' `Layout`.
        independent: indices of the base columns in ``theta`` (r,).
        dependent: indices of the other identifiable-in-combination columns (d,).
        unseen: indices of the columns no motion moves (all-zero), e.g. the first body's mass (u,).
        K: shape (r, d), the combination coefficients.
        names: the base parameters as combinations, ``"link3.Ixx + 0.5 link4.m"`` (r,).
    """

    layout: Layout
    independent: np.ndarray
    dependent: np.ndarray
    unseen: np.ndarray
    K: np.ndarray
    names: tuple[str, ...]

    @property
    def rank(self) -> int:
        return len(self.independent)

    def base_parameters(self, theta: np.ndarray) -> np.ndarray:
        """``theta_base`` of full parameters ``theta`` (p,), shape (r,)."""
        theta = np.asarray(theta, dtype=float)
        return theta[self.independent] + self.K @ theta[self.dependent]

    def columns(self, W: np.ndarray) -> np.ndarray:
        """The base regressor: the independent columns of a full regressor ``W``, shape (rows, r)."""
        return W[:, self.independent]

    def projection(self) -> np.ndarray:
        """The (r, p) matrix ``P`` with ``theta_base = P theta``."""
        P = np.zeros((self.rank, self.layout.size))
        P[np.arange(self.rank), self.independent] = 1.0
        if len(self.dependent):
            P[:, self.dependent] = self.K
        return P


def _combination(name: str, coefficients: np.ndarray, names: list[str]) -> str:
    terms = [name]
    for c, other in zip(coefficients, names, strict=True):
        if abs(c) < 1e-9:
            continue
        text = f"{abs(c):.4g} {other}" if abs(abs(c) - 1) > 1e-9 else other
        terms.append(f"{'-' if c < 0 else '+'} {text}")
    return " ".join(terms)


def base_regressor(
    robot,
    *,
    armature: bool = True,
    friction: bool = True,
    offset: bool = True,
    samples: int = 200,
    seed: int = 0,
    tolerance: float = 1e-8,
) -> BaseRegressor:
    """The base parameters of ``robot``'s identification model: which combinations of the inertial,
    armature and friction parameters any joint motion can show, and how to compute them.

    The structural rank comes from Pinocchio's regressor on ``samples`` random states (q uniform in
    the joint limits, or in [-pi, pi] where there are none; v, a standard normal [rad/s, rad/s^2]):
    QR of the columns scaled to unit norm, taken in a fixed preference order (friction, armature,
    then the bodies from the base outwards): a column whose diagonal entry of R falls below
    ``tolerance`` times the largest lies in the span of those before it and is written as a
    combination of the independent ones (``W_dep = W_ind K``, least squares).

    Use it to reduce a regressor of data (``base.columns(W)``), to judge an excitation
    (the condition number of ``base.columns(regressor(robot, q, v, a, base.layout))``), and to name
    what is identifiable (``base.names``).

    Args:
        robot: a `pidrobust.model.robot.Robot` (nq == nv).
        armature, friction, offset: whether ``theta`` holds the armature, the viscous and Coulomb,
            and the offset columns.
        samples: random states drawn (each gives nv rows).
        seed: the random generator's seed (the same seed, the same result).
        tolerance: relative rank tolerance.

    Returns:
        A `BaseRegressor`.
    """
    if robot.nq != robot.nv:
        raise ParameterError(f"robot {robot.name!r} has nq != nv; load it with pidrobust.load_robot")
    layout = Layout.of(robot, armature=armature, friction=friction, offset=offset)
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    lo, hi = np.where(bounded, lo, -np.pi), np.where(bounded, hi, np.pi)
    q = rng.uniform(lo, hi, size=(samples, robot.nq))
    v, a = rng.standard_normal((2, samples, robot.nv))
    W = regressor(robot, q, v, a, layout)
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max()
    unseen = np.flatnonzero(norms <= tolerance * scale)
    seen = np.flatnonzero(norms > tolerance * scale)
    import scipy.linalg

    # A fixed preference order, then QR without pivoting: a column is a base parameter when it is not
    # in the span of those before it. Friction and armature come first (they are what a controller
    # needs by name), then the bodies from the base outwards (an outer body's mass and first
    # moments regroup into its parents' parameters, as in the classical base parameters).
    preference = np.concatenate([np.arange(layout.n_inertial, layout.size), np.arange(layout.n_inertial)])
    order_seen = preference[np.isin(preference, seen)]
    Ws = W[:, order_seen] / norms[order_seen]
    R = scipy.linalg.qr(Ws, mode="r")[0]
    diag = np.abs(np.diag(R))
    keep = diag > tolerance * diag.max()
    ind, dep = order_seen[keep], order_seen[~keep]
    K = np.linalg.lstsq(W[:, ind], W[:, dep], rcond=None)[0] if len(dep) else np.zeros((len(ind), 0))
    K[np.abs(K) < 1e-8 * max(1.0, float(np.abs(K).max(initial=0.0)))] = 0.0
    order = np.argsort(ind)  # base parameters in the layout's column order
    ind, K = ind[order], K[order]
    names = layout.names()
    dep_names = [names[k] for k in dep]
    labels = tuple(_combination(names[k], K[i], dep_names) for i, k in enumerate(ind))
    return BaseRegressor(layout, ind, dep, unseen, K, labels)
