"""STAND-IN for the identify-readers branch's preprocessing (issue 34): ``prepare(log, *, cutoff,
rate, decimate) -> Samples`` and ``split_by_time(log, fraction)``, as the identification codes
against them. On merge, take the identify-readers version of this file.

What it does (the protocol of data/panda-gaz-2019's README): rows whose time does not increase are
dropped, everything is resampled linearly to a uniform grid, the velocity (or dq/dt of q when the
log has none) and the torque are low-passed by a zero-phase 4th-order Butterworth at ``cutoff``,
accelerations are central differences of the filtered velocity.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = ["Samples", "prepare", "split_by_time"]


@dataclass(frozen=True)
class Samples:
    """Uniformly sampled, filtered data: t (N,) [s]; q, v, a, tau, tau_raw (N, nv)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    tau_raw: np.ndarray
    notes: tuple[str, ...] = ()


def prepare(log, *, cutoff: float = 10.0, rate: float | None = None, decimate: int = 1) -> Samples:
    """The log on a uniform grid, filtered (see the module doc)."""
    from scipy.signal import butter, sosfiltfilt

    keep = np.concatenate([[True], np.diff(log.t) > 0])
    t0 = log.t[keep]
    step = 1.0 / rate if rate else float(np.median(np.diff(t0)))
    t = np.arange(t0[0], t0[-1] + 1e-12, step)

    def grid(x):
        return np.stack([np.interp(t, t0, x[keep][:, j]) for j in range(x.shape[1])], axis=1)

    q, tau = grid(log.q), grid(log.tau)
    v = grid(log.v) if log.v is not None else np.gradient(q, step, axis=0)
    sos = butter(4, cutoff, fs=1.0 / step, output="sos")
    vf, tf = sosfiltfilt(sos, v, axis=0), sosfiltfilt(sos, tau, axis=0)
    a = np.gradient(vf, step, axis=0)
    sl = slice(None, None, decimate)
    return Samples(t[sl], q[sl], vf[sl], a[sl], tf[sl], tau[sl], ())


def split_by_time(log, fraction: float = 0.6):
    """(first ``fraction`` of the log by time, the rest)."""
    cut = log.t[0] + fraction * (log.t[-1] - log.t[0])
    first, rest = log.t <= cut, log.t > cut

    def part(mask):
        return replace(log, t=log.t[mask], q=log.q[mask], v=None if log.v is None else log.v[mask], tau=log.tau[mask])

    return part(first), part(rest)
