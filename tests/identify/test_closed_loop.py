"""Issue 35, "logged in closed loop": the closed-loop output-error refinement (DIDIM,
``identify(..., refine="closed-loop", spec=...)``, ``pidrobust identify --refine closed-loop --spec``)
on a UR5 log recorded under the toolkit's robust PID with 1e-4 rad of position noise, the log
holding the controller's own draws, v from the logged q: one seed of
``benchmarks/closed_loop_bias.py --noise 1e-4`` (there the refinement lowered the inertial base
parameters' error on all 6 seeds of this log)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pidrobust
from pidrobust.exceptions import ParameterError
from pidrobust.identify.excitation import design_excitation
from pidrobust.identify.regressor import INERTIAL_NAMES, inertial_parameters
from pidrobust.io.log_writer import sensor_log, write_log
from pidrobust.io.logs import JointLog
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.model.trajectory import save_trajectory_csv
from tests.cli.test_cli_options import run

ARMATURE = [0.05, 0.04, 0.03, 0.02, 0.015, 0.01]
VISCOUS = np.array([1.5, 1.4, 1.2, 0.3, 0.28, 0.26])
COULOMB = np.array([2.2, 2.4, 2.0, 0.45, 0.5, 0.55])
NOISE, DURATION, DEAD_BAND, SEED = 1e-4, 9.0, 0.05, 2


def _values(x) -> str:
    return ",".join(repr(float(v)) for v in x)


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    """The run's spec, its log (the log's own noise draws, no velocity: v from the logged q) as a
    JointLog and as a CSV file, and the robot."""
    folder = tmp_path_factory.mktemp("closed_loop")
    ur5 = pidrobust.load_robot("ur5")
    excite = design_excitation(ur5, duration=DURATION, starts=1, iterations=200, seed=0, time_limit=600)
    trajectory = folder / "excite.csv"
    save_trajectory_csv(trajectory, excite.times, excite.q, ur5.joint_names, excite.v, excite.a)
    spec = {
        "robot": "ur5",
        "trajectory": str(trajectory),
        "duration": DURATION,
        "dt": 1e-4,
        "log_every": 10,
        "armature": _values(ARMATURE),
        "friction": f"static:viscous={_values(VISCOUS)},coulomb={_values(COULOMB)},smoothing=0.01",
        "noise": NOISE,
        "resolution": 2.0**-16,
        "seed": SEED,
    }
    scenario = build_scenario(spec)
    result = pidrobust.simulate(scenario)
    t, q, _, tau, names = sensor_log(result, scenario.measurement, 0.05, SEED, draws="controller")
    path = write_log(folder / "log.csv", t, q, None, tau, names)
    spec_file = folder / "run.toml"
    spec_file.write_text("\n".join(f"{k} = {v!r}" for k, v in spec.items()).replace("'", '"') + "\n")
    return {
        "spec": spec,
        "spec_file": spec_file,
        "log": JointLog(t, q, None, tau, names, "closed loop"),
        "path": path,
        "robot": ur5,
    }


def _errors(ident) -> np.ndarray:
    """(||b - b_true|| / ||b_true|| of the inertial base parameters, the joints' median relative
    error of the Coulomb levels)."""
    f = ident.fitted
    truth = ident.robot.with_armature(ARMATURE)
    theta = np.zeros(f.layout.size)
    theta[f.layout.block("inertial")] = inertial_parameters(truth)
    for block, values in (("armature", ARMATURE), ("viscous", VISCOUS), ("coulomb", COULOMB)):
        theta[f.layout.block(block)] = values
    inertial = [i for i, n in enumerate(f.base.names) if n.split(" ")[0].split(".")[-1] in INERTIAL_NAMES]
    b, b_true = f.base_values[inertial], f.base.base_parameters(theta)[inertial]
    return np.array(
        [np.linalg.norm(b - b_true) / np.linalg.norm(b_true), np.median(np.abs(f.friction[:, 1] / COULOMB - 1))]
    )


@pytest.fixture(scope="module")
def fits(loop):
    kw = {"armature": True, "dead_band": DEAD_BAND}
    plain = pidrobust.identify(loop["log"], loop["robot"], **kw)
    refined = pidrobust.identify(loop["log"], loop["robot"], refine="closed-loop", spec=loop["spec"], **kw)
    return plain, refined


def test_refinement_reduces_the_error(fits):
    """On the closed-loop log, the refined inertial base parameters and Coulomb levels are closer to
    the truth than the least-squares fit's, and the refinement lowered its own torque output error."""
    plain, refined = fits
    r = refined.refinement
    assert r.iterations >= 1, r.stopped
    assert np.sqrt(np.mean(r.torque_error_after**2)) < np.sqrt(np.mean(r.torque_error_before**2))
    assert np.all(_errors(refined) < _errors(plain)), (_errors(plain), _errors(refined))


def test_refinement_starts_from_the_urdf_when_the_fit_cannot_be_simulated(loop, fits):
    """A least-squares model whose loop the spec's period cannot hold (its links 100x lighter) is
    not simulated: the refinement starts from the model the spec's law was designed on (the spec's
    arm and armature), says so, and returns a fit."""
    from pidrobust.identify.closed_loop import closed_loop_scenario, design_model, refine_closed_loop

    plain = fits[0]
    theta = plain.fitted.theta.copy()
    theta[plain.fitted.layout.block("inertial")] *= 0.01
    light = dataclasses.replace(plain, fitted=dataclasses.replace(plain.fitted, theta=theta))
    settings = {"cutoff": 10.0, "rate": None, "decimate": 1}
    np.testing.assert_array_equal(design_model(loop["spec"], None).armature, ARMATURE)
    scenario = closed_loop_scenario(loop["spec"])  # built once, as identify() passes it
    fitted, refinement = refine_closed_loop(
        light, loop["log"], loop["spec"], prepare_settings=settings, iterations=1, scenario=scenario
    )
    assert any("cannot be simulated" in n and "the model the law was designed on" in n for n in refinement.notes)
    assert refinement.iterations == 1 and fitted is not light.fitted


def test_refinement_is_reported(fits):
    """The result's dict and its notes say what the refinement did; a plain fit has none."""
    plain, refined = fits
    assert plain.refinement is None and plain.to_dict()["refinement"] is None
    d = refined.to_dict()["refinement"]
    assert d["method"].startswith("closed-loop output error")
    assert len(d["torque_error"]) >= d["iterations"] + 1
    assert any("closed-loop refinement" in n for n in refined.notes)


def test_same_seed_same_refinement(loop, fits):
    """The same log and spec give the identical refined parameters."""
    again = pidrobust.identify(
        loop["log"], loop["robot"], armature=True, dead_band=DEAD_BAND, refine="closed-loop", spec=loop["spec_file"]
    )
    np.testing.assert_array_equal(again.fitted.theta, fits[1].fitted.theta)


def test_refinement_needs_the_run(loop):
    """Without a spec the refinement names what is missing (law, gains, reference; --spec); an
    unknown refinement lists the valid ones; a spec without refine is refused; two logs are refused."""
    with pytest.raises(ParameterError, match=r"law, gains and reference.*--spec"):
        pidrobust.identify(loop["log"], loop["robot"], refine="closed-loop")
    with pytest.raises(ParameterError, match="valid: closed-loop"):
        pidrobust.identify(loop["log"], loop["robot"], refine="didim", spec=loop["spec"])
    with pytest.raises(ParameterError, match="refine='closed-loop'"):
        pidrobust.identify(loop["log"], loop["robot"], spec=loop["spec"])
    with pytest.raises(ParameterError, match="give one log, got 2"):
        pidrobust.identify([loop["log"], loop["log"]], loop["robot"], refine="closed-loop", spec=loop["spec"])


def test_refinement_refuses_a_spec_of_another_arm(loop):
    """A spec whose arm has other joints than the identified robot is refused, naming both."""
    with pytest.raises(ParameterError, match="the spec's arm has joints"):
        pidrobust.identify(loop["log"], loop["robot"], refine="closed-loop", spec={"robot": "paper", "duration": 1.0})


def test_cli_refine_without_spec_exits_2(loop, capsys):
    """``identify --refine closed-loop`` without --spec exits 2 with one line naming --spec."""
    code, _, err = run(["identify", str(loop["path"]), "--robot", "ur5", "--refine", "closed-loop"], capsys)
    assert code == 2
    assert "--spec" in err and len(err.strip().splitlines()) == 1


def test_cli_log_without_torque_exits_2(loop, tmp_path, capsys):
    """A log without torque exits 2 with one line naming the missing torque."""
    log = loop["log"]
    header = "t," + ",".join(f"q[{n}]" for n in log.joint_names)
    rows = np.column_stack([log.t, log.q])[:400]
    path = tmp_path / "no_tau.csv"
    np.savetxt(path, rows, delimiter=",", header=header, comments="")
    argv = ["identify", str(path), "--robot", "ur5", "--refine", "closed-loop", "--spec", str(loop["spec_file"])]
    code, _, err = run(argv, capsys)
    assert code == 2
    assert "no torque" in err and len(err.strip().splitlines()) == 1


def test_cli_refine_prints_the_output_error(loop, tmp_path, capsys):
    """``identify --refine closed-loop --spec RUN.toml --out DIR`` prints the refinement's line and
    writes it into identification.json and report.html."""
    out = tmp_path / "ident"
    argv = ["identify", str(loop["path"]), "--robot", "ur5", "--armature", "--dead-band", repr(DEAD_BAND)]
    code, text, err = run(
        [*argv, "--refine", "closed-loop", "--spec", str(loop["spec_file"]), "--out", str(out)], capsys
    )
    assert code == 0, err
    assert "closed-loop refinement:" in text and "torque output error" in text
    assert "Closed-loop refinement" in (out / "report.html").read_text(encoding="utf-8")
    assert '"refinement": {' in (out / "identification.json").read_text(encoding="utf-8").replace("\n", "")


@pytest.mark.parametrize(
    ("form", "values", "kind"),
    [
        ("viscous-coulomb", [[0.5, 1.0], [0.3, 2.0]], "ViscousCoulomb"),
        ("stribeck", [[1.0, 1.5, 0.1, 0.2], [2.0, 1.0, 0.0, 0.3]], "Stribeck"),
        ("sigmoid", [[3.0, 20.0, -0.01], [1.0, 5.0, 0.02]], "Sigmoid"),
    ],
)
def test_friction_model_simulates_the_fitted_curve(form, values, kind):
    """The plant friction the refinement simulates gives the fitted form's torque (a breakaway
    below Coulomb raised to it, a zero Stribeck velocity to 1e-6 rad/s)."""
    from types import SimpleNamespace

    from pidrobust.identify.closed_loop import friction_model
    from pidrobust.identify.fit import Settings
    from pidrobust.identify.friction_fit import curve

    fitted = SimpleNamespace(settings=Settings(friction=form), friction=np.array(values))
    model = friction_model(fitted)
    assert type(model).__name__ == kind
    v = np.array([[0.3, -0.5], [1.2, 0.8]])
    tau = model.torque(v, np.zeros_like(v))
    simulated = [list(x) for x in values]
    if form == "stribeck":  # joint 2: breakaway 1.0 < Coulomb 2.0 and vs 0 are repaired
        simulated[1] = [2.0, 2.0, 1e-6, 0.3]
    expected = np.column_stack([curve(form, np.array(simulated[j]), v[:, j]) for j in range(2)])
    np.testing.assert_allclose(tau, expected, rtol=1e-12)


def test_identify_reads_with_the_columns_given(loop, tmp_path):
    """identify(columns=...) reads the log with that map (here one leaving the logged v out: v then
    comes from the differences of q), as --columns does."""
    log = loop["log"]
    path = write_log(tmp_path / "with_v.csv", log.t, log.q, np.gradient(log.q, log.t, axis=0), log.tau, log.joint_names)
    kw = {"armature": True, "dead_band": DEAD_BAND}
    plain = pidrobust.identify(path, loop["robot"], **kw)
    mapped = pidrobust.identify(path, loop["robot"], columns="t=t,q=q[{joint}],tau=tau[{joint}]", **kw)
    assert not any("no logged velocity" in n for n in plain.notes)
    assert any("no logged velocity" in n for n in mapped.notes)
