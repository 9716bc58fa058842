"""``analyze montecarlo --model DIR/model.toml``: plants drawn from the identification's standard
errors (diagonal), run under the gains designed on the nominal identified model, compared per joint
with the design's worst-corner prediction."""

import json

import numpy as np
import pytest

import pidrobust
from pidrobust.cli.main import main
from pidrobust.identify.model_file import model_toml
from pidrobust.model.identified import read_identified
from pidrobust.studies.analysis.montecarlo_identified import PARAMETERS, draw_identified

from ._logs import DEAD_BAND, known_friction, simulated_log


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    """A UR5 identified (armature and friction) from a short simulated log: its model.toml."""
    folder = tmp_path_factory.mktemp("mc-model")
    truth = pidrobust.load_robot("ur5", armature=np.linspace(0.05, 0.01, 6))
    log, _ = simulated_log(truth, known_friction(truth), duration=6.0, dt=2e-4)
    arm = pidrobust.load_robot("ur5")
    ident = pidrobust.identify(log, arm, armature=True, dead_band=DEAD_BAND, cutoff=100.0)
    path = folder / "model.toml"
    path.write_text(model_toml(ident))
    return path


def _run(model_path, capsys, seed=0):
    args = ["analyze", "montecarlo", "--robot", "ur5", "--model", str(model_path), "--samples", "8"]
    assert main([*args, "--duration", "1", "--seed", str(seed), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_montecarlo_model_runs_and_compares_with_the_worst_corner(model_path, capsys):
    out = _run(model_path, capsys)
    m = out["settings"]["model"]
    assert m["covariance"].startswith("diagonal") and m["finished"] == 8 == len(m["draws"])
    assert m["statuses"] == {"ok": 8}
    assert len(m["actual_max_abs_error"]) == 6 and len(m["share_within_1_5"]) == 6
    assert all(0 <= s <= 1 for s in m["share_within_1_5"])
    assert all(b >= n for b, n in zip(m["predicted_error_box"], m["predicted_error"], strict=True))
    assert out["summary"][0]["controller"] == "robust-pid" and out["summary"][0]["finished"] == 8
    # the runs' draws are `draw_identified`'s; same seed, same draws; another seed, others
    assert m["draws"] == [s.row() for s in draw_identified(read_identified(model_path), 8, seed=0)]
    assert _run(model_path, capsys)["settings"]["model"]["draws"] == m["draws"]
    assert _run(model_path, capsys, seed=1)["settings"]["model"]["draws"] != m["draws"]


def test_draws_spread_by_the_standard_errors(model_path):
    """Over 400 draws the sample std of each drawn parameter is within a factor 2 of its se (where
    the se is not small against the nominal, so that the clip at 0 does not narrow the spread)."""
    model = read_identified(model_path)
    drawn = draw_identified(model, 400, seed=3)
    centre = {"armature": model.armature, **model.friction["viscous-coulomb"]}
    checked = 0
    for key in PARAMETERS:
        values = np.array([getattr(s, key) for s in drawn])
        assert np.all(values >= 0)
        se = model.se[key]
        wide = (se > 0) & (se < 0.3 * centre[key])
        std = values.std(axis=0)
        assert np.all((std[wide] > se[wide] / 2) & (std[wide] < 2 * se[wide])), (key, std, se)
        assert np.all(std[se == 0] < 1e-12)  # a zero se: not drawn
        checked += int(wide.sum())
    assert checked >= 6


def test_model_without_standard_errors_is_refused_in_one_line(model_path, tmp_path, capsys):
    lines = [x for x in model_path.read_text().splitlines() if not x.startswith("se")]
    bare = tmp_path / "bare.toml"
    bare.write_text("\n".join(lines) + "\n")
    code = main(["analyze", "montecarlo", "--robot", "ur5", "--model", str(bare), "--samples", "2"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "bare.toml" in err and "standard errors" in err


def test_payload_mass_is_drawn_and_simulated(model_path, tmp_path):
    """With an identified payload of 1 kg +- 0.1 kg, the draws' masses spread by about 0.1 kg and
    each draw's plant carries the drawn mass at the identified centre of mass."""
    from pidrobust.io.scenario_spec import build_scenario

    text = model_path.read_text() + (
        '\n[payload]\nlink = "tool0"\nmass = 1.0\ncom = [0.0, 0.0, 0.05]\n'
        "inertia = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\nse = [0.1, 0.0, 0.0, 0.0]\n"
    )
    path = tmp_path / "payload.toml"
    path.write_text(text)
    model = read_identified(path)
    masses = np.array([s.payload_mass for s in draw_identified(model, 400, seed=5)])
    assert np.all(masses >= 0) and 0.05 < masses.std() < 0.2 and abs(masses.mean() - 1.0) < 0.03
    sample = draw_identified(model, 1, seed=5)[0]
    spec = {"robot": "ur5", "model": str(path), "duration": 0.1}
    nominal = build_scenario(spec).plant
    drawn = build_scenario({**spec, **sample.spec(model)}).plant
    added = sum(Y.mass for Y in drawn.model.inertias) - sum(Y.mass for Y in nominal.model.inertias)
    assert abs(added - (sample.payload_mass - 1.0)) < 1e-9


@pytest.fixture(scope="module")
def panda_model_path(tmp_path_factory):
    """A Panda with its fingers locked, identified (armature and friction) from a short log."""
    folder = tmp_path_factory.mktemp("mc-panda")
    arm = pidrobust.load_robot("panda", lock_fingers=True)
    truth = arm.with_armature(np.linspace(0.05, 0.01, arm.nv))
    log, _ = simulated_log(truth, known_friction(truth), duration=4.0, dt=2e-4)
    ident = pidrobust.identify(log, arm, armature=True, dead_band=DEAD_BAND, cutoff=100.0)
    path = folder / "model.toml"
    path.write_text(model_toml(ident))
    return path


def test_montecarlo_model_on_an_arm_with_locked_fingers(panda_model_path, capsys):
    """``--lock-fingers`` loads the arm the model was identified on: 7 joints compared; without it
    the command exits 2 in one line naming the model's joints and the option."""
    args = ["analyze", "montecarlo", "--robot", "panda", "--model", str(panda_model_path), "--samples", "2"]
    assert main([*args, "--lock-fingers", "--duration", "0.5", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)["settings"]["model"]
    assert m["finished"] == 2 and len(m["actual_max_abs_error"]) == 7 == len(m["predicted_error_box"])
    code = main([*args, "--duration", "0.5"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "--lock-fingers" in err and "panda_joint7" in err


def test_locks_apply_to_the_plain_monte_carlo_too(capsys):
    """``analyze montecarlo --lock-fingers`` without ``--model``: the draws run on the 7-joint arm."""
    args = ["analyze", "montecarlo", "--robot", "panda", "--lock-fingers", "--controllers", "robust-pid"]
    assert main([*args, "--samples", "2", "--duration", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["summary"][0]["finished"] == 2 and len(out["torque_limit"]) == 7
