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
import os

import numpy as np
import pinocchio as pin
from numba.typed import List

from pidrobust._memo import fingerprint
from pidrobust.model.solve import mirror_upper, solve_mass_row

__all__ = ["NOMINAL_TERMS", "BatchDynamics", "NominalTerms", "PlantOutputs", "content_groups", "solve_mass_row"]


# the one solve of M(q) a = tau - h lives with the model (Robot.forward_dynamics uses it too);
# the simulator's compiled step calls it from here


def content_groups(robots, memo: dict | None = None) -> list[tuple[list[int], object]]:
    """Rows grouped by the robot's content: ``[(rows, robot), ...]`` in first-row order, where
    rows holding equal models (equal `fingerprint`, e.g. copies)
    share a group and ``robot`` is the group's first. Each distinct object is fingerprinted once
    (``memo``: the caller's memo for one call, `pidrobust._memo.once`)."""
    memo = {} if memo is None else memo  # the objects are alive and unchanged during the call
    groups: dict[str, tuple[list[int], object]] = {}
    for i, robot in enumerate(robots):
        groups.setdefault(fingerprint(robot, memo), ([], robot))[0].append(i)
    return list(groups.values())


def _index(rows: list[int]):
    """A slice for contiguous rows (a view when indexing), else the index array."""
    contiguous = rows == list(range(rows[0], rows[0] + len(rows)))
    return slice(rows[0], rows[0] + len(rows)) if contiguous else np.array(rows)


class BatchDynamics:
    """``a = FD(q, v, tau)`` for ``B`` rows, each row simulated on its own plant.

    Args:
        plants: one ``Robot`` per row (rows holding equal models, by content, are grouped).
        threads: C++ threads for the parallel calls (default: the number of cores, at most 4).

    Attributes:
        groups: ``(rows, robot, pool)`` per group: rows a slice or an index array, the group's
            robot, a ``ModelPool`` for groups of several ABA rows (else None).
        data: one ``Data`` per group (never a Robot's own), in the order of ``groups``.
    """

    def __init__(self, plants, threads: int | None = None, memo: dict | None = None):
        self.threads = threads or min(os.cpu_count() or 1, 4)
        self.nv = plants[0].nv
        self.B = len(plants)
        self.groups, self.members = [], []  # members: each group's rows as a list
        for rows, robot in content_groups(plants, memo):
            pool = pin.ModelPool(robot.model, self.threads) if len(rows) > 1 and not robot.has_mimic else None
            self.groups.append((_index(rows), robot, pool))
            self.members.append(rows)
        # each call works on Data of its own: never the Robot's, so that one plant or nominal model
        # can serve runs on several threads at once
        self.data = [robot.model.createData() for _, robot, _ in self.groups]
        self.single_group = len(self.groups) == 1

    def __call__(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations [rad/s^2], shape (B, nv), for q (B, nq), v (B, nv), tau (B, nv)."""
        a = np.empty((self.B, self.nv))
        for (rows, robot, pool), data in zip(self.groups, self.data, strict=True):
            index = np.arange(self.B)[rows]
            if robot.has_mimic:
                for i in index:
                    pin.crba(robot.model, data, q[i])
                    pin.nonLinearEffects(robot.model, data, q[i], v[i])
                    solve_mass_row(data.M, data.nle, np.ascontiguousarray(tau[i]), a[i])
            elif pool is None:
                for i in index:
                    a[i] = pin.aba(robot.model, data, q[i], v[i], tau[i], pin.Convention.WORLD)
            else:  # the WORLD convention is abaInParallel's: a row alone and in a batch agree bit for bit
                a[rows] = pin.abaInParallel(self.threads, pool, q[rows].T, v[rows].T, tau[rows].T).T
        return a


#: Layouts of `PlantOutputs` (as `pidrobust.sim.kernel` reads them).
OUT_ACC, OUT_MASS = range(2)


class PlantOutputs:
    """The Pinocchio calls of one physics step of B plants, written where the compiled step reads them.

    Rows are grouped by the plant's content (`content_groups`). For state arrays ``q``,
    ``v``, ``tau`` of shape (B, nv), `__call__` makes the calls; the compiled step reads
    their outputs from ``(MS, HS)``, row by row, in the layout ``kind``:

    - ``OUT_ACC`` (models without mimic joints): ``HS[b]`` = row b's accelerations (nv,) by ABA
      (WORLD convention, as ``abaInParallel``); MS is unused. A row alone in its group is one
      ``pinocchio.aba`` call on its group's Data, read in place from ``data.ddq`` (no parallel call
      for one row, no copy); a group of several rows is one in-place ``abaInParallel`` call on
      column-major views (rows that are not contiguous are gathered first);
    - ``OUT_MASS`` (models with mimic joints): ``MS[b]`` = ``M(q_b)`` (nv, nv) by CRBA and
      ``HS[b]`` = ``h(q_b, v_b)`` (nv,) by ``nonLinearEffects``, each read in place from row b's own
      ``Data``.

    For one row MS, HS are (1, ·) array views; for several, numba typed lists of the rows' arrays,
    except HS of ABA plants whose groups are all contiguous and parallel: one (B, nv) array.
    A row gives the same numbers alone and in a batch: the same algorithm serves both.

    ``calls`` are the bound calls of all rows; ``segments`` the same cut as ``(b0, b1, calls)``: the
    calls that advance rows b0 .. b1 - 1, one segment per group of contiguous rows (consecutive
    lone rows merged), so that the simulator can step a group's rows and then make its calls while
    both are in cache (one segment of all rows when a group's rows are scattered).

    Args:
        plants: one ``Robot`` per row; q, v, tau: the (B, nv) arrays the calls read (views into the
            run's state; they must stay the same objects); threads: C++ threads of the parallel calls.
    """

    def __init__(
        self,
        plants,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        threads: int | None = None,
        memo: dict | None = None,
    ):
        self.base = BatchDynamics(plants, threads, memo)
        self.q, self.v, self.tau = q, v, tau
        mimic = plants[0].has_mimic
        if any(p.has_mimic != mimic for p in plants):
            from pidrobust.exceptions import ParameterError

            raise ParameterError("a batch cannot mix plants with and without mimic joints; split it")
        self.kind = OUT_MASS if mimic else OUT_ACC
        self.MS, self.HS, self.calls, self.segments = self._mass_layout() if mimic else self._acc_layout()

    def __call__(self):
        """Make this step's Pinocchio calls on the current q, v, tau; returns (MS, HS)."""
        for call in self.calls:
            call()
        return self.MS, self.HS

    def _acc_layout(self):
        """(MS, HS, calls, segments) of ABA plants: the cheapest callables, each a Pinocchio function
        bound to its arguments (no Python frame): ``aba`` on the group's Data for a row alone in its
        group (its output read in place from data.ddq, no parallel call for one row), one in-place
        ``abaInParallel`` on column-major views for a contiguous group, a gathering function for a
        group whose rows are not contiguous. When every group is contiguous and parallel, HS is one
        (B, nv) array that the groups' calls write (read without a typed list's per-row lookup)."""
        base, q, v, tau = self.base, self.q, self.v, self.tau
        nv, world, aba, parallel_aba, threads = base.nv, pin.Convention.WORLD, pin.aba, pin.abaInParallel, base.threads
        pieces, rows_out = [], [None] * base.B  # pieces: (first row, end row or None if scattered, calls, lone)
        acc = np.empty((base.B, nv))  # the contiguous groups' outputs, row b in acc[b]
        for (rows, robot, pool), data, index in zip(base.groups, base.data, base.members, strict=True):
            if pool is None:
                (b,) = index
                pieces.append((b, b + 1, (functools.partial(aba, robot.model, data, q[b], v[b], tau[b], world),), True))
                rows_out[b] = data.ddq
                continue
            out = acc[rows] if isinstance(rows, slice) else np.empty((len(index), nv))  # row r: out[r]
            if isinstance(rows, slice):  # column-major views: no copy
                call = functools.partial(parallel_aba, threads, pool, q[rows].T, v[rows].T, tau[rows].T, out.T)
                pieces.append((rows.start, rows.stop, (call,), False))
            else:
                pieces.append((index[0], None, (_gathering_aba(threads, pool, rows, (q, v, tau), out),), False))
            for r, b in enumerate(index):
                rows_out[b] = out[r]
        if all(pool is not None and isinstance(rows, slice) for rows, _, pool in base.groups):
            HS = acc
        else:
            HS = rows_out[0].reshape(1, nv) if base.B == 1 else List(rows_out)
        return np.zeros((1, 1, 1)), HS, *_segments(pieces, base.B)

    def _mass_layout(self):
        """(MS, HS, calls, segments) of mimic plants: CRBA and nonLinearEffects bound per row to the
        row's own Data (rows on one plant share its model), read in place by the step."""
        base, q, v = self.base, self.q, self.v
        nv = base.nv
        crba, nle = pin.crba, pin.nonLinearEffects
        datas, pieces = [None] * base.B, []
        for (rows, robot, _), index in zip(base.groups, base.members, strict=True):
            calls = []
            for b in index:
                datas[b] = robot.model.createData()
                calls += [
                    functools.partial(crba, robot.model, datas[b], q[b]),
                    functools.partial(nle, robot.model, datas[b], q[b], v[b]),
                ]
            end = index[0] + 1 if len(index) == 1 else rows.stop if isinstance(rows, slice) else None
            pieces.append((index[0], end, tuple(calls), len(index) == 1))  # a row alone: merged with its neighbours
        if base.B == 1:
            return datas[0].M.reshape(1, nv, nv), datas[0].nle.reshape(1, nv), *_segments(pieces, 1)
        return List([d.M for d in datas]), List([d.nle for d in datas]), *_segments(pieces, base.B)


def _gathering_aba(threads, pool, index, state, out):
    """``abaInParallel`` of a group whose rows (the index array) are not contiguous: its rows of the
    state (q, v, tau) gathered into row-major buffers (read column-major), the output into out."""
    gathered = tuple(np.empty((len(index), x.shape[1])) for x in state)
    parallel_aba = pin.abaInParallel

    def call():
        for x, buffer in zip(state, gathered, strict=True):
            np.take(x, index, axis=0, out=buffer)
        parallel_aba(threads, pool, gathered[0].T, gathered[1].T, gathered[2].T, out.T)

    return call


#: Consecutive lone rows (each on a plant of its own) merged into one segment, at most: the simulator
#: advances a segment's rows over a stretch of steps before the next segment's
#: (`pidrobust.sim.loop.Stepper.blocked`), so a segment's models and Data stay in cache. A
#: 1000-row Panda batch of distinct payloads ran 2.3x faster in segments of 16 to 50 rows than in
#: one (5.1 against 11.9 us per row-step), 1.5x in segments of 128.
LONE_ROWS_PER_SEGMENT = 32


def _segments(pieces, B: int) -> tuple[tuple, list]:
    """(calls, segments) of a plant's pieces ``(first row, end row or None, calls, lone)``: all
    calls in row order, and the segments ``(b0, b1, calls)`` that advance rows b0 .. b1 - 1, one
    per group (consecutive lone rows merged, `LONE_ROWS_PER_SEGMENT` at most), or one segment of
    all rows when a group is scattered (its rows not contiguous)."""
    pieces = sorted(pieces, key=lambda p: p[0])
    calls = tuple(call for *_, cs, _ in pieces for call in cs)
    if any(b1 is None for _, b1, _, _ in pieces):
        return calls, [(0, B, calls)]
    segments: list = []
    for b0, b1, cs, lone in pieces:
        previous = segments[-1] if segments else None
        if lone and previous and previous[3] and previous[1] == b0 and b0 - previous[0] < LONE_ROWS_PER_SEGMENT:
            segments[-1] = (segments[-1][0], b1, segments[-1][2] + cs, True)
        else:
            segments.append((b0, b1, cs, lone))
    return calls, [(b0, b1, cs) for b0, b1, cs, _ in segments]


#: The terms `NominalTerms` computes: ``"gravity"``: ``G^(q_m)`` (as ``RNEA(q_m, 0, 0)``);
#: ``"rnea"``: ``RNEA^(q_m, v_m, pre)``; ``"rnea+coriolis"``: that and the Coriolis matrix ``C^(q_m, v_m)``.
NOMINAL_TERMS = ("gravity", "rnea", "rnea+coriolis")
#: The law names NominalTerms took before it named its terms (deprecated, kept one release).
_LAW_TERMS = {"pd-gravity": "gravity", "computed-torque": "rnea", "reference-error": "rnea+coriolis"}


class NominalTerms:
    """Model terms from each row's nominal model, on a control tick: what the model-based laws need.

    ``terms`` (`NOMINAL_TERMS`) names them: ``"gravity"`` (PD + gravity's ``G^``),
    ``"rnea"`` (computed torque's ``RNEA^(q_m, v_m, a)`` with a = pre), ``"rnea+coriolis"`` (Eq. 5's
    ``RNEA^(q_m, v_m, qdd_r)`` with pre = qdd_r, and ``C^(q_m, v_m)``, which the compiled step
    multiplies by its s). Rows on equal nominal models share one ``rneaInParallel`` call; the
    Coriolis matrix (no parallel version) is one call per row. The old law names
    (``"pd-gravity"``, ``"computed-torque"``, ``"reference-error"``) are accepted for one release.

    `__call__` makes the calls; the compiled step reads ``MT[b]`` (nv,), the RNEA term [N m],
    and ``MC[b]`` (nv, nv), the Coriolis matrix [N m s] (``"rnea+coriolis"`` only): for one row
    views of its ``Data`` (no copy), for several a (B, nv) buffer and a numba typed list of views.

    Args:
        nominals: one ``Robot`` per row; terms: as above; qm, vm, pre: the (B, nv) arrays the calls
            read (views into the run's state; they must stay the same objects); threads: C++ threads.
    """

    def __init__(
        self,
        nominals,
        terms: str,
        qm: np.ndarray,
        vm: np.ndarray,
        pre: np.ndarray,
        threads: int | None = None,
        memo: dict | None = None,
    ):
        terms = _LAW_TERMS.get(terms, terms)
        if terms not in NOMINAL_TERMS:
            from pidrobust.exceptions import ParameterError

            raise ParameterError(f"unknown nominal terms {terms!r}; valid: {', '.join(NOMINAL_TERMS)}")
        self.terms = terms
        self.base = BatchDynamics(nominals, threads, memo)
        nv, B = self.base.nv, self.base.B
        self.nv, self.B = nv, B
        zero = np.zeros((B, nv))
        self._q = qm
        self._v = zero if terms == "gravity" else vm
        self._a = zero if terms == "gravity" else pre
        self._vm = vm
        coriolis = terms == "rnea+coriolis"
        # Data of its own per row for the Coriolis matrix (read in place), one per group for RNEA
        self._cdata = [nominals[b].model.createData() for b in range(B)] if coriolis else []
        if B == 1:
            data = self.base.data[0]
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
            model, data, q0, v0, a0, vm0 = robot.model, self.base.data[0], q[0], v[0], a[0], vm[0]
            if self.terms != "rnea+coriolis":
                return functools.partial(rnea, model, data, q0, v0, a0)  # writes data.tau: MT
            cdata = self._cdata[0]

            def rnea_and_coriolis_one():
                rnea(model, data, q0, v0, a0)
                coriolis(model, cdata, q0, vm0)

            return rnea_and_coriolis_one
        groups = [
            (rows, robot, pool, index, data)
            for (rows, robot, pool), data, index in zip(
                self.base.groups, self.base.data, self.base.members, strict=True
            )
        ]
        rows_c = [(self._models[b], self._cdata[b], q[b], vm[b]) for b in range(self.B)] if self._cdata else []
        MT, threads = self.MT, self.base.threads

        def terms():
            for rows, robot, pool, index, data in groups:
                if pool is None:
                    for i in index:
                        MT[i] = rnea(robot.model, data, q[i], v[i], a[i])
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
    ``datas``: model id -> a Data to use (the plant's ABA Data: CRBA writes M and the body
    quantities, never ``ddq``, which the step reads).
    """

    def __init__(self, plants, datas: dict | None = None):
        datas = {} if datas is None else dict(datas)
        for p in plants:
            if id(p.model) not in datas:
                datas[id(p.model)] = p.model.createData()
        self._rows = [(p.model, datas[id(p.model)]) for p in plants]
        self._M = np.empty((len(plants), plants[0].nv, plants[0].nv))

    def __call__(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the rows' M(q)^-1 for configurations q (B, nq) into out (nv, B, nv); returns out."""
        M, crba = self._M, pin.crba
        for b, (model, data) in enumerate(self._rows):
            M[b] = crba(model, data, q[b])
        out[:] = np.linalg.inv(mirror_upper(M)).transpose(1, 0, 2)  # one batched inverse (LAPACK per matrix)
        return out
