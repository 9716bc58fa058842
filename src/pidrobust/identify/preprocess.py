"""A log's rows as samples to identify from: stale rows out, a uniform time grid, zero-phase
low-pass of the velocities and torques, accelerations by central differences.

`prepare` follows the protocol that Gaz et al. (RA-L 2019) used on the Panda and that the
README of ``panda-gaz-2019`` measures with:

1. rows whose q repeats the previous row's exactly (stale samples) are dropped;
2. the rest is resampled by linear interpolation to a uniform grid at ``rate`` (default: the
   median rate of the file the log was read from, `JointLog.rate`: both parts of a split share it);
3. v and tau are low-passed with a zero-phase Butterworth filter (``scipy.signal.sosfiltfilt``,
   order ``order``, cut-off ``cutoff`` Hz: no lag, the gain squared); without a logged v, the
   central differences of q are filtered instead;
4. a is the central difference of the filtered v (``np.gradient``: one-sided at the two ends);
5. every ``decimate``-th sample is kept (the cut-off must stay below the decimated Nyquist rate).

``tau_raw`` is the resampled, unfiltered torque: the measured torque a fit's residual is judged
against. `split_by_time` cuts a log in two before this, so that each part is filtered on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import signal

from pidrobust._checks import integer, scalar
from pidrobust.exceptions import ParameterError
from pidrobust.io.log_checks import check_rows, stale_rows
from pidrobust.io.logs import JointLog

__all__ = ["Samples", "prepare", "split_by_time"]


@dataclass(frozen=True, eq=False)
class Samples:
    """A log prepared for identification (see the module doc), K samples of nv joints.

    Attributes:
        t: the uniform time grid [s], shape (K,).
        q: joint positions [rad], (K, nv), interpolated, not filtered.
        v: joint velocities [rad/s], (K, nv), filtered.
        a: joint accelerations [rad/s^2], (K, nv), central differences of the filtered v.
        tau: joint torques [N m], (K, nv), filtered.
        tau_raw: joint torques [N m], (K, nv), interpolated, not filtered.
        notes: the log's notes, then what `prepare` did.
        joint_names, source, sha256: the log's.
        rate: the grid's sample rate after decimation [Hz]; cutoff: the filter's cut-off [Hz].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    tau_raw: np.ndarray
    notes: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    source: str = ""
    sha256: str = ""
    rate: float = 0.0
    cutoff: float = 0.0

    @property
    def nv(self) -> int:
        return self.q.shape[1]


def _interp(grid: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])])


def _settings(log, cutoff, rate, decimate, order) -> tuple[float, float, int, int]:
    cutoff = scalar(cutoff, "cutoff [Hz]", positive=True)
    order = integer(order, "order", minimum=1, maximum=12)
    decimate = integer(decimate, "decimate", minimum=1)
    if rate is None:
        step = np.diff(log.t)
        rate = log.rate or (1.0 / float(np.median(step)) if step.size else math.nan)
    rate = scalar(rate, "rate [Hz]", positive=True)
    nyquist = 0.5 * rate / decimate
    if cutoff >= nyquist:
        raise ParameterError(
            f"cutoff {cutoff:g} Hz is not below the Nyquist rate {nyquist:g} Hz of the grid ({rate:g} Hz"
            + (f" / decimate {decimate}" if decimate > 1 else "")
            + "): lower the cut-off, raise the rate or decimate less"
        )
    return cutoff, rate, decimate, order


def prepare(
    log: JointLog,
    *,
    cutoff: float = 10.0,
    rate: float | None = None,
    decimate: int = 1,
    order: int = 4,
    drop_stale: bool = True,
    min_samples: int = 0,
) -> Samples:
    """The samples of ``log`` to identify from (see the module doc).

    Args:
        log: a `JointLog` (`pidrobust.io.logs.read_log`, or one part of `split_by_time`).
        cutoff: the low-pass cut-off [Hz] of v and tau (10 Hz: Gaz et al.'s Panda protocol).
        rate: the uniform grid's rate [Hz]; None: the median rate of the file (``log.rate``).
        decimate: keep every decimate-th sample after filtering (>= 1).
        order: the Butterworth filter's order (applied forward and backward: twice the roll-off).
        drop_stale: drop the rows whose q repeats the previous row's exactly.
        min_samples: refuse fewer samples than this after decimation (e.g. what the fit needs).

    Raises:
        ParameterError: a setting out of range, a cut-off at or above the (decimated) Nyquist
            rate, or fewer samples than the filter (or ``min_samples``) needs.
    """
    cutoff, rate, decimate, order = _settings(log, cutoff, rate, decimate, order)
    notes = list(log.notes)
    keep = ~stale_rows(log.q) if drop_stale else np.ones(len(log.t), dtype=bool)
    if drop_stale:
        notes.append(f"{int((~keep).sum())} stale rows dropped (q repeats the previous row's exactly)")
    t = log.t[keep]
    check_rows(len(t), log.source, what="rows left without the stale ones")
    count = int(math.floor((t[-1] - t[0]) * rate + 1e-9)) + 1
    grid = t[0] + np.arange(count) / rate
    sos = signal.butter(order, cutoff, fs=rate, output="sos")
    padlen = 3 * (2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum())))
    check_rows(count, log.source, need=padlen + 1, what=f"samples at {rate:g} Hz (the order-{order} filter)")
    q = _interp(grid, t, log.q[keep])
    tau_raw = _interp(grid, t, log.tau[keep])
    dt = 1.0 / rate
    if log.v is None:
        v_raw = np.gradient(q, dt, axis=0)
        notes.append("no logged velocity: v from central differences of q, then filtered")
    else:
        v_raw = _interp(grid, t, log.v[keep])
    v = signal.sosfiltfilt(sos, v_raw, axis=0)
    tau = signal.sosfiltfilt(sos, tau_raw, axis=0)
    a = np.gradient(v, dt, axis=0)
    notes.append(
        f"resampled linearly to {count} samples at {rate:g} Hz; v and tau low-passed (zero-phase Butterworth, "
        f"order {order}, {cutoff:g} Hz); a by central differences of the filtered v"
    )
    if decimate > 1:
        notes.append(f"decimated by {decimate} to {rate / decimate:g} Hz")
    pick = slice(None, None, decimate)
    check_rows(len(grid[pick]), log.source, need=max(int(min_samples), 1), what="samples after decimation")
    return Samples(
        t=grid[pick],
        q=q[pick],
        v=v[pick],
        a=a[pick],
        tau=tau[pick],
        tau_raw=tau_raw[pick],
        notes=tuple(notes),
        joint_names=tuple(log.joint_names),
        source=log.source,
        sha256=log.sha256,
        rate=rate / decimate,
        cutoff=cutoff,
    )


def split_by_time(log: JointLog, fraction: float = 0.6) -> tuple[JointLog, JointLog]:
    """The log cut in two at ``t[0] + fraction x duration``: the rows before, and those from there
    on, each to be prepared (filtered) on its own. Each part's notes say which part it is.

    Raises:
        ParameterError: ``fraction`` not in (0, 1), or a part with too few rows.
    """
    fraction = scalar(fraction, "fraction", positive=True)
    if fraction >= 1.0:
        raise ParameterError(f"fraction must be in (0, 1) (the share of the time in the first part), got {fraction:g}")
    first = log.t < log.t[0] + fraction * log.duration
    parts = []
    for keep, what in ((first, f"first {100 * fraction:g} %"), (~first, f"last {100 * (1 - fraction):g} %")):
        check_rows(int(keep.sum()), log.source, what=f"rows in the {what} of the log by time")
        t = log.t[keep]
        note = f"the {what} of the log by time ({t[0]:.6g} to {t[-1]:.6g} s, {int(keep.sum())} rows)"
        v = None if log.v is None else log.v[keep]
        parts.append(replace(log, t=t, q=log.q[keep], v=v, tau=log.tau[keep], notes=(*log.notes, note)))
    return parts[0], parts[1]
