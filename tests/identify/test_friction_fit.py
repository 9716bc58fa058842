"""The nonlinear friction curves: fitted back from their own torques, and simulated as fitted."""

import numpy as np
import pytest

from pidrobust.identify.friction_fit import curve, fit_curve
from pidrobust.plant.friction import Sigmoid, Stribeck


@pytest.mark.parametrize(
    ("form", "true"),
    [("sigmoid", np.array([1.2, 12.0, 0.03])), ("stribeck", np.array([0.5, 0.8, 0.15, 0.3]))],
)
def test_curve_is_fitted_back(form, true):
    """A curve's own torques plus 1 % noise give its parameters back within 3 %, with standard errors."""
    rng = np.random.default_rng(0)
    v = rng.uniform(-1.5, 1.5, 4000)
    tau = curve(form, true, v)
    tau = tau + 0.01 * np.std(tau) * rng.standard_normal(v.size)
    params, se, rms = fit_curve(form, v, tau, viscous=0.2, coulomb=0.5, dead_band=0.01)
    np.testing.assert_allclose(params[:2], true[:2], rtol=0.03)
    assert np.all(np.isfinite(se)) and rms < 0.02 * np.std(tau)
    if form == "stribeck":
        assert params[1] >= params[0]  # breakaway never below Coulomb


def test_simulated_friction_is_the_fitted_curve():
    """The plant's Sigmoid and Stribeck models give the torque of the curves the fit uses."""
    v = np.linspace(-2, 2, 101)[:, None] * np.ones(2)
    phi = np.array([[1.0, 10.0, 0.02], [0.5, 30.0, -0.01]])
    model = Sigmoid(phi1=phi[:, 0], phi2=phi[:, 1], phi3=phi[:, 2])
    expected = np.stack([curve("sigmoid", phi[j], v[:, j]) for j in range(2)], axis=1)
    np.testing.assert_allclose(model.torque(v, model.initial_state(v.shape)), expected, atol=1e-12)
    assert model.kernel_parameters() is None  # the generic (Python) path
    s = np.array([0.5, 0.8, 0.15, 0.3])
    st = Stribeck(coulomb=s[0], breakaway=s[1], stribeck_velocity=s[2], viscous=s[3])
    np.testing.assert_allclose(st.torque(v[:, 0], None), curve("stribeck", s, v[:, 0]), atol=1e-12)
