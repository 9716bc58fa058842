"""The attenuation check: the measured gain from disturbance torque w to the reference error s.

What the theory says (continuous time, ``s(0) = 0``). Both reference-error laws make the loop

    M(q) s' + (C(q, v) + k) s = w + delta,     k = 1/gamma^2,

with ``delta = (M - M^) qdd_r + (C - C^) qd_r + (G - G^)`` the model mismatch (zero for the
full-model ``nonlinear-hinf`` law on an exact model; for the decentralized robust PID, M^ = m_hat I,
C^ = 0, G^ = 0, so delta contains the whole inverse dynamics). With the storage ``V = s' M s / 2``
and ``M' - 2C`` skew-symmetric, ``dV/dt = s . (w + delta) - k |s|^2``, hence for every horizon

    ||s||_2 <= (1/k) ||w + delta||_2 = gamma^2 ||w + delta||_2.

So the gain the measurements should be compared with is **gamma^2 = 1/k**, not gamma: gamma is
the L2 gain from w to the *weighted* output ``z = sqrt(k) s = s / gamma``. The bound is tight at
low frequency (at DC, s = w / k exactly), so the worst case found should approach gamma^2 from below.
For the robust PID the guarantee is on ``w + delta``: the measured ||s|| / ||w + delta|| is checked,
and the increment ``s(w) - s(0)`` gives its practical gain from w (delta depends on the state,
so that increment has no guarantee, only the approximation delta(w) ~ delta(0) when k is large).
The tracking error follows from s through ``e = p s / (p^2 + kv p + kp)``, whose H-infinity norm is
1 / kv: ``||e||_2 <= gamma^2 ||w + delta||_2 / kv``.

Measurement. Each run logs every physics step and the controller runs every step (control period
= dt), so ``s = de + kv e + kp I`` with the controllers' rectangle-rule integral is exactly the
controller's own s; ``w = tau_disturbance + tau_friction``; norms are ``sqrt(sum x^2 dt)``.

Signals: seeded random ones of five families (constant, step, sinusoid, piecewise-constant,
band-limited) with log-uniform amplitudes, and a worst-case search: power iteration on the
linearized loop along the reference (giving the top singular vector of the finite-horizon
operator w -> s), and random search plus a (1+1) evolution strategy over DC + multi-sine signals
(direction, amplitude, frequencies, phases), each candidate measured with the full simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pidrobust._checks import integer, per_joint, scalar, work_size
from pidrobust._checks import seed as check_seed
from pidrobust.control.laws import ReferenceErrorLaw, RobustPID, reference_torque
from pidrobust.exceptions import ParameterError, SimulationDiverged
from pidrobust.model.robot import Robot
from pidrobust.plant.disturbance import Disturbance, NoDisturbance
from pidrobust.studies import paper
from pidrobust.studies.analysis import _common
from pidrobust.studies.analysis.linear import linearized_loop, worst_input
from pidrobust.studies.analysis.signals import FAMILIES, MultiSine, TabulatedDisturbance, random_signal

__all__ = ["FAMILIES", "AttenuationSample", "AttenuationStudy", "attenuation_study", "mismatch_torque"]


# ----------------------------------------------------------------------------- measurement
@dataclass(frozen=True)
class AttenuationSample:
    """One measured disturbance signal.

    Attributes:
        source: ``random:<family>``, ``search`` or ``power-iteration``; description: the signal.
        status: ``ok`` or ``diverged``.
        w_rms: RMS of |w| [N m]; centroid_hz: power-weighted mean frequency of w [Hz].
        gain: ||s(w) - s(0)|| / ||w|| [rad/s per N m] (the disturbance's own effect).
        raw_gain: ||s(w)|| / ||w||; e_gain: ||e(w) - e(0)|| / ||w|| [rad/(N m)].
        a_posteriori: ||s(w)|| / ||w + delta|| (the quantity the passivity bound covers).
        mismatch_ratio: ||delta|| / ||w|| (0 for an exact full-model law).
    """

    source: str
    description: dict
    status: str
    w_rms: float = math.nan
    centroid_hz: float = math.nan
    gain: float = math.nan
    raw_gain: float = math.nan
    e_gain: float = math.nan
    a_posteriori: float = math.nan
    mismatch_ratio: float = math.nan

    def row(self) -> dict:
        return _common.jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})


class _Bench:
    """One plant, controller, reference and timing; measures a disturbance against the zero-w baseline."""

    def __init__(self, robot: Robot, controller: str, gains: dict, duration: float, dt: float, friction, case):
        self.robot, self.controller_name, self.gains = robot, controller, gains
        self.duration, self.dt, self.friction, self.case = float(duration), float(dt), friction, case
        self._ctrl = self.controller()
        self.kp, self.kv, self.k = _common.reference_gains(self._ctrl)
        self.trajectory = _common.reference_for(robot)
        self.runs = 0
        base = self._simulate(NoDisturbance())
        self.s0, self.e0 = _common.reference_error(base, self.kp, self.kv), base.error

    def controller(self):
        return _common.build_controller(self.controller_name, self.robot, **self.gains)

    def _simulate(self, disturbance: Disturbance):
        from pidrobust.sim.simulate import simulate

        scenario = _common.base_scenario(
            self.robot,
            self.controller(),
            case=self.case,
            duration=self.duration,
            dt=self.dt,
            log_every=1,
            friction=self.friction,
            disturbance=disturbance,
        )
        self.runs += 1
        return simulate(scenario)

    def measure(self, disturbance: Disturbance, source: str) -> AttenuationSample:
        description = disturbance.describe()
        try:
            r = self._simulate(disturbance)
        except SimulationDiverged as exc:
            return AttenuationSample(source, {**description, "error": str(exc)}, "diverged")
        s = _common.reference_error(r, self.kp, self.kv)
        w = r.tau_disturbance + r.tau_friction
        w_norm = _common.l2(w, self.dt)
        if w_norm == 0:
            raise ParameterError(f"disturbance {description} is zero on the horizon; nothing to measure")
        delta = mismatch_torque(self.robot, self._ctrl, r)
        return AttenuationSample(
            source,
            description,
            "ok",
            w_rms=w_norm / math.sqrt(self.duration),
            centroid_hz=_centroid(w, self.dt),
            gain=_common.l2(s - self.s0, self.dt) / w_norm,
            raw_gain=_common.l2(s, self.dt) / w_norm,
            e_gain=_common.l2(r.error - self.e0, self.dt) / w_norm,
            a_posteriori=_common.l2(s, self.dt) / _common.l2(w + delta, self.dt),
            mismatch_ratio=_common.l2(delta, self.dt) / w_norm,
        )

    def signals(self, disturbance: Disturbance) -> dict:
        """Time series of one run for plotting: t [s], w [N m], s [rad/s], each decimated to <= 2000 samples."""
        r = self._simulate(disturbance)
        s = _common.reference_error(r, self.kp, self.kv)
        step = max(1, len(r.t) // 2000)
        return {
            "t": r.t[::step],
            "w": (r.tau_disturbance + r.tau_friction)[::step],
            "s": (s - self.s0)[::step],
        }


def mismatch_torque(plant: Robot, controller, result) -> np.ndarray:
    """delta = (M - M^) qdd_r + (C - C^) qd_r + (G - G^) [N m] along a result, shape (T, nv).

    Evaluated at the logged (q, v) with ``qd_r = v_ref + kv e + kp I`` and
    ``qdd_r = a_ref + kv de + kp e`` (I as in `_common.reference_error`).
    """
    kp, kv, _ = _common.reference_gains(controller)
    s = _common.reference_error(result, kp, kv)  # qd_r - v
    qdd_r = result.a_ref + kv * (result.v_ref - result.v) + kp * result.error

    model, data = plant.model, plant.model.createData()
    out = np.empty_like(s)
    nominal = None
    if isinstance(controller, ReferenceErrorLaw):
        nominal = (controller.nominal.model, controller.nominal.model.createData())
    elif not isinstance(controller, RobustPID):
        raise ParameterError(f"no model mismatch defined for controller {controller.name!r}")
    m_hat = None if nominal is not None else np.asarray(controller.m_hat)
    for i in range(s.shape[0]):
        q, v = result.q[i], result.v[i]
        out[i] = reference_torque(model, data, q, v, s[i], qdd_r[i])
        if nominal is not None:
            out[i] -= reference_torque(*nominal, q, v, s[i], qdd_r[i])
        else:
            out[i] -= m_hat * qdd_r[i]
    return out


def _centroid(w: np.ndarray, dt: float) -> float:
    spectrum = np.abs(np.fft.rfft(w, axis=0)) ** 2
    f = np.fft.rfftfreq(w.shape[0], dt)
    power = spectrum.sum(axis=1)
    return float((f * power).sum() / max(power.sum(), 1e-300))


# ----------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class AttenuationStudy:
    """Measured gains of many disturbance signals and the worst case found, against the bound.

    Attributes:
        controller: its name; gamma, k = 1/gamma^2, kp, kv: its gains (k the smallest over joints).
        bound: gamma^2 = 1/k, the passivity bound of ||s|| / ||w|| (exact for the full-model law on an
            exact model; for the robust PID it covers ||s|| / ||w + delta||).
        e_bound: gamma^2 / kv, the implied bound of ||e|| / ||w + delta||.
        samples: every measured signal; worst: the sample with the largest gain;
        worst_signals: t, w and s(w) - s(0) of the worst run (for the figure).
        linear_gain: the gain of the linearized loop found by power iteration.
        settings: duration, dt, seed, counts, and ``baseline_s_norm`` = ||s(0)|| [rad s^-0.5], the
            reference error without disturbance (the mismatch's effect; for an exact model the
            residue of the time discretization).
    """

    controller: str
    gamma: float
    k: float
    kp: float
    kv: float
    bound: float
    e_bound: float
    samples: tuple[AttenuationSample, ...]
    worst: AttenuationSample
    worst_signals: dict = field(repr=False, default_factory=dict)
    linear_gain: float = math.nan
    settings: dict = field(default_factory=dict)

    def _best(self, prefix: str) -> float:
        gains = [x.gain for x in self.samples if x.source.startswith(prefix) and x.status == "ok"]
        return max(gains) if gains else math.nan

    @property
    def measured_gain(self) -> float:
        """The largest measured ||s(w) - s(0)|| / ||w|| over every signal."""
        return self.worst.gain

    @property
    def random_gain(self) -> float:
        return self._best("random")

    @property
    def search_gain(self) -> float:
        return max(self._best("search"), self._best("power-iteration"))

    @property
    def exact_model(self) -> bool:
        """The controller's model equals the plant (delta = 0 on every run)."""
        return all(x.mismatch_ratio == 0 for x in self.samples if x.status == "ok")

    def guaranteed(self, sample: AttenuationSample) -> float:
        """The ratio the passivity bound covers for one sample.

        Exact model: ||s(w) - s(0)|| / ||w||; s(0), a residue of the time discretization of the
        sampled loop (~1e-6 rad s^-0.5 on the paper arm at dt = 1e-4 s), is not caused by w.
        Model mismatch: ||s|| / ||w + delta||.
        """
        return sample.gain if self.exact_model else sample.a_posteriori

    @property
    def holds(self) -> bool:
        """No measured sample exceeded the bound in the quantity it covers (see `guaranteed`)."""
        return all(self.guaranteed(x) <= self.bound for x in self.samples if x.status == "ok")

    def claim(self) -> str:
        """What the measurements say about the paper's "gamma is the L2 gain"."""
        ratio = self.measured_gain / self.bound
        randoms = self.random_gain
        random_text = (
            "no random signals" if math.isnan(randoms) else f"random signals {randoms / self.bound:.4f} gamma^2"
        )
        found = (
            f"worst measured ||s||/||w|| = {self.measured_gain:.4g} = {ratio:.4f} gamma^2 (gamma = {self.gamma:.4g}; "
            f"search {self.search_gain / self.bound:.4f} gamma^2, {random_text})."
        )
        weighted = (
            f"The paper's 'gamma is the L2 gain' holds for the weighted output z = s/gamma (worst ||z||/||w|| = "
            f"{self.measured_gain / self.gamma:.4g} vs gamma = {self.gamma:.4g}), not for s, whose gain is about "
            f"gamma^2, {1 / self.gamma:.3g} times smaller than gamma. The tracking error's worst ||e||/||w|| was "
            f"{self.e_gain_max / self.e_bound:.3f} of gamma^2/kv."
        )
        if self.exact_model:
            verdict = "bounds every signal and is nearly reached" if ratio <= 1 else "is EXCEEDED"
            return (
                f"{found} The passivity bound gamma^2 = 1/k = {self.bound:.4g} {verdict} (at low frequency, along "
                f"the lightest inertia direction). {weighted}"
            )
        worst_ap = max(x.a_posteriori for x in self.samples if x.status == "ok")
        return (
            f"{found} With model mismatch (the decentralized robust PID: M^ = m_hat I, no C^, no G^) the passivity "
            f"bound covers w + delta: worst ||s||/||w + delta|| = {worst_ap / self.bound:.4f} gamma^2 "
            f"({'within' if worst_ap <= self.bound else 'BEYOND'} the bound). The disturbance's own effect "
            f"s(w) - s(0) has no guarantee because delta reacts to w: it reached {ratio:.4f} gamma^2"
            f"{' (above gamma^2)' if ratio > 1 else ''}. {weighted}"
        )

    @property
    def e_gain_max(self) -> float:
        return max(x.e_gain for x in self.samples if x.status == "ok")

    def summary(self) -> dict:
        """JSON-friendly summary (the CLI's ``--json``)."""
        ok = [x for x in self.samples if x.status == "ok"]
        return _common.jsonable(
            {
                "controller": self.controller,
                "gamma": self.gamma,
                "k": self.k,
                "kp": self.kp,
                "kv": self.kv,
                "measured_gain": self.measured_gain,
                "bound": self.bound,
                "ratio_to_bound": self.measured_gain / self.bound,
                "holds": self.holds,
                "exact_model": self.exact_model,
                "guaranteed_ratio_max": max(self.guaranteed(x) for x in ok),
                "random_gain_max": self.random_gain,
                "search_gain": self.search_gain,
                "power_iteration_gain": self._best("power-iteration"),
                "linear_model_gain": self.linear_gain,
                "raw_gain_max": max(x.raw_gain for x in ok),
                "a_posteriori_max": max(x.a_posteriori for x in ok),
                "weighted_gain": self.measured_gain / self.gamma,
                "weighted_bound": self.gamma,
                "tracking_error_gain": self.e_gain_max,
                "tracking_error_bound": self.e_bound,
                "diverged": sum(x.status != "ok" for x in self.samples),
                "worst": self.worst.row(),
                "claim": self.claim(),
                "settings": self.settings,
            }
        )

    def rows(self) -> list[dict]:
        return [x.row() for x in self.samples]

    def figure(self):
        from pidrobust.studies.analysis.figures import attenuation_figure

        return attenuation_figure(self)

    def write(self, out) -> list:
        """Write ``attenuation.csv``, ``attenuation.json`` and ``attenuation.png`` into ``out``."""
        out = _common.prepare_out(out)
        return [
            _common.write_table(out / "attenuation.csv", self.rows()),
            _common.write_json(out / "attenuation.json", {**self.summary(), "samples": self.rows()}),
            _common.write_figure(out / "attenuation.png", self.figure()),
        ]


#: Most signals one attenuation study simulates.
MAX_SIGNALS = 10**5


def attenuation_study(
    robot: str | Robot = "paper",
    controller: str = "nonlinear-hinf",
    *,
    gamma: float | None = None,
    kp: float | None = None,
    kv: float | None = None,
    m_hat=None,
    signals: int = 15,
    search_starts: int = 5,
    search_steps: int = 10,
    power_iterations: int = 6,
    duration: float = 1.0,
    dt: float | None = None,
    amplitude_range=(0.1, 50.0),
    friction=None,
    seed: int = 0,
    progress=None,
) -> AttenuationStudy:
    """Measure ||s||/||w|| over seeded random signals and a worst-case search; compare with gamma^2.

    Args:
        robot: a source string or Robot; controller: ``nonlinear-hinf`` (full model, the nominal is an
            exact copy of the plant) or ``robust-pid``; gamma, kp, kv, m_hat: gains (paper's by default).
        signals: random signals (families cycle through `FAMILIES`).
        search_starts, search_steps: random starts and (1+1)-ES steps of the multi-sine search.
        power_iterations: block power (Krylov) steps on the linearized loop (0: skip).
        duration [s], dt [s]: horizon and physics step (= control period); default 1e-4 s, or half
            the predicted stable limit when that is smaller (UR5 with the paper's gains needs ~12 us).
        amplitude_range: RMS torque range [N m] of the signals (log-uniform).
        friction: optional plant friction (its torque counts as part of w).
        seed: the study's seed (same seed, same signals, same numbers).
        progress: ``progress(done, total, label)`` after each measured signal.
    """
    counts, (lo, hi) = _check_arguments(
        controller, signals, search_starts, search_steps, power_iterations, amplitude_range
    )
    signals, search_starts, search_steps, power_iterations = counts
    duration = scalar(duration, "duration [s]", positive=True)
    dt = None if dt is None else scalar(dt, "dt [s]", positive=True)
    seed = check_seed(seed)
    plant = _common.resolve_robot(robot)
    gains = dict(gamma=gamma, kp=kp, kv=kv, m_hat=m_hat)
    if dt is None:
        dt = _default_dt(plant, controller, gains, duration)
    bench = _Bench(plant, controller, gains, duration, dt, friction, "case1" if paper.is_paper_arm(plant) else None)
    # the search's steps run when a start did not diverge; the worst signal is run once more at the end
    total = int(signals) + (int(power_iterations) > 0) + int(search_starts) + int(search_steps) + 1
    measure = _Recorder(bench, total, progress)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(8,)))
    for i in range(int(signals)):
        family = FAMILIES[i % len(FAMILIES)]
        measure(random_signal(rng, plant.nv, duration, family, (lo, hi)), f"random:{family}")
    linear_gain = math.nan
    if int(power_iterations) > 0:
        linear_gain = _power_iteration(measure, power_iterations, seed, math.sqrt(lo * hi))
    search_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(9,)))
    _search(measure, MultiSine(plant.nv, amplitude_range=(lo, hi)), search_rng, search_starts, search_steps)
    settings = {
        "robot": plant.name,
        "duration_s": float(duration),
        "dt_s": float(dt),
        "seed": int(seed),
        "signals": int(signals),
        "search_starts": int(search_starts),
        "search_steps": int(search_steps),
        "power_iterations": int(power_iterations),
        "amplitude_range_N_m": [lo, hi],
        "friction": None if friction is None else friction.describe(),
    }
    return _study(controller, measure, linear_gain, settings)


def _check_arguments(controller, signals, search_starts, search_steps, power_iterations, amplitude_range):
    """Refuse what `attenuation_study` cannot measure, before anything runs; returns the four counts
    (whole numbers >= 0) and the amplitude range (lo, hi) [N m]."""
    if controller not in _common.REFERENCE_ERROR_LAWS:
        raise ParameterError(
            f"the attenuation check needs a reference-error law ({', '.join(_common.REFERENCE_ERROR_LAWS)}), "
            f"got {controller!r}"
        )
    counts = (signals, search_starts, search_steps, power_iterations)
    signals, search_starts, search_steps, power_iterations = (
        integer(value, name, minimum=0) for value, name in zip(counts, _COUNT_NAMES, strict=True)
    )
    runs = signals + search_starts * (1 + search_steps)
    work_size(runs, MAX_SIGNALS, "the simulated signals (signals + starts x (1 + steps))", "use fewer signals or steps")
    if signals + search_starts + power_iterations == 0:
        raise ParameterError("nothing to measure: give signals, search_starts or power_iterations > 0")
    amplitude = per_joint(amplitude_range, "amplitude_range [N m]", positive=True)
    if amplitude.shape != (2,) or not amplitude[0] <= amplitude[1]:
        raise ParameterError(f"amplitude_range must be 0 < lo <= hi [N m], got {amplitude_range!r}")
    return (signals, search_starts, search_steps, power_iterations), (float(amplitude[0]), float(amplitude[1]))


#: `attenuation_study`'s counts, as its messages name them.
_COUNT_NAMES = ("signals", "search_starts", "search_steps", "power_iterations")


def _default_dt(plant: Robot, controller: str, gains: dict, duration: float) -> float:
    """1e-4 s, or half the predicted stable limit along the reference when that is smaller [s]."""
    from pidrobust.dynamics.stability import stability_limit

    probe = _common.build_controller(controller, plant, **gains)
    return min(1e-4, 0.5 * stability_limit(plant, probe, _common.reference_for(plant), duration))


class _Recorder:
    """Measures signals on a bench (``recorder(signal, source)``), keeps every (sample, signal) in
    order and reports progress after each."""

    def __init__(self, bench: _Bench, total: int, progress):
        self.bench, self.total, self.progress = bench, total, progress
        self.measured: list[tuple[AttenuationSample, Disturbance]] = []

    def __call__(self, signal: Disturbance, source: str) -> AttenuationSample:
        sample = self.bench.measure(signal, source)
        self.measured.append((sample, signal))
        if self.progress:
            self.progress(len(self.measured), self.total, source)
        return sample


def _power_iteration(measure: _Recorder, iterations: int, seed: int, rms: float) -> float:
    """Measure the linearized loop's worst input, scaled to ``rms`` [N m]; returns the linear model's gain."""
    bench = measure.bench
    A, B = linearized_loop(bench.robot, bench.trajectory, bench.duration, bench.dt, bench.k)
    w_unit, linear_gain = worst_input(A, B, iterations, seed)
    table = w_unit / math.sqrt(np.mean(np.sum(w_unit**2, axis=1))) * rms
    measure(TabulatedDisturbance(table, bench.dt), "power-iteration")
    return linear_gain


def _search(measure: _Recorder, shape: MultiSine, rng, starts: int, steps: int) -> None:
    """Random multi-sine starts, then a (1+1) evolution strategy from the best one (no steps if every start diverged)."""
    x_best, g_best = None, -math.inf
    for _ in range(int(starts)):
        x = shape.random(rng)
        sample = measure(shape.signal(x), "search")
        if sample.status == "ok" and sample.gain > g_best:
            x_best, g_best = x, sample.gain
    sigma = 1.0
    for _ in range(int(steps) if x_best is not None else 0):
        x = shape.clip(x_best + sigma * shape.scale * rng.normal(size=shape.size))
        sample = measure(shape.signal(x), "search")
        if sample.status == "ok" and sample.gain > g_best:
            x_best, g_best, sigma = x, sample.gain, sigma * 1.5
        else:
            sigma *= 0.7


def _study(controller: str, measure: _Recorder, linear_gain: float, settings: dict) -> AttenuationStudy:
    """The study of the measured samples: the worst one re-run for its time series, the gains and bounds."""
    bench = measure.bench
    ok = [(x, d) for x, d in measure.measured if x.status == "ok"]
    if not ok:
        raise ParameterError("every disturbance signal made the loop diverge; lower amplitude_range or dt")
    worst, worst_signal = max(ok, key=lambda pair: pair[0].gain)
    series = bench.signals(worst_signal)
    if measure.progress:
        measure.progress(measure.total, measure.total, "worst signal")
    k = float(np.min(bench.k))
    kv_min = float(np.min(bench.kv))
    return AttenuationStudy(
        controller=controller,
        gamma=1.0 / math.sqrt(k),
        k=k,
        kp=float(np.min(bench.kp)),
        kv=kv_min,
        bound=1.0 / k,
        e_bound=1.0 / (k * kv_min),
        samples=tuple(x for x, _ in measure.measured),
        worst=worst,
        worst_signals=series,
        linear_gain=linear_gain,
        settings={**settings, "runs": bench.runs, "baseline_s_norm": _common.l2(bench.s0, bench.dt)},
    )
