"""Forward dynamics of a batch of plants, through Pinocchio.

Rows that share a plant ``Robot`` are computed together: ABA for ordinary models
(``pinocchio.abaInParallel`` over a ``ModelPool`` when there is more than one row), and for models
with mimic joints, which ABA does not support (the paper arm's geared rotor), the mass matrix by
CRBA and the bias ``h = C(q, v) v + G(q)`` by ``nonLinearEffects``, then a linear solve (closed form
for 2 joints): two Pinocchio calls per row, the cheapest exact route (three RNEA columns cost 1.8x
as much on the paper arm). A single row uses the same algorithms as many rows, so a scenario gives
the same numbers alone or in a batch.
"""

from __future__ import annotations

import functools
import math
import os

import numpy as np
import pinocchio as pin
from numba import njit
from numba.typed import List

__all__ = ["BatchDynamics", "NominalTerms", "PlantOutputs", "solve_mass_row"]


# -- the one solve of M(q) a = tau - h (compiled; the simulator's step calls it too)
@njit(cache=True, error_model="numpy", inline="always")
def solve_mass_row(M, h, tau, a):
    """a = M^-1 (tau - h) [rad/s^2] for one row: M (nv, nv) symmetric [kg m^2], h, tau, a (nv,).

    Closed form for 2 joints; otherwise M = L L^T by Cholesky (lower triangle of M) and two
    triangular solves. A singular or non-finite M (a diverged state) gives NaN or inf, which the
    simulator reports.
    """
    nv = a.shape[0]
    if nv == 2:
        m00, m01, m11 = M[0, 0], M[1, 0], M[1, 1]
        b0, b1 = tau[0] - h[0], tau[1] - h[1]
        det = m00 * m11 - m01 * m01
        a[0] = (m11 * b0 - m01 * b1) / det
        a[1] = (m00 * b1 - m01 * b0) / det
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

    def __call__(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations [rad/s^2], shape (B, nv), for q (B, nq), v (B, nv), tau (B, nv)."""
        a = np.empty((self.B, self.nv))
        for rows, robot, pool in self.groups:
            if robot.has_mimic:
                data = self.data[id(robot)]
                for i in np.arange(self.B)[rows]:
                    pin.crba(robot.model, data, q[i])
                    pin.nonLinearEffects(robot.model, data, q[i], v[i])
                    solve_mass_row(data.M, data.nle, np.ascontiguousarray(tau[i]), a[i])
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


#: Layouts of :class:`PlantOutputs` (as :mod:`pidrobust.sim.kernel` reads them).
OUT_ACC, OUT_MASS = range(2)


class PlantOutputs:
    """The Pinocchio calls of one physics step of B plants, written where the compiled step reads them.

    Built on :class:`BatchDynamics`'s grouping (rows on the same plant object share one parallel
    call). For state arrays ``q``, ``v``, ``tau`` of shape (B, nv), :meth:`__call__` makes the calls;
    the compiled step reads their outputs from ``(MS, HS)``, in the layout ``kind``:

    - ``OUT_ACC`` (models without mimic joints): ``HS[b]`` = row b's accelerations (nv,) by ABA
      (WORLD convention, as ``abaInParallel``; a single row reads ``data.ddq`` in place: no copy);
      MS is unused;
    - ``OUT_MASS`` (models with mimic joints): ``MS[b]`` = ``M(q_b)`` (nv, nv) by CRBA and
      ``HS[b]`` = ``h(q_b, v_b)`` (nv,) by ``nonLinearEffects``, each read in place from row b's own
      ``Data`` (a (1, ·) array view for one row, a numba typed list of views for several).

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
        self._model = plants[0].model
        unused = np.zeros((1, 1, 1))
        if not mimic:
            self.kind = OUT_ACC
            if B == 1:
                self._data = self._model.createData()
                self.MS, self.HS = unused, self._data.ddq.reshape(1, nv)
            else:
                self._acc = np.empty((B, nv))
                self.MS, self.HS = unused, self._acc
        else:
            self.kind = OUT_MASS
            # one Data per row (rows on one plant share its model), read in place by the step
            self._rows = [(p.model, p.model.createData(), q[b], v[b]) for b, p in enumerate(plants)]
            datas = [data for _, data, _, _ in self._rows]
            if B == 1:
                self.MS, self.HS = datas[0].M.reshape(1, nv, nv), datas[0].nle.reshape(1, nv)
            else:
                self.MS, self.HS = List([d.M for d in datas]), List([d.nle for d in datas])
        self.calls = self._specialized()

    def __call__(self):
        """Make this step's Pinocchio calls on the current q, v, tau; returns (MS, HS)."""
        for call in self.calls:
            call()
        return self.MS, self.HS

    def _specialized(self):
        """The cheapest callables that make this step's calls, in order (the simulator calls them
        every step): one Pinocchio function bound to its arguments per call where one row makes
        them (no Python frame), else one function that loops over the groups or rows."""
        B, model = self.base.B, self._model
        if self.kind == OUT_ACC and B == 1:  # one C call, no Python frame
            q0, v0, t0 = self._row0
            return (functools.partial(pin.aba, model, self._data, q0, v0, t0, pin.Convention.WORLD),)
        if self.kind == OUT_ACC:

            def aba_groups():
                for rows, robot, pool in self.base.groups:
                    self.base.aba(rows, robot, pool, self.q, self.v, self.tau, self._acc)

            return (aba_groups,)
        crba, nle = pin.crba, pin.nonLinearEffects
        if B == 1:
            ((model, data, q0, v0),) = self._rows
            return functools.partial(crba, model, data, q0), functools.partial(nle, model, data, q0, v0)
        rows = self._rows

        def mass_terms():
            for model, data, qb, vb in rows:
                crba(model, data, qb)
                nle(model, data, qb, vb)

        return (mass_terms,)


class NominalTerms:
    """The model terms of the model-based laws, from each row's nominal model, on a control tick.

    ``kind`` is the law's: ``"pd-gravity"``: ``G^(q_m)`` (as ``RNEA(q_m, 0, 0)``); ``"computed-torque"``:
    ``RNEA^(q_m, v_m, a)`` with a = pre; ``"reference-error"``: ``RNEA^(q_m, v_m, qdd_r)`` (pre = qdd_r)
    and the Coriolis matrix ``C^(q_m, v_m)``, which the compiled step multiplies by its s. Rows on the
    same nominal object share one ``rneaInParallel`` call; the Coriolis matrix (no parallel
    version) is one call per row.

    :meth:`__call__` makes the calls; the compiled step reads ``MT[b]`` (nv,), the RNEA term [N m],
    and ``MC[b]`` (nv, nv), the Coriolis matrix [N m s] (``"reference-error"`` only): for one row
    views of its ``Data`` (no copy), for several a (B, nv) buffer and a numba typed list of views.

    Args:
        nominals: one ``Robot`` per row; kind: as above; qm, vm, pre: the (B, nv) arrays the calls
            read (views into the run's state; they must stay the same objects); threads: C++ threads.
    """

    def __init__(
        self, nominals, kind: str, qm: np.ndarray, vm: np.ndarray, pre: np.ndarray, threads: int | None = None
    ):
        self.kind = kind
        self.base = BatchDynamics(nominals, threads)
        nv, B = self.base.nv, self.base.B
        self.nv, self.B = nv, B
        zero = np.zeros((B, nv))
        self._q = qm
        self._v = zero if kind == "pd-gravity" else vm
        self._a = zero if kind == "pd-gravity" else pre
        self._vm = vm
        coriolis = kind == "reference-error"
        # Data of its own per row for the Coriolis matrix (read in place), one per group for RNEA
        self._cdata = [nominals[b].model.createData() for b in range(B)] if coriolis else []
        if B == 1:
            data = self.base.data[id(nominals[0])]
            self.MT = data.tau.reshape(1, nv)
            self.MC = self._cdata[0].C.reshape(1, nv, nv) if coriolis else np.zeros((1, 1, 1))
        else:
            self.MT = np.empty((B, nv))
            self.MC = List([d.C for d in self._cdata]) if coriolis else np.zeros((1, 1, 1))
        self._models = [p.model for p in nominals]
        self.call = self._specialized()

    def __call__(self) -> None:
        """Make this tick's calls on the current qm, vm, pre (written where MT, MC read)."""
        self.call()

    def _specialized(self):
        """The cheapest callable that makes a tick's calls."""
        rnea, coriolis = pin.rnea, pin.computeCoriolisMatrix
        q, v, a, vm = self._q, self._v, self._a, self._vm
        if self.B == 1:
            ((_, robot, _),) = self.base.groups
            model, data, q0, v0, a0, vm0 = robot.model, self.base.data[id(robot)], q[0], v[0], a[0], vm[0]
            if self.kind != "reference-error":
                return functools.partial(rnea, model, data, q0, v0, a0)  # writes data.tau: MT
            cdata = self._cdata[0]

            def rnea_and_coriolis_one():
                rnea(model, data, q0, v0, a0)
                coriolis(model, cdata, q0, vm0)

            return rnea_and_coriolis_one
        groups = [(rows, robot, pool, np.arange(self.B)[rows]) for rows, robot, pool in self.base.groups]
        rows_c = [(self._models[b], self._cdata[b], q[b], vm[b]) for b in range(self.B)] if self._cdata else []
        MT, threads = self.MT, self.base.threads

        def terms():
            for rows, robot, pool, index in groups:
                if pool is None:
                    for i in index:
                        MT[i] = rnea(robot.model, self.base.data[id(robot)], q[i], v[i], a[i])
                else:
                    MT[rows] = pin.rneaInParallel(threads, pool, q[rows].T, v[rows].T, a[rows].T).T
            for model, cdata, qb, vb in rows_c:
                coriolis(model, cdata, qb, vb)

        return terms


class InverseInertia:
    """``M(q_b)^-1`` [1/(kg m^2)] of B rows, written as ``out[i, b, j]`` (nv, B, nv): what the
    simulator's sticking rule weighs the friction torques with.

    One ``Data`` per distinct plant model (never a Robot's own, which other threads may use); CRBA
    and an inverse per row (CRBA serves mimic models too). Rows on one plant share its Data.
    """

    def __init__(self, plants):
        datas: dict = {}
        self._rows = [(p.model, datas.setdefault(id(p.model), p.model.createData())) for p in plants]

    def __call__(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the rows' M(q)^-1 for configurations q (B, nq) into out (nv, B, nv); returns out."""
        for b, (model, data) in enumerate(self._rows):
            M = pin.crba(model, data, q[b])
            out[:, b, :] = np.linalg.inv(np.triu(M) + np.triu(M, 1).T)
        return out
