"""Per-joint friction curves: the forms the identification fits and their nonlinear fits.

Every form gives the friction torque [N m] at joint velocity v [rad/s] (shape of v), with the
plant's sign convention (it opposes the motion: it is part of the torque the drive must supply):

- ``viscous-coulomb``: ``Fv v + Fc sgn(v)`` (linear in its parameters, fitted with the rest);
- ``stribeck``: ``(Fc + (Fs - Fc) exp(-(v/vs)^2)) sgn(v) + Fv v``;
- ``sigmoid`` (Gaz et al. 2019, RA-L 4(4), Eq. 9):
  ``phi1 / (1 + exp(-phi2 (v + phi3))) - phi1 / (1 + exp(-phi2 phi3))``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

__all__ = ["FORMS", "PARAMETERS", "curve", "fit_curve"]

#: Friction forms and their parameters (per joint), in order.
PARAMETERS = {
    "viscous-coulomb": ("viscous", "coulomb"),
    "stribeck": ("coulomb", "breakaway", "stribeck_velocity", "viscous"),
    "sigmoid": ("phi1", "phi2", "phi3"),
}
FORMS = tuple(PARAMETERS)


def _logistic(x):
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # 1 / (1 + exp(-x)) without overflow


def curve(form: str, params: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The friction torque [N m] of one joint's ``params`` (`PARAMETERS` order) at ``v`` [rad/s]."""
    v = np.asarray(v, dtype=float)
    if form == "viscous-coulomb":
        fv, fc = params
        return fv * v + fc * np.sign(v)
    if form == "stribeck":
        fc, fs, vs, fv = params
        return (fc + (fs - fc) * np.exp(-((v / vs) ** 2))) * np.sign(v) + fv * v
    phi1, phi2, phi3 = params
    return phi1 * _logistic(phi2 * (v + phi3)) - phi1 * _logistic(phi2 * phi3)


def fit_curve(form: str, v: np.ndarray, tau_f: np.ndarray, viscous: float, coulomb: float, dead_band: float):
    """One joint's nonlinear friction ``params`` fitted to the friction torque ``tau_f`` [N m] seen at
    velocities ``v`` [rad/s] (samples within ``dead_band`` left out), from the linear fit's
    ``viscous`` and ``coulomb`` (``scipy.optimize.least_squares``, levels >= 0).

    Returns:
        (params, standard errors, residual RMS [N m]).
    """
    keep = np.abs(v) > dead_band
    v, tau_f = v[keep], tau_f[keep]
    vmax = max(float(np.abs(v).max()), 1e-6)
    fc = max(coulomb, 1e-6)
    if form == "stribeck":
        x0 = [fc, 1.2 * fc, 0.1 * vmax, max(viscous, 0.0)]
        lo, hi = [1e-9, 0, 1e-4 * vmax, 0], [np.inf, np.inf, vmax, np.inf]
    else:  # sigmoid: the step's height 2 Fc + the viscous rise over the range, its slope at 0 from Fv
        phi1 = 2 * fc + max(viscous, 0.0) * vmax
        x0 = [phi1, 4.0 * max(fc, 1e-3) / (phi1 * max(dead_band, 1e-3)) + 10.0, 0.0]
        lo, hi = [0.0, 1e-3, -vmax], [np.inf, 1e4, vmax]
    x0 = np.clip(x0, lo, np.where(np.isfinite(hi), hi, np.inf))
    if form == "stribeck":  # fitted as (Fc, Fs - Fc, vs, Fv): the breakaway level never below Coulomb
        x0[1] = max(x0[1] - x0[0], 0.0)

    def params(x):
        return np.array([x[0], x[0] + x[1], x[2], x[3]]) if form == "stribeck" else x

    sol = least_squares(lambda x: curve(form, params(x), v) - tau_f, x0, bounds=(lo, hi), x_scale="jac")
    dof = max(v.size - len(x0), 1)
    sigma2 = 2 * sol.cost / dof
    J = sol.jac
    if form == "stribeck":  # the Jacobian in (Fc, Fs, vs, Fv): d/dFc = d/dx0 - d/dx1
        J = np.column_stack([J[:, 0] - J[:, 1], J[:, 1], J[:, 2], J[:, 3]])
    se = np.sqrt(np.abs(np.diag(np.linalg.pinv(J.T @ J))) * sigma2)
    return params(sol.x), se, float(np.sqrt(sigma2))
