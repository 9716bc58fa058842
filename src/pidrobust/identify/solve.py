"""The least-squares solves of the identification: plain, and physically consistent (cvxpy + CLARABEL).

Every solve works on the regressor reduced once by a thin QR (`Factor`): the data enter once, and
the solves are on a (p, p) problem whatever the number of samples.
"""

from __future__ import annotations

import warnings

import numpy as np

from pidrobust.exceptions import ParameterError

__all__ = ["Factor", "consistent_solve", "pseudo_inertia"]

#: CLARABEL's settings: tighter than its defaults (1e-8), as the fit's objective is relative.
_CLARABEL = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, "max_iter": 200}


class Factor:
    """The rows ``W`` (n, p) of a least-squares problem reduced once, through the Gram matrix
    ``W^T W = V L V^T`` (one BLAS product, half the work of a QR): with ``R = L^1/2 V^T`` and
    ``z = L^-1/2 V^T W^T y``, for any torques ``y`` and any subset S of the columns
    ``||W[:, S] theta - y||^2 = ||R[:, S] theta - z||^2 + ||y||^2 - ||z||^2``:
    every solve is a (p, |S|) problem whatever the number of rows. Columns are scaled to unit
    norm inside (the squared condition number stays within double precision up to about 1e7)."""

    def __init__(self, W: np.ndarray):
        if W.shape[0] < W.shape[1]:
            raise ParameterError(f"{W.shape[0]} rows cannot fit {W.shape[1]} parameters; give a longer log")
        self.W, self.rows = W, W.shape[0]
        norms = np.sqrt(np.einsum("ij,ij->j", W, W))
        self._scale = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
        G = (W.T @ W) * np.outer(self._scale, self._scale)
        lam, V = np.linalg.eigh(G)
        self._seen = lam > 1e-15 * max(lam.max(), 1e-300)
        self._V, self._root = V[:, self._seen], np.sqrt(lam[self._seen])
        self.R = (self._root[:, None] * self._V.T) / np.where(self._scale > 0, self._scale, np.inf)

    @property
    def rank(self) -> int:
        """The number of independent directions the columns span (of the Gram's eigenvalues kept)."""
        return len(self._root)

    def project(self, y: np.ndarray) -> tuple[np.ndarray, float]:
        """(z, the part of ||y||^2 no column can explain)."""
        z = (self._V.T @ ((self.W.T @ y) * self._scale)) / self._root
        return z, max(float(y @ y - z @ z), 0.0)


def pseudo_inertia(theta10: np.ndarray) -> np.ndarray:
    """The 4x4 pseudo-inertia ``[[Sigma, h], [h^T, m]]`` of 10 parameters in Pinocchio's order
    (m [kg], h = m c [kg m], I about the frame origin [kg m^2]); ``Sigma = tr(I)/2 1 - I``. A body
    is physical (positive mass, triangle inequalities) when it is positive definite."""
    m, h, (ixx, ixy, iyy, ixz, iyz, izz) = theta10[0], theta10[1:4], theta10[4:10]
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    return np.block([[sigma, h[:, None]], [h[None, :], np.array([[m]])]])


def _pseudo_inertia_expr(cp, t):
    """`pseudo_inertia` of a cvxpy vector of 10 entries (symmetric by construction)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (t[k] for k in range(10))
    half = 0.5 * (ixx + iyy + izz)
    return cp.bmat(
        [
            [half - ixx, -ixy, -ixz, hx],
            [-ixy, half - iyy, -iyz, hy],
            [-ixz, -iyz, half - izz, hz],
            [hx, hy, hz, m],
        ]
    )


def consistent_solve(
    A: np.ndarray,
    z: np.ndarray,
    rest: float,
    *,
    bodies: list[np.ndarray],
    nonnegative: np.ndarray,
    prior: np.ndarray,
    regularized: np.ndarray,
    regularization: float,
    margin: float = 1e-9,
) -> tuple[np.ndarray, list[str]]:
    """Minimise ``||A theta - z||^2 + regularization sum_k (n_k (theta_k - prior_k))^2``
    over ``regularized`` columns k (n_k: the column's norm, so the weight is the same in every unit)
    subject to each body's pseudo-inertia >= ``margin`` I and ``theta[nonnegative] >= 0``.

    Args:
        A, z, rest: the problem reduced by a `Factor`: (m, p), (m,) and the residual no column
            explains [N^2 m^2], which sets the objective's scale.
        bodies: index arrays (10 each) of the bodies' parameters in ``theta``.
        nonnegative: indices of friction levels and armature.
        prior: the values the regularisation pulls towards (the URDF's), shape (p,).
        regularized: indices of the regularised columns.

    Returns:
        (theta (p,), the active constraints by index: ``"body 2"``, ``"column 71"``).
    """
    try:
        import cvxpy as cp
    except ImportError:
        raise ParameterError(
            "the physically consistent fit needs cvxpy and clarabel: pip install 'pidrobust[identify]' "
            "(or fit plain least squares: --unconstrained)"
        ) from None

    p = A.shape[1]
    norms = np.linalg.norm(A, axis=0)
    scale = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
    # a column the data never moves (zero norm) keeps its prior value
    free = norms > 1e-12 * norms.max()
    # The data term as the excess over the plain least-squares optimum theta_ls, normalised by the
    # data's own scale: values of order one where the fit gets meaningfully worse (the solver's
    # tolerances are relative), the same minimiser as ||A theta - z||^2.
    As = A * scale
    x_ls = np.linalg.lstsq(As, z, rcond=1e-12)[0]
    excess = As @ x_ls - z
    normalize = max(float(excess @ excess) + rest, 1e-12 * float(z @ z), 1e-300)
    x = cp.Variable(p)
    theta = cp.multiply(scale, x)
    reg_weight = np.zeros(p)
    reg_weight[regularized] = np.where(free[regularized], 1.0, 0.0)
    # scaled by 1 / regularization, so that the pull towards the prior is of order one where it
    # decides (directions the data do not see) and not lost in the solver's absolute tolerance
    weight = 1.0 / (normalize * max(regularization, 1e-12))
    objective = weight * cp.sum_squares(As @ (x - x_ls))
    objective += cp.sum_squares(cp.multiply(reg_weight, x - prior / scale)) / normalize
    constraints = [x[~free] == (prior / scale)[~free]] if np.any(~free) else []
    lmis = [_pseudo_inertia_expr(cp, theta[idx]) >> margin * np.eye(4) for idx in bodies]
    bounds = [x[nonnegative] >= 0] if len(nonnegative) else []
    problem = cp.Problem(cp.Minimize(objective), constraints + lmis + bounds)
    for settings in (_CLARABEL, {}):  # CLARABEL's own tolerances where the tight ones fail
        try:
            with warnings.catch_warnings():  # "optimal_inaccurate" at the tight tolerances is a solution
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL, **settings)
        except cp.error.SolverError as exc:
            failure = str(exc)
            continue
        if x.value is not None:
            break
        failure = problem.status
    else:
        raise ParameterError(f"the consistent fit found no solution (CLARABEL: {failure}); try --unconstrained")
    # a constraint is active where its multiplier is not negligible against the objective's scale
    tol = 1e-6 * max(float(problem.value), 1e-9)
    active = [f"body {b}" for b, c in enumerate(lmis) if np.linalg.norm(c.dual_value) > tol]
    if bounds:
        active += [f"column {int(k)}" for k, d in zip(nonnegative, bounds[0].dual_value, strict=True) if d > tol]
    value = scale * np.asarray(x.value)
    value[nonnegative] = np.maximum(value[nonnegative], 0.0)  # the solver's round-off below a bound
    return value, active
