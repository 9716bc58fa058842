"""Issue 35, "logged in closed loop": the closed-loop output-error refinement (DIDIM,
``identify(..., refine="closed-loop", spec=...)``, ``pidrobust identify --refine closed-loop --spec``)
on a UR5 log recorded under the toolkit's robust PID with position noise, v from the logged q."""

from __future__ import annotations

import numpy as np
import pytest

import pidrobust
from pidrobust.exceptions import ParameterError
from pidrobust.identify.excitation import design_excitation
from pidrobust.io.log_writer import sensor_log, write_log
from pidrobust.io.logs import JointLog
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.model.trajectory import save_trajectory_csv
from tests.cli.test_cli_options import run

ARMATURE = [0.05, 0.04, 0.03, 0.02, 0.015, 0.01]
VISCOUS = np.array([1.5, 1.4, 1.2, 0.3, 0.28, 0.26])
COULOMB = np.array([2.2, 2.4, 2.0, 0.45, 0.5, 0.55])
NOISE, DURATION, DEAD_BAND = 1e-4, 6.0, 0.05


def _values(x) -> str:
    return ",".join(repr(float(v)) for v in x)


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    """The run's spec, its log (the log's own noise draws, no velocity: v from the logged q) as a
    JointLog and as a CSV file, and the robot."""
    folder = tmp_path_factory.mktemp("closed_loop")
    ur5 = pidrobust.load_robot("ur5")
    excite = design_excitation(ur5, duration=DURATION, starts=1, iterations=40, seed=0)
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
        "seed": 1,
    }
    scenario = build_scenario(spec)
    t, q, _, tau, names = sensor_log(pidrobust.simulate(scenario), scenario.measurement, 0.05, 1)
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


def _friction_errors(ident) -> np.ndarray:
    """The worst relative error of the viscous and of the Coulomb levels over the joints, (2,)."""
    f = ident.fitted.friction
    return np.array([np.max(np.abs(f[:, 0] / VISCOUS - 1)), np.max(np.abs(f[:, 1] / COULOMB - 1))])


@pytest.fixture(scope="module")
def fits(loop):
    kw = {"armature": True, "dead_band": DEAD_BAND}
    plain = pidrobust.identify(loop["log"], loop["robot"], **kw)
    refined = pidrobust.identify(loop["log"], loop["robot"], refine="closed-loop", spec=loop["spec"], **kw)
    return plain, refined


def test_refinement_reduces_the_friction_error(fits):
    """On the closed-loop log, the refined viscous and Coulomb levels are closer to the truth (worst
    joint) than the least-squares fit's, and the refinement lowered its own torque output error."""
    plain, refined = fits
    r = refined.refinement
    assert r.iterations >= 1, r.stopped
    assert np.sqrt(np.mean(r.torque_error_after**2)) < np.sqrt(np.mean(r.torque_error_before**2))
    assert np.all(_friction_errors(refined) < _friction_errors(plain)), (
        _friction_errors(plain),
        _friction_errors(refined),
    )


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
