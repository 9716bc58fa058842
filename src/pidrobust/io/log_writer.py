"""What a robot would log of a simulated run: t, q, v and tau as its sensors see them, written in
a format `pidrobust.io.logs.read_log` reads (``pidrobust simulate --log FILE``).

`sensor_log` applies the scenario's measurement (`pidrobust.plant.measurement.Measurement`: noise,
then encoder / velocity quantization) to the run's logged states, and adds torque-sensor noise
if asked. By default (``draws="independent"``) the noise is drawn from its own stream (seeded by
the measurement's seed): it has the statistics of what the controller saw at its ticks, not the
same draws. With ``draws="controller"`` the rows logged at a control tick get the very draws the
controller saw there (the run's noise stream replayed: position noise only), as a robot that logs
its controller's own measurements: the logged q's noise is then the one the torque reacted to.
The torque is the drive's applied command (after any torque limit), as `Result` stores
it; friction and disturbances act on the plant and show in the log only through the motion.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from pidrobust._files import atomic_write
from pidrobust.exceptions import ParameterError

__all__ = ["DRAWS", "sensor_log", "write_log"]

#: Salt of the log's noise stream, kept apart from the controller's (seeded by the same seed).
_LOG_STREAM = 35


#: Where the logged q's noise comes from (`sensor_log`'s ``draws``).
DRAWS = ("independent", "controller")


def sensor_log(result, measurement=None, torque_noise: float = 0.0, seed: int = 0, *, draws: str = "independent"):
    """(t, q, v, tau, joint_names) of ``result`` as sensors see them.

    Args:
        result: a `pidrobust.sim.result.Result`; its t [s] (T,), q [rad], v [rad/s], tau [N m] (T, nv).
        measurement: a `Measurement` (None: exact q and v).
        torque_noise: standard deviation of the torque sensor's noise [N m], >= 0.
        seed: the seed of the torque noise (and of the q, v noise when no measurement is given).
        draws: ``"independent"`` (a stream of the log's own) or ``"controller"``: on the rows logged
            at a control tick, the draws the controller saw (``measurement`` must be the run's own,
            with position noise only); rows between ticks get the log's own draws.

    Returns:
        t (T,), q, v, tau (T, nv) as new arrays, and the joint names.
    """
    torque_noise = float(torque_noise)
    if not (math.isfinite(torque_noise) and torque_noise >= 0):
        raise ParameterError(f"torque_noise must be a finite standard deviation >= 0 [N m], got {torque_noise!r}")
    t = np.array(result.t, dtype=float)
    q, v, tau = (np.array(x, dtype=float) for x in (result.q, result.v, result.tau))
    n, nv = q.shape
    base = measurement.seed if measurement is not None else seed
    rng = np.random.default_rng((int(base), _LOG_STREAM))
    if draws not in DRAWS:
        raise ParameterError(f"unknown log noise draws {draws!r}; valid: {', '.join(DRAWS)}")
    if measurement is not None:
        q_noise, v_noise = measurement.draw(rng, n, nv, nv)
        if draws == "controller":
            _controller_draws(result, measurement, q_noise)
        q, v = measurement.quantize(q + q_noise, v + v_noise)
    if torque_noise:
        tau = tau + np.random.default_rng((int(seed), _LOG_STREAM + 1)).normal(0.0, torque_noise, tau.shape)
    return t, q, v, tau, tuple(result.joint_names)


def _controller_draws(result, measurement, q_noise: np.ndarray) -> None:
    """Overwrite (in place) the rows of ``q_noise`` (T, nv) logged at a control tick with the draws
    the run's controller saw there: `pidrobust.sim.loop` draws ``measurement.draw`` once per tick in
    order from ``default_rng(measurement.seed)`` (the chunks of position noise alone concatenate)."""
    if measurement.v_noise:
        raise ParameterError(
            "draws='controller' replays the run's position noise; with velocity noise the run's stream "
            "interleaves per chunk: log with draws='independent'"
        )
    settings = result.settings
    if result.settings.get("measurement") != dict(vars(measurement)):
        raise ParameterError("draws='controller' needs the run's own measurement (its noise, resolution and seed)")
    dt, log_every = float(settings["dt"]), int(settings["log_every"])
    ratio = max(round(float(settings["control_period"]) / dt), 1)
    ticks = -(-round(float(settings["duration"]) / dt) // ratio)
    nv = q_noise.shape[1]
    seen = measurement.draw(np.random.default_rng(measurement.seed), ticks, nv, nv)[0]
    step = np.arange(q_noise.shape[0]) * log_every
    rows = (step % ratio == 0) & (step // ratio < ticks)
    q_noise[rows] = seen[step[rows] // ratio]


def write_log(path: str | os.PathLike, t, q, v, tau, joint_names) -> Path:
    """Write a log (atomically): an ``.npz`` of ``t, q, v, tau, joint_names`` for a ``.npz`` path,
    else a CSV with the header ``t, q[J]..., v[J]..., tau[J]...`` (exact float text). Returns the path.

    Args:
        t: [s], shape (T,); q [rad], v [rad/s] (or None), tau [N m]: shape (T, nv); joint_names: nv names.
    """
    path = Path(path)
    names = list(joint_names)
    t = np.asarray(t, dtype=float).reshape(-1)
    groups = {"q": q, "v": v, "tau": tau}
    groups = {k: np.asarray(x, dtype=float) for k, x in groups.items() if x is not None}
    for key, x in groups.items():
        if x.shape != (len(t), len(names)):
            raise ParameterError(f"log {key} must have shape ({len(t)}, {len(names)}), got {x.shape}")
    if path.suffix == ".npz":

        def write_npz(f):
            np.savez(f, t=t, joint_names=np.array(names), **groups)

        atomic_write(path, write_npz, binary=True)
        return path
    header = ["t"] + [f"{key}[{name}]" for key in groups for name in names]
    table = np.column_stack([t, *groups.values()])

    def write_csv(f):
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows([list(map(repr, row)) for row in table.tolist()])

    atomic_write(path, write_csv)
    return path
