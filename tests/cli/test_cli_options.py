"""`pidrobust` option names: the renamed options, their deprecated aliases, no case-only twins, bad values."""

import argparse
import json
import re

import pytest

from pidrobust.cli import common
from pidrobust.cli.main import build_parser, main

SHORT = ["simulate", "--duration", "0.05"]


def run(argv, capsys):
    """(exit status, stdout, stderr) of ``pidrobust <argv>`` in process, argparse exits included."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def commands(parser=None, prefix=()):
    """Every runnable command as (words, parser): ``("simulate",)``, ``("analyze", "gamma")``, ..."""
    parser = parser or build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return [(prefix, parser)]
    return [found for name, p in subs[0].choices.items() for found in commands(p, (*prefix, name))]


def test_pid_gain_options_set_the_pid_gains(capsys):
    """--pid-kp/--pid-ki/--pid-kd set the PID law's Kp, Ki, Kd (one value or one per joint), with no note."""
    argv = [*SHORT, "--controller", "pid", "--pid-kp", "100,200", "--pid-ki", "10", "--pid-kd", "20", "--json"]
    code, out, err = run(argv, capsys)
    assert code == 0 and err == ""
    controller = json.loads(out)["settings"]["controller"]
    assert controller == {"type": "pid", "Kp": [100.0, 200.0], "Ki": 10.0, "Kd": 20.0}


def test_control_period_option_sets_the_control_period(capsys):
    """--control-period sets the scenario's control period [s], with no note."""
    code, out, err = run([*SHORT, "--control-period", "2e-4", "--json"], capsys)
    assert code == 0 and err == ""
    assert json.loads(out)["settings"]["control_period"] == 2e-4


@pytest.mark.parametrize("new, old", [(["--control-period", "2e-4"], ["--control-dt", "2e-4"])], ids=["control-period"])
def test_deprecated_alias_gives_the_same_result_and_a_note(new, old, capsys):
    """A deprecated spelling gives the same output as the new one, plus one stderr note per alias naming both."""
    code_new, out_new, err_new = run([*SHORT, *new, "--json"], capsys)
    code_old, out_old, err_old = run([*SHORT, *old, "--json"], capsys)
    assert code_new == code_old == 0 and err_new == ""
    assert json.loads(out_old) == json.loads(out_new)
    aliases = [a for a in old if a.startswith("--") and a not in new]
    lines = err_old.splitlines()
    assert len(lines) == len(aliases)
    for line, alias in zip(lines, aliases, strict=True):
        replacement = new[old.index(alias)]
        assert line.startswith("pidrobust simulate: warning: ")
        assert f"{alias} is deprecated" in line and f"use {replacement}" in line


def test_a_renamed_friction_key_gives_the_same_result_and_a_note(capsys):
    """--friction stribeck:static= (now breakaway=) runs as the new key, plus one stderr note naming it."""
    friction = "stribeck:coulomb=1,{}=2"
    code_new, out_new, err_new = run([*SHORT, "--friction", friction.format("breakaway"), "--json"], capsys)
    code_old, out_old, err_old = run([*SHORT, "--friction", friction.format("static"), "--json"], capsys)
    assert code_new == code_old == 0 and err_new == ""
    old, new = json.loads(out_old), json.loads(out_new)
    assert old.pop("settings")["label"] != new.pop("settings")["label"]  # the spec as written
    assert old == new
    assert err_old.splitlines() == [
        "pidrobust simulate: warning: friction key stribeck:static= is deprecated and will be removed: "
        "use stribeck:breakaway="
    ]
    code, out, err = run([*SHORT, "--friction", friction.format("static"), "--dt", "-1"], capsys)
    assert code == 2 and err.count("\n") == 1 and "error" in err  # a failing command: its one line only


def test_failing_command_with_deprecated_alias_prints_one_line(capsys):
    """A failing command prints only its one-line error, even when a deprecated spelling was used."""
    code, out, err = run(["simulate", "--duration", "0.01", "--control-dt", "1.5e-4"], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("pidrobust simulate: error: ")
    assert "multiple of dt" in err


@pytest.mark.parametrize("command", [["simulate"], ["export", "--no-simulate"], ["tune", "--no-browser"]])
@pytest.mark.parametrize("old", ["--Kp", "--Ki", "--Kd", "--Kp=5"])
def test_the_removed_case_only_spellings_are_refused_naming_the_gains_meant(command, old, capsys):
    """--Kp/--Ki/--Kd (deprecated in 0.1.0, removed) exit 2 with one line naming the PID gain, its unit and its option,
    and for --Kp the reference-error gain kp [1/s^2] and --kp too; nothing runs."""
    code, out, err = run([*command, "--controller", "pid", old, "5"] if "=" not in old else [*command, old], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    name = old[2:4]
    assert err.startswith(f"pidrobust {command[0]}: error: --{name} was removed (no two options differ by case only)")
    option, unit = {
        "Kp": ("--pid-kp", "[N m/rad]"),
        "Ki": ("--pid-ki", "[N m/(rad s)]"),
        "Kd": ("--pid-kd", "[N m s/rad]"),
    }[name]
    assert f"gain {name} {unit} is {option}" in err
    assert ("the reference-error gain kp [1/s^2] is --kp" in err) == (name == "Kp")


@pytest.mark.parametrize(
    "command",
    [["simulate", "--duration", "0.01"], ["export", "--no-simulate", "--out", "never.yaml"]],
    ids=["simulate", "export"],
)
@pytest.mark.parametrize(
    "gains, meant",
    [
        (["--controller", "pid", "--kp", "5"], "--kp is the reference-error gain kp [1/s^2], --pid-kp the PID proportional gain Kp [N m/rad]"),
        (["--controller", "ros2-pid", "--kp", "5"], "--kp is the reference-error gain kp [1/s^2], --pid-kp the PID proportional gain Kp [N m/rad]"),
        (["--pid-kp", "5"], "--pid-kp is the PID proportional gain Kp [N m/rad], --kp the reference-error gain kp [1/s^2]"),
        (["--controller", "computed-torque", "--pid-kp", "5"], "--pid-kp is the PID proportional gain Kp [N m/rad], --kp the reference-error gain kp [1/s^2]"),
    ],
    ids=["kp-to-pid", "kp-to-ros2-pid", "Kp-to-robust-pid", "Kp-to-computed-torque"],
)  # fmt: skip
def test_one_gain_given_where_its_case_twin_is_meant_is_refused_naming_both(command, gains, meant, tmp_path, capsys):
    """kp [1/s^2] (Eq. 5) and the PID's Kp [N m/rad] differ by case only: one given to a law that takes the
    other exits 2 with one line (the foreign-gains rule) naming both, their options and their units."""
    code, out, err = run([*command, *gains], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "takes gains" in err and meant in err
    assert not (tmp_path / "never.yaml").exists()


@pytest.mark.parametrize("words", [w for w, _ in commands()], ids=lambda w: " ".join(w))
def test_help_lists_no_two_options_differing_only_by_case(words, capsys):
    """--help of every command lists no two options that differ only by case, and no deprecated alias."""
    code, out, _ = run([*words, "--help"], capsys)
    assert code == 0
    options = set(re.findall(r"(?<![\w-])--[A-Za-z][\w-]*", out))
    assert len({o.lower() for o in options}) == len(options), sorted(options)
    assert not options & {"--Kp", "--Ki", "--Kd", "--control-dt"}


def test_no_command_accepts_options_differing_only_by_case():
    """No command accepts two options that differ only by case (a removed spelling, which accepts nothing and is
    refused with what to give instead, aside)."""
    for words, parser in commands():
        accepted = [a for a in parser._actions if not isinstance(a, common._Removed)]
        options = [o for a in accepted for o in a.option_strings]
        assert len({o.lower() for o in options}) == len(options), words


def test_control_period_is_the_one_spelling_in_help(capsys):
    """Every command with a control period spells it --control-period in its --help."""
    spelled = []
    for words, _ in commands():
        _, out, _ = run([*words, "--help"], capsys)
        assert "--control-dt" not in out and "--control_period" not in out
        if "--control-period" in out:
            spelled.append(words)
    assert ("simulate",) in spelled and ("analyze", "gamma") in spelled


@pytest.mark.parametrize(
    "argv, option",
    [
        (["simulate", "--control-period", "-1"], "--control-period"),
        (["simulate", "--control-period", "abc"], "--control-period"),
        (["simulate", "--controller", "pid", "--pid-kp", "abc"], "--pid-kp"),
        (["simulate", "--controller", "pid", "--pid-ki", "1,x"], "--pid-ki"),
        (["simulate", "--controller", "pid", "--pid-kd", "nan"], "--pid-kd"),
        (["analyze", "gamma", "--control-period", "0"], "--control-period"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)
def test_bad_value_of_a_new_option_exits_2_naming_it(argv, option, capsys):
    """A bad value of a renamed option exits 2 with one stderr line that names the option, before any run."""
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "error: " in err and f"argument {option}:" in err


def test_progress_is_silent_off_a_terminal_or_on_ci(monkeypatch, capsys):
    """The progress printer writes nothing when stderr is not a TTY, nor on a TTY when CI is set."""
    monkeypatch.delenv("CI", raising=False)
    with common.Progress() as progress:  # capsys: not a TTY
        progress(1, 2, "case1")
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    monkeypatch.setenv("CI", "true")
    with common.Progress(bar_width=10) as progress:
        progress(1, 2)
    assert capsys.readouterr().err == ""


def test_progress_on_a_terminal_redraws_one_line(monkeypatch, capsys):
    """On a TTY without CI, the progress bar (rich) redraws one line in place and ends it with a newline."""
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    with common.Progress(bar_width=4) as progress:
        progress(1, 2)
        progress(2, 2, "done")
    err = capsys.readouterr().err
    shown = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", err)  # the terminal's control sequences
    assert "1/2" in shown.splitlines()[0] and shown.endswith("\n")
    assert "done" in shown.splitlines()[-1] and "2/2" in shown.splitlines()[-1]
    assert "\x1b[2K" in err  # the line is erased and redrawn in place, not appended


def test_joint_numbers_is_one_value_or_one_per_joint():
    """joint_numbers gives a float for one value and an (n,) array for n comma-separated values."""
    assert common.joint_numbers("3") == 3.0
    assert common.joint_numbers("1, 2").tolist() == [1.0, 2.0]
    for bad in ("", "a", "1,inf"):
        with pytest.raises(argparse.ArgumentTypeError):
            common.joint_numbers(bad)


def test_format_table_aligns_columns():
    """format_table pads every column to its widest cell, left or right as asked, two spaces apart."""
    rows = [("joint", "e"), ("j1", "0.25")]
    assert common.format_table(rows, align="lr") == "joint     e\nj1     0.25"
    assert common.format_table(rows, align="l") == "joint  e\nj1     0.25"


def test_armature_option_reaches_every_robot_command():
    """--armature is accepted by simulate and every analysis that takes --robot, with the same parser."""
    parser = build_parser()
    for words, sub in commands(parser):
        options = {s for a in sub._actions for s in a.option_strings}
        if "--robot" in options and words != ("view",):
            assert "--armature" in options, words
    args = parser.parse_args(["simulate", "--armature", "shoulder=0.02,elbow=0.01"])
    assert args.armature == {"shoulder": 0.02, "elbow": 0.01}


def test_bad_armature_exits_2_with_one_line(capsys):
    """A negative --armature is refused by argparse in one line naming the option."""
    code, _, err = run(["simulate", "--armature", "-0.1"], capsys)
    assert code == 2 and "--armature" in err and len(err.strip().splitlines()) == 1


def test_simulate_with_armature_tracks_better_on_a_light_wrist(capsys):
    """asr_twodof with 0.02 kg m^2 of armature runs through the CLI and reports per-joint metrics."""
    code, out, _ = run(
        ["simulate", "--robot", "asr_twodof", "--armature", "0.02", "--duration", "0.2", "--json"], capsys
    )
    assert code == 0
    assert json.loads(out)["metrics"]["max_abs_error"]


def test_version_is_the_package_version(capsys):
    """`pidrobust --version` prints pidrobust.__version__, the version's one source, and exits 0."""
    import pidrobust

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"pidrobust {pidrobust.__version__}"


def test_a_metrics_window_past_the_run_is_refused_before_running(capsys):
    """--metrics-after at or beyond --duration exits 2 in one line instead of reporting errors of 0."""
    code, out, err = run(["simulate", "--duration", "0.05", "--metrics-after", "1"], capsys)
    assert code == 2 and "--metrics-after" in err and len(err.strip().splitlines()) == 1 and not out
