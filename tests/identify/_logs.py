"""Simulated logs for the identification tests: a multi-sine per joint over the joint ranges, run
in closed loop (computed torque on the exact model) with known friction, then logged as a real
arm logs: q quantized, torque with noise."""

from __future__ import annotations

import numpy as np

import pidrobust
from pidrobust.control.laws import make_controller
from pidrobust.io.logs import JointLog
from pidrobust.model.trajectory import SumOfSines
from pidrobust.plant.friction import ViscousCoulomb
from pidrobust.sim.simulate import Scenario


def multisine(robot, period: float = 10.0, harmonics=(1, 3, 5, 8), speed: float = 1.5, seed: int = 0) -> SumOfSines:
    """A periodic multi-sine per joint within 70 % of each joint's range (or +-1.2 rad without
    limits) and with a peak speed of about ``speed`` [rad/s]; phases random (seeded)."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo) & (hi - lo < 20)
    centre = np.where(bounded, 0.5 * (lo + hi), 0.0)
    half = np.where(bounded, 0.35 * (hi - lo), 1.2)
    home = np.asarray(robot.q_home, dtype=float)
    centre = np.where(bounded, np.clip(home, centre - 0.3 * half, centre + 0.3 * half), home)
    half = half - np.abs(centre - np.where(bounded, 0.5 * (lo + hi), centre))
    k = np.asarray(harmonics, dtype=float)[:, None] * np.ones(robot.nq)
    omega = 2 * np.pi * k / period * (1 + 0.03 * np.arange(robot.nq))  # distinct per joint
    weights = 1.0 / k
    amp = half * weights / weights.sum(axis=0)
    peak = np.sum(amp * omega, axis=0)
    amp = amp * np.minimum(1.0, speed / peak)[None, :]
    return SumOfSines(amp, omega, rng.uniform(0, 2 * np.pi, amp.shape), centre)


def simulated_log(
    plant, friction, *, duration=30.0, dt=5e-4, noise=0.01, seed=0, period=10.0, reference=None
) -> tuple[JointLog, float]:
    """(a JointLog of ``plant`` tracking ``reference`` (default `multisine`) under ``friction``, the
    torque noise std per joint [N m] (``noise`` times each joint's RMS torque); q quantized to
    2^-16 rad, logged at 1 kHz."""
    reference = multisine(plant, period=period, seed=seed) if reference is None else reference
    controller = make_controller("computed-torque", nominal=plant.copy(), kp=2500.0, kv=100.0)
    s = Scenario(plant, controller, reference, duration=duration, dt=dt, friction=friction, log_every=round(1e-3 / dt))
    r = pidrobust.simulate(s)
    rng = np.random.default_rng(seed + 1)
    tau = np.array(r.tau)
    sigma = noise * np.sqrt(np.mean(tau**2, axis=0))
    step = 2.0**-16
    q = np.round(np.array(r.q) / step) * step
    log = JointLog(
        np.array(r.t),
        q,
        np.array(r.v),
        tau + sigma * rng.standard_normal(tau.shape),
        tuple(plant.joint_names),
        "simulated",
    )
    return log, sigma


#: The simulated Coulomb term's tanh width [rad/s]: without it, a joint the drive takes through zero
#: velocity sticks (the simulator's stiction), and neither the held torque nor the impulses that stop
#: it are a function of the logged velocity; the fit's dead band (`DEAD_BAND`) covers 5 widths.
SMOOTHING = 0.01
DEAD_BAND = 0.05


def known_friction(robot) -> ViscousCoulomb:
    """Viscous + Coulomb, different on every joint: Fc 1.5-2.5 %, Fv 1-0.6 % of the effort limits."""
    effort = robot.effort_limit
    j = np.arange(robot.nv)
    return ViscousCoulomb(
        viscous=0.01 * effort * (1 - 0.06 * j),
        coulomb=0.015 * effort * (1 + 0.1 * j),
        smoothing=SMOOTHING,
        sticking="none",
    )
