"""The readings study: a reduced grid on a short horizon end to end (CI), its distance and
truncation rules checked against direct runs, Euler's converged steps, bad grids refused."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from pidrobust.cli import main as cli
from pidrobust.exceptions import ParameterError
from pidrobust.sim.simulate import simulate
from pidrobust.studies import paper
from pidrobust.studies.paper import readings as R

SMALL = R.Grid(
    ct_laws=("eq5", "classical-crude", "hinf"),
    horizons=(0.2, 0.4),
    integrators=("euler", "rk45"),
    sampling=(0.01, 0.05, "steps"),
    cases=("case1", "case2-static", "case3-none"),
)


@pytest.fixture(scope="module")
def small():
    return R.run_readings(SMALL, jobs=1)


def test_every_reading_has_a_row(small):
    """One row per reading and law: the product of the grid's settings (no 'steps' sampling for Euler)."""
    g = SMALL
    per_integrator = {"euler": 2, "rk45": 3}  # samplings
    combos = sum(per_integrator[i] for i in g.integrators) * len(g.td) * len(g.horizons) * len(g.starts) * len(g.joints)
    ct = (len(g.ct_laws) - 1 + len(g.k)) * combos  # hinf carries both k readings
    pid = len(g.k) * combos
    overall = len(g.k) * len(g.ct_laws) * combos
    counts = {law: sum(r["law"] == law for r in small.rows) for law in ("computed torque law", "robust PID", "overall")}
    assert counts == {"computed torque law": ct, "robust PID": pid, "overall": overall}
    assert not small.failures


def test_rows_are_ranked_by_distance(small):
    """Within each law ranks run 1, 2, ... with non-decreasing finite distances >= 0; entries = 4 per published row."""
    for law, entries in (("computed torque law", 12), ("robust PID", 12), ("overall", 24)):
        rows = [r for r in small.rows if r["law"] == law]
        assert [r["rank"] for r in rows] == list(range(1, len(rows) + 1))
        d = [r["distance"] for r in rows]
        assert all(math.isfinite(x) and x >= 0 for x in d) and d == sorted(d)
        assert {r["entries"] for r in rows} == {entries}
        assert small.best(law, 5) == rows[:5]


def test_distance_is_rms_log_ratio_of_direct_runs(small, paper_robot):
    """A reading's distance recomputed from separate runs at its own horizon and 2-norm sampling
    (the default study's scenario) equals the study's: shorter horizons are the first part of the longest run."""
    row = next(
        r
        for r in small.rows
        if r["law"] == "computed torque law"
        and r["ct_law"] == "eq5"
        and r["td"] == "every case"
        and r["horizon_s"] == 0.2
        and r["start"] == "on reference"
        and r["integrator"] == "euler"
        and r["sampling"] == 0.05
        and r["joints"] == "as printed"
    )
    logs = []
    for case in SMALL.cases:
        m = paper.run_case(case, "paper-eq5", robot=paper_robot, duration=0.2, log_interval=0.05).metrics()
        published = paper.PUBLISHED[(case, "paper-eq5")]
        logs += [
            math.log(o / p) for o, p in zip([*m.max_abs_error, *m.norm2], [*published[0], *published[1]], strict=True)
        ]
    assert row["distance"] == pytest.approx(math.sqrt(np.mean(np.square(logs))), rel=1e-12)


def test_entries_and_swapped_columns(small):
    """A reading's entries give back its distance; 'swapped' compares our joint 2 with the published joint 1."""
    for law in ("computed torque law", "robust PID", "overall"):
        for row in small.best(law, 3):
            entries = small.entries(row)
            logs = [math.log(e["ours"] / e["published"]) for e in entries]
            assert len(entries) == row["entries"]
            assert row["distance"] == pytest.approx(math.sqrt(np.mean(np.square(logs))), rel=1e-12)
    printed = next(r for r in small.rows if r["law"] == "robust PID" and r["joints"] == "as printed")
    swapped = next(
        r
        for r in small.rows
        if r["law"] == "robust PID"
        and r["joints"] == "swapped"
        and all(r[k] == printed[k] for k in ("k", "td", "horizon_s", "start", "integrator", "sampling"))
    )
    a, b = small.entries(printed), small.entries(swapped)
    assert [e["ours"] for e in a[0:2]] == [e["ours"] for e in b[0:2]][::-1]


def test_td_reading_changes_case1_only(small):
    """'Td where named' removes Td from Case 1 and leaves Cases 2-3 alone (their runs are shared)."""
    runs = R.runs_of(SMALL)
    assert all(r.td == "every case" for r in runs if r.case != "case1")
    s = R.scenario(R.Run("case1", "eq5", None, "where named", "at rest", "euler"), 0.2)
    assert s.disturbance.name == "none" and np.all(s.q0 == 0) and np.all(s.v0 == 0)
    s = R.scenario(R.Run("case2-static", "robust-pid", "1/gamma", "every case", "on reference", "rk45"), 0.2)
    assert s.controller.k == pytest.approx(1 / paper.GAMMA) and s.friction.smoothing == R.ADAPTIVE_COULOMB_SMOOTHING


def test_identity_model_is_the_crudest_model():
    """M^ = I, no Coriolis, no gravity at any state."""
    m = R.identity_model(2)
    q, v = np.array([0.4, -1.3]), np.array([2.0, -3.0])
    np.testing.assert_allclose(m.mass_matrix(q), np.eye(2), atol=1e-15)
    np.testing.assert_allclose(m.nonlinear_effects(q, v), 0.0, atol=1e-15)


@pytest.mark.parametrize(
    "law, k, dt",
    [
        ("classical-exact", None, 1e-3),
        ("classical-crude", None, 1e-3),
        ("hinf", "1/gamma", paper.DT),
        ("robust-pid", "1/gamma", 5e-4),
        ("hinf", "1/gamma^2", paper.DT),
        ("robust-pid", "1/gamma^2", paper.DT),
        ("eq5", None, paper.DT),
    ],
)
def test_euler_step_is_converged(law, k, dt, paper_robot):
    """euler_dt's step: the metrics agree with a 5x finer step to 1 % (a distance moves by < 0.01)."""
    for case in ("case2-static", "case3-dahl"):
        s = R.scenario(R.Run(case, law, k, "every case", "on reference", "euler"), 3.0)
        assert s.dt == dt
        coarse = simulate(s).metrics()
        fine = simulate(dataclasses.replace(s, dt=s.dt / 5, log_every=s.log_every * 5)).metrics()
        np.testing.assert_allclose(coarse.max_abs_error, fine.max_abs_error, rtol=1e-2)
        np.testing.assert_allclose(coarse.norm2, fine.norm2, rtol=1e-2)


def test_outputs_written_and_consistent(small, tmp_path):
    """readings.csv and .json hold the same rows; the figure and the section are written."""
    paths = small.write(tmp_path)
    rows = list(csv.DictReader(open(paths["csv"])))
    data = json.loads(paths["json"].read_text())
    assert len(rows) == len(data["rows"]) == len(small.rows)
    assert set(R.Readings.COLUMNS) <= set(rows[0]) and float(rows[0]["distance"]) == pytest.approx(
        data["rows"][0]["distance"]
    )
    assert paths["png"].stat().st_size > 1000
    text = paths["md"].read_text()
    assert text.startswith("## Which reading fits the paper's tables") and "closest readings" in text


def test_explanations_name_reading_and_distance(small):
    """Every explanation of the report names a reading's distance."""
    notes = small.explanations()
    assert notes and all("distance" in n for n in notes)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"ct_laws": ("eq6",)}, "ct_laws"),
        ({"sampling": (0.0015,)}, "multiple of"),
        ({"horizons": (0.0,)}, "horizons"),
        ({"cases": ("case9",)}, "valid: case1"),
    ],
)
def test_bad_grid_is_refused(kwargs, match):
    """Unknown readings, a sampling off the 1 ms log, a horizon <= 0, an unknown case: ParameterError."""
    with pytest.raises(ParameterError, match=match):
        R.Grid(**kwargs)


def test_parse_horizons():
    """'10,20' -> (10.0, 20.0); a word or a negative horizon is refused."""
    assert R.parse_horizons("10,20") == (10.0, 20.0)
    for bad in ("ten", "-1", ""):
        with pytest.raises(ParameterError):
            R.parse_horizons(bad)


def test_cli_readings_report(tmp_path, capsys):
    """`reproduce --readings` writes the readings files; the report links its section and cites distances."""
    out = tmp_path / "rep"
    code = cli.main(
        [
            "reproduce",
            "--readings",
            "--cases",
            "1",
            "--duration",
            "0.1",
            "--horizons",
            "0.1",
            "--jobs",
            "1",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert "closest reading, robust PID: distance" in capsys.readouterr().out
    for name in ("readings.csv", "readings.json", "readings.png", "readings.md"):
        assert (out / name).exists(), name
    md = (out / "report.md").read_text()
    assert "(readings.md)" in md and "coarser" not in md
    section = md.split("## Where and why our numbers differ")[1].split("##")[0]
    assert section.count("distance") >= 2
    assert "id='readings'" in (out / "report.html").read_text()
    assert cli.main(["reproduce", "--readings", "--horizons", "x", "--out", str(out)]) == 2
    assert cli.main(["reproduce", "--horizons", "10", "--out", str(out)]) == 2
    assert "add --readings" in capsys.readouterr().err


def test_euler_dt_old_spelling_warns_and_agrees():
    """EULER_DT (deprecated) warns and gives euler_dt's step."""
    from pidrobust.studies.paper import readings

    run = readings.runs_of(readings.DEFAULT_GRID)[0]
    with pytest.warns(DeprecationWarning, match="euler_dt"):
        assert readings.EULER_DT(run) == readings.euler_dt(run)
