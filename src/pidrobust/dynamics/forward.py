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
        self._rows = [(q[0], v[0], tau[0])]  # persistent (nv,) views of row 0
        robot = plants[0]
        if not mimic:
            self.kind = OUT_ACC
            if B == 1:
                self._data = robot.model.createData()
                self.D = (self._data.ddq.reshape(nv, 1),) * 3
            else:
                self._buffer = np.empty((nv, B))
                self.D = (self._buffer,) * 3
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

    def __call__(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Make this step's Pinocchio calls on the current q, v, tau; returns (D0, D1, D2)."""
        if self.kind == OUT_RNEA3:
            q0, v0, _ = self._rows[0]
            model = self._model
            for data, a in zip(self._datas, self._unit, strict=True):
                pin.rnea(model, data, q0, v0, a)
            return self.D
        if self.kind == OUT_ACC:
            if self.base.B == 1:
                q0, v0, t0 = self._rows[0]
                pin.aba(self._model, self._data, q0, v0, t0, pin.Convention.WORLD)
                return self.D
            out = self._buffer
            for rows, robot, pool in self.base.groups:
                if pool is None:
                    i = rows.start if isinstance(rows, slice) else int(rows[0])
                    out[:, i] = pin.aba(
                        robot.model, robot.data, self.q[i], self.v[i], self.tau[i], pin.Convention.WORLD
                    )
                else:
                    out[:, rows] = pin.abaInParallel(
                        self.base.threads, pool, self.q[rows].T, self.v[rows].T, self.tau[rows].T
                    )
            return self.D
        out, B, nv = self._buffer, self.base.B, self.base.nv
        zero, unit = self.base._zero, self.base._unit
        for rows, robot, pool in self.base.groups:
            index = np.arange(B)[rows]
            if pool is None:
                for i in index:
                    out[:, i] = pin.rnea(robot.model, robot.data, self.q[i], self.v[i], zero)
                    for j in range(nv):
                        out[:, (j + 1) * B + i] = pin.rnea(robot.model, robot.data, self.q[i], self.v[i], unit[j])
                continue
            n = len(index)
            reps = nv + 1
            res = pin.rneaInParallel(
                self.base.threads,
                pool,
                np.tile(self.q[rows], (reps, 1)).T,
                np.tile(self.v[rows], (reps, 1)).T,
                self.base._accelerations(n).T,
            )
            for j in range(reps):
                out[:, j * B + index] = res[:, j * n : (j + 1) * n]
        return self.D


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

    def __call__(self, qm: np.ndarray, vm: np.ndarray, pre: np.ndarray, sref: np.ndarray, out: np.ndarray) -> None:
        """Write the terms [N m] of every row into ``out`` (B, nv); qm, vm, pre, sref are (B, nv)."""
        zero = np.zeros_like(vm)
        v = zero if self.kind == "pd-gravity" else vm
        a = zero if self.kind == "pd-gravity" else pre
        for rows, robot, pool in self.base.groups:
            if pool is None:
                for i in np.arange(self.B)[rows]:
                    out[i] = pin.rnea(robot.model, robot.data, qm[i], v[i], a[i])
            else:
                out[rows] = pin.rneaInParallel(self.base.threads, pool, qm[rows].T, v[rows].T, a[rows].T).T
            if self.kind == "reference-error":
                for i in np.arange(self.B)[rows]:
                    out[i] += pin.computeCoriolisMatrix(robot.model, robot.data, qm[i], vm[i]) @ sref[i]
