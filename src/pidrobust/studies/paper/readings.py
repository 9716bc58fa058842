"""Which reading of the paper fits its tables: the three cases run under every combination of the
readings its text leaves open, ranked by their distance to the published numbers
(``pidrobust reproduce --readings``).

A *reading* fixes, for the rows of one law of Tables 1-3:

- ``ct_law``: what "computed torque law" means: ``eq5`` (Eq. 5 with u = 0, exact nominal
  model), ``classical-exact`` (M^(a_d + kv de + kp e) + C^ v + G^, exact model),
  ``classical-crude`` (the crudest model M^ = I, no V^, no G^: a_d + kv de + kp e) or ``hinf``
  (the nonlinear H-infinity law, Eq. 5 + 7);
- ``k``: Eq. 7 / 8's k read as ``1/gamma^2`` (as printed) or ``1/gamma`` (robust PID, and the
  H-infinity law);
- ``td``: the disturbance Td = [-10, 20] N m in ``every case`` or only ``where named`` (the text
  names it for Cases 2 and 3; Case 1 is "no friction and uncertainties");
- ``horizon`` [s]: 10, 20, 30; ``start``: ``on reference`` (q(0) = q_d(0)) or ``at rest``
  (q(0) = 0, dq(0) = 0);
- ``integrator``: ``euler`` (our semi-implicit Euler, compiled kernel, at a converged step:
  0.2 ms for Eq. 5, the H-infinity law and the robust PID at k = 1/gamma^2 (the default study's),
  0.5 ms for the robust PID at k = 1/gamma, 1 ms for the classical computed torque, see
  `euler_dt`), ``rk45`` (scipy's solve_ivp at its default rtol 1e-3, atol 1e-6) or
  ``rk45-tight`` (rtol 1e-6, atol 1e-9), the law evaluated inside the solver
  (`pidrobust.sim.adaptive`);
- ``sampling``: the "2 norm" (and max |e|) over samples every 1, 5, 10, 20, 50 or 100 ms, or at
  the adaptive solver's own ``steps``;
- ``joints``: the tables' columns "joint angle 1 / 2" ``as printed`` or ``swapped`` (a reading we
  add: it needs no run, and the robust PID's published joint-1 errors look like our joint 2's).

Distance of a reading: ``sqrt(mean(log(ours / published)^2))`` over the entries the paper
publishes for that law (max |e| and 2-norm per joint; 24 for the computed-torque rows, 16 for
the robust PID's), and ``overall`` over all 40 for a reading of both laws at once. A distance d
means our entries are off by a typical factor exp(d).

Each simulation runs the longest horizon once: a shorter horizon is its first part (the runs are
causal and the random torque does not depend on the horizon), and every sampling is taken from
one 1 ms log (or the solver's steps).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from pidrobust.batch.sweep import run_batched, run_chunks
from pidrobust.control.laws import make_controller
from pidrobust.exceptions import ParameterError, PidRobustError
from pidrobust.model.robot import Description, Robot
from pidrobust.plant.disturbance import NoDisturbance
from pidrobust.studies.paper import cases as paper
from pidrobust.studies.paper.constants import GAMMA, KP, KV, PUBLISHED

__all__ = [
    "CT_LAWS",
    "DEFAULT_GRID",
    "EULER_DT",
    "euler_dt",
    "Grid",
    "Readings",
    "Run",
    "describe_reading",
    "identity_model",
    "check_readings",
    "parse_horizons",
    "run_readings",
]

#: The readings of "computed torque law".
CT_LAWS = ("eq5", "classical-exact", "classical-crude", "hinf")
K_READINGS = ("1/gamma^2", "1/gamma")
TD_READINGS = ("every case", "where named")
START_READINGS = ("on reference", "at rest")
JOINT_READINGS = ("as printed", "swapped")
INTEGRATORS = ("euler", "rk45", "rk45-tight")
#: solve_ivp tolerances (rtol, atol) of the adaptive readings.
TOLERANCES = {"rk45": (1e-3, 1e-6), "rk45-tight": (1e-6, 1e-9)}
#: Coulomb's sgn(v) in the adaptive runs: tanh(v / this) [rad/s]. With the exact sign RK45 chatters
#: across v = 0 (the step shrinks to ~atol / (2 Fc / M)): 82 844 steps for 30 s of the classical
#: computed torque with static friction at the default tolerances, > 5 min at rtol 1e-6.
ADAPTIVE_COULOMB_SMOOTHING = 1e-4
#: The finest uniform sampling [s]: every run logs at this interval.
FINE = 1e-3
#: The settings of a reading (the columns of readings.csv besides law, rank, distance, entries).
SETTINGS = ("ct_law", "k", "td", "horizon_s", "start", "integrator", "sampling", "joints")
#: The law names of the published rows.
TABLE_LAWS = {"computed torque law": "paper-eq5", "robust PID": "robust-pid"}
OVERALL = "overall"


@dataclass(frozen=True)
class Grid:
    """The readings to combine (each a tuple of the values to try)."""

    ct_laws: tuple[str, ...] = CT_LAWS
    k: tuple[str, ...] = K_READINGS
    td: tuple[str, ...] = TD_READINGS
    horizons: tuple[float, ...] = (10.0, 20.0, 30.0)
    starts: tuple[str, ...] = START_READINGS
    integrators: tuple[str, ...] = INTEGRATORS
    sampling: tuple[float | str, ...] = (0.001, 0.005, 0.01, 0.02, 0.05, 0.1, "steps")
    cases: tuple[str, ...] = tuple(c.key for c in paper.CASES)
    joints: tuple[str, ...] = JOINT_READINGS

    def __post_init__(self):
        for name, valid in (
            ("ct_laws", CT_LAWS),
            ("k", K_READINGS),
            ("td", TD_READINGS),
            ("starts", START_READINGS),
            ("integrators", INTEGRATORS),
            ("joints", JOINT_READINGS),
        ):
            values = tuple(getattr(self, name))
            bad = [v for v in values if v not in valid]
            if bad or not values:
                raise ParameterError(f"readings grid {name}: {bad or 'empty'}; valid: {', '.join(valid)}")
            object.__setattr__(self, name, values)
        horizons = tuple(float(h) for h in self.horizons)
        if not horizons or not all(math.isfinite(h) and h > 0 for h in horizons):
            raise ParameterError(f"readings horizons must be > 0 [s], got {list(self.horizons)}")
        object.__setattr__(self, "horizons", horizons)
        sampling = []
        for s in self.sampling:
            if s == "steps":
                sampling.append(s)
                continue
            m = float(s) / FINE
            if not (m >= 1 and abs(m - round(m)) < 1e-9):
                raise ParameterError(f"a 2-norm sampling interval must be a multiple of {FINE:g} s, got {s!r}")
            sampling.append(round(m) * FINE)
        if not sampling:
            raise ParameterError("readings grid sampling is empty")
        object.__setattr__(self, "sampling", tuple(sampling))
        for key in self.cases:
            paper.case(key)
        object.__setattr__(self, "cases", tuple(self.cases))


DEFAULT_GRID = Grid()


@dataclass(frozen=True)
class Run:
    """One simulation: a case, a law variant and the readings that change the run.

    ``law`` is a `CT_LAWS` name or ``"robust-pid"``; ``k`` is None for the laws without
    Eq. 7; ``td`` is ``"every case"`` wherever the reading does not change the run (Cases 2, 3).
    """

    case: str
    law: str
    k: str | None
    td: str
    start: str
    integrator: str

    @property
    def label(self) -> str:
        k = f" k={self.k}" if self.k else ""
        return f"{self.case} {self.law}{k} Td {self.td}, {self.start}, {self.integrator}"


def _td_for(case: str, td: str) -> str:
    return td if paper.case(case).table == 1 else "every case"


#: Euler's converged step per run [s]: the tables change < 1 % against a 5x finer step
#: (tests/studies/test_readings.py; a distance then moves by < 0.01): 1 ms for the classical
#: computed torque, 0.5 ms for the robust PID at k = 1/gamma, and the default study's 0.2 ms for
#: the robust PID at k = 1/gamma^2 (the default study's reading then gives its Tables exactly), for
#: the H-infinity law (Eq. 5 + 7; with friction that sticks, its error converges at first order in
#: the step: 2.9 % off at 1 ms, 0.5 % at 0.2 ms) and for Eq. 5 (its error grows without bound and is
#: step-sensitive late in the run).
def euler_dt(run: Run) -> float:
    """The Euler step [s] of a run (the rule above)."""
    if run.law in ("eq5", "hinf") or (run.law == "robust-pid" and run.k == "1/gamma^2"):
        return paper.DT
    return 5e-4 if run.law == "robust-pid" else 1e-3


def EULER_DT(run: Run) -> float:  # noqa: N802 - the old spelling
    """Deprecated spelling of `euler_dt` (a function, not a constant), kept for one release."""
    import warnings

    warnings.warn("EULER_DT is deprecated: use euler_dt", DeprecationWarning, stacklevel=2)
    return euler_dt(run)


def _gamma(k: str) -> float:
    """The gamma that gives Eq. 8's k = 1/gamma^2 the value of the reading."""
    return GAMMA if k == "1/gamma^2" else math.sqrt(GAMMA)


def identity_model(nv: int = 2) -> Robot:
    """A nominal model with M^ = I, no V^, no G^ [kg m^2]: ``nv`` orthogonal prismatic joints moving
    one unit mass, no gravity (the crudest model of the classical computed torque)."""
    if nv not in (1, 2, 3):
        raise ParameterError(f"identity_model supports 1-3 joints, got {nv}")
    model = pin.Model()
    joints = (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ)
    parent = 0
    for j in range(nv):
        parent = model.addJoint(parent, joints[j](), pin.SE3.Identity(), f"axis{j + 1}")
        mass = 1.0 if j == nv - 1 else 0.0
        model.appendBodyToJoint(parent, pin.Inertia(mass, np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity())
    model.gravity.linear = np.zeros(3)
    return Robot(model, Description("identity (M^ = I, no V^, no G^)", "identity", ""))


def scenario(run: Run, duration: float):
    """The Scenario of one run (Euler settings; the adaptive solver takes the same one)."""
    dt = euler_dt(run)
    if run.law == "robust-pid":
        base = "robust-pid"
    else:
        base = {"eq5": "paper-eq5", "hinf": "nonlinear-hinf"}.get(run.law, "computed-torque")
    s = paper.scenario(run.case, base, duration=duration, dt=dt, log_interval=FINE)
    robot = s.controller.nominal if hasattr(s.controller, "nominal") else None
    if run.law == "classical-crude":
        controller = make_controller("computed-torque", nominal=identity_model(2), kp=KP, kv=KV)
    elif run.law in ("hinf", "robust-pid"):
        controller = make_controller(base, nominal=robot, kp=KP, kv=KV, gamma=_gamma(run.k))
    else:
        controller = s.controller
    changes: dict = {"controller": controller, "label": run.label}
    if run.td == "where named" and paper.case(run.case).table == 1:
        changes["disturbance"] = NoDisturbance()
    if run.start == "at rest":
        changes["q0"], changes["v0"] = np.zeros(2), np.zeros(2)
    if run.integrator != "euler" and s.friction.name == "static":
        changes["friction"] = dataclasses.replace(s.friction, smoothing=ADAPTIVE_COULOMB_SMOOTHING)
    return dataclasses.replace(s, **changes)


def runs_of(grid: Grid) -> list[Run]:
    """Every distinct simulation the grid needs (cases with published rows only)."""
    out: list[Run] = []
    seen = set()
    for case in grid.cases:
        laws = []
        if (case, "paper-eq5") in PUBLISHED:
            for law in grid.ct_laws:
                laws += [(law, k) for k in grid.k] if law == "hinf" else [(law, None)]
        if (case, "robust-pid") in PUBLISHED:
            laws += [("robust-pid", k) for k in grid.k]
        for (law, k), td, start, integ in itertools.product(laws, grid.td, grid.starts, grid.integrators):
            run = Run(case, law, k, _td_for(case, td), start, integ)
            if run not in seen:
                seen.add(run)
                out.append(run)
    return out


@dataclass
class RunOutput:
    """What one run leaves: its errors on the 1 ms grid and at the solver's steps.

    Attributes:
        error: e = q_ref - q [rad] every `FINE` s from t = 0, shape (N, 2) (None if it failed).
        step_t, step_error: the adaptive solver's step times [s] and errors [rad] (None for Euler).
        status: ``ok`` or the failure (``diverged``, ``unstable``, ``error``) with ``message``.
        seconds, cpu_seconds: wall and CPU time of the run [s]; steps: physics or solver steps.
    """

    run: Run
    status: str
    message: str = ""
    error: np.ndarray | None = None
    step_t: np.ndarray | None = None
    step_error: np.ndarray | None = None
    seconds: float = 0.0
    steps: int = 0
    cpu_seconds: float = 0.0


def _cost(run: Run) -> float:
    """Relative wall time (measured on the paper arm, 30 s): longest first balances the workers."""
    stiff = run.k == "1/gamma^2"
    if run.integrator == "euler":
        base = {"eq5": 3.0, "hinf": 2.4 if stiff else 0.6, "classical-exact": 0.6}.get(run.law, 0.9 if stiff else 0.2)
    else:
        base = 2.5 if stiff else 0.6
        if run.integrator == "rk45-tight":
            base *= 1.5
    return base


def _run_one(item: tuple[Run, float]) -> list[RunOutput]:
    """Run one simulation (picklable: runs on workers); a failure is recorded, never raised."""
    cpu = time.process_time()
    outputs = _simulate_one(item)
    for o in outputs:
        o.cpu_seconds = time.process_time() - cpu
    return outputs


def _simulate_one(item: tuple[Run, float]) -> list[RunOutput]:
    from pidrobust.batch.outcome import RunOutcome
    from pidrobust.sim.adaptive import simulate_adaptive

    run, duration = item
    start = time.perf_counter()
    try:
        s = scenario(run, duration)
        if run.integrator == "euler":
            outcome = run_batched([s], lambda x: x)[0]
            if isinstance(outcome, PidRobustError):
                failed = RunOutcome.classify(outcome)
                return [RunOutput(run, failed.status, failed.message, seconds=time.perf_counter() - start)]
            return [
                RunOutput(
                    run,
                    "ok",
                    error=outcome.error.copy(),
                    seconds=time.perf_counter() - start,
                    steps=round(duration / s.dt),
                )
            ]
        rtol, atol = TOLERANCES[run.integrator]
        a = simulate_adaptive(s, rtol=rtol, atol=atol, sample_interval=FINE)
        return [
            RunOutput(
                run,
                "ok",
                error=a.result.error.copy(),
                step_t=a.step_t,
                step_error=a.step_error,
                seconds=time.perf_counter() - start,
                steps=len(a.step_t) - 1,
            )
        ]
    except PidRobustError as exc:
        failed = RunOutcome.classify(exc)
        return [RunOutput(run, failed.status, failed.message, seconds=time.perf_counter() - start)]


def _metrics(out: RunOutput, horizon: float, sampling) -> tuple[np.ndarray, np.ndarray] | None:
    """(max |e|, 2-norm) per joint over the samples of ``sampling`` in [0, horizon), or None."""
    if out.status != "ok":
        return None
    if sampling == "steps":
        if out.step_t is None:
            return None
        e = out.step_error[out.step_t < horizon - 1e-9]
    else:
        m = round(sampling / FINE)
        n = int(math.ceil(horizon / FINE - 1e-9))
        e = out.error[:n:m]
    if len(e) == 0 or not np.all(np.isfinite(e)):
        return None
    return np.abs(e).max(axis=0), np.sqrt((e**2).sum(axis=0))


def _log_ratios(
    outputs: dict, runs: list[tuple[str, Run]], horizon: float, sampling, swapped: bool = False
) -> list[float] | None:
    """log(ours / published) for every published entry of the (case, run) pairs (our joints in
    reverse order when ``swapped``); None if a run is missing or failed."""
    logs: list[float] = []
    for table_key, run in runs:
        m = _metrics(outputs[run], horizon, sampling)
        if m is None:
            return None
        published = PUBLISHED[table_key]
        ours_pair = (m[0][::-1], m[1][::-1]) if swapped else (m[0], m[1])
        for ours, theirs in zip(ours_pair, published, strict=True):
            logs += [math.log(max(float(o), 1e-300) / p) for o, p in zip(ours, theirs, strict=True)]
    return logs


@dataclass
class Readings:
    """The study's outcome: one row per reading and law, ranked.

    Attributes:
        rows: dicts with the settings (``law``, ``ct_law``, ``k``, ``td``, ``horizon_s``, ``start``,
            ``integrator``, ``sampling``), ``distance``, ``entries`` and ``rank`` (within the law),
            sorted by law then distance; a reading whose run failed has ``distance`` inf.
        outputs: Run -> RunOutput; grid; seconds: wall time [s]; jobs: worker processes.
    """

    rows: list[dict]
    outputs: dict
    grid: Grid
    seconds: float = 0.0
    jobs: int = 1
    failures: list[str] = field(default_factory=list)

    def best(self, law: str, n: int = 5) -> list[dict]:
        """The n closest readings for ``law`` (``"computed torque law"``, ``"robust PID"``, ``"overall"``)."""
        return [r for r in self.rows if r["law"] == law][:n]

    def default_reading(self, law: str) -> dict | None:
        """The row of the default study's reading (Eq. 5, k = 1/gamma^2, Td everywhere, 20 s, on the
        reference, Euler, 10 ms), or the closest the grid holds; None if the law has no rows."""
        rows = [r for r in self.rows if r["law"] == law]
        want = {
            "ct_law": "eq5" if law != "robust PID" else "",
            "k": "1/gamma^2",
            "td": "every case",
            "horizon_s": paper.DURATION,
            "start": "on reference",
            "integrator": "euler",
            "sampling": paper.LOG_INTERVAL,
            "joints": "as printed",
        }
        if law == "computed torque law":
            want["k"] = ""

        def score(r):
            return sum(r[k] != v for k, v in want.items())

        return min(rows, key=score) if rows else None

    def entries(self, row: dict) -> list[dict]:
        """The published entries of a reading beside ours: case, quantity (``max|e|`` / ``2-norm``),
        joint (as published, 1 or 2), ours, published."""
        out = []
        for table_key, run in _pairs(self.grid, row):
            m = _metrics(self.outputs[run], row["horizon_s"], row["sampling"])
            for qi, quantity in enumerate(("max|e|", "2-norm")):
                for j in range(2):
                    ours = None if m is None else float(m[qi][1 - j if row["joints"] == "swapped" else j])
                    out.append(
                        {
                            "case": table_key[0],
                            "law": table_key[1],
                            "quantity": quantity,
                            "joint": j + 1,
                            "ours": ours,
                            "published": PUBLISHED[table_key][qi][j],
                        }
                    )
        return out

    def best_by_setting(self, law: str, setting: str) -> dict:
        """value -> the best row for ``law`` with that value of ``setting``."""
        out: dict = {}
        for r in self.rows:
            if r["law"] == law and r[setting] not in out:
                out[r[setting]] = r
        return out

    # ------------------------------------------------------------------ output
    COLUMNS = (
        "law",
        "rank",
        "distance",
        "entries",
        "ct_law",
        "k",
        "td",
        "horizon_s",
        "start",
        "integrator",
        "sampling",
        "joints",
    )

    def to_csv(self, path: str | os.PathLike) -> Path:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.COLUMNS)
        for r in self.rows:
            w.writerow([f"{r[c]:.12g}" if isinstance(r[c], float) else r[c] for c in self.COLUMNS])
        Path(path).write_text(buf.getvalue(), encoding="utf-8")
        return Path(path)

    def to_json(self, path: str | os.PathLike) -> Path:
        data = {
            "settings": self.settings(),
            "rows": [
                {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in r.items()} for r in self.rows
            ],
            "runs": [
                {
                    **dataclasses.asdict(o.run),
                    "status": o.status,
                    "message": o.message,
                    "seconds": round(o.seconds, 3),
                    "cpu_seconds": round(o.cpu_seconds, 3),
                    "steps": o.steps,
                }
                for o in self.outputs.values()
            ],
        }
        Path(path).write_text(json.dumps(data, indent=1), encoding="utf-8")
        return Path(path)

    def settings(self) -> dict:
        g = self.grid
        return {
            "ct_laws": list(g.ct_laws),
            "k": list(g.k),
            "td": list(g.td),
            "horizons_s": list(g.horizons),
            "starts": list(g.starts),
            "integrators": list(g.integrators),
            "tolerances": {k: list(v) for k, v in TOLERANCES.items()},
            "sampling": list(g.sampling),
            "cases": list(g.cases),
            "joints": list(g.joints),
            "euler_dt_s": {"eq5, robust PID k = 1/gamma^2": paper.DT, "hinf k = 1/gamma^2": 5e-4, "others": 1e-3},
            "adaptive_coulomb_smoothing_rad_s": ADAPTIVE_COULOMB_SMOOTHING,
            "runs": len(self.outputs),
            "seconds": round(self.seconds, 2),
            "cpu_seconds": round(sum(o.cpu_seconds for o in self.outputs.values()), 2),
            "jobs": self.jobs,
        }

    def figure(self, n: int = 12):
        """Distance per reading: the ``n`` best of each law as bars, the default study's reading in red."""
        from pidrobust.viz.plots import _figure

        laws = [law for law in (*TABLE_LAWS, OVERALL) if any(r["law"] == law for r in self.rows)]
        fig, axes = _figure(len(laws), 1, size=(9.0, 3.4))
        for ax, law in zip(axes[:, 0], laws, strict=True):
            rows = self.best(law, n)
            default = self.default_reading(law)
            if default is not None and default not in rows:
                rows = [*rows, default]
            y = np.arange(len(rows))[::-1]
            d = [r["distance"] if math.isfinite(r["distance"]) else np.nan for r in rows]
            colors = ["tab:red" if r is default else "tab:blue" for r in rows]
            ax.barh(y, d, color=colors)
            ax.set_yticks(y, [_short(r) for r in rows], fontsize=6)
            ax.set_xlabel("distance = rms log(ours / published)")
            ax.set_title(f"{law}: {n} closest readings (red: the default study's)", fontsize=9)
        return fig

    def figure_by_setting(self):
        """The best distance for each value of each reading, one panel per law: which readings matter."""
        from pidrobust.viz.plots import _figure

        laws = [law for law in (*TABLE_LAWS, OVERALL) if any(r["law"] == law for r in self.rows)]
        fig, axes = _figure(1, len(laws), size=(11.0, 4.6))
        for ax, law in zip(axes[0], laws, strict=True):
            labels, values = [], []
            for setting in SETTINGS:
                best = self.best_by_setting(law, setting)
                if len(best) < 2:
                    continue
                for value, row in best.items():
                    shown = _sampling(value) if setting == "sampling" else (value if value != "" else "-")
                    labels.append(f"{setting} = {shown}")
                    values.append(row["distance"] if math.isfinite(row["distance"]) else np.nan)
            y = np.arange(len(values))[::-1]
            ax.plot(values, y, "o", color="tab:blue")
            ax.set_yticks(y, labels, fontsize=6)
            ax.grid(axis="x", alpha=0.4)
            ax.set_xlabel("best distance with this value")
            ax.set_title(law, fontsize=9)
        return fig

    def section_markdown(self, n: int = 5) -> str:
        """The report section "Which reading fits the paper's tables" (Markdown)."""
        g = self.grid
        lines = [
            "## Which reading fits the paper's tables",
            "",
            f"{len(self.outputs)} runs ({', '.join(g.integrators)}; horizons {', '.join(f'{h:g}' for h in g.horizons)} s "
            f"taken from the longest run) in {self.seconds:.1f} s with {self.jobs} worker(s) "
            f"({sum(o.cpu_seconds for o in self.outputs.values()):.0f} s of CPU time); "
            f"{sum(1 for r in self.rows)} rows in readings.csv. "
            "Distance = rms of log(ours / published) over the published entries (max |e| and 2-norm per joint): "
            "a distance d is a typical factor exp(d) between our entry and the paper's.",
            "",
        ]
        if self.failures:
            lines += [f"Runs that failed (their readings rank last): {'; '.join(self.failures[:8])}", ""]
        lines += self._closest_markdown(n) + self._entries_markdown() + self._by_setting_markdown()
        lines.append("")
        return "\n".join(lines)

    def _closest_markdown(self, n: int) -> list[str]:
        """The tables of the ``n`` closest readings of each law (Markdown lines)."""
        lines: list[str] = []
        for law in (*TABLE_LAWS, OVERALL):
            best = self.best(law, n)
            if not best:
                continue
            lines += [f"### {law}: the {len(best)} closest readings", ""]
            lines += [
                "| rank | distance | factor | ct_law | k | Td | horizon [s] | start | integrator | 2-norm sampling | joints |",
                "|---|---|---|---|---|---|---|---|---|---|---|",
            ]
            rows = list(best)
            default = self.default_reading(law)
            if default is not None and default not in rows:
                rows.append(default)
            for r in rows:
                mark = " (default study)" if r is default else ""
                lines.append(
                    f"| {r['rank']}{mark} | {_fmt(r['distance'])} | {_factor(r['distance'])} | {r['ct_law'] or '-'} | "
                    f"{r['k'] or '-'} | {r['td']} | {r['horizon_s']:g} | {r['start']} | {r['integrator']} | "
                    f"{_sampling(r['sampling'])} | {r['joints']} |"
                )
            lines.append("")
        return lines

    def _entries_markdown(self) -> list[str]:
        """The closest reading's entries of each law, ours (published) (Markdown lines)."""
        lines: list[str] = []
        for law in (*TABLE_LAWS, OVERALL):
            best = self.best(law, 1)
            if not best:
                continue
            lines += [
                f"### {law}: the closest reading's entries, ours (published)",
                "",
                "| case | published row | max abs e1 | max abs e2 | 2-norm e1 | 2-norm e2 |",
                "|---|---|---|---|---|---|",
            ]
            cells: dict = {}
            for e in self.entries(best[0]):
                ours = "-" if e["ours"] is None else f"{e['ours']:.4g}"
                cells.setdefault((e["case"], e["law"]), []).append(f"{ours} ({e['published']:.4g})")
            lines += [f"| {c} | {law_name} | " + " | ".join(v) + " |" for (c, law_name), v in cells.items()]
            lines.append("")
        return lines

    def _by_setting_markdown(self) -> list[str]:
        """The best distance for each value of each reading setting (Markdown lines)."""
        lines = ["### Best distance for each value of each reading", ""]
        for law in (*TABLE_LAWS, OVERALL):
            if not any(r["law"] == law for r in self.rows):
                continue
            parts = []
            for setting in SETTINGS:
                values = self.best_by_setting(law, setting)
                if len(values) < 2:
                    continue
                parts.append(
                    f"{setting}: "
                    + ", ".join(
                        f"{_sampling(v) if setting == 'sampling' else (v if v != '' else '-')} {_fmt(r['distance'])}"
                        for v, r in values.items()
                    )
                )
            lines.append(f"- **{law}**: " + "; ".join(parts))
        return lines

    def explanations(self) -> list[str]:
        """The report's "Where and why our numbers differ": each names its reading and distance."""
        notes = []
        for law in TABLE_LAWS:
            best = self.best(law, 1)
            default = self.default_reading(law)
            if not best or default is None:
                continue
            b = best[0]
            notes.append(
                f"{law}: the paper's rows are closest to the reading {describe_reading(b)} (distance {_fmt(b['distance'])}, "
                f"entries typically off by x{_factor(b['distance'])}); the default study's reading {describe_reading(default)} "
                f"is at distance {_fmt(default['distance'])} (x{_factor(default['distance'])})."
            )
            for setting, text in (
                ("integrator", "integration"),
                ("sampling", "2-norm sampling"),
                ("horizon_s", "horizon"),
                ("k", "k of Eq. 7/8"),
                ("ct_law", "computed-torque law"),
                ("td", "Td"),
                ("start", "initial state"),
                ("joints", "joint columns"),
            ):
                values = self.best_by_setting(law, setting)
                if len(values) < 2 or (setting == "k" and "" in values):  # k: only the hinf rows carry it
                    continue
                spread = max(r["distance"] for r in values.values()) - min(r["distance"] for r in values.values())
                listing = ", ".join(
                    f"{_sampling(v) if setting == 'sampling' else (v or '-')}: {_fmt(r['distance'])}"
                    for v, r in values.items()
                )
                verdict = "barely matters" if spread < 0.05 else "matters"
                notes.append(f"{law}, {text} ({verdict}): best distance per value: {listing}.")
        o = self.best(OVERALL, 1)
        if o:
            notes.append(
                f"Both laws at once: the closest single reading is {describe_reading(o[0])} (distance {_fmt(o[0]['distance'])})."
            )
        return notes

    def write(self, out: str | os.PathLike) -> dict[str, Path]:
        """readings.csv, readings.json, readings.png, readings_by_setting.png and readings.md into ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "csv": self.to_csv(out / "readings.csv"),
            "json": self.to_json(out / "readings.json"),
            "md": out / "readings.md",
            "png": out / "readings.png",
            "png_by_setting": out / "readings_by_setting.png",
        }
        paths["md"].write_text(
            self.section_markdown()
            + "\n![distance per reading](readings.png)\n\n![best distance per value of each reading](readings_by_setting.png)\n",
            encoding="utf-8",
        )
        self.figure().savefig(paths["png"], dpi=110)
        self.figure_by_setting().savefig(paths["png_by_setting"], dpi=110)
        return paths


def _fmt(value) -> str:
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.4g}"
    return str(value)


def _factor(d: float) -> str:
    return "inf" if not math.isfinite(d) else f"{math.exp(d):.3g}"


def _sampling(s) -> str:
    return "solver steps" if s == "steps" else f"{s * 1e3:g} ms"


def describe_reading(r: dict) -> str:
    """A reading's settings in one parenthesis, e.g. "(eq5, Td every case, 20 s, ...)"."""
    parts = []
    if r["ct_law"]:
        parts.append(r["ct_law"])
    if r["k"]:
        parts.append(f"k = {r['k']}")
    parts += [
        f"Td {r['td']}",
        f"{r['horizon_s']:g} s",
        r["start"],
        r["integrator"],
        f"2-norm every {_sampling(r['sampling'])}",
    ]
    if r["joints"] != "as printed":
        parts.append("joint columns swapped")
    return "(" + ", ".join(parts) + ")"


def _short(r: dict) -> str:
    parts = [p for p in (r["ct_law"], f"k={r['k']}" if r["k"] else "") if p]
    return ", ".join(
        [
            *parts,
            "Td all" if r["td"] == "every case" else "Td named",
            f"{r['horizon_s']:g}s",
            r["start"],
            r["integrator"],
            _sampling(r["sampling"]),
            *(["swapped"] if r["joints"] != "as printed" else []),
        ]
    )


def _pairs(grid: Grid, row: dict) -> list[tuple[tuple[str, str], Run]]:
    """The (published row key, Run) pairs a reading's distance is taken over."""
    pairs = []
    if row["law"] in ("robust PID", OVERALL):
        pairs += [
            ((c, "robust-pid"), Run(c, "robust-pid", row["k"], _td_for(c, row["td"]), row["start"], row["integrator"]))
            for c in grid.cases
            if (c, "robust-pid") in PUBLISHED
        ]
    if row["law"] in ("computed torque law", OVERALL):
        k = (row["k"] or None) if row["ct_law"] == "hinf" else None
        pairs += [
            ((c, "paper-eq5"), Run(c, row["ct_law"], k, _td_for(c, row["td"]), row["start"], row["integrator"]))
            for c in grid.cases
            if (c, "paper-eq5") in PUBLISHED
        ]
    return pairs


def _rank(grid: Grid, outputs: dict) -> list[dict]:
    """Every reading's distance per law, sorted by law then distance (rank 1 = closest)."""
    rows: list[dict] = []
    ct_cases = [c for c in grid.cases if (c, "paper-eq5") in PUBLISHED]
    pid_cases = [c for c in grid.cases if (c, "robust-pid") in PUBLISHED]

    def run_of(case, law, k, td, start, integ):
        return Run(case, law, k, _td_for(case, td), start, integ)

    def samplings(integ):
        return [s for s in grid.sampling if s != "steps" or integ != "euler"]

    def add(law, ct_law, k, td, horizon, start, integ, sampling, pairs):
        for joints in grid.joints:
            add_one(law, ct_law, k, td, horizon, start, integ, sampling, pairs, joints)

    def add_one(law, ct_law, k, td, horizon, start, integ, sampling, pairs, joints):
        logs = _log_ratios(outputs, pairs, horizon, sampling, joints == "swapped") if pairs else None
        distance = math.inf if not logs else math.sqrt(sum(x * x for x in logs) / len(logs))
        rows.append(
            {
                "joints": joints,
                "law": law,
                "ct_law": ct_law,
                "k": k,
                "td": td,
                "horizon_s": horizon,
                "start": start,
                "integrator": integ,
                "sampling": sampling,
                "distance": distance,
                "entries": len(logs) if logs else 0,
            }
        )

    for td, horizon, start, integ in itertools.product(grid.td, grid.horizons, grid.starts, grid.integrators):
        for sampling in samplings(integ):
            for ct_law in grid.ct_laws:
                for k in grid.k if ct_law == "hinf" else [""]:
                    pairs = [((c, "paper-eq5"), run_of(c, ct_law, k or None, td, start, integ)) for c in ct_cases]
                    add("computed torque law", ct_law, k, td, horizon, start, integ, sampling, pairs)
            for k in grid.k:
                pairs = [((c, "robust-pid"), run_of(c, "robust-pid", k, td, start, integ)) for c in pid_cases]
                add("robust PID", "", k, td, horizon, start, integ, sampling, pairs)
                if ct_cases and pid_cases:
                    for ct_law in grid.ct_laws:
                        both = pairs + [
                            ((c, "paper-eq5"), run_of(c, ct_law, k if ct_law == "hinf" else None, td, start, integ))
                            for c in ct_cases
                        ]
                        add(OVERALL, ct_law, k, td, horizon, start, integ, sampling, both)
    order = {law: i for i, law in enumerate((*TABLE_LAWS, OVERALL))}
    rows.sort(key=lambda r: (order[r["law"]], r["distance"]))
    rank: dict = {}
    for r in rows:
        rank[r["law"]] = rank.get(r["law"], 0) + 1
        r["rank"] = rank[r["law"]]
    return rows


def run_readings(
    grid: Grid = DEFAULT_GRID,
    *,
    jobs: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> Readings:
    """Run every simulation of ``grid`` and rank the readings (see the module notes).

    Args:
        grid: the readings to combine (`Grid`; the default is the full study, about 270
            runs of 30 s).
        jobs: worker processes (default: one per core; 1 = in this process).
        progress: called as progress(done, total, label) after each run.
    """
    from pidrobust.batch.runner import make_executor

    runs, jobs = check_readings(grid, jobs)
    duration = max(grid.horizons)
    # validate before any long run: each law variant's first scenario builds and passes the stability check
    from pidrobust.sim.simulate import check_stability

    checked = set()
    for run in runs:
        if (run.law, run.k) not in checked:
            s = scenario(run, duration)
            check_stability(s, s.dt)
            checked.add((run.law, run.k))
    ordered = sorted(runs, key=_cost, reverse=True)
    outputs: dict = {}
    start = time.perf_counter()

    def record(batch: list[RunOutput]) -> None:
        for o in batch:
            outputs[o.run] = o
            if progress:
                progress(len(outputs), len(runs), o.run.label)

    executor = make_executor(jobs)
    try:
        run_chunks(_run_one, [(r, duration) for r in ordered], executor, record)
    finally:
        if executor is not None:
            executor.shutdown()
    outputs = {r: outputs[r] for r in runs}
    failures = [f"{o.run.label}: {o.status}: {o.message}" for o in outputs.values() if o.status != "ok"]
    return Readings(_rank(grid, outputs), outputs, grid, time.perf_counter() - start, jobs, failures)


def check_readings(grid: Grid, jobs: int | None = None) -> tuple[list[Run], int]:
    """The runs of ``grid`` and the worker count (at most one per run), checked before any run:
    refuses a study that cannot finish or fit in memory, i.e. each run's physics steps
    (`MAX_STEPS`), all runs' steps together, and the 1 ms samples
    [bytes] that the runs in progress (one per worker) hold at once.

    Raises:
        ParameterError: no published entry for the cases, or too much work / memory.
    """
    from pidrobust._checks import MAX_TOTAL_STEPS, memory, run_steps, work_size

    runs = runs_of(grid)
    if not runs:
        raise ParameterError(f"no published table entry for the cases {list(grid.cases)}")
    jobs = min(os.cpu_count() or 1, len(runs)) if jobs is None else max(1, min(int(jobs), len(runs)))
    duration = max(grid.horizons)
    hint = "give shorter --horizons"
    total = sum(run_steps(duration, euler_dt(run), f"a readings run ({run.label})", hint) for run in runs)
    work_size(total, MAX_TOTAL_STEPS, "the readings' physics steps in all", hint)
    samples = duration / FINE + 1  # the log and the error, every 1 ms, of each joint (2) and channel (8)
    memory(samples * 2 * (1 + 8 * 2) * 8 * jobs, f"{jobs} readings run(s) of {duration:g} s at once", hint)
    return runs, jobs


def parse_horizons(text: str | Sequence[float]) -> tuple[float, ...]:
    """Horizons [s] from ``"10,20,30"`` or a sequence; each must be a number > 0."""
    items = text.split(",") if isinstance(text, str) else list(text)
    out = []
    for item in items:
        try:
            value = float(item)
        except (TypeError, ValueError):
            raise ParameterError(f"a horizon must be a number of seconds, got {item!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise ParameterError(f"a horizon must be > 0 [s], got {item!r}")
        out.append(value)
    if not out:
        raise ParameterError("give at least one horizon [s]")
    return tuple(out)
