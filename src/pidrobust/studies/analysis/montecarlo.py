"""Robustness statistics: Monte Carlo over payload, mass, friction and disturbance, per controller.

Each sample draws (seeded, independently of the controllers so every controller sees the same
plants): a point payload on the last moving link's outermost frame (the paper arm's ``tool``,
UR5's ``tool0``) with its centre of mass offset in that frame, a scale of every body's mass and
inertia, a friction model with scaled parameters, a constant torque and a piecewise-constant
random torque. The controllers' models stay nominal (the unperturbed robot). Every run is
recorded, including those that diverge or that the stability check refuses; saturation is
counted on runs that finish. Each run is a scenario spec (`sample_spec`,
`pidrobust.io.scenario_spec`) and the runs go through `pidrobust.batch.sweep.run_sweep`
(batched, optional executor).

Base values: on the paper arm its Td = [-10, 20] N m, random torque amplitude [1, 2] N m, and
friction (Fc = [5, 1] N m, sigma1 = [1, 1] N m s/rad, Dahl sigma0 = [1, 1.2]). On other arms,
fractions of the URDF effort limits: Td 3 %, random 1 %, Coulomb 1 % (viscous: the same
number in N m s/rad); LuGre and Stribeck use Fs = 1.5 Fc, vs = 0.1 rad/s, LuGre sigma0 = 1e3 N m/rad
and sigma1 = 1 N m s/rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pidrobust._checks import MAX_RUNS, MAX_TOTAL_STEPS, integer, per_joint, scalar, work_size
from pidrobust._checks import seed as check_seed
from pidrobust.batch.runner import RunRecord
from pidrobust.exceptions import ParameterError
from pidrobust.model.robot import Robot
from pidrobust.plant.limits import parse_torque_limit
from pidrobust.studies import paper
from pidrobust.studies.analysis import _common

#: Controllers compared by default.
DEFAULT_CONTROLLERS = ("robust-pid", "nonlinear-hinf", "computed-torque")
#: Friction models a sample may draw.
FRICTION_CHOICES = ("none", "static", "dahl", "lugre", "stribeck")


@dataclass(frozen=True)
class Distributions:
    """What a Monte Carlo sample draws (all uniform unless said otherwise).

    Attributes:
        payload_mass: (lo, hi) point-payload mass [kg]; payload_offset: half-width [m] of its
            centre-of-mass offset in the payload frame (each axis); payload_link: the frame (None:
            the last moving link's outermost frame).
        mass_scale: (lo, hi) factor on every body's mass and rotational inertia.
        friction_models: names drawn with equal probability (`FRICTION_CHOICES`);
            friction_scale: (lo, hi) factor on the base friction parameters.
        constant_scale: (lo, hi) factor, per joint, on the base constant torque.
        random_scale: (lo, hi) factor on the base random-torque amplitude;
        random_hold: (lo, hi) hold time [s] of the random torque, log-uniform.
    """

    payload_mass: tuple[float, float] = (0.0, 1.0)
    payload_offset: float = 0.05
    payload_link: str | None = None
    mass_scale: tuple[float, float] = (0.9, 1.1)
    friction_models: tuple[str, ...] = FRICTION_CHOICES
    friction_scale: tuple[float, float] = (0.5, 1.5)
    constant_scale: tuple[float, float] = (-1.0, 1.0)
    random_scale: tuple[float, float] = (0.0, 1.0)
    random_hold: tuple[float, float] = (0.01, 0.5)

    def __post_init__(self):
        for name in ("payload_mass", "mass_scale", "friction_scale", "constant_scale", "random_scale", "random_hold"):
            pair = per_joint(getattr(self, name), f"distribution {name}")
            if pair.shape != (2,) or not pair[0] <= pair[1]:
                raise ParameterError(f"distribution {name} must be (lo, hi) with lo <= hi, got {getattr(self, name)!r}")
        scalar(self.payload_offset, "distribution payload_offset [m]", nonnegative=True)
        if self.payload_mass[0] < 0 or self.mass_scale[0] <= 0 or self.friction_scale[0] < 0:
            raise ParameterError("payload_mass must be >= 0, mass_scale > 0 and friction_scale >= 0")
        if self.random_scale[0] < 0 or self.random_hold[0] <= 0:
            raise ParameterError("random_scale must be >= 0 and random_hold > 0 [s]")
        unknown = set(self.friction_models) - set(FRICTION_CHOICES)
        if unknown or not self.friction_models:
            raise ParameterError(
                f"friction_models must be a non-empty subset of {', '.join(FRICTION_CHOICES)}, got {self.friction_models}"
            )


@dataclass(frozen=True)
class Sample:
    """One drawn plant and disturbance (plain numbers: picklable, JSON-friendly).

    Attributes:
        index; payload_mass [kg]; payload_com [m] (3,); payload_link; mass_scale;
        friction: model name; friction_scale; td: constant torque [N m] (nv,);
        random_amplitude [N m] (nv,); random_hold [s]; random_seed.
    """

    index: int
    payload_mass: float
    payload_com: tuple[float, float, float]
    payload_link: str
    mass_scale: float
    friction: str
    friction_scale: float
    td: tuple[float, ...]
    random_amplitude: tuple[float, ...]
    random_hold: float
    random_seed: int

    def row(self) -> dict:
        return _common.jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})


def payload_frame(robot: Robot) -> str:
    """Where the sampled payload is mounted: the arm's flange (`pidrobust.model.arms.flange_frame`)."""
    from pidrobust.model.arms import flange_frame

    return flange_frame(robot)


def _bases(robot: Robot) -> dict:
    if paper.is_paper_arm(robot):
        return {
            "td": np.array(paper.TD),
            "random": np.array(paper.RANDOM_AMPLITUDE),
            "coulomb": np.array(paper.FC),
            "viscous": np.array(paper.SIGMA1),
            "sigma0": np.array(paper.SIGMA0),
        }
    effort = np.where(robot.effort_limit > 0, robot.effort_limit, 100.0)
    return {
        "td": 0.03 * effort,
        "random": 0.01 * effort,
        "coulomb": 0.01 * effort,
        "viscous": 0.01 * effort,
        "sigma0": 0.01 * effort,
    }


def draw_samples(robot: Robot, n: int, distributions: Distributions | None = None, seed: int = 0) -> list[Sample]:
    """n seeded samples (the same seed gives the same samples)."""
    d = Distributions() if distributions is None else distributions
    n = integer(n, "samples", minimum=1)
    seed = check_seed(seed)
    link = d.payload_link or payload_frame(robot)
    robot.frame_id(link)  # unknown names raise with the list of valid ones
    base = _bases(robot)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
    nv = robot.nv
    out = []
    for i in range(int(n)):
        out.append(
            Sample(
                index=i,
                payload_mass=float(rng.uniform(*d.payload_mass)),
                payload_com=tuple(float(x) for x in rng.uniform(-d.payload_offset, d.payload_offset, 3)),
                payload_link=link,
                mass_scale=float(rng.uniform(*d.mass_scale)),
                friction=str(d.friction_models[int(rng.integers(len(d.friction_models)))]),
                friction_scale=float(rng.uniform(*d.friction_scale)),
                td=tuple(float(x) for x in base["td"] * rng.uniform(*d.constant_scale, nv)),
                random_amplitude=tuple(float(x) for x in base["random"] * rng.uniform(*d.random_scale)),
                random_hold=float(math.exp(rng.uniform(*np.log(d.random_hold)))),
                random_seed=int(rng.integers(0, 2**62)),
            )
        )
    return out


def _values(x) -> str:
    """Numbers as a spec's comma-separated list (repr: read back exactly)."""
    return ",".join(repr(float(v)) for v in np.atleast_1d(x))


def sample_friction(robot: Robot, sample: Sample) -> str:
    """The friction spec of a sample (`pidrobust.io.spec_text.parse_friction`): base parameters scaled."""
    base = _bases(robot)
    c = sample.friction_scale
    fc, fv = _values(base["coulomb"] * c), _values(base["viscous"] * c)
    fs = _values(1.5 * base["coulomb"] * c)
    if sample.friction == "none" or c == 0:
        return "none"
    if sample.friction == "static":
        return f"static:viscous={fv},coulomb={fc}"
    if sample.friction == "dahl":
        return f"dahl:sigma0={_values(base['sigma0'] * c)},sigma1={fv},coulomb={fc}"
    if sample.friction == "lugre":
        return f"lugre:sigma0=1000.0,sigma1=1.0,sigma2={fv},coulomb={fc},breakaway={fs},stribeck_velocity=0.1"
    return f"stribeck:coulomb={fc},breakaway={fs},stribeck_velocity=0.1,viscous={fv}"


def sample_payload(sample: Sample) -> str | None:
    """The payload spec of a sample: ``LINK:KG@x,y,z`` (None without payload)."""
    if sample.payload_mass <= 0:
        return None
    return f"{sample.payload_link}:{sample.payload_mass!r}@{_values(sample.payload_com)}"


def sample_disturbance(sample: Sample) -> list[str]:
    """The disturbance specs of a sample: constant plus piecewise-constant random torque."""
    specs = [f"constant:{_values(sample.td)}"]
    if any(a > 0 for a in sample.random_amplitude):
        amp = _values(sample.random_amplitude)
        specs.append(f"random:amp={amp},hold={sample.random_hold!r},seed={sample.random_seed}")
    return specs


def sample_spec(robot: Robot, sample: Sample) -> dict:
    """The plant part of a sample's scenario spec: mass scale, payload, friction, disturbance."""
    return {
        "mass_scale": sample.mass_scale,
        "payload": sample_payload(sample),
        "friction": sample_friction(robot, sample),
        "disturbance": sample_disturbance(sample),
    }


@dataclass(frozen=True)
class MonteCarloStudy:
    """Every run of the study and its statistics.

    Attributes:
        samples: the drawn samples; controllers: names; records: controller -> one RunRecord per sample.
        percentiles: the percentiles reported (e.g. 5, 50, 95); torque_limit [N m] (nv,) or None.
        settings: duration, dt, seed, distributions.
    """

    samples: tuple[Sample, ...]
    controllers: tuple[str, ...]
    records: dict = field(default_factory=dict)
    percentiles: tuple[float, ...] = (5.0, 50.0, 95.0)
    torque_limit: tuple | None = None
    settings: dict = field(default_factory=dict)

    def values(self, controller: str, metric: str) -> np.ndarray:
        """A metric of the finished runs of one controller: the worst joint's value, shape (n_ok,).

        metric: ``max_abs_error`` [rad], ``l2`` [rad s^0.5] (over all joints), ``peak_torque`` /
        ``rms_torque`` [N m] (worst joint), ``saturated_fraction``.
        """
        out = []
        for rec in self.records[controller]:
            if not rec.ok:
                continue
            value = getattr(rec.metrics, metric)
            out.append(float(np.sqrt(np.sum(value**2))) if metric == "l2" else float(np.max(value)))
        return np.array(out)

    def summary_rows(self) -> list[dict]:
        """Per controller: counts, fractions and the percentiles of each metric."""
        rows = []
        for c in self.controllers:
            recs: list[RunRecord] = self.records[c]
            n = len(recs)
            ok = [r for r in recs if r.ok]
            saturated = sum(float(np.max(r.metrics.saturated_fraction)) > 0 for r in ok)
            row = {
                "controller": c,
                "runs": n,
                "finished": len(ok),
                "diverged_fraction": sum(r.status == "diverged" for r in recs) / n,
                "refused_fraction": sum(r.status in ("unstable", "error") for r in recs) / n,
                "saturated_fraction": saturated / n,
            }
            for metric in ("max_abs_error", "l2", "peak_torque", "rms_torque"):
                values = self.values(c, metric)
                for p in self.percentiles:
                    row[f"{metric}_p{p:g}"] = float(np.percentile(values, p)) if values.size else None
            rows.append(row)
        return rows

    def run_rows(self) -> list[dict]:
        """One row per run: the sample, the controller, the status and the metrics."""
        rows = []
        for c in self.controllers:
            for sample, rec in zip(self.samples, self.records[c], strict=True):
                m = rec.metrics
                rows.append(
                    {
                        **sample.row(),
                        "controller": c,
                        "status": rec.status,
                        "max_abs_error": None if m is None else m.max_abs_error,
                        "l2": None if m is None else m.l2,
                        "peak_torque": None if m is None else m.peak_torque,
                        "rms_torque": None if m is None else m.rms_torque,
                        "saturated_fraction": None if m is None else m.saturated_fraction,
                        "failed_at_s": rec.failed_at_s,
                        "message": rec.message,
                    }
                )
        return rows

    def summary(self) -> dict:
        return _common.jsonable(
            {"summary": self.summary_rows(), "settings": self.settings, "torque_limit": self.torque_limit}
        )

    def figure(self):
        from pidrobust.studies.analysis.figures import montecarlo_figure

        return montecarlo_figure(self)

    def write(self, out) -> list:
        """Write ``montecarlo_summary.csv``, ``montecarlo_runs.csv``, ``montecarlo.json`` and ``montecarlo.png``."""
        out = _common.prepare_out(out)
        return [
            _common.write_table(out / "montecarlo_summary.csv", self.summary_rows()),
            _common.write_table(out / "montecarlo_runs.csv", self.run_rows()),
            _common.write_json(out / "montecarlo.json", {**self.summary(), "runs": self.run_rows()}),
            _common.write_figure(out / "montecarlo.png", self.figure()),
        ]


def monte_carlo(
    robot: str | Robot = "paper",
    samples: int = 8,
    controllers: Sequence[str] = DEFAULT_CONTROLLERS,
    *,
    distributions: Distributions | None = None,
    gamma: float | None = None,
    kp: float | None = None,
    kv: float | None = None,
    duration: float = 2.0,
    dt: float | None = None,
    log_interval: float = 0.01,
    torque_limit="urdf",
    percentiles: Sequence[float] = (5.0, 50.0, 95.0),
    seed: int = 0,
    executor=None,
    chunk_size: int | None = None,
    progress=None,
) -> MonteCarloStudy:
    """Run every controller on the same ``samples`` drawn plants and disturbances.

    Args:
        robot: a source string (loaded as the specs load it, `pidrobust.load_robot`) or a
            Robot (a string with an executor, for robots with mimic joints).
        samples: number of draws; controllers: names (gamma laws use ``gamma``, default the paper's).
        distributions: what is drawn (`Distributions`).
        duration [s]; dt [s]: physics step = control period (default: at most half the nominal
            stability limit of the stiffest controller, and 1e-4 s); log_interval [s].
        torque_limit: applied in the runs (saturation): ``"urdf"``, values [N m] or None.
        percentiles: reported percentiles (0-100).
        seed: the draws' seed; executor: optional ``concurrent.futures.Executor``.
        chunk_size: runs per batch (None: `pidrobust.batch.sweep.auto_chunk_size`).
        progress: ``progress(done, total)`` after each batch of runs.
    """
    from pidrobust.batch.sweep import run_sweep
    from pidrobust.io.scenario_spec import spec_robot

    controllers = tuple(controllers)
    if not controllers:
        raise ParameterError("give at least one controller")
    plant = spec_robot(robot)
    pct = tuple(float(p) for p in per_joint(percentiles, "percentiles", nonnegative=True).reshape(-1))
    if not all(p <= 100 for p in pct):
        raise ParameterError(f"percentiles must lie in [0, 100], got {list(percentiles)}")
    samples = integer(samples, "samples", minimum=1)
    duration = scalar(duration, "duration [s]", positive=True)
    dt = None if dt is None else scalar(dt, "dt [s]", positive=True)
    log_interval = scalar(log_interval, "log_interval [s]", positive=True)
    seed = check_seed(seed)
    work_size(samples * len(controllers), MAX_RUNS, "the Monte Carlo runs (samples x controllers)", "use fewer samples")
    drawn = draw_samples(plant, samples, distributions, seed)
    gains_of, limit = _gains_and_limit(plant, controllers, duration, gamma=gamma, kp=kp, kv=kv)
    step = float(dt) if dt is not None else _common.stable_step(limit, log_interval)
    work_size(  # before any point is built or checked
        samples * len(controllers) * float(duration) / step,
        MAX_TOTAL_STEPS,
        f"the Monte Carlo's physics steps in all ({samples} samples x {len(controllers)} controllers, "
        f"{float(duration):g} s at dt = {step:.3g} s)",
        "use fewer samples or a shorter duration",
    )
    log_every = max(1, round(log_interval / step))
    applied = _applied_torque_limit(plant, torque_limit)
    base = {
        "robot": _common.robot_source(robot) if executor is not None else robot,
        "duration": float(duration),
        "dt": step,
        "log_every": log_every,
        "torque_limit": applied if applied is None or isinstance(applied, str) else np.asarray(applied).tolist(),
    }
    runs, points = _points(base, plant, controllers, gains_of, drawn)
    rows = run_sweep(points, executor=executor, chunk_size=chunk_size, progress=progress).rows
    n = len(drawn)
    by_controller: dict = {c: [None] * n for c in controllers}
    for (k, sample), row in zip(runs, rows, strict=True):
        by_controller[controllers[k]][sample.index] = RunRecord.from_row(row, sample.index)
    shown_limit = None
    if applied is not None:
        shown_limit = tuple(float(x) for x in parse_torque_limit(applied, plant.nv, plant.effort_limit))
    settings = {
        "robot": plant.name,
        "samples": n,
        "duration_s": float(duration),
        "dt_s": step,
        "log_interval_s": step * log_every,
        "seed": int(seed),
        "distributions": _common.jsonable(distributions or Distributions()),
        "gains": {c: dict(g) for c, g in gains_of.items()},
    }
    return MonteCarloStudy(tuple(drawn), controllers, by_controller, pct, shown_limit, settings)


def _gains_and_limit(plant: Robot, controllers: tuple[str, ...], duration: float, **given) -> tuple[dict, float]:
    """Each controller's given gains (``gamma`` for the gamma laws only, None left out) as sorted
    (name, value) pairs, and the smallest nominal stable period of them all along the reference [s]."""
    from pidrobust.dynamics.stability import stability_limit

    gains_of = {}
    limit = math.inf
    trajectory = _common.reference_for(plant)
    for c in controllers:
        gains = {"kp": given["kp"], "kv": given["kv"]}
        if c in _common.GAMMA_LAWS:
            gains["gamma"] = given["gamma"]
        gains = {k: v for k, v in gains.items() if v is not None}
        ctrl = _common.build_controller(c, plant, **gains)
        limit = min(limit, stability_limit(plant, ctrl, trajectory, duration))
        gains_of[c] = tuple(sorted(gains.items()))
    return gains_of, limit


def _applied_torque_limit(plant: Robot, torque_limit):
    """The runs' torque limit: ``"urdf"`` where every joint has a positive effort limit (else
    none), other settings as given."""
    if isinstance(torque_limit, str) and torque_limit == "urdf":
        return "urdf" if np.all(plant.effort_limit > 0) else None
    return torque_limit


def _points(base: dict, plant: Robot, controllers: tuple[str, ...], gains_of: dict, drawn: list[Sample]):
    """The sweep's runs ``(controller index, sample)`` and their scenario specs.

    One point per (controller, sample), ordered by controller and friction model so that the runs
    of a chunk share batches; the caller puts the records back in (controller, sample) order.
    """
    plants = [sample_spec(plant, sample) for sample in drawn]
    runs = sorted(
        ((k, sample) for k in range(len(controllers)) for sample in drawn),
        key=lambda run: (run[0], run[1].friction, run[1].index),
    )
    points = [
        {
            **base,
            "controller": controllers[k],
            **_common.study_gains(controllers[k], **dict(gains_of[controllers[k]])),
            **plants[sample.index],
        }
        for k, sample in runs
    ]
    return runs, points
