"""The worst disturbance of the linearized loop ``M s' + (C + k) s = w`` along the reference.

The finite-horizon operator G: w -> s is discretized on the simulation grid; its top singular
vector (the worst input) is found by block Krylov iteration on G^T G, with G^T applied by the
exact adjoint recursion (time reversed).
"""

from __future__ import annotations

import numpy as np

from pidrobust.model.robot import Robot


def linearized_loop(robot: Robot, trajectory, duration: float, dt: float, k) -> tuple[np.ndarray, np.ndarray]:
    """The loop ``M s' + (C + k) s = w`` along the reference, discretized: ``s[n+1] = A[n] s[n] + B[n] w[n]``.

    Returns A, B of shape (N, nv, nv) with ``A = I - dt M^-1 (C + k)``, ``B = dt M^-1`` at
    (q_ref, v_ref) of each step.
    """
    n = round(duration / dt)
    q, v, _ = trajectory.sample(np.arange(n) * dt)
    nv = robot.nv
    K = np.diag(np.broadcast_to(np.asarray(k, dtype=float), (nv,)))
    A = np.empty((n, nv, nv))
    B = np.empty((n, nv, nv))
    for i in range(n):
        Minv = np.linalg.inv(robot.mass_matrix(q[i]))
        B[i] = dt * Minv
        A[i] = np.eye(nv) - B[i] @ (robot.coriolis_matrix(q[i], v[i]) + K)
    return A, B


def _forward(A: np.ndarray, B: np.ndarray, W: np.ndarray) -> np.ndarray:
    """S = G W for a block of inputs W (N, nv, p): ``s[0] = 0``, ``s[i+1] = A[i] s[i] + B[i] w[i]``."""
    S = np.zeros_like(W)
    x = np.zeros(W.shape[1:])
    for i in range(W.shape[0] - 1):
        x = A[i] @ x + B[i] @ W[i]
        S[i + 1] = x
    return S


def _adjoint(A: np.ndarray, B: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """G^T Y for a block Y (N, nv, p): ``p_m = y[m+1] + A[m+1]^T p_{m+1}``, ``(G^T y)[m] = B[m]^T p_m``."""
    out = np.zeros_like(Y)
    n = Y.shape[0]
    p = np.zeros(Y.shape[1:])
    for m in range(n - 2, -1, -1):
        p = Y[m + 1] + (A[m + 1].T @ p if m + 1 < n - 1 else 0.0)
        out[m] = B[m].T @ p
    return out


def worst_input(A: np.ndarray, B: np.ndarray, steps: int = 6, seed: int = 0) -> tuple[np.ndarray, float]:
    """The worst input of the linear operator G: w -> s and its gain, by block power (Krylov) iteration.

    Power iteration on G^T G converges slowly here: the loop is low-pass with a flat top (its
    singular values cluster just below 1/k), so plain iteration from noise keeps high-frequency
    content for hundreds of steps. The block Krylov space of G^T G started from one constant
    input per joint plus one random input, with a Rayleigh-Ritz step on it, converges in a few
    steps (every step runs the whole block through G and G^T at once).

    Returns:
        (w, gain): w of shape (N, nv) with sum w^2 = 1 (grid samples), gain = ||G w|| / ||w||.
    """
    n, nv = A.shape[0], A.shape[1]
    rng = np.random.default_rng(seed)
    start = np.zeros((n, nv, nv + 1))
    for j in range(nv):
        start[:, j, j] = 1.0
    start[:, :, nv] = rng.normal(size=(n, nv))
    Q, _ = np.linalg.qr(start.reshape(n * nv, -1))
    basis = [Q]
    for _ in range(int(steps)):
        block = Q.reshape(n, nv, -1)
        Y = _adjoint(A, B, _forward(A, B, block)).reshape(n * nv, -1)
        everything = np.hstack(basis)
        for _ in range(2):  # re-orthogonalize against the whole basis (twice, for rounding)
            Y = Y - everything @ (everything.T @ Y)
        Q, r = np.linalg.qr(Y)
        keep = np.abs(np.diag(r)) > 1e-12 * max(1.0, float(np.abs(r).max()))
        if not np.any(keep):
            break
        Q = Q[:, keep]
        basis.append(Q)
    V = np.hstack(basis)
    GV = _forward(A, B, V.reshape(n, nv, -1)).reshape(n * nv, -1)
    values, vectors = np.linalg.eigh(GV.T @ GV)
    w = (V @ vectors[:, -1]).reshape(n, nv)
    w /= np.linalg.norm(w)
    return w, float(np.sqrt(max(values[-1], 0.0)))
