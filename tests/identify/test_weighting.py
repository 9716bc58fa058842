"""The fit weighted by joint: each joint's rows divided by its equation-error std from a first plain
pass. Samples are exact (q, v, a of a multi-sine, torques by inverse dynamics + friction) with white
noise of a different size on every joint, so the fit's only error is the noise."""

import numpy as np
import pytest

import pidrobust
from pidrobust.identify.model_file import model_toml
from pidrobust.identify.preprocess import Samples

#: Torque noise std per joint [N m]: the wrist 100x quieter than the shoulder.
NOISE = np.array([0.3, 0.3, 0.1, 0.01, 0.003, 0.003])


def _samples(robot, seed: int, n: int = 6000) -> tuple[Samples, np.ndarray]:
    """(n samples at 1 kHz with NOISE on the torque, the noise-free torque (n, nv))."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    w = 2 * np.pi * np.array([0.3, 0.7, 1.3])[:, None] * (1 + 0.07 * np.arange(robot.nv))
    phase = rng.uniform(0, 2 * np.pi, (3, robot.nv))
    arg = w[None] * t[:, None, None] + phase[None]
    q = np.asarray(robot.q_home) + 0.4 * np.sin(arg).sum(axis=1)
    v = 0.4 * (w * np.cos(arg)).sum(axis=1)
    a = -0.4 * (w**2 * np.sin(arg)).sum(axis=1)
    exact = np.array([robot.inverse_dynamics(*s) for s in zip(q, v, a, strict=True)]) + 0.5 * v + np.sign(v)
    tau = exact + NOISE * rng.standard_normal(exact.shape)
    return Samples(t, q, v, a, tau, tau), exact


@pytest.fixture(scope="module")
def fits():
    robot = pidrobust.load_robot("ur5", armature=0.02)
    fit_samples, _ = _samples(robot, 0)
    check, exact = _samples(robot, 1)
    out = {}
    for weighted in (True, False):
        ident = pidrobust.identify(fit_samples, robot, armature=True, dead_band=0.05, weighted=weighted)
        error = ident.fitted.predict(robot, check) - exact
        out[weighted] = (ident, np.sqrt(np.mean(error**2, axis=0)))
    return out


def test_joint_sigma_estimates_each_joints_noise(fits):
    """The first pass's per-joint equation-error std is each joint's injected noise within 5 %."""
    for weighted in (True, False):
        np.testing.assert_allclose(fits[weighted][0].fitted.joint_sigma, NOISE, rtol=0.05)


def test_weighting_predicts_the_quiet_joints_better(fits):
    """On another motion the weighted model's torque error on the two quiet wrist joints is below the
    unweighted one's and within a fifth of their noise; no joint's error is above a third of its noise
    more than the unweighted one's."""
    weighted, plain = fits[True][1], fits[False][1]
    assert np.all(weighted[-2:] < plain[-2:]), (weighted, plain)
    assert np.all(weighted[-2:] <= 0.2 * NOISE[-2:]), weighted / NOISE
    assert np.all(weighted <= plain + NOISE / 3), (weighted / NOISE, plain / NOISE)


def test_settings_say_whether_weighted(fits):
    """The result's settings carry the choice (model.toml and the JSON write them)."""
    assert fits[True][0].to_dict()["settings"]["weighted"] is True
    assert fits[False][0].to_dict()["settings"]["weighted"] is False
    assert "weighted = false" in model_toml(fits[False][0])


def test_cli_unweighted(tmp_path, capsys):
    """``identify --unweighted`` fits every row alike and says so in its JSON."""
    import json

    from pidrobust.cli.main import main

    robot = pidrobust.load_robot("ur5")
    s, _ = _samples(robot, 2, n=3000)
    np.savez(tmp_path / "log.npz", t=s.t, q=s.q, v=s.v, tau=s.tau)
    capsys.readouterr()
    args = ["identify", str(tmp_path / "log.npz"), "--robot", "ur5", "--cutoff", "50", "--dead-band", "0.05"]
    assert main([*args, "--unweighted", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["settings"]["weighted"] is False
