"""Forward dynamics of a batch of plants, through Pinocchio.

Rows that share a plant ``Robot`` are computed together: ABA for ordinary models
(``pinocchio.abaInParallel`` over a ``ModelPool`` when there is more than one row), and for models
with mimic joints, which ABA does not support (the paper arm's geared rotor), the mass matrix and
the bias from RNEA calls (``rneaInParallel`` for many rows): ``h = RNEA(q, v, 0)``,
``M e_j = RNEA(q, v, e_j) - h``, then a linear solve (closed form for 2 joints). A single row uses
the same algorithms as many rows, so a scenario gives the same numbers alone or in a batch.
"""

from __future__ import annotations

import functools
import math
import os

import numpy as np
import pinocchio as pin
from numba import njit

__all__ = ["BatchDynamics", "NominalTerms", "PlantOutputs", "solve_rnea_columns", "solve_rnea_row"]


# -- the one solve of M(q) a = tau - h from RNEA outputs (compiled; the simulator's step calls it too)
@njit(cache=True, error_model="numpy")
def _solve2(m00, m01, m11, b0, b1, a):
    """M = [[m00, m01], [m01, m11]], closed form: a = M^-1 b (NaN for a singular / non-finite M)."""
    det = m00 * m11 - m01 * m01
    a[0] = (m11 * b0 - m01 * b1) / det
    a[1] = (m00 * b1 - m01 * b0) / det


@njit(cache=True, error_model="numpy")
def solve_rnea_row(D0, D1, D2, layout, B, b, tau, a):
    """Row b's accelerations a (nv,) [rad/s^2] from RNEA outputs and its torque tau (nv,) [N m].

    ``layout`` OUT_RNEA3: D0, D1, D2 are RNEA(q, v, 0), RNEA(q, v, e_1), RNEA(q, v, e_2) of one row,
    each (2, 1); OUT_RNEA_COLUMNS: D0 holds h in column b and ``M e_j + h`` in column (j + 1) B + b
    (shape (nv, (nv + 1) B); D1, D2 unused). ``M`` is symmetrized for nv > 2 (closed form for 2).
    """
    nv = a.shape[0]
    if layout == OUT_RNEA3:
        h0, h1 = D0[0, 0], D0[1, 0]
        _solve2(D1[0, 0] - h0, D2[0, 0] - h0, D2[1, 0] - h1, tau[0] - h0, tau[1] - h1, a)
        return
    if nv == 2:
        h0, h1 = D0[0, b], D0[1, b]
        _solve2(D0[0, B + b] - h0, D0[0, 2 * B + b] - h0, D0[1, 2 * B + b] - h1, tau[0] - h0, tau[1] - h1, a)
        return
    # M (symmetrized) = L L^T by Cholesky, then two triangular solves; a non-positive pivot (a
    # diverged, non-finite state) gives NaN, which the simulator reports
    L = np.empty((nv, nv))
    for i in range(nv):
        a[i] = tau[i] - D0[i, b]
        for j in range(i + 1):
            m = 0.5 * ((D0[i, (j + 1) * B + b] - D0[i, b]) + (D0[j, (i + 1) * B + b] - D0[j, b]))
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


@njit(cache=True, error_model="numpy")
def solve_rnea_columns(columns, tau, a):
    """Every row's accelerations a (B, nv) from the OUT_RNEA_COLUMNS layout and torques tau (B, nv)."""
    B = tau.shape[0]
    for b in range(B):
        solve_rnea_row(columns, columns, columns, OUT_RNEA_COLUMNS, B, b, tau[b], a[b])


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
        # each call works on Data of its own: never the Robot's, so that one plant or nominal model
        # can serve runs on several threads at once
        self.data = {id(robot): robot.model.createData() for _, robot, _ in self.groups}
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
        a = np.empty((self.B, self.nv))
        for rows, robot, pool in self.groups:
            if robot.has_mimic:
                n = len(np.arange(self.B)[rows])
                columns = np.empty((self.nv, (self.nv + 1) * n))
                self.rnea_columns(robot, pool, q[rows], v[rows], columns, np.arange(n), n)
                a_rows = np.empty((n, self.nv))
                solve_rnea_columns(columns, np.ascontiguousarray(tau[rows]), a_rows)
                a[rows] = a_rows
            else:
                self.aba(rows, robot, pool, q, v, tau, a)
        return a

    def aba(self, rows, robot, pool, q, v, tau, out: np.ndarray) -> None:
        """ABA of one group's rows of q, v, tau (B, nv) into ``out[rows]`` (B, nv) [rad/s^2].

        The WORLD convention is what ``abaInParallel`` uses: a row alone and in a batch agree bit for bit.
        """
        if pool is None:
            i = rows.start if isinstance(rows, slice) else int(rows[0])
            out[i] = pin.aba(robot.model, self.data[id(robot)], q[i], v[i], tau[i], pin.Convention.WORLD)
        else:
            out[rows] = pin.abaInParallel(self.threads, pool, q[rows].T, v[rows].T, tau[rows].T).T

    def rnea_columns(self, robot, pool, q, v, out: np.ndarray, index: np.ndarray, B: int) -> None:
        """``h = RNEA(q, v, 0)`` of row i into ``out[:, index[i]]`` and ``M e_j + h = RNEA(q, v, e_j)``
        into ``out[:, (j + 1) B + index[i]]``, for the n rows of q, v (n, nv) on one plant.

        One ``rneaInParallel`` call for the rows repeated nv + 1 times (accelerations 0, e_1, ...,
        e_nv; each parallel call costs a thread wake-up), or nv + 1 ``rnea`` calls for one row: the
        same algorithm either way, so a row gives the same numbers alone and in a batch.
        """
        nv, n = self.nv, q.shape[0]
        if pool is None:
            data = self.data[id(robot)]
            for r in range(n):
                out[:, index[r]] = pin.rnea(robot.model, data, q[r], v[r], self._zero)
                for j in range(nv):
                    out[:, (j + 1) * B + index[r]] = pin.rnea(robot.model, data, q[r], v[r], self._unit[j])
            return
        reps = nv + 1
        res = pin.rneaInParallel(
            self.threads, pool, np.tile(q, (reps, 1)).T, np.tile(v, (reps, 1)).T, self._accelerations(n).T
        )
        for j in range(reps):
            out[:, j * B + index] = res[:, j * n : (j + 1) * n]


#: Layouts of :meth:`BatchDynamics.outputs` (as :mod:`pidrobust.sim.kernel` reads them).
OUT_ACC, OUT_RNEA3, OUT_RNEA_COLUMNS = range(3)


class PlantOutputs:
    """The Pinocchio calls of one physics step of B plants, written where the compiled step reads them.

    Built on :class:`BatchDynamics`'s grouping (rows on the same plant object share one parallel
    call). For state arrays ``q``, ``v``, ``tau`` of shape (B, nv), :meth:`__call__` makes the calls
    and returns ``(D0, D1, D2)`` in the layout ``kind``:

    - ``OUT_ACC`` (models without mimic joints): D0 = accelerations, (nv, B), by ABA (WORLD
      convention, as ``abaInParallel``; a single row reads ``data.ddq`` in place: no copy);
    - ``OUT_RNEA3`` (a single 2-joint mimic model, the paper arm): D0, D1, D2 = ``RNEA(q, v, 0)``,
      ``RNEA(q, v, e_1)``, ``RNEA(q, v, e_2)``, each (2, 1), read in place from three ``Data``;
    - ``OUT_RNEA_COLUMNS`` (other mimic cases): D0 = h in column b, ``M e_j + h`` in column
      (j + 1) B + b, shape (nv, (nv + 1) B) (``rneaInParallel`` on the rows repeated nv + 1 times).

    A row gives the same numbers alone and in a batch: the same algorithm serves both.

    Args:
        plants: one ``Robot`` per row; q, v, tau: the (B, nv) arrays the calls read (views into the
            run's state; they must stay the same objects); threads: C++ threads of the parallel calls.
    """

    def __init__(self, plants, q: np.ndarray, v: np.ndarray, tau: np.ndarray, threads: int | None = None):
        self.base = BatchDynamics(plants, threads)
        self.q, self.v, self.tau = q, v, tau
        nv, B = self.base.nv, self.base.B
        mimic = plants[0].has_mimic
        if any(p.has_mimic != mimic for p in plants):
            from pidrobust.exceptions import ParameterError

            raise ParameterError("a batch cannot mix plants with and without mimic joints; split it")
        self._row0 = (q[0], v[0], tau[0])  # persistent (nv,) views of row 0
        self._index = {id(robot): np.arange(B)[rows] for rows, robot, _ in self.base.groups}
        robot = plants[0]
        if not mimic:
            self.kind = OUT_ACC
            if B == 1:
                self._data = robot.model.createData()
                self.D = (self._data.ddq.reshape(nv, 1),) * 3
            else:
                self._acc = np.empty((B, nv))
                self.D = (self._acc.T,) * 3  # (nv, B) views
        elif B == 1 and nv == 2:
            self.kind = OUT_RNEA3
            self._datas = [robot.model.createData() for _ in range(3)]
            self._unit = [np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0])]
            self.D = tuple(d.tau.reshape(2, 1) for d in self._datas)
        else:
            self.kind = OUT_RNEA_COLUMNS
            self._buffer = np.empty((nv, (nv + 1) * B))
            self.D = (self._buffer,) * 3
        self._model = robot.model
        self.call = self._specialized()

    def __call__(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Make this step's Pinocchio calls on the current q, v, tau; returns (D0, D1, D2)."""
        self.call()
        return self.D

    def _specialized(self):
        """The cheapest callable that makes this step's calls (the simulator calls it every step)."""
        B, model = self.base.B, self._model
        if self.kind == OUT_ACC and B == 1:  # one C call, no Python frame
            q0, v0, t0 = self._row0
            return functools.partial(pin.aba, model, self._data, q0, v0, t0, pin.Convention.WORLD)
        if self.kind == OUT_RNEA3:
            q0, v0, _ = self._row0
            (d0, d1, d2), (a0, a1, a2) = self._datas, self._unit
            rnea = pin.rnea

            def rnea3():
                rnea(model, d0, q0, v0, a0)
                rnea(model, d1, q0, v0, a1)
                rnea(model, d2, q0, v0, a2)

            return rnea3
        if self.kind == OUT_ACC:

            def aba_groups():
                for rows, robot, pool in self.base.groups:
                    self.base.aba(rows, robot, pool, self.q, self.v, self.tau, self._acc)

            return aba_groups

        def rnea_columns():
            for rows, robot, pool in self.base.groups:
                self.base.rnea_columns(robot, pool, self.q[rows], self.v[rows], self._buffer, self._index[id(robot)], B)

        return rnea_columns


class NominalTerms:
    """The model terms of the model-based laws, from each row's nominal model, on a control tick.

    ``kind`` is the law's: ``"pd-gravity"``: ``G^(q_m)`` (as ``RNEA(q_m, 0, 0)``); ``"computed-torque"``:
    ``RNEA^(q_m, v_m, a)`` with a = pre; ``"reference-error"``: ``RNEA^(q_m, v_m, qdd_r) + C^(q_m, v_m) s``
    (pre = qdd_r, s = sref). Rows on the same nominal object share one ``rneaInParallel`` call; the
    Coriolis matrix (no parallel version) is one call per row.

    Args:
        nominals: one ``Robot`` per row; kind: as above; threads: C++ threads.
    """

    def __init__(self, nominals, kind: str, threads: int | None = None):
        self.kind = kind
        self.base = BatchDynamics(nominals, threads)
        self.nv, self.B = self.base.nv, self.base.B
        self._zero = np.zeros((self.B, self.nv))
        self._index = [np.arange(self.B)[rows] for rows, _, _ in self.base.groups]

    def __call__(self, qm: np.ndarray, vm: np.ndarray, pre: np.ndarray, sref: np.ndarray, out: np.ndarray) -> None:
        """Write the terms [N m] of every row into ``out`` (B, nv); qm, vm, pre, sref are (B, nv)."""
        v = self._zero if self.kind == "pd-gravity" else vm
        a = self._zero if self.kind == "pd-gravity" else pre
        for (rows, robot, pool), index in zip(self.base.groups, self._index, strict=True):
            if pool is None:
                for i in index:
                    out[i] = pin.rnea(robot.model, self.base.data[id(robot)], qm[i], v[i], a[i])
            else:
                out[rows] = pin.rneaInParallel(self.base.threads, pool, qm[rows].T, v[rows].T, a[rows].T).T
            if self.kind == "reference-error":
                for i in index:
                    out[i] += pin.computeCoriolisMatrix(robot.model, self.base.data[id(robot)], qm[i], vm[i]) @ sref[i]
