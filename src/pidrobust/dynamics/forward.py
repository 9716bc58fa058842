"""Forward dynamics of a batch of plants, through Pinocchio.

Rows that share a plant ``Robot`` are computed together: ABA for ordinary models
(``pinocchio.abaInParallel`` over a ``ModelPool`` when there is more than one row), and for models
with mimic joints, which ABA does not support (the paper arm's geared rotor), the mass matrix and
the bias from RNEA calls (``rneaInParallel`` for many rows): ``h = RNEA(q, v, 0)``,
``M e_j = RNEA(q, v, e_j) - h``, then a linear solve (closed form for 2 joints). A single row uses
the same algorithms as many rows, so a scenario gives the same numbers alone or in a batch.
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin


class BatchDynamics:
    """``a = FD(q, v, tau)`` for ``B`` rows, each row simulated on its own plant.

    Args:
        plants: one ``Robot`` per row (rows holding the same object are grouped).
        threads: C++ threads for the parallel calls (default: the number of cores, at most 4).
    """

    def __init__(self, plants, threads: int | None = None):
        self.threads = threads or min(os.cpu_count() or 1, 4)
        self.nv = plants[0].nv
        self.B = len(plants)
        order: dict[int, list[int]] = {}
        robots: dict[int, object] = {}
        for i, robot in enumerate(plants):
            order.setdefault(id(robot), []).append(i)
            robots[id(robot)] = robot
        self.groups = []
        for key, rows in order.items():
            robot = robots[key]
            pool = pin.ModelPool(robot.model, self.threads) if len(rows) > 1 else None
            contiguous = rows == list(range(rows[0], rows[0] + len(rows)))
            index = slice(rows[0], rows[0] + len(rows)) if contiguous else np.array(rows)  # a slice is a view
            self.groups.append((index, robot, pool))
        self.single_group = len(self.groups) == 1
        self._unit = np.eye(self.nv)
        self._zero = np.zeros(self.nv)
        self._acc_cache: dict[int, np.ndarray] = {}

    def _accelerations(self, n: int) -> np.ndarray:
        """Rows 0 (n times), then e_1 (n times), ..., e_nv: shape ((nv + 1) n, nv), cached per n."""
        if n not in self._acc_cache:
            self._acc_cache[n] = np.repeat(np.vstack([np.zeros(self.nv), self._unit]), n, axis=0)
        return self._acc_cache[n]

    def __call__(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations [rad/s^2], shape (B, nv), for q (B, nq), v (B, nv), tau (B, nv)."""
        if self.single_group:
            _, robot, pool = self.groups[0]
            return self._group(robot, pool, q, v, tau)
        a = np.empty((self.B, self.nv))
        for rows, robot, pool in self.groups:
            a[rows] = self._group(robot, pool, q[rows], v[rows], tau[rows])
        return a

    def _group(self, robot, pool, q, v, tau):
        model, data = robot.model, robot.data
        if not robot.has_mimic:
            if pool is None:
                # the WORLD convention is what abaInParallel uses: bit-identical single and batched rows
                return pin.aba(model, data, q[0], v[0], tau[0], pin.Convention.WORLD)[None, :]
            return pin.abaInParallel(self.threads, pool, q.T, v.T, tau.T).T
        return self._mimic(robot, pool, q, v, tau)

    def _mimic(self, robot, pool, q, v, tau):
        nv = self.nv
        if pool is None:
            model, data, q0, v0 = robot.model, robot.data, q[0], v[0]
            h = pin.rnea(model, data, q0, v0, self._zero)
            if nv == 2:  # the same arithmetic as the batched closed form below, on Python floats
                h0, h1 = h.tolist()
                c00, c01 = pin.rnea(model, data, q0, v0, self._unit[0]).tolist()
                c10, c11 = pin.rnea(model, data, q0, v0, self._unit[1]).tolist()
                m00, m01, m11 = c00 - h0, c10 - h0, c11 - h1
                b0, b1 = tau[0].tolist()
                b0, b1 = b0 - h0, b1 - h1
                det = m00 * m11 - m01 * m01
                if det == 0.0:  # only for a non-finite (diverged) state; the simulator reports it
                    return np.full((1, 2), np.nan)
                return np.array([[(m11 * b0 - m01 * b1) / det, (m00 * b1 - m01 * b0) / det]])
            h = h[None, :]
            cols = [pin.rnea(model, data, q0, v0, self._unit[j])[None, :] - h for j in range(nv)]
        else:
            # one parallel call for h and the nv columns: the rows repeated nv + 1 times, with
            # accelerations 0, e_1, ..., e_nv (each parallel call costs a thread wake-up)
            n = q.shape[0]
            reps = nv + 1
            out = pin.rneaInParallel(
                self.threads, pool, np.tile(q, (reps, 1)).T, np.tile(v, (reps, 1)).T, self._accelerations(n).T
            ).T
            h = out[:n]
            cols = [out[(j + 1) * n : (j + 2) * n] - h for j in range(nv)]
        b = tau - h
        if nv == 2:  # M = [[m00, m01], [m01, m11]], closed-form solve
            m00, m01, m11 = cols[0][:, 0], cols[1][:, 0], cols[1][:, 1]
            with np.errstate(invalid="ignore", divide="ignore"):  # diverged rows: NaN, reported by the simulator
                det = m00 * m11 - m01 * m01
                return np.stack([(m11 * b[:, 0] - m01 * b[:, 1]) / det, (m00 * b[:, 1] - m01 * b[:, 0]) / det], axis=1)
        M = np.stack(cols, axis=2)  # M[:, i, j] = column j, row i
        M = 0.5 * (M + np.swapaxes(M, 1, 2))
        return np.linalg.solve(M, b[:, :, None])[:, :, 0]
