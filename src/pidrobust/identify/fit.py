"""The identification fit: ``tau = Y(q, v, a) theta + armature a + friction(v) + offset``.

One pass builds the regressor of every sample once (`pidrobust.identify.regressor`); the fits are
solves on its triangular factor (`pidrobust.identify.solve`):

1. the linear model (viscous + Coulomb friction), physically consistent by default (each body's
   pseudo-inertia positive definite, friction levels and armature >= 0; cvxpy + CLARABEL) or plain
   least squares (``constrained=False``). Either way the inertial parameters are pulled towards the
   robot's own (URDF, CAD) values with a small weight (``regularization``, relative to each column's
   norm): directions the data cannot see stay at the CAD values instead of wandering off;
2. with ``friction="stribeck"`` or ``"sigmoid"``, a few alternations: each joint's friction curve
   fitted to what the rest of the model leaves (`pidrobust.identify.friction_fit`), then the rest
   refitted with those curves subtracted;
3. with ``payload=LINK``, the arm's inertial parameters are frozen (the robot's as loaded: give it
   an identified model) and the payload's mass, centre of mass and inertia are fitted with the
   friction (and, with ``armature``, the armature).

Rows of joint j where |v_j| <= ``dead_band`` are left out of the fit (their sign is noise).

Weighted by joint (the default, ``weighted``): each joint's rows are divided by that joint's
equation-error standard deviation, estimated by plain least squares on that joint's rows alone (the
weighted least squares of Gautier and Poignet 2001, which BIRDy and FloBaRoID offer). A wrist's torque noise can be 60x
smaller than a shoulder's; unweighted, the parameters the wrist shares with the shoulder are fitted
to the shoulder's noise (simulated Panda, 9 s excitation: held-out wrist residual 1.54x its noise
unweighted, 1.003x weighted).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pidrobust.exceptions import ParameterError
from pidrobust.identify import friction_fit
from pidrobust.identify.regressor import (
    BaseRegressor,
    Layout,
    base_regressor,
    inertial_parameters,
    regressor,
)
from pidrobust.identify.solve import Factor, consistent_solve

__all__ = ["IdentificationError", "Settings", "Fitted", "fit"]


class IdentificationError(ParameterError):
    """The data cannot identify what was asked (a motion that does not excite some parameters)."""


@dataclass(frozen=True)
class Settings:
    """How to fit.

    Attributes:
        friction: ``"viscous-coulomb"``, ``"stribeck"`` or ``"sigmoid"`` (`friction_fit.FORMS`).
        armature: fit one rotor inertia per joint (else the robot's own is used).
        payload: a link to fit a payload on, the arm's inertial parameters frozen; None: fit the arm.
        constrained: physically consistent (the default) or plain least squares.
        regularization: weight [-] of the pull towards the robot's inertial parameters, relative to
            each column's squared norm (1e-6: a direction seen at 1e-3 of the strongest keeps its data).
        dead_band: |v| [rad/s] at or below which a joint's row is left out.
        iterations: alternations of the nonlinear friction fit.
        weighted: weight each joint's rows by the inverse of its equation-error std (estimated by
            plain least squares on that joint's rows alone); False: every row alike.
    """

    friction: str = "viscous-coulomb"
    armature: bool = True
    payload: str | None = None
    constrained: bool = True
    regularization: float = 1e-6
    dead_band: float = 0.01
    iterations: int = 3
    weighted: bool = True

    def __post_init__(self):
        if self.friction not in friction_fit.FORMS:
            raise ParameterError(f"unknown friction form {self.friction!r}; valid: {', '.join(friction_fit.FORMS)}")
        for name in ("regularization", "dead_band"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ParameterError(f"{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True, eq=False)
class Fitted:
    """What `fit` found (arrays per joint have shape (nv,)).

    Attributes:
        settings: the `Settings`.
        layout: the columns of ``theta`` (inertial, armature, viscous, Coulomb, offset).
        theta: every parameter, shape (p,): inertial in the joint frames (payload included), armature,
            the linear friction (the last linear fit's), offset.
        friction: the friction form's parameters, shape (nv, k) (`friction_fit.PARAMETERS`).
        friction_se: their standard errors, shape (nv, k).
        base: the base parameters (`BaseRegressor`) or None (payload fit).
        base_values, base_se: the base parameters' values and standard errors, shape (r,).
        parameter_se: standard error of each column of ``theta`` identifiable on its own, NaN
            otherwise (a combination, or frozen), shape (p,).
        payload: None, or {"link", "mass" [kg], "com" [m] (3,), "inertia" [kg m^2] (3, 3) about the
            com in the link frame, "se": standard errors of the 10 parameters in the joint frame}.
        active: the active constraints, named ("panda_link3 pseudo-inertia", "joint2.armature >= 0").
        condition_number: of the column-scaled regressor of the fitted parameters on the data.
        excluded: rows left out per joint by the dead band, shape (nv,).
        sigma: the residual's standard deviation over all rows [N m].
        joint_sigma: each joint's equation-error std [N m], from a plain fit of that joint's rows
            alone: the weights are its inverse (with ``weighted``), shape (nv,).
    """

    settings: Settings
    layout: Layout
    theta: np.ndarray
    friction: np.ndarray
    friction_se: np.ndarray
    base: BaseRegressor | None
    base_values: np.ndarray
    base_se: np.ndarray
    parameter_se: np.ndarray
    payload: dict | None
    active: tuple[str, ...]
    condition_number: float
    excluded: np.ndarray
    sigma: float
    joint_sigma: np.ndarray
    notes: tuple[str, ...] = field(default=())

    def block(self, what: str) -> np.ndarray:
        return self.theta[self.layout.block(what)]

    @property
    def armature(self) -> np.ndarray:
        return self.block("armature")

    @property
    def offset(self) -> np.ndarray:
        return self.block("offset")

    @property
    def inertias(self) -> np.ndarray:
        """Each body's 10 inertial parameters (Pinocchio's order, joint frame), shape (nb, 10)."""
        return self.block("inertial").reshape(-1, 10)

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """The identified friction torque [N m] (without the offset) at velocities v (N, nv)."""
        v = np.asarray(v, dtype=float)
        return np.stack(
            [friction_fit.curve(self.settings.friction, self.friction[j], v[:, j]) for j in range(v.shape[1])], axis=1
        )

    def predict(self, robot, samples) -> np.ndarray:
        """The model's joint torques [N m] on ``samples`` (q, v, a), shape (N, nv); ``robot``: the
        robot it was fitted on (its armature where none was fitted)."""
        layout = Layout(self.layout.bodies, self.layout.joints, True, False, True)
        armature = self.armature if self.layout.armature else robot.armature
        theta = np.concatenate([self.block("inertial"), armature, self.offset])
        tau = (regressor(robot, samples.q, samples.v, samples.a, layout) @ theta).reshape(samples.v.shape)
        return tau + self.friction_torque(samples.v)


# ------------------------------------------------------------------------------ data
@dataclass
class _Data:
    """The regressor of every sample, kept once: W (rows, p) of the full layout, y (rows,), the
    joint of each row, v of each row, and the rows kept (outside the dead band)."""

    W: np.ndarray
    y: np.ndarray
    joint: np.ndarray
    v: np.ndarray
    keep: np.ndarray


def _data(robot, samples, layout: Layout, settings: Settings, progress) -> _Data:
    nv = len(layout.joints)
    total = sum(s.q.shape[0] for s in samples)
    W = np.empty((total * nv, layout.size))
    row = done = 0
    for s in samples:
        for start in range(0, s.q.shape[0], 2000):
            sl = slice(start, start + 2000)
            block = regressor(robot, s.q[sl], s.v[sl], s.a[sl], layout, dead_band=settings.dead_band)
            W[row : row + block.shape[0]] = block
            row += block.shape[0]
            done += s.q[sl].shape[0]
            if progress is not None:
                progress(done, total)
    y = np.concatenate([s.tau.ravel() for s in samples])
    v = np.concatenate([s.v.ravel() for s in samples])
    joint = np.arange(W.shape[0]) % nv
    return _Data(W, y, joint, v, np.abs(v) > settings.dead_band)


# ------------------------------------------------------------------------------ solves
def _plain_solve(A: np.ndarray, z: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """Least squares, the directions the data do not see at ``prior`` (the minimum-norm change
    from it, columns scaled to unit norm)."""
    norms = np.linalg.norm(A, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    delta = np.linalg.lstsq(A / norms, z - A @ prior, rcond=1e-10)[0] / norms
    return prior + delta


def _rank_check(A: np.ndarray, names: list[str], columns: np.ndarray, what: str) -> float:
    """The condition number of the column-scaled ``A[:, columns]``; raises `IdentificationError`
    naming the parameters the data do not excite."""
    sub = A[:, columns]
    norms = np.linalg.norm(sub, axis=0)
    if np.any(norms <= 1e-12 * max(norms.max(), 1e-300)):
        dead = [names[c] for c, n in zip(columns, norms, strict=True) if n <= 1e-12 * max(norms.max(), 1e-300)][:6]
        raise IdentificationError(_not_excited(dead, what))
    _, sv, vt = np.linalg.svd(sub / norms, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if cond > 1e8:
        worst = np.argsort(-np.abs(vt[-1]))[:3]
        raise IdentificationError(_not_excited([names[columns[k]] for k in worst], what, cond))
    return cond


def _not_excited(names: list[str], what: str, cond: float | None = None) -> str:
    joints = sorted({n.split(".")[0] for n in names})
    head = f"the motion does not excite {', '.join(names)}" + (
        "" if cond is None else f" (condition number {cond:.3g} of the scaled regressor)"
    )
    return (
        f"{head}: {what}; move {', '.join(joints)} (or the joints carrying those links) over a wider range, "
        "faster and with more acceleration, both ways, or fit less (no --armature, viscous-coulomb friction)"
    )


def _covariance(A: np.ndarray, columns: np.ndarray, sigma2: float) -> np.ndarray:
    """sigma^2 (W_c^T W_c)^-1 of the columns ``columns`` of the reduced regressor A."""
    Rc = np.linalg.qr(A[:, columns], mode="r")
    Rinv = np.linalg.pinv(Rc)
    return sigma2 * Rinv @ Rinv.T


def fit(robot, samples, settings: Settings = Settings(), *, progress=None) -> Fitted:
    """Fit the model to ``samples`` (a list of `pidrobust.identify.preprocess.Samples`) of ``robot``.

    ``progress``: called as ``progress(done, total)`` [samples] while the regressor is built.

    Raises:
        IdentificationError: the motion does not excite some fitted parameter (named, with what to do).
        ParameterError: an unknown payload link, a failed consistent solve.
    """
    layout = Layout.of(robot, armature=settings.armature, friction=True, offset=True)
    data = _data(robot, samples, layout, settings, progress)
    payload_body = _payload_body(robot, settings.payload) if settings.payload else None
    prior, frozen, y0 = _targets(robot, samples, layout, settings, data, payload_body)
    nl = settings.friction != "viscous-coulomb"
    friction_cols = np.r_[layout.block("viscous"), layout.block("coulomb")]
    f_nl = np.zeros_like(y0)
    params = se = start = None
    factor, wk, joint_sigma = _weighted_factor(data, y0, np.flatnonzero(~frozen), settings, robot.nv)
    for it in range(1 + (settings.iterations if nl else 0)):
        use = np.ones(layout.size, dtype=bool) if it == 0 else ~np.isin(np.arange(layout.size), friction_cols)
        cols = np.flatnonzero(use & ~frozen)
        z, rest = factor.project(wk * (y0 - f_nl)[data.keep])
        A = factor.R[:, cols]
        if it == 0:
            cond, base = _check(A, layout, cols, robot, settings, payload_body)
        theta_c, active = _solve(A, z, rest, layout, cols, prior, settings, payload_body)
        theta = prior.copy()
        theta[cols] = theta_c
        if it == 0:
            start = theta[friction_cols].copy()
        else:
            theta[friction_cols] = 0.0
        if nl:
            params, se, f_nl = _friction_pass(data, theta, y0, layout, settings, start)
    rss = float(np.sum((A @ theta[cols] - z) ** 2) + rest)
    dof = max(factor.rows - (base.rank if base is not None else len(cols)), 1)
    sigma2 = rss / dof  # of the weighted rows: the covariance below is the weighted fit's
    residual = (factor.W[:, cols] @ theta[cols]) / wk - (y0 - f_nl)[data.keep]
    base_values, base_se, parameter_se = _errors(A, cols, theta, layout, base, sigma2)
    nv = robot.nv
    if nl:
        theta[friction_cols] = _linear_equivalent(data, f_nl, layout)
        friction, friction_se = params, se
    else:
        friction = theta[friction_cols].reshape(2, nv).T.copy()
        friction_se = parameter_se[friction_cols].reshape(2, nv).T.copy()
    payload = None
    if payload_body is not None:
        payload = _payload_result(robot, settings.payload, payload_body, theta, parameter_se)
        theta[layout.block("inertial")] += inertial_parameters(robot)
    excluded = np.bincount(data.joint[~data.keep], minlength=nv)
    return Fitted(
        settings,
        layout,
        theta,
        friction,
        friction_se,
        base,
        base_values,
        base_se,
        parameter_se,
        payload,
        tuple(active),
        cond,
        excluded,
        float(np.sqrt(residual @ residual / dof)),
        joint_sigma,
    )


#: A joint's equation-error std is taken as at least this fraction of the largest joint's when it
#: sets the weights (a joint fitted almost exactly, e.g. noise-free data, gets no unbounded weight).
WEIGHT_FLOOR = 1e-3


def _joint_sigma(W, y, joint, nv: int) -> np.ndarray:
    """Each joint's equation-error std [N m] (nv,): the plain least-squares residual of that joint's
    rows alone (W (n, p), y (n,), ``joint`` (n,)), ``rss_j / (n_j - rank_j)``, as Gautier and Poignet
    (2001): fitted together, a quiet joint's residual would carry the loud joints' noise through the
    shared parameters. A joint with no more rows than columns takes the largest of the others'."""
    sigma = np.full(nv, np.nan)
    for j in range(nv):
        rows = joint == j
        if rows.sum() <= W.shape[1]:
            continue
        factor = Factor(W[rows])
        _, rest = factor.project(y[rows])
        sigma[j] = np.sqrt(rest / (factor.rows - factor.rank))
    known = np.isfinite(sigma)
    return np.where(known, sigma, float(sigma[known].max()) if known.any() else 1.0)


def _weighted_factor(data: _Data, y0, cols, settings: Settings, nv: int):
    """(the `Factor` of the kept rows of the columns' weighted by joint, the weight of each kept row
    (k,), each joint's equation-error std [N m] (nv,), `_joint_sigma`).

    The weights are ``s / sigma_j`` with ``s`` the pooled std, so that weighted residuals stay of the
    data's scale [N m]; all 1 without ``settings.weighted``."""
    W, y, joint = data.W[data.keep], y0[data.keep], data.joint[data.keep]
    sigma = _joint_sigma(W[:, cols], y, joint, nv)
    n = np.bincount(joint, minlength=nv).astype(float)
    pooled = float(np.sqrt(np.sum(n * sigma**2) / max(n.sum(), 1.0)))
    if not (settings.weighted and pooled > 0):
        return Factor(W), np.ones(len(y)), sigma
    w = pooled / np.maximum(sigma, WEIGHT_FLOOR * float(sigma.max()))
    wk = w[joint]
    W *= wk[:, None]  # in place: W is the boolean-indexed copy, not needed unweighted
    return Factor(W), wk, sigma


def _targets(robot, samples, layout: Layout, settings: Settings, data: _Data, payload_body):
    """(prior (p,), frozen columns (p,), the torque the fitted columns must explain (rows,)).

    The prior is the robot's inertial parameters and armature (zero for the payload alone); without
    ``armature`` the robot's armature torque, with a payload the frozen arm's torque, is subtracted."""
    prior = np.zeros(layout.size)
    prior[layout.block("inertial")] = inertial_parameters(robot)
    if layout.armature:
        prior[layout.block("armature")] = robot.armature
    y0 = data.y.copy()
    if not settings.armature:
        a = np.concatenate([s.a.ravel() for s in samples])
        y0 -= np.tile(robot.armature, a.size // robot.nv) * a
    frozen = np.zeros(layout.size, dtype=bool)
    if payload_body is not None:
        frozen[layout.block("inertial")] = True
        frozen[10 * payload_body : 10 * payload_body + 10] = False
        y0 -= data.W[:, layout.block("inertial")] @ prior[layout.block("inertial")]
        prior[layout.block("inertial")] = 0.0
    return prior, frozen, y0


def _payload_body(robot, link: str) -> int:
    """The index of the body (joint - 1) that carries link ``link`` (unknown names list the valid ones)."""
    return robot.model.frames[robot.frame_id(link)].parentJoint - 1


def _check(A, layout: Layout, cols, robot, settings: Settings, payload_body):
    """(condition number, base parameters or None): raises where the data do not excite the fit."""
    names = [layout.names()[c] for c in cols]
    if payload_body is None:
        base = base_regressor(robot, armature=settings.armature)
        position = {c: i for i, c in enumerate(cols)}
        labels = [""] * len(cols)
        for c, name in zip(base.independent, base.names, strict=True):
            labels[position[c]] = name
        cond = _rank_check(A, labels, np.array([position[c] for c in base.independent]), "the fit needs them")
        return cond, base
    mass = 10 * payload_body
    check = np.array([i for i, c in enumerate(cols) if c == mass or c >= layout.n_inertial])
    _rank_check(A, names, check, "the payload's mass and the friction need them")
    sub = A / np.where(np.linalg.norm(A, axis=0) > 0, np.linalg.norm(A, axis=0), 1.0)
    sv = np.linalg.svd(sub, compute_uv=False)
    return float(sv[0] / max(sv[-1], 1e-300)), None


def _solve(A, z, rest, layout: Layout, cols, prior, settings: Settings, payload_body):
    """theta on ``cols`` and the named active constraints."""
    names = layout.names()
    position = {c: i for i, c in enumerate(cols)}
    if not settings.constrained:
        return _plain_solve(A, z, prior[cols]), []
    body_ids = [payload_body] if payload_body is not None else range(len(layout.bodies))
    bodies = [np.array([position[c] for c in range(10 * b, 10 * b + 10)]) for b in body_ids]
    nonneg = np.array([position[c] for c in cols if c >= layout.n_inertial and not names[c].endswith(".offset")], int)
    regularized = np.array([position[c] for c in cols if c < layout.n_inertial], int)
    theta, active = consistent_solve(
        A,
        z,
        rest,
        bodies=bodies,
        nonnegative=nonneg,
        prior=prior[cols],
        regularized=regularized,
        regularization=settings.regularization,
    )
    labels = []
    for item in active:
        kind, k = item.split()
        if kind == "body":
            b = list(body_ids)[int(k)]
            labels.append(
                "payload pseudo-inertia >= 0" if payload_body is not None else f"{layout.bodies[b]} pseudo-inertia >= 0"
            )
        else:
            labels.append(f"{names[cols[int(k)]]} >= 0")
    return theta, labels


def _friction_pass(data: _Data, theta, y0, layout: Layout, settings: Settings, start):
    """Each joint's nonlinear friction fitted to what the rest of the model leaves: (params (nv, k),
    standard errors (nv, k), the friction torque of every row)."""
    friction_cols = np.r_[layout.block("viscous"), layout.block("coulomb")]
    rest = np.ones(layout.size, dtype=bool)
    rest[friction_cols] = False
    left = y0 - data.W[:, rest] @ theta[rest]
    nv = len(layout.joints)
    params, ses, f = [], [], np.zeros_like(y0)
    for j in range(nv):
        rows = data.joint == j
        p, se, _ = friction_fit.fit_curve(
            settings.friction, data.v[rows], left[rows], start[j], start[nv + j], settings.dead_band
        )
        params.append(p)
        ses.append(se)
        f[rows] = friction_fit.curve(settings.friction, p, data.v[rows])
    return np.array(params), np.array(ses), f


def _linear_equivalent(data: _Data, f_rows, layout: Layout) -> np.ndarray:
    """The viscous and Coulomb levels closest (least squares) to the nonlinear curves, (2 nv,)."""
    nv = len(layout.joints)
    out = np.zeros(2 * nv)
    for j in range(nv):
        rows = (data.joint == j) & data.keep
        v = data.v[rows]
        coef = np.linalg.lstsq(np.column_stack([v, np.sign(v)]), f_rows[rows], rcond=None)[0]
        out[j], out[nv + j] = np.maximum(coef, 0.0)
    return out


def _errors(A, cols, theta, layout: Layout, base: BaseRegressor | None, sigma2: float):
    """(base values, base standard errors, per-column standard errors (NaN: not alone))."""
    parameter_se = np.full(layout.size, np.nan)
    position = {c: i for i, c in enumerate(cols)}
    if base is None:
        se = np.sqrt(np.diag(_covariance(A, np.arange(len(cols)), sigma2)))
        parameter_se[cols] = se
        return theta[cols], se, parameter_se
    values = base.base_parameters(theta)
    se = np.full(base.rank, np.nan)
    seen = [i for i, c in enumerate(base.independent) if c in position]
    cov = _covariance(A, np.array([position[base.independent[i]] for i in seen]), sigma2)
    se[seen] = np.sqrt(np.diag(cov))
    for i in seen:
        if not np.any(base.K[i]):
            parameter_se[base.independent[i]] = se[i]
    return values, se, parameter_se


def _payload_result(robot, link: str, body: int, theta, parameter_se) -> dict:
    """The payload in ``link``'s frame: mass [kg], com [m], inertia about the com [kg m^2]."""
    params = theta[10 * body : 10 * body + 10]
    frame = robot.model.frames[robot.frame_id(link)]
    inertia = frame.placement.actInv(pin.Inertia.FromDynamicParameters(params))
    return {
        "link": link,
        "mass": float(inertia.mass),
        "com": np.array(inertia.lever),
        "inertia": np.array(inertia.inertia),
        "se": parameter_se[10 * body : 10 * body + 10].copy(),
    }
