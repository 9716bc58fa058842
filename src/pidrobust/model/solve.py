"""The one solve of ``M(q) a = tau - h`` for one row (compiled; shared by `Robot`'s forward
dynamics of mimic models and the simulator's step, through `pidrobust.dynamics.forward`)."""

from __future__ import annotations

import math

import numpy as np

from pidrobust._jit import njit

__all__ = ["mirror_upper", "solve_2x2", "solve_mass_row"]


def mirror_upper(M: np.ndarray) -> np.ndarray:
    """The symmetric matrices whose upper triangles are those of M (..., nv, nv): what CRBA fills
    (its lower triangle is not to be read); a new array."""
    return np.triu(M) + np.swapaxes(np.triu(M, 1), -1, -2)


@njit(cache=True, error_model="numpy", inline="always")
def solve_2x2(m00, m01, m11, b0, b1):
    """(a0, a1) with [[m00, m01], [m01, m11]] a = b: the closed-form 2x2 symmetric solve (Cramer's
    rule), the one both the simulator's 2-joint step and the adaptive solver's right-hand side use."""
    det = m00 * m11 - m01 * m01
    return (m11 * b0 - m01 * b1) / det, (m00 * b1 - m01 * b0) / det


@njit(cache=True, error_model="numpy", inline="always")
def solve_mass_row(M, h, tau, a):
    """a = M^-1 (tau - h) [rad/s^2] for one row: M (nv, nv) symmetric [kg m^2], h, tau, a (nv,).

    Closed form for 2 joints; otherwise M = L L^T by Cholesky (lower triangle of M) and two
    triangular solves. A singular or non-finite M (a diverged state) gives NaN or inf, which the
    simulator reports.
    """
    nv = a.shape[0]
    if nv == 2:
        a[0], a[1] = solve_2x2(M[0, 0], M[1, 0], M[1, 1], tau[0] - h[0], tau[1] - h[1])
        return
    L = np.empty((nv, nv))
    for i in range(nv):
        a[i] = tau[i] - h[i]
        for j in range(i + 1):
            m = M[i, j]
            for k in range(j):
                m -= L[i, k] * L[j, k]
            L[i, j] = math.sqrt(m) if i == j else m / L[j, j]
    for i in range(nv):  # L y = rhs
        for k in range(i):
            a[i] -= L[i, k] * a[k]
        a[i] /= L[i, i]
    for i in range(nv - 1, -1, -1):  # L^T a = y
        for k in range(i + 1, nv):
            a[i] -= L[k, i] * a[k]
        a[i] /= L[i, i]
