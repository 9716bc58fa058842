"""Checks of a log's rows: what is repaired (and said in a note), what is refused (and why).

Rules (the thresholds are module constants):

- **NaN / inf**: rows with a non-finite value are dropped and counted when they are at most
  `MAX_NONFINITE` (1 %) of the rows; more is refused, naming the column with the most.
- **Time**: a time stamp below its predecessor (time that goes back) is refused, naming the
  row; a time stamp equal to its predecessor is dropped (the first row is kept) and counted.
- **Too few rows**: fewer than `MIN_ROWS` is refused (the filter and the fit need more; their own
  minimum is checked where they run).
- **Jitter and gaps**: the time step's median, range and the steps above `GAP_NOTE` x the median
  are reported; a step above ``max_gap`` x the median (`MAX_GAP`, 25) is refused: interpolating
  across it would invent the samples, so split the log there into two files.
- **Stale rows**: rows whose q repeats the previous row's exactly are counted here and dropped
  by `pidrobust.identify.preprocess.prepare`.
- **Units**: with a robot, a joint whose q leaves its position limits by more than
  `RANGE_MARGIN` of the range is refused (degrees when |q| exceeds twice the largest limit and
  q / 57.3 fits the limits, else columns in another order or of another joint). Without a robot
  too: the logged v, integrated over windows of `VELOCITY_WINDOW` (50 ms), against the change of
  q (least squares, on the joints where they correlate by at least 0.9): a ratio near 57.3 or
  1/57.3 is refused as degrees, another outside [0.8, 1.25] (or a negative one) as a velocity
  column that is not the position's.
"""

from __future__ import annotations

import numpy as np

from pidrobust.exceptions import LogFileError
from pidrobust.io.log_columns import RawLog

__all__ = ["MAX_GAP", "MAX_NONFINITE", "MIN_ROWS", "check_rows", "check_units", "stale_rows", "time_steps"]

MAX_NONFINITE = 0.01
MIN_ROWS = 3
GAP_NOTE = 5.0
MAX_GAP = 25.0
RANGE_MARGIN = 0.05
DEGREE = 180.0 / np.pi


def _keep(raw: RawLog, keep: np.ndarray) -> None:
    raw.t = raw.t[keep]
    raw.signals = {role: x[keep] for role, x in raw.signals.items()}
    raw.rows = raw.rows[keep] if raw.rows is not None else np.flatnonzero(keep) + 1


def drop_nonfinite(raw: RawLog, source: str) -> None:
    """Drop rows with a NaN or inf (at most `MAX_NONFINITE` of the rows), else refuse (in place)."""
    n = len(raw.t)
    bad = ~np.isfinite(raw.t)
    per_column = {"time": int(bad.sum())}
    for role, x in raw.signals.items():
        rows = ~np.isfinite(x)
        bad |= rows.any(axis=1)
        per_column.update({label: int(c) for label, c in zip(raw.labels[role], rows.sum(axis=0), strict=True)})
    count = int(bad.sum())
    if not count:
        return
    worst = max(per_column, key=per_column.get)
    if count > MAX_NONFINITE * n:
        raise LogFileError(
            f"{source}: {count} of {n} rows ({100 * count / n:.1f} %) have NaN or inf, more than "
            f"{100 * MAX_NONFINITE:g} %; column {worst!r} has {per_column[worst]}: fill or cut them, or choose another column"
        )
    first = raw.row(int(np.flatnonzero(bad)[0]))
    raw.notes.append(
        f"{count} rows with NaN or inf dropped ({100 * count / n:.2f} %, first at {first}, most in {worst!r})"
    )
    _keep(raw, ~bad)


def check_time(raw: RawLog, source: str) -> None:
    """Refuse time that goes back; drop rows whose time repeats the previous row's (in place)."""
    step = np.diff(raw.t)
    back = np.flatnonzero(step < 0)
    if back.size:
        i = int(back[0]) + 1
        raise LogFileError(
            f"{source}: time goes back at {raw.row(i)}: t = {raw.t[i]:.9g} s after {raw.t[i - 1]:.9g} s "
            f"({back.size} such steps); sort the rows by time or split the log where it restarts"
        )
    same = np.flatnonzero(step == 0) + 1
    if same.size:
        keep = np.ones(len(raw.t), dtype=bool)
        keep[same] = False
        raw.notes.append(
            f"{same.size} rows whose time stamp repeats the previous one dropped (first at {raw.row(int(same[0]))})"
        )
        _keep(raw, keep)


def check_rows(n: int, source: str, need: int = MIN_ROWS, what: str = "rows") -> None:
    """Refuse fewer than ``need`` samples."""
    if n < need:
        raise LogFileError(f"{source}: {n} {what}, at least {need} are needed; log a longer motion")


def time_steps(t: np.ndarray, source: str, max_gap: float = MAX_GAP) -> list[str]:
    """Notes on the time steps of ``t`` [s] (N,): median, range, long steps; a gap above
    ``max_gap`` x the median step is refused."""
    step = np.diff(t)
    median = float(np.median(step))
    notes = [
        f"time steps: median {1e3 * median:.3f} ms ({1 / median:.5g} Hz), smallest {1e3 * step.min():.3f} ms, "
        f"largest {1e3 * step.max():.3f} ms"
    ]
    long = np.flatnonzero(step > GAP_NOTE * median)
    if long.size:
        notes.append(f"{long.size} steps longer than {GAP_NOTE:g}x the median (the longest {1e3 * step.max():.3f} ms)")
    worst = int(np.argmax(step))
    if step[worst] > max_gap * median:
        raise LogFileError(
            f"{source}: a gap of {1e3 * step[worst]:.4g} ms at t = {t[worst]:.6g} s, {step[worst] / median:.0f}x the "
            f"median step {1e3 * median:.4g} ms (limit {max_gap:g}x): split the log there into two files (each is a log "
            "of its own) or fill the gap"
        )
    return notes


def stale_rows(q: np.ndarray) -> np.ndarray:
    """Rows whose q (N, nv) repeats the previous row's exactly (a stale sample), shape (N,) bool."""
    stale = np.zeros(len(q), dtype=bool)
    stale[1:] = np.all(q[1:] == q[:-1], axis=1)
    return stale


def _range(q, names, lower, upper, source) -> None:
    for j, name in enumerate(names):
        lo, hi = float(lower[j]), float(upper[j])
        if not (np.isfinite(lo) and np.isfinite(hi)):
            continue
        margin = RANGE_MARGIN * (hi - lo) + 1e-3
        qmin, qmax = float(q[:, j].min()), float(q[:, j].max())
        if qmin >= lo - margin and qmax <= hi + margin:
            continue
        far = max(abs(qmin), abs(qmax)) > 2 * max(abs(lo), abs(hi))  # no angle in radians could be this
        deg = far and qmin / DEGREE >= lo - margin and qmax / DEGREE <= hi + margin
        why = (
            "degrees? q / 57.3 fits the limits: convert the log to radians (multiply by pi / 180)"
            if deg
            else "columns of another joint or in another order? name the columns by joint or give columns"
        )
        raise LogFileError(
            f"{source}: joint {name!r}: q spans [{qmin:.4g}, {qmax:.4g}], outside its limits [{lo:.4g}, {hi:.4g}] rad; {why}"
        )


#: The span [s] over which the logged v is integrated and compared with the change of q.
VELOCITY_WINDOW = 0.05


def _velocity(t, q, v, names, source) -> str | None:
    """The logged v against the logged q: over windows of `VELOCITY_WINDOW`, the integral of v
    (trapezoids) against the change of q, by least squares with the change of q as the regressor.
    Both are equal for a true velocity whatever the window; a plain dq/dt by differences would be
    noisy, and least squares on a noisy regressor is biased low (0.95 on the real Panda log)."""
    fresh = ~stale_rows(q)
    t, q, v = t[fresh], q[fresh], v[fresh]
    if len(t) < 4:
        return None
    moved = np.concatenate([np.zeros((1, q.shape[1])), np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None], axis=0)])
    width = max(1, round(VELOCITY_WINDOW / float(np.median(np.diff(t)))))
    edges = np.arange(0, len(t), width)
    integral, change = np.diff(moved[edges], axis=0), np.diff(q[edges], axis=0)
    ratios = []
    for j, name in enumerate(names):
        a, b = integral[:, j], change[:, j]
        if len(a) < 3 or np.std(a) == 0 or np.std(b) == 0 or abs(np.corrcoef(a, b)[0, 1]) < 0.9:
            continue
        r = float(np.sum(a * b) / np.sum(b * b))  # not a @ b: BLAS on strided columns took 60 ms here
        ratios.append(r)
        if abs(r / DEGREE - 1) < 0.25 or abs(r * DEGREE - 1) < 0.25:
            which = "v in deg/s while q is in rad" if r > 1 else "q in degrees while v is in rad/s"
            raise LogFileError(
                f"{source}: joint {name!r}: the logged v is {r:.4g} x dq/dt of the logged q ({which}?); "
                "convert the log to radians (multiply by pi / 180)"
            )
        if not 0.8 <= r <= 1.25:
            raise LogFileError(
                f"{source}: joint {name!r}: the logged v is {r:.4g} x dq/dt of the logged q, not 1: a velocity column "
                "of another joint, another sign or unit? name the columns or leave the velocity out (columns)"
            )
    if not ratios:
        return "the logged v could not be checked against dq/dt (no joint moves enough)"
    return (
        f"logged v / (dq/dt of q): {min(ratios):.4f} to {max(ratios):.4f} over {len(ratios)} joints "
        f"(v integrated over {1e3 * VELOCITY_WINDOW:g} ms windows against the change of q)"
    )


def check_units(t, q, v, names, source, lower=None, upper=None) -> list[str]:
    """Refuse degrees for radians, and positions outside the limits or velocities that are not
    the positions' rate (see the module doc); returns notes.

    Args:
        t: [s] (N,); q: [rad] (N, nv); v: [rad/s] (N, nv) or None; names: the nv joint names;
        lower, upper: the robot's position limits (nv,), or None (no range check).
    """
    if lower is not None:
        _range(q, names, lower, upper, source)
    if v is None:
        return []
    note = _velocity(t, q, v, names, source)
    return [note] if note else []
