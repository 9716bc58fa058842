"""The CSV reference's spline is scipy's CubicSpline: it agrees with the hand-written C2 spline it replaced.

The hand-written spline (second derivatives at the knots by the Thomas algorithm, then the
textbook cubic per interval) is kept here as the reference the library must reproduce to 1e-12.
"""

import numpy as np
import pytest

from pidrobust.model.trajectory import CubicSpline


def _thomas_second_derivatives(x, y, bc):
    K = len(x)
    h = np.diff(x)
    slope = np.diff(y, axis=0) / h[:, None]
    sub, diag, sup, rhs = np.zeros(K), np.ones(K), np.zeros(K), np.zeros_like(y)
    sub[1:-1], diag[1:-1], sup[1:-1] = h[:-1], 2.0 * (h[:-1] + h[1:]), h[1:]
    rhs[1:-1] = 6.0 * (slope[1:] - slope[:-1])
    if bc == "clamped":
        diag[0], sup[0], rhs[0] = 2.0 * h[0], h[0], 6.0 * slope[0]
        sub[-1], diag[-1], rhs[-1] = h[-1], 2.0 * h[-1], -6.0 * slope[-1]
    c, d = np.zeros(K), np.zeros_like(y)
    c[0], d[0] = sup[0] / diag[0], rhs[0] / diag[0]
    for i in range(1, K):
        denom = diag[i] - sub[i] * c[i - 1]
        c[i] = sup[i] / denom
        d[i] = (rhs[i] - sub[i] * d[i - 1]) / denom
    m = np.empty_like(y)
    m[-1] = d[-1]
    for i in range(K - 2, -1, -1):
        m[i] = d[i] - c[i] * m[i + 1]
    return m


def _hand_written_sample(x, y, bc, t):
    m = _thomas_second_derivatives(x, y, bc)
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, len(x) - 2)
    h = (x[k + 1] - x[k])[:, None]
    tc = np.clip(t, x[0], x[-1])[:, None]
    A = (x[k + 1][:, None] - tc) / h
    B = 1.0 - A
    y0, y1, m0, m1 = y[k], y[k + 1], m[k], m[k + 1]
    q = A * y0 + B * y1 + ((A**3 - A) * m0 + (B**3 - B) * m1) * h**2 / 6.0
    v = (y1 - y0) / h + (-(3 * A**2 - 1) * m0 + (3 * B**2 - 1) * m1) * h / 6.0
    a = A * m0 + B * m1
    outside = ((t < x[0]) | (t > x[-1]))[:, None]
    return q, np.where(outside, 0.0, v), np.where(outside, 0.0, a)


@pytest.mark.parametrize("bc", ["clamped", "natural"])
@pytest.mark.parametrize("knots", [2, 3, 7, 60])
def test_scipy_spline_equals_the_hand_written_one(bc, knots):
    """q, v and a of the CSV spline equal the former hand-written spline to 1e-12, inside and outside the samples."""
    rng = np.random.default_rng(knots)
    x = np.cumsum(np.r_[0.2, rng.uniform(0.02, 0.4, knots - 1)])
    y = rng.uniform(-2.0, 2.0, (knots, 3))
    t = np.r_[x[0] - 0.1, x, np.linspace(x[0], x[-1], 2001), x[-1] + 0.1]
    spline = CubicSpline(x, y, bc=bc)
    for ours, theirs in zip(spline.sample(t), _hand_written_sample(x, y, bc, t), strict=True):
        scale = max(1.0, np.abs(theirs).max())
        assert np.abs(ours - theirs).max() <= 1e-12 * scale
