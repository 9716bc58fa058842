"""Every output path is checked before any work (issue 23): a path under a file, a directory given
for a file, a file given for a folder, a device. The run never starts, so no result is lost."""

from __future__ import annotations

from pathlib import Path

import pytest

import pidrobust.sim.simulate as simulate_module
from pidrobust._files import atomic_write, check_output
from pidrobust.cli.main import main
from pidrobust.exceptions import ParameterError
from tests.cli.hints import foreign_options

S = ["simulate", "--duration", "100"]
G = ["analyze", "gamma", "--gammas", "0.02,0.03", "--duration", "0.5"]

#: argv -> a piece of the expected message; {tmp} is the test's folder, holding FILE and DIR.
CASES = {
    "simulate --out FILE/x.npz": ([*S, "--out", "{tmp}/FILE/x.npz"], "FILE' is a file, not a folder"),
    "simulate --out FILE/a/b/x.npz": ([*S, "--out", "{tmp}/FILE/a/b/x.npz"], "FILE' is a file, not a folder"),
    "simulate --out DIR": ([*S, "--out", "{tmp}/DIR"], "--out '{tmp}/DIR' is a directory; give a file name, e.g."),
    "simulate --csv FILE/x.csv": ([*S, "--csv", "{tmp}/FILE/x.csv"], "--csv"),
    "simulate --csv DIR": ([*S, "--csv", "{tmp}/DIR"], "--csv '{tmp}/DIR' is a directory"),
    "simulate --csv /dev/null": ([*S, "--csv", "/dev/null"], "not a regular file"),
    "analyze gamma --out FILE/g": ([*G, "--out", "{tmp}/FILE/g"], "FILE' is a file, not a folder"),
    "analyze gamma --out FILE": ([*G, "--out", "{tmp}/FILE"], "--out '{tmp}/FILE' is a file; give a folder"),
    "analyze montecarlo --out FILE": (["analyze", "montecarlo", "--out", "{tmp}/FILE"], "is a file; give a folder"),
    "analyze sampling --out FILE/x": (["analyze", "sampling", "--out", "{tmp}/FILE/x"], "is a file, not a folder"),
    "reproduce --out FILE/r": (["reproduce", "--out", "{tmp}/FILE/r"], "FILE' is a file, not a folder"),
    "reproduce --out FILE": (["reproduce", "--out", "{tmp}/FILE"], "is a file; give a folder"),
    "sweep --out FILE/s": (["sweep", "{tmp}/ok.toml", "--out", "{tmp}/FILE/s"], "FILE' is a file, not a folder"),
    "sweep --out FILE": (["sweep", "{tmp}/ok.toml", "--out", "{tmp}/FILE"], "is a file; give a folder"),
    "sweep default out is a file": (["sweep", "{tmp}/FILE.toml"], "is a file; give a folder"),
    "view --html DIR": (["view", "--case", "case1", "--html", "{tmp}/DIR"], "--html '{tmp}/DIR' is a directory"),
    "view --html FILE/v.html": (["view", "--case", "case1", "--html", "{tmp}/FILE/v.html"], "is a file, not a folder"),
}


@pytest.fixture
def tmp(tmp_path: Path, monkeypatch) -> Path:
    (tmp_path / "FILE").write_text("not a folder")
    (tmp_path / "DIR").mkdir()
    (tmp_path / "ok.toml").write_text("[base]\nduration = 0.05\n")
    (tmp_path / "FILE.toml").write_text("[base]\nduration = 0.05\n")  # its default --out is the file FILE

    def no_work(*args, **kwargs):
        raise AssertionError("a simulation started before the output path was checked")

    monkeypatch.setattr(simulate_module, "_prepare", no_work)
    return tmp_path


@pytest.mark.parametrize("argv, expected", list(CASES.values()), ids=list(CASES))
def test_bad_output_path_is_refused_before_any_run(argv, expected, tmp, capsys):
    """Status 2 and one line naming the option and the reason, before any simulation starts."""
    argv = [a.replace("{tmp}", str(tmp)) for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert expected.replace("{tmp}", str(tmp)) in err, err
    assert not foreign_options(argv, err), err
    assert (tmp / "FILE").read_text() == "not a folder"  # nothing was created or replaced


def test_check_output_creates_nothing(tmp_path):
    """A new file or folder in new folders is accepted, and nothing is created by the check."""
    assert check_output(tmp_path / "a" / "b" / "x.npz") == tmp_path / "a" / "b" / "x.npz"
    check_output(tmp_path / "c" / "d", folder=True)
    check_output(tmp_path, folder=True)  # an existing folder is fine for a folder
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_under_a_file_names_the_file(tmp_path):
    """The Python writer says which path component is a file (not 'File exists')."""
    (tmp_path / "FILE").write_text("x")
    with pytest.raises(ParameterError, match="FILE' is a file, not a folder"):
        atomic_write(tmp_path / "FILE" / "y.csv", lambda f: f.write("y"))
    assert (tmp_path / "FILE").read_text() == "x"
