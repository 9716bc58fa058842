"""Friction models: dissipation, Dahl's bound and hysteresis, LuGre's steady state, exact state update, bad input."""

import numpy as np
import pytest

from pidrobust import DimensionError, ParameterError
from pidrobust.plant.friction import (
    FRICTION_MODELS,
    Dahl,
    LuGre,
    NoFriction,
    Stribeck,
    ViscousCoulomb,
    friction_from_name,
)
from pidrobust.studies import paper

LUGRE = dict(sigma0=1e4, sigma1=50.0, sigma2=0.4, coulomb=1.0, breakaway=1.5, stribeck_velocity=0.1)


def _velocities(rng, shape):
    """Velocities over decades of magnitude, both signs, with exact zeros [rad/s]."""
    v = rng.choice([-1, 1], shape) * 10.0 ** rng.uniform(-8, 2, shape)
    v[rng.random(shape) < 0.05] = 0.0
    return v


# ---------------------------------------------------------------- stateless models
@pytest.mark.parametrize(
    "model",
    [
        ViscousCoulomb(viscous=[1, 0.5], coulomb=[5, 1]),
        ViscousCoulomb(viscous=0.0, coulomb=[5, 1], smoothing=0.01),
        ViscousCoulomb(viscous=[2, 0], coulomb=0.0),
        Stribeck(coulomb=[1, 2], breakaway=[1.5, 2], stribeck_velocity=[0.1, 1], viscous=[0.3, 0]),
        Stribeck(coulomb=1, breakaway=3, smoothing=0.05),
    ],
    ids=["viscous-coulomb", "smooth-coulomb", "viscous-only", "stribeck", "smooth-stribeck"],
)
def test_static_friction_never_injects_energy(model, rng):
    """Static friction dissipates: v_j F_j >= 0 joint by joint for any velocity."""
    v = _velocities(rng, (20000, 2))
    F = model.torque(v, model.initial_state(v.shape))
    assert F.shape == v.shape
    assert np.all(v * F >= 0)


def test_viscous_coulomb_is_eq2_with_zero_at_rest(rng):
    """ViscousCoulomb is Fv v + Fc sgn(v), and zero at exactly zero velocity (no stiction)."""
    model = paper.static_friction()
    v = _velocities(rng, (1000, 2))
    np.testing.assert_array_equal(model.torque(v, None), np.array([1, 1]) * v + np.array([5, 1]) * np.sign(v))
    np.testing.assert_array_equal(model.torque(np.zeros(2), None), [0.0, 0.0])


def test_smooth_coulomb_is_within_half_percent_beyond_three_scales():
    """The tanh variant is within 0.5 % of Fc for |v| > 3 smoothing and is continuous through zero."""
    model = ViscousCoulomb(coulomb=5.0, smoothing=0.01)
    v = np.linspace(0.03, 1, 500)
    assert np.all(np.abs(model.torque(v, None) - 5.0) <= 0.005 * 5.0)
    assert abs(model.torque(np.array([1e-9]), None)[0]) < 1e-5


def test_from_urdf_reads_dynamics_tags(paper_robot):
    """ViscousCoulomb.from_urdf takes Fv from <dynamics damping> and Fc from friction (paper arm: 1, 1 and 5, 1)."""
    model = ViscousCoulomb.from_urdf(paper_robot)
    np.testing.assert_array_equal(model.viscous, [1.0, 1.0])
    np.testing.assert_array_equal(model.coulomb, [5.0, 1.0])


def test_paper_friction_defaults():
    """The paper's parameters: Fc = diag(5, 1), sigma1 = diag(1, 1), Dahl sigma0 = diag(1, 1.2)."""
    static, dahl = paper.static_friction(), paper.dahl_friction()
    np.testing.assert_array_equal(static.coulomb, [5, 1])
    np.testing.assert_array_equal(static.viscous, [1, 1])
    np.testing.assert_array_equal(dahl.sigma0, [1, 1.2])
    np.testing.assert_array_equal(dahl.sigma1, [1, 1])
    np.testing.assert_array_equal(dahl.coulomb, [5, 1])


# ---------------------------------------------------------------- Dahl
def test_dahl_bristle_force_never_exceeds_coulomb(rng):
    """From z = 0, Dahl's |F_d| <= Fc for any velocity sequence and step, driven through advance()."""
    dahl = Dahl(sigma0=[1.0, 1.2], sigma1=[1.0, 1.0], coulomb=[5.0, 1.0])
    z = dahl.initial_state((500, 2))
    np.testing.assert_array_equal(z, 0.0)
    worst = 0.0
    for _ in range(400):
        v = _velocities(rng, (500, 2))
        z = dahl.advance(v, z, 10.0 ** rng.uniform(-5, 0))
        assert np.all(np.abs(z) <= dahl.coulomb)  # z is the bristle force F_d of F = sigma1 v + F_d
        worst = max(worst, float((np.abs(z) / dahl.coulomb).max()))
    np.testing.assert_array_equal(dahl.torque(v, z), dahl.sigma1 * v + z)
    assert worst > 0.99  # the bound is approached: the test can see a violation


def test_dahl_traces_a_closed_hysteresis_loop():
    """Under x = A sin(w t), after transients Dahl's F(x) closes over one period and encloses a positive area."""
    sigma0, fc, amplitude, omega = 100.0, 1.0, 0.05, 2 * np.pi
    dahl = Dahl(sigma0=sigma0, sigma1=0.0, coulomb=fc)
    dt, per_period, periods = 1e-3, 1000, 6
    t = np.arange(per_period * periods) * dt
    v = amplitude * omega * np.cos(omega * t)
    z = np.zeros(1)
    F = np.empty_like(t)
    for n in range(len(t)):
        F[n] = dahl.torque(v[n : n + 1], z)[0]
        z = dahl.advance(v[n : n + 1], z, dt)
    last = slice(per_period * (periods - 1), per_period * periods)
    end = dahl.torque(v[:1], z)[0]  # one period after the last lap's start (v is periodic)
    assert abs(end - F[last.start]) < 1e-6
    np.testing.assert_allclose(F[last], F[per_period * (periods - 2) : last.start], atol=1e-6)
    area = float(np.sum(F[last] * v[last]) * dt)  # the loop integral of F dx
    assert area > 0.5 * fc * amplitude  # dissipative (a Coulomb rectangle would be 4 Fc A)
    up, down = F[last][: per_period // 2], F[last][per_period // 2 :]  # passing x = 0 going up / going down
    assert up[0] > 0.1 * fc and down[0] < -0.1 * fc


def test_dahl_state_derivative_matches_paper_equation(rng):
    """Dahl's dz/dt is sigma0 (v - |v| z / Fc)."""
    dahl = paper.dahl_friction()
    v, z = rng.normal(size=(100, 2)), rng.uniform(-5, 5, (100, 2))
    np.testing.assert_allclose(
        dahl.state_derivative(v, z), dahl.sigma0 * (v - np.abs(v) * z / dahl.coulomb), rtol=1e-14
    )


# ---------------------------------------------------------------- LuGre
def test_lugre_at_constant_velocity_converges_to_stribeck_plus_viscous():
    """At constant v, LuGre's F tends to g(v) sgn(v) + sigma2 v, the stateless Stribeck + viscous model."""
    lugre = LuGre(**LUGRE)
    stribeck = Stribeck(coulomb=1.0, breakaway=1.5, stribeck_velocity=0.1, viscous=0.4)
    v = np.array([-2.0, -0.3, -0.05, 0.02, 0.1, 0.25, 1.0, 3.0])
    z = lugre.initial_state(v.shape)
    for _ in range(2000):
        z = lugre.advance(v, z, 1e-3)
    np.testing.assert_allclose(lugre.torque(v, z), stribeck.torque(v, None), rtol=1e-9)
    np.testing.assert_allclose(lugre.state_derivative(v, z), 0.0, atol=1e-9)
    assert stribeck.torque(np.array([0.01]), None)[0] > stribeck.torque(np.array([1.0]), None)[0]  # Stribeck dip


def _rk4(f, z, dt, substeps):
    h = dt / substeps
    for _ in range(substeps):
        k1 = f(z)
        k2 = f(z + h / 2 * k1)
        k3 = f(z + h / 2 * k2)
        k4 = f(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


@pytest.mark.parametrize(
    "model",
    [LuGre(**LUGRE), Dahl(sigma0=[1.0, 1.2], sigma1=[1, 1], coulomb=[5, 1]), Dahl(sigma0=300.0, coulomb=0.5)],
    ids=["lugre", "dahl-paper", "dahl-stiff"],
)
def test_advance_is_exact_for_held_velocity(model, rng):
    """advance(v, z, dt) equals a fine RK4 integration of state_derivative over the step at held v."""
    v = _velocities(rng, (200, 2)) / 10
    scale = model.coulomb / model.sigma0 if isinstance(model, LuGre) else model.coulomb
    z = rng.uniform(-1.5, 1.5, (200, 2)) * scale
    dt = 1e-3
    fine = _rk4(lambda zz: model.state_derivative(v, zz), z, dt, 2000)
    np.testing.assert_allclose(model.advance(v, z, dt), fine, rtol=1e-9, atol=1e-12 * np.max(scale))


def test_stateful_models_expose_their_state():
    """Dahl and LuGre have one state per joint starting at zero; stateless models have none."""
    for model in (Dahl(), LuGre()):
        assert model.state_size == 1
        np.testing.assert_array_equal(model.initial_state((3, 2)), np.zeros((3, 2)))
    for model in (NoFriction(), ViscousCoulomb(1, 1), Stribeck(coulomb=1, breakaway=1)):
        assert model.state_size == 0 and model.initial_state((3, 2)).shape == (3, 0)
        z = model.initial_state((2,))
        assert model.advance(np.ones(2), z, 1e-3) is z


# ---------------------------------------------------------------- names and bad input
_PARAMETERS = {
    ViscousCoulomb: ({}, ["viscous", "coulomb", "smoothing"]),
    Stribeck: (
        {"coulomb": 1.0, "breakaway": 1.5},
        ["coulomb", "breakaway", "stribeck_velocity", "viscous", "smoothing"],
    ),
    Dahl: ({}, ["sigma0", "sigma1", "coulomb"]),
    LuGre: ({}, ["sigma0", "sigma1", "sigma2", "coulomb", "breakaway", "stribeck_velocity"]),
}
_CASES = [(cls, p) for cls, (_, params) in _PARAMETERS.items() for p in params]


@pytest.mark.parametrize("cls, param", _CASES, ids=[f"{c.__name__}-{p}" for c, p in _CASES])
@pytest.mark.parametrize("value", [-1.0, np.nan, np.inf, [1.0, -0.5]], ids=["negative", "nan", "inf", "one-negative"])
def test_bad_coefficient_is_parameter_error_naming_it(cls, param, value):
    """A negative or non-finite friction coefficient raises ParameterError naming it."""
    base = dict(_PARAMETERS[cls][0])
    if param == "smoothing" and isinstance(value, list):
        value = -1.0
    with pytest.raises(ParameterError, match=param):
        cls(**{**base, param: value})


@pytest.mark.parametrize("cls, param", _CASES, ids=[f"{c.__name__}-{p}" for c, p in _CASES])
def test_badly_shaped_coefficient_is_dimension_error_naming_it(cls, param):
    """A coefficient with too many dimensions, or the wrong joint count for the robot, raises DimensionError naming it."""
    base = dict(_PARAMETERS[cls][0])
    with pytest.raises(DimensionError, match=param):
        cls(**{**base, param: np.ones((2, 2, 2))})
    if param == "smoothing":
        with pytest.raises((DimensionError, ParameterError), match="smoothing"):
            cls(**{**base, param: [0.1, 0.1]})  # one velocity scale, not per joint
        return
    value = np.full(3, 2.0) if param != "coulomb" else np.full(3, 1.0)
    model = cls(**{**base, param: value})
    with pytest.raises(DimensionError, match=f"friction {param}.*3 entries"):
        model.check_joints(2)
    model.check_joints(3)


def test_breakaway_below_coulomb_is_refused():
    """Stribeck and LuGre refuse a breakaway level Fs < Fc."""
    for cls in (Stribeck, LuGre):
        with pytest.raises(ParameterError, match="Fs .* must be >= Coulomb"):
            cls(coulomb=2.0, breakaway=1.0)


def test_friction_from_name():
    """friction_from_name builds each model; unknown names list the valid ones; unknown parameters are ParameterError."""
    assert set(FRICTION_MODELS) == {"none", "static", "stribeck", "dahl", "lugre"}
    assert isinstance(friction_from_name("dahl", sigma0=2.0), Dahl)
    assert friction_from_name("lugre").name == "lugre"
    with pytest.raises(ParameterError, match="unknown friction model 'coulomb'.*none, static, stribeck, dahl, lugre"):
        friction_from_name("coulomb")
    with pytest.raises(ParameterError, match="friction 'dahl'.*sigma9"):
        friction_from_name("dahl", sigma9=1.0)


def test_describe_rebuilds_the_model(rng):
    """describe() holds every parameter: the model rebuilt from it gives the same torque."""
    v, z = rng.normal(size=(50, 2)), rng.normal(size=(50, 2)) * 1e-4
    for model in (paper.static_friction(), paper.dahl_friction(), LuGre(**LUGRE), Stribeck(coulomb=1, breakaway=2)):
        params = model.describe()
        rebuilt = friction_from_name(params.pop("type"), **params)
        np.testing.assert_array_equal(rebuilt.torque(v, z), model.torque(v, z))
