"""The paper's closed-form dynamics of its two-link arm (section IV), exactly as printed, fixing
only the evident typo in V (the printed V has q2 and q1 + q2 where dq2 and dq1 + dq2 are meant:
Mdot - 2V is skew-symmetric only with the velocities).

All functions accept a leading batch axis: q and v of shape (..., 2). The bundled URDF
reproduces them (``pidrobust check``, tests/studies).
"""

from __future__ import annotations

import numpy as np

__all__ = ["coriolis_matrix", "gravity", "mass_matrix"]


def mass_matrix(q) -> np.ndarray:
    """The paper's M(q) [kg m^2], shape (..., 2, 2)."""
    q = np.asarray(q, dtype=float)
    c2 = np.cos(q[..., 1])
    M = np.empty(q.shape[:-1] + (2, 2))
    M[..., 0, 0] = 8.77 + 1.02 * c2
    M[..., 0, 1] = M[..., 1, 0] = 0.76 + 0.51 * c2
    M[..., 1, 1] = 0.62
    return M


def coriolis_matrix(q, v) -> np.ndarray:
    """The paper's V(q, dq) [kg m^2/s], shape (..., 2, 2) (velocities where the print has angles)."""
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    s2 = np.sin(q[..., 1])
    V = np.empty(q.shape[:-1] + (2, 2))
    V[..., 0, 0] = -0.51 * s2 * v[..., 1]
    V[..., 0, 1] = -0.51 * s2 * (v[..., 0] + v[..., 1])
    V[..., 1, 0] = 0.51 * s2 * v[..., 0]
    V[..., 1, 1] = 0.0
    return V


def gravity(q) -> np.ndarray:
    """The paper's G(q) [N m], shape (..., 2)."""
    q = np.asarray(q, dtype=float)
    s12 = np.sin(q[..., 0] + q[..., 1])
    return np.stack([74.48 * np.sin(q[..., 0]) + 6.174 * s12, 6.174 * s12], axis=-1)
