"""The identified model is a robot: ``pidrobust identify --out DIR`` writes model.toml, and
``--model DIR/model.toml`` (``load_robot(..., model=)``, the spec key ``model``) gives every command the
identified inertias, armature and friction."""

import json

import numpy as np
import pinocchio as pin
import pytest

import pidrobust
from pidrobust.cli.main import main
from pidrobust.exceptions import ParameterError
from pidrobust.io.scenario_spec import build_scenario

from ._logs import DEAD_BAND, known_friction, simulated_log


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """A UR5 log identified through the command line: (folder, the printed JSON)."""
    folder = tmp_path_factory.mktemp("identify")
    truth = pidrobust.load_robot("ur5", armature=np.linspace(0.05, 0.01, 6))
    log, _ = simulated_log(truth, known_friction(truth), duration=8.0, dt=2e-4)
    np.savez(folder / "log.npz", t=log.t, q=log.q, v=log.v, tau=log.tau)
    args = ["identify", str(folder / "log.npz"), "--robot", "ur5", "--armature", "--cutoff", "100"]
    args += ["--dead-band", str(DEAD_BAND), "--out", str(folder / "out"), "--json"]
    return folder, args


@pytest.fixture
def model_path(identified):
    """The model.toml the command writes (run once per module)."""
    folder, args = identified
    if not (folder / "out" / "model.toml").exists():
        assert main(args) == 0
    return folder / "out" / "model.toml"


def test_identify_writes_the_folder(identified, capsys):
    """The command exits 0, prints per-joint RMS [N m] and relative RMS, and writes model.toml, the URDF
    and report.html with its PNGs."""
    folder, args = identified
    assert main(args) == 0
    printed = json.loads(capsys.readouterr().out)
    assert len(printed["residuals"]["fit"]["rms"]) == 6 and len(printed["residuals"]["fit"]["relative"]) == 6
    names = {p.name for p in (folder / "out").iterdir()}
    assert {"model.toml", "robot.urdf", "report.html", "torque_fit.png", "friction.png"} <= names
    assert "sha256" in (folder / "out" / "model.toml").read_text()


def _typed_in(path):
    """The robot and friction spec with the model file's values typed in by hand."""
    model = pidrobust.load_robot("ur5").copy()
    ident = json.loads((path.parent / "identification.json").read_text())
    text = path.read_text()
    import tomllib

    data = tomllib.loads(text)
    for table in data["bodies"].values():
        j = model.model.getJointId(table["joint"])
        model.model.inertias[j] = pin.Inertia.FromDynamicParameters(np.array(table["parameters"]))
    model.data = model.model.createData()
    fr = data["friction"]["viscous-coulomb"]
    friction = "static:viscous=" + ",".join(map(repr, fr["viscous"])) + ",coulomb=" + ",".join(map(repr, fr["coulomb"]))
    return model, data["armature"]["values"], friction, ident


def test_simulated_run_of_model_equals_typed_in_values(model_path):
    """A run with model = DIR/model.toml equals the same run with its values typed in, to 1e-12 rad."""
    path = model_path
    robot, armature, friction, _ = _typed_in(path)
    base = {"duration": 0.5, "controller": "computed-torque", "dt": 1e-4}
    a = pidrobust.simulate(build_scenario({**base, "robot": "ur5", "model": str(path)}))
    b = pidrobust.simulate(build_scenario({**base, "robot": robot, "armature": armature, "friction": friction}))
    assert np.abs(np.array(a.q) - np.array(b.q)).max() <= 1e-12
    assert np.abs(np.array(a.tau_friction)).max() > 0  # the identified friction acts


def test_load_robot_with_model_carries_its_values(model_path):
    """load_robot(model=) has the file's armature and inertias; another arm's file is refused by name."""
    path = model_path
    robot, armature, _, _ = _typed_in(path)
    loaded = pidrobust.load_robot("ur5", model=path)
    np.testing.assert_array_equal(loaded.armature, armature)
    assert loaded.fingerprint() == robot.with_armature(armature).fingerprint()
    with pytest.raises(ParameterError, match="identified on joints"):
        pidrobust.load_robot("panda", lock_fingers=True, model=path)


def test_simulate_command_takes_model(model_path, capsys):
    """``pidrobust simulate --robot ur5 --model DIR/model.toml`` runs with the identified friction."""
    capsys.readouterr()
    path = model_path
    code = main(["simulate", "--robot", "ur5", "--model", str(path), "--duration", "0.2", "--json"])
    assert code == 0
    settings = json.loads(capsys.readouterr().out)["settings"]
    assert settings["friction"]["type"] == "static"


def test_unexcited_joint_is_named(tmp_path, capsys):
    """A log where a joint never moves: exit 2, one line naming that joint's parameters, nothing written."""
    truth = pidrobust.load_robot("ur5")
    log, _ = simulated_log(truth, known_friction(truth), duration=3.0, dt=2e-4)
    q, v = np.array(log.q), np.array(log.v)
    q[:, 5], v[:, 5] = q[0, 5], 0.0
    np.savez(tmp_path / "still.npz", t=log.t, q=q, v=v, tau=log.tau)
    code = main(["identify", str(tmp_path / "still.npz"), "--robot", "ur5", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "wrist_3_joint" in err and "does not excite" in err
    assert not (tmp_path / "out").exists()


def test_payload_model_loads_with_its_payload(tmp_path):
    """A payload identified with the arm frozen, written to model.toml, loads as the arm plus that
    payload on its link (the total mass grows by the identified mass); its sigmoid-free friction runs."""
    from pidrobust.identify.model_file import model_toml

    arm = pidrobust.load_robot("ur5", armature=np.linspace(0.05, 0.01, 6))
    loaded = arm.with_payload("tool0", 1.0, com=(0.0, 0.0, 0.05))
    log, _ = simulated_log(loaded, known_friction(arm), duration=5.0, dt=2e-4, seed=3)
    ident = pidrobust.identify(log, arm, payload="tool0", dead_band=DEAD_BAND, cutoff=100.0)
    (tmp_path / "model.toml").write_text(model_toml(ident))
    robot = pidrobust.load_robot("ur5", model=tmp_path / "model.toml")
    added = sum(Y.mass for Y in robot.model.inertias) - sum(Y.mass for Y in arm.model.inertias)
    assert abs(added - ident.fitted.payload["mass"]) < 1e-9 and abs(added - 1.0) < 0.03
    np.testing.assert_allclose(robot.armature, arm.armature)  # armature not fitted: the arm's


def test_sigmoid_model_simulates_through_the_generic_path(model_path, tmp_path):
    """A model file whose friction form is the sigmoid simulates with that friction (the Python
    friction path): its logged friction torque is the curve at the logged velocity."""
    text = model_path.read_text().replace('friction_form = "viscous-coulomb"', 'friction_form = "sigmoid"')
    text += "\n[friction.sigmoid]\nphi1 = [1.0, 1.0, 0.8, 0.3, 0.3, 0.3]\nphi2 = [10.0, 10.0, 10.0, 20.0, 20.0, 20.0]\n"
    text += "phi3 = [0.01, 0.0, -0.01, 0.0, 0.0, 0.0]\n"
    (tmp_path / "model.toml").write_text(text)
    spec = {"robot": "ur5", "model": str(tmp_path / "model.toml"), "duration": 0.2, "controller": "computed-torque"}
    scenario = build_scenario(spec)
    assert scenario.friction.name == "sigmoid"
    r = pidrobust.simulate(scenario)
    expected = scenario.friction.torque(np.array(r.v), None)
    np.testing.assert_allclose(np.array(r.tau_friction), expected, atol=1e-12)


def test_bad_model_file_is_refused_in_one_line(tmp_path):
    """A missing model file, another format, or a malformed table: ParameterError naming the file."""
    with pytest.raises(ParameterError, match="does not exist"):
        pidrobust.load_robot("ur5", model=tmp_path / "missing.toml")
    (tmp_path / "other.toml").write_text('format = "something-else"\n')
    with pytest.raises(ParameterError, match="not a pidrobust identified model"):
        pidrobust.load_robot("ur5", model=tmp_path / "other.toml")
    (tmp_path / "bad.toml").write_text(
        'format = "pidrobust-identified-1"\njoints = ["a"]\n[armature]\nvalues = ["x"]\n'
    )
    with pytest.raises(ParameterError, match=r"\[armature\]"):
        pidrobust.load_robot("ur5", model=tmp_path / "bad.toml")
    with pytest.raises(ParameterError, match="'model'"):
        build_scenario({"robot": "ur5", "model": 3})
