"""The stability rule of an explicit / zero-order-hold loop with velocity feedback."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["stable_period"]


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
            return math.inf if lam <= 0 else (1.0 if delay else 2.0) / lam
    lam = float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, D)))))
    if lam <= 0:
        return math.inf
    return (1.0 if delay else 2.0) / lam
