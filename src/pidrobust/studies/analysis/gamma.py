"""Tuning gamma: tracking error and torque need against gamma (the choice is in `.selection`).

The sweep simulates one scenario per gamma (same plant, reference, friction, disturbance, sensor
model, physics step and control period for every gamma) and records per joint the max |e|
[rad], the paper's "2 norm" [rad], the L2 norm [rad s^0.5], and the peak and RMS torque [N m],
against the arm's effort limits.

Why a sensor model by default: with perfect measurements the torque a tracking controller needs
is the inverse dynamics plus the disturbance whatever gamma is (measured: the peak torque on the
paper arm changes by about 1 % from gamma = 0.005 to 0.5). What grows as gamma shrinks is the gain
k = 1/gamma^2 applied to measurement noise. The default `DEFAULT_SENSOR` is a 16-bit-per-
turn encoder (quantization 2 pi / 2^16 rad) and velocity noise of standard deviation 0.01 rad/s;
pass ``measurement=None`` for ideal sensors.

All gammas share one physics step, stable for the smallest gamma (``stable_step``): the noise is
then sampled at the same rate for every gamma and the torque curves compare like with like.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pidrobust._checks import run_steps, scalar
from pidrobust.batch.runner import RunRecord, run_scenarios
from pidrobust.dynamics.stability import stability_limit
from pidrobust.exceptions import ParameterError
from pidrobust.model.robot import Robot
from pidrobust.plant.measurement import Measurement
from pidrobust.studies import paper
from pidrobust.studies.analysis import _common

#: The sensor model of the sweep: 16-bit encoder, 0.01 rad/s velocity noise, seed 0.
DEFAULT_SENSOR = Measurement(q_resolution=2 * math.pi / 2**16, v_noise=0.01, seed=0)
#: The default gammas: log-spaced from 0.01 to 0.3 (the paper's 0.0275 lies inside).
DEFAULT_GAMMAS = tuple(float(g) for g in np.geomspace(0.01, 0.3, 8))
#: Error metrics a target may use (TrackingMetrics fields).
ERROR_METRICS = ("max_abs_error", "norm2", "l2")


@dataclass(frozen=True)
class GammaPoint:
    """One gamma of the sweep.

    Attributes:
        gamma: the value; status: ``ok | diverged | unstable | error`` (see the runner).
        max_abs_error, norm2, l2: per-joint tracking error metrics [rad], [rad], [rad s^0.5], (nv,).
        peak_torque, rms_torque: per-joint torque [N m], (nv,).
        predicted_period_s: the lambda-rule stability limit of the control period [s].
        message: why the run failed ("" when ok).
    """

    gamma: float
    status: str
    max_abs_error: np.ndarray
    norm2: np.ndarray
    l2: np.ndarray
    peak_torque: np.ndarray
    rms_torque: np.ndarray
    predicted_period_s: float
    message: str = ""

    def error(self, metric: str = "max_abs_error") -> float:
        """The worst joint's value of an error metric (nan when the run failed)."""
        return float(np.max(getattr(self, metric)))

    def row(self) -> dict:
        return _common.jsonable(
            {
                "gamma": self.gamma,
                "status": self.status,
                "max_abs_error": self.max_abs_error,
                "norm2": self.norm2,
                "l2": self.l2,
                "peak_torque": self.peak_torque,
                "rms_torque": self.rms_torque,
                "predicted_period_s": self.predicted_period_s,
                "message": self.message,
            }
        )


@dataclass(frozen=True)
class GammaSweep:
    """The sweep.

    Attributes:
        points: one per gamma, ascending.
        torque_limit: the limits the torques were compared with [N m], (nv,) (inf: none).
        effort_limit: the URDF effort limits [N m], (nv,) (inf where the URDF gives none).
        joint_names: the nv joint names; settings: what every run shared.
        sweeper: the sweep's runner (lets `select_gamma` simulate more gammas with the
            same settings); not part of the saved tables.
    """

    points: tuple[GammaPoint, ...]
    torque_limit: np.ndarray
    effort_limit: np.ndarray
    joint_names: tuple[str, ...]
    settings: dict = field(default_factory=dict)
    sweeper: object = field(default=None, repr=False, compare=False)

    @property
    def gammas(self) -> np.ndarray:
        return np.array([p.gamma for p in self.points])

    def rows(self) -> list[dict]:
        return [p.row() for p in self.points]

    def summary(self) -> dict:
        return _common.jsonable(
            {
                "joint_names": self.joint_names,
                "torque_limit": self.torque_limit,
                "settings": self.settings,
                "points": self.rows(),
            }
        )

    def figure(self, selection=None):
        from pidrobust.studies.analysis.figures import gamma_figure

        return gamma_figure(self, selection)

    def write(self, out, selection=None) -> list:
        """Write ``gamma.csv``, ``gamma.json`` (with the selection, if any) and ``gamma.png`` into ``out``."""
        out = _common.prepare_out(out)
        data = self.summary()
        if selection is not None:
            data["selection"] = selection.summary()
        return [
            _common.write_table(out / "gamma.csv", self.rows()),
            _common.write_json(out / "gamma.json", data),
            _common.write_figure(out / "gamma.png", self.figure(selection)),
        ]


@dataclass(frozen=True)
class _GammaRun:
    """Picklable factory of one sweep scenario (built where it runs)."""

    robot: object
    controller: str
    gamma: float
    kp: float | None
    kv: float | None
    m_hat: object
    case: str | None
    duration: float
    dt: float
    log_every: int
    control_period: float | None
    measurement: Measurement | None
    friction: object
    disturbance: object

    def __call__(self):
        robot = _common.resolve_robot(self.robot)
        controller = _common.build_controller(
            self.controller, robot, gamma=self.gamma, kp=self.kp, kv=self.kv, m_hat=self.m_hat
        )
        return _common.base_scenario(
            robot,
            controller,
            case=self.case,
            duration=self.duration,
            dt=self.dt,
            log_every=self.log_every,
            friction=self.friction,
            disturbance=self.disturbance,
            control_period=self.control_period,
            measurement=self.measurement,
            label=f"gamma={self.gamma:.6g}",
        )


def _limit(robot: Robot, torque_limit) -> np.ndarray:
    """Per-joint limits [N m] (inf where none), as the simulator parses them."""
    from pidrobust.plant.limits import parse_torque_limit

    limit = parse_torque_limit(
        torque_limit, robot.nv, robot.effort_limit, robot_name=robot.name, no_effort_limit_is_unlimited=True
    )
    return np.full(robot.nv, np.inf) if limit is None else limit


class _Sweeper:
    """Holds the sweep's fixed settings; simulates any list of gammas with them."""

    def __init__(
        self,
        robot,
        controller,
        *,
        kp,
        kv,
        m_hat,
        case,
        duration,
        dt,
        log_interval,
        control_period,
        measurement,
        friction,
        disturbance,
        gamma_min,
        executor,
    ):
        if controller not in _common.GAMMA_LAWS:
            raise ParameterError(f"a gamma sweep needs one of {', '.join(_common.GAMMA_LAWS)}, got {controller!r}")
        self.robot = _common.resolve_robot(robot)
        self.source = _common.robot_source(robot) if executor is not None else robot
        self.executor = executor
        self.controller = controller
        self.trajectory = _common.reference_for(self.robot)
        self.duration = scalar(duration, "duration [s]", positive=True)
        log_interval = scalar(log_interval, "log_interval [s]", positive=True)
        dt = None if dt is None else scalar(dt, "dt [s]", positive=True)
        control_period = None if control_period is None else scalar(control_period, "control_period [s]", positive=True)
        self.gains = dict(kp=kp, kv=kv, m_hat=m_hat)
        stiffest = _common.build_controller(controller, self.robot, gamma=gamma_min, **self.gains)
        limit = stability_limit(self.robot, stiffest, self.trajectory, self.duration)
        if dt is not None:
            self.dt = dt
        elif control_period is None:
            self.dt = _common.stable_step(limit, log_interval)
        else:  # gammas too stiff for this period are reported unstable, not run: dt need not suit them
            self.dt = control_period / math.ceil(control_period / 1e-4 * (1 - 1e-12))
        run_steps(self.duration, self.dt, "each gamma's run")  # dt finite and > 0, a run that can finish
        if control_period is not None:
            ratio = round(control_period / self.dt)
            if ratio < 1 or abs(ratio * self.dt - control_period) > 1e-9 * control_period:
                raise ParameterError(f"control_period {control_period:g} s must be a multiple of dt {self.dt:g} s")
        self.control_period = None if control_period is None else float(control_period)
        self.log_every = max(1, round(log_interval / self.dt))
        self.case = case if paper.is_paper_arm(self.robot) else None
        if self.case is not None:
            paper.case(self.case)  # an unknown case is refused here, not turned into rows of nan
        self.measurement, self.friction, self.disturbance = measurement, friction, disturbance
        self.period = self.control_period or self.dt

    def settings(self) -> dict:
        return {
            "robot": self.robot.name,
            "controller": self.controller,
            **{k: v for k, v in self.gains.items() if v is not None},
            "case": self.case,
            "duration_s": self.duration,
            "dt_s": self.dt,
            "control_period_s": self.period,
            "log_interval_s": self.dt * self.log_every,
            "measurement": None if self.measurement is None else vars(self.measurement),
            "friction": None if self.friction is None else self.friction.describe(),
            "disturbance": None if self.disturbance is None else self.disturbance.describe(),
        }

    def run(self, gammas, progress=None) -> list[GammaPoint]:
        nv = self.robot.nv
        nan = np.full(nv, np.nan)
        runs, points = [], {}
        for g in gammas:
            ctrl = _common.build_controller(self.controller, self.robot, gamma=float(g), **self.gains)
            predicted = stability_limit(self.robot, ctrl, self.trajectory, self.duration)
            if self.period >= predicted:
                points[float(g)] = GammaPoint(
                    float(g),
                    "unstable",
                    nan,
                    nan,
                    nan,
                    nan,
                    nan,
                    predicted,
                    f"control period {self.period:g} s >= the stable limit {predicted:g} s",
                )
                continue
            runs.append(
                (
                    float(g),
                    predicted,
                    _GammaRun(
                        self.source,
                        self.controller,
                        float(g),
                        *(self.gains[k] for k in ("kp", "kv", "m_hat")),
                        self.case,
                        self.duration,
                        self.dt,
                        self.log_every,
                        self.control_period,
                        self.measurement,
                        self.friction,
                        self.disturbance,
                    ),
                )
            )
        records: list[RunRecord] = run_scenarios([r[2] for r in runs], self.executor, progress=progress)
        for (g, predicted, _), rec in zip(runs, records, strict=True):
            if rec.ok:
                m = rec.metrics
                points[g] = GammaPoint(g, "ok", m.max_abs_error, m.norm2, m.l2, m.peak_torque, m.rms_torque, predicted)
            else:
                points[g] = GammaPoint(g, rec.status, nan, nan, nan, nan, nan, predicted, rec.message)
        return [points[float(g)] for g in gammas]


def gamma_sweep(
    robot: str | Robot = "paper",
    gammas: Sequence[float] = DEFAULT_GAMMAS,
    *,
    controller: str = "robust-pid",
    kp: float | None = None,
    kv: float | None = None,
    m_hat=None,
    case: str | None = "case1",
    duration: float = 3.0,
    dt: float | None = None,
    log_interval: float = 0.01,
    control_period: float | None = None,
    measurement: Measurement | None = DEFAULT_SENSOR,
    friction=None,
    disturbance=None,
    torque_limit="urdf",
    executor=None,
    progress=None,
) -> GammaSweep:
    """Simulate one run per gamma and collect error and torque per joint.

    Args:
        robot: a source string or a Robot; controller: ``robust-pid`` or ``nonlinear-hinf``.
        gammas: values > 0 (sorted, duplicates dropped).
        kp, kv, m_hat: the other gains (paper's by default).
        case: paper case of the setting (paper arm only): its friction, Td, payload.
        duration: horizon [s]; dt: physics step [s] (default: the largest divisor of
            ``log_interval`` at most half the stable limit of the smallest gamma, and 1e-4 s).
        log_interval: sampling of the "2 norm" [s].
        control_period: None (the controller runs every dt) or a fixed period [s]; gammas whose
            predicted stable limit is below it are reported ``unstable`` without running.
        measurement: the sensor model (`DEFAULT_SENSOR`; None for ideal sensors).
        friction, disturbance: replace the case's (or add them on other robots).
        torque_limit: the limits the torque is compared with: ``"urdf"`` (effort limits),
            values [N m], or None. The runs themselves are not saturated.
        executor: optional ``concurrent.futures.Executor``.
        progress: ``progress(done, total)`` after each chunk of runs.
    """
    gammas = _common.check_gammas(gammas)
    sweeper = _Sweeper(
        robot,
        controller,
        kp=kp,
        kv=kv,
        m_hat=m_hat,
        case=case,
        duration=duration,
        dt=dt,
        log_interval=log_interval,
        control_period=control_period,
        measurement=measurement,
        friction=friction,
        disturbance=disturbance,
        gamma_min=float(gammas[0]),
        executor=executor,
    )
    points = sweeper.run(gammas, progress)
    return GammaSweep(
        tuple(points),
        _limit(sweeper.robot, torque_limit),
        _limit(sweeper.robot, "urdf"),
        tuple(sweeper.robot.joint_names),
        sweeper.settings(),
        sweeper,
    )
