"""`pidrobust reproduce`: end to end on a short horizon, atomic report, errors before simulating."""

import csv
import json
import os

import numpy as np
import pytest

from pidrobust.cli import main as cli
from pidrobust.studies.paper import reproduce


@pytest.fixture(scope="module")
def short_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "report"
    code = cli.main(["reproduce", "--out", str(out), "--duration", "0.3", "--jobs", "1"])
    assert code == 0
    return out


def test_report_files_written(short_report):
    """The report folder holds the HTML and Markdown report, the tables and the paper's Figs. 1-10."""
    names = set(os.listdir(short_report))
    assert {"report.html", "report.md", "tables.csv", "tables.json", "tables.txt"} <= names
    for number in range(1, 11):
        assert any(n.startswith(f"fig{number:02d}_") and n.endswith(".png") for n in names), number
    html = (short_report / "report.html").read_text()
    assert "data:image/png;base64," in html and "Interpretation choices" in html and "differ" in html


def test_tables_parse_and_match_json(short_report):
    """tables.csv parses, has one row per case and controller, and agrees with tables.json."""
    rows = list(csv.DictReader(open(short_report / "tables.csv")))
    data = json.loads((short_report / "tables.json").read_text())
    assert len(rows) == 6 * 3 == len(data["rows"])
    for row, js in zip(rows, data["rows"], strict=True):
        assert float(row["max_e1"]) == pytest.approx(js["max_abs_error"][0])
        assert (row["paper_max_e1"] == "") == (js["paper_max_abs_error"] is None)
    published = [r for r in rows if r["case"] == "case1" and r["controller"] == "robust-pid"][0]
    assert float(published["paper_max_e1"]) == 0.0172


def test_claims_follow_from_the_numbers(short_report):
    """The first claim's verdict is recomputed from the table numbers, not asserted constants."""
    data = json.loads((short_report / "tables.json").read_text())
    by_key = {(r["case"], r["controller"]): max(r["max_abs_error"]) for r in data["rows"]}
    ratio = max(by_key[(k, "robust-pid")] / by_key[(k, c)] for k, c in by_key if c != "robust-pid")
    claim = data["claims"][0]
    assert claim["passed"] == (ratio < 0.1)
    assert f"{ratio:.3g}" in claim["evidence"]


def test_rerun_replaces_report_atomically(tmp_path, monkeypatch):
    """A failure while writing leaves the previous report untouched and no temporary folder behind."""
    out = tmp_path / "r"
    study = reproduce.run_study(["case1"], duration=0.1, jobs=1)
    reproduce.write_report(study, out)
    before = (out / "tables.csv").read_text()

    def broken(study, folder):
        (folder / "tables.csv").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce, "_write_report_files", broken)
    with pytest.raises(KeyboardInterrupt):
        reproduce.write_report(study, out)
    assert (out / "tables.csv").read_text() == before
    assert sorted(os.listdir(tmp_path)) == ["r"]


def test_unwritable_out_fails_before_simulating(tmp_path, monkeypatch, capsys):
    """An --out that is a file is a one-line error (status 2) and no simulation runs."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setattr(reproduce, "run_study", lambda *a, **k: pytest.fail("simulated anyway"))
    assert cli.main(["reproduce", "--out", str(blocker)]) == 2
    assert "is a file" in capsys.readouterr().err
    assert cli.main(["reproduce", "--out", str(blocker / "sub")]) == 2


def test_case_selection():
    """Cases select by table number or key; unknown ones list the valid keys."""
    assert reproduce.select_cases("1,3") == ("case1", "case3-none", "case3-static", "case3-dahl")
    assert reproduce.select_cases(["case2-dahl"]) == ("case2-dahl",)
    with pytest.raises(ValueError, match="valid: case1"):
        reproduce.select_cases("case2-lugre")
    with pytest.raises(ValueError, match="Tables 1-3"):
        reproduce.select_cases("4")


def test_default_step_is_converged():
    """At the study's dt the metrics agree with a 4x finer step to 0.5 % (robust PID and computed torque)."""
    from pidrobust.studies import paper

    for controller in ("robust-pid", "computed-torque"):
        coarse = paper.run_case("case2-static", controller, duration=2.0).metrics()
        fine = paper.run_case("case2-static", controller, duration=2.0, dt=paper.DT / 4).metrics()
        np.testing.assert_allclose(coarse.max_abs_error, fine.max_abs_error, rtol=5e-3)
        np.testing.assert_allclose(coarse.l2, fine.l2, rtol=5e-3)


def test_unpublished_cells_are_explained(short_report):
    """Every table with a '(-)' cell says below it that '(-)' means not published, and for which rows."""
    text = (short_report / "tables.txt").read_text()
    for block in text.split("\n\n"):
        if "(-)" in block.split("\n(-):")[0]:
            assert "(-): not published" in block and "Classical computed torque" in block
    assert "case3-static, case3-dahl" in text
    assert "not published" in (short_report / "report.html").read_text()


def test_claim_two_compares_the_same_cases(short_report):
    """Claim 2 is judged on the cases the paper publishes, for ours and for the published numbers alike."""
    data = json.loads((short_report / "tables.json").read_text())
    like = [c for c in data["claims"] if "cases the paper publishes" in c["text"]]
    assert len(like) == 1 and like[0]["paper_passed"] is not None
    assert "case1, case2-static, case2-dahl, case3-none" in like[0]["text"]
    assert "over the same 4 cases" in like[0]["evidence"]
    every = [c for c in data["claims"] if "over all 6 cases" in c["text"]]
    assert len(every) == 1 and every[0]["paper_passed"] is None


def test_report_states_its_own_step(short_report):
    """The report names one physics step, the one it ran at, never another (the text used to say 1e-4 s beside 2e-4 s)."""
    md = (short_report / "report.md").read_text()
    dt = json.loads((short_report / "tables.json").read_text())["settings"]["dt_s"]
    assert f"dt = {dt:g} s" in md and "(1e-4 s)" not in md


def test_horizon_choice_states_the_run_not_the_default(short_report):
    """A short run's report names its own horizon and says it differs from the 20 s study."""
    md = (short_report / "report.md").read_text()
    line = next(x for x in md.splitlines() if "**Horizon and step**" in x)
    assert "0.3 s;" in line and "differs from the paper study's 20 s" in line
