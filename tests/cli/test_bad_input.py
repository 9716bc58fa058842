"""Every command refuses bad input in one line with exit status 2, before any work (issue 15).

Each case runs ``pidrobust`` in process through ``main()``: status 2, exactly one line on stderr,
no traceback, and quickly (the checks run before any simulation).
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from pidrobust.cli.main import main
from tests.cli.hints import foreign_options

S = ["simulate", "--duration", "0.05"]
G = ["analyze", "gamma", "--gammas", "0.02,0.03", "--duration", "0.05"]

CYCLIC = """<robot name="cyc"><link name="b"/>
<joint name="j1" type="revolute"><parent link="b"/><child link="l1"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<link name="l1"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<joint name="j3" type="revolute"><parent link="l2"/><child link="l1"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<link name="l2"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
</robot>"""

BAD_LIMITS = CYCLIC.replace('<joint name="j3" type="revolute"><parent link="l2"/><child link="l1"/><axis xyz="0 1 0"/>\n'
                            '<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>\n', "").replace(
    'lower="-3" upper="3"', 'lower="3" upper="-3"', 1)  # fmt: skip

#: A two-joint arm whose second link has no mass and no inertia: M(q) is singular.
MASSLESS = """<robot name="massless"><link name="b"/>
<joint name="j1" type="revolute"><parent link="b"/><child link="l1"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<link name="l1"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
<link name="l2"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
</robot>"""

#: MASSLESS with a link of 1e30 kg: the problem is that mass, not a joint that moves none (issue 33).
HEAVY = MASSLESS.replace('<mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
                         '<mass value="1e30"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>')  # fmt: skip
#: MASSLESS with a 1e5 kg link before a 1e-9 kg one: neither absurd alone, but M(q)'s diagonal spans 1e14.
ILL = MASSLESS.replace('<mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1"',
                       '<mass value="1e5"/><inertia ixx="1e5" ixy="0" ixz="0" iyy="1e5"').replace(
    '<mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
    '<mass value="1e-9"/><inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>')  # fmt: skip
#: CYCLIC's first two joints without effort limits (effort="0").
NO_EFFORT = BAD_LIMITS.replace('lower="3" upper="-3"', 'lower="-3" upper="3"').replace('effort="50"', 'effort="0"')

#: argv -> a piece of the expected message. ``{tmp}`` is replaced by the test's folder.
CASES = {
    # numbers out of range, NaN, zero periods
    "simulate --dt 0": ([*S, "--dt", "0"], "--dt"),
    "simulate --dt nan": ([*S, "--dt", "nan"], "--dt"),
    "simulate --duration nan": (["simulate", "--duration", "nan"], "--duration"),
    "simulate --noise -1": ([*S, "--noise", "-1"], "--noise"),
    "simulate --resolution inf": ([*S, "--resolution", "inf"], "--resolution"),
    "reproduce --dt 0": (["reproduce", "--dt", "0"], "--dt"),
    "reproduce --duration nan": (["reproduce", "--duration", "nan"], "--duration"),
    "reproduce --jobs 0": (["reproduce", "--jobs", "0"], "--jobs"),
    "view --speed 0": (["view", "--case", "case1", "--speed", "0"], "--speed"),
    "view --port 99999": (["view", "--robot", "paper", "--port", "99999"], "--port"),
    "analyze gamma --v-noise -1": ([*G, "--v-noise", "-1"], "--v-noise"),
    "analyze gamma --encoder-bits 5000": ([*G, "--encoder-bits", "5000"], "--encoder-bits"),
    # seeds
    "simulate --seed=-1": ([*S, "--seed=-1"], "seed"),
    "simulate random seed=-1": ([*S, "--disturbance", "random:amp=1,seed=-1"], "seed"),
    "check --seed=-1": (["check", "--seed=-1"], "seed"),
    "analyze montecarlo --seed=-1": (["analyze", "montecarlo", "--seed=-1"], "seed"),
    "analyze attenuation --seed=-1": (["analyze", "attenuation", "--seed=-1"], "seed"),
    "simulate --seed 2**64": ([*S, "--seed", str(2**64)], "seed"),
    # names, shapes and keys
    'reproduce --cases ""': (["reproduce", "--cases", ""], "no paper case"),
    "analyze gamma --case case9": ([*G, "--case", "case9"], "case9"),
    "analyze gamma --m-hat 1,2,3": ([*G, "--m-hat", "1,2,3"], "m_hat"),
    "analyze sampling --m-hat 1,2,3": (["analyze", "sampling", "--m-hat", "1,2,3", "--gammas", "none"], "m_hat"),
    "simulate --friction dahl:foo=1": ([*S, "--friction", "dahl:foo=1"], "valid: 'coulomb', 'sigma0', 'sigma1'"),
    "simulate --friction lugre:sigma=1": ([*S, "--friction", "lugre:sigma=1"], "sigma0"),
    "simulate --lock joint2=0.1": ([*S, "--lock", "joint2=0.1"], "mimic"),
    "simulate --log-every 10**8": ([*S, "--log-every", "100000000"], "initial state only"),
    "simulate --out DIR": ([*S, "--out", "{tmp}"], "is a directory"),
    "simulate --robot cyclic.urdf": ([*S, "--robot", "{tmp}/cyclic.urdf"], "a URDF is a tree"),
    "simulate --robot lower>upper": ([*S, "--robot", "{tmp}/limits.urdf"], "lower=3 is above upper=-3"),
    "simulate --trajectory from 2 s": (["simulate", "--trajectory", "{tmp}/late.csv"], "starts at 2 s"),
    # work that cannot finish
    "simulate --dt 1e-300": (["simulate", "--dt", "1e-300"], "more than the limit"),
    "simulate --duration 1e12": (["simulate", "--duration", "1e12"], "more than the limit"),
    "analyze sampling --rtol 1e-300": (["analyze", "sampling", "--rtol", "1e-300", "--gammas", "none"], "rtol"),
    "analyze gamma --gammas 0.01:0.3:1e8": (["analyze", "gamma", "--gammas", "0.01:0.3:100000000"], "gammas"),
    "analyze gamma --duration 1e9": (
        ["analyze", "gamma", "--gammas", "0.02", "--duration", "1e9"],
        "more than the limit",
    ),
    "analyze montecarlo --duration 1e9": (["analyze", "montecarlo", "--duration", "1e9"], "more than the limit"),
    "check --samples 1e20": (["check", "--samples", "99999999999999999999"], "--samples"),
    "analyze montecarlo --samples 1e9": (["analyze", "montecarlo", "--samples", "1000000000"], "--samples"),
    "analyze attenuation --signals 1e9": (["analyze", "attenuation", "--signals", "1000000000"], "--signals"),
    "reproduce --readings --horizons 1e9": (
        ["reproduce", "--readings", "--horizons", "1e9", "--out", "{tmp}/r"],
        "more than the limit",
    ),
    "reproduce --readings --horizons 1e6": (
        ["reproduce", "--readings", "--horizons", "1e6", "--out", "{tmp}/r"],
        "give shorter --horizons",
    ),
    "reproduce --readings: memory": (
        ["reproduce", "--readings", "--cases", "case1", "--horizons", "1e5", "--jobs", "1024", "--out", "{tmp}/r"],
        "of memory, more than this machine has free",
    ),
    # hints name the command's options only
    "simulate unstable: --no-stability-check": ([*S, "--dt", "1e-3"], "--no-stability-check runs it anyway"),
    "reproduce unstable: no such option": (
        ["reproduce", "--dt", "1e-3", "--out", "{tmp}/r"],
        "stability_check=False runs it anyway",
    ),
    "simulate massless joint: --lock": ([*S, "--robot", "{tmp}/massless.urdf"], "(--lock j2=0 or --lock-fingers;"),
    "analyze massless joint: no --lock": ([*G, "--robot", "{tmp}/massless.urdf"], "(lock j2=0 or lock_fingers;"),
    # messages name the real cause and only options valid for the law (issue 33)
    "simulate 1e30 kg link": ([*S, "--robot", "{tmp}/heavy.urdf"], "weighs 1e+30 kg, absurdly large"),
    "export 1e30 kg link": (["export", "--robot", "{tmp}/heavy.urdf", "--out", "{tmp}/x.yaml"], "absurdly large"),
    "simulate ill-conditioned M": ([*S, "--robot", "{tmp}/ill.urdf"], "M(q) is ill-conditioned"),
    "simulate --payload flange:1e30": ([*S, "--payload", "flange:1e30"], "absurdly large"),
    "simulate --torque-limit urdf without limits": (
        [*S, "--robot", "{tmp}/no_effort.urdf", "--torque-limit", "urdf"],
        "give --torque-limit values [N m] (one, or one per joint) or none",
    ),
    "export pd-gravity unstable: its own gain": (
        ["export", "--controller", "pd-gravity", "--pid-kd", "5000", "--control-period", "0.01", "--out", "{tmp}/x"],
        "softer gains (a lower Kd)",
    ),
    "export pid unstable: its own gain": (
        ["export", "--controller", "pid", "--pid-kd", "5000", "--control-period", "0.01", "--out", "{tmp}/x"],
        "softer gains (a lower Kd)",
    ),
    "export computed-torque unstable: kv": (
        ["export", "--controller", "computed-torque", "--kv", "2000", "--control-period", "0.01", "--out", "{tmp}/x"],
        "softer gains (a lower kv)",
    ),
    "export robust-pid unstable: gamma, --auto-gains": (
        ["export", "--gamma", "0.001", "--control-period", "0.01", "--out", "{tmp}/x"],
        "a larger gamma, or --auto-gains",
    ),
    "simulate pid unstable: its own gain": ([*S, "--controller", "pid", "--dt", "0.05"], "softer gains (a lower Kd)"),
    "simulate robust-pid unstable: gamma": ([*S, "--dt", "1e-3"], "softer gains (a larger gamma, or --auto-gains"),
    # a directory or a truncated file is named as such
    "sweep DIR": (["sweep", "{tmp}"], "is a directory; give the sweep's TOML file"),
    "view --result DIR": (["view", "--result", "{tmp}", "--html", "{tmp}/v.html"], "is a directory; give a .npz"),
    "view --result truncated.npz": (["view", "--result", "{tmp}/cut.npz", "--html", "{tmp}/v.html"], "not a pidrobust"),
    "simulate --robot DIR": ([*S, "--robot", "{tmp}"], "is a directory; give the URDF file in it"),
    "simulate random components=1e9": (
        [*S, "--disturbance", "random:amp=1,bandwidth=9,components=1000000000"],
        "<= 10000",
    ),
    "analyze sampling --periods --substeps": (
        ["analyze", "sampling", "--periods", "1000000", "--substeps", "10000", "--gammas", "none"],
        "use fewer periods or substeps",
    ),
    "analyze montecarlo 1e5 x 1e4 s": (
        ["analyze", "montecarlo", "--samples", "100000", "--duration", "1e4"],
        "Monte Carlo's physics steps in all",
    ),
    "simulate log: --log-every": ([*S, "--duration", "1e5", "--log-every", "1"], "use --log-every >= 69"),
    "analyze attenuation log: no --log-every": (
        ["analyze", "attenuation", "--duration", "1e5", "--signals", "1"],
        "use log_every >= 69 or a shorter run",
    ),
    # sweeps
    "sweep dt = 0": (["sweep", "{tmp}/dt0.toml", "--out", "{tmp}/o"], "'dt' must be > 0"),
    'sweep n_samples = "four"': (["sweep", "{tmp}/four.toml", "--out", "{tmp}/o"], "n_samples must be an integer"),
    "sweep n_samples = 1.9": (["sweep", "{tmp}/frac.toml", "--out", "{tmp}/o"], "n_samples must be an integer"),
    "sweep chunk_size = 2.7": (["sweep", "{tmp}/chunk.toml", "--out", "{tmp}/o"], "chunk_size"),
    "sweep seed = 1.5": (["sweep", "{tmp}/seed.toml", "--out", "{tmp}/o"], "seed must be an integer"),
    "sweep dt = [1e-4]": (["sweep", "{tmp}/dtlist.toml", "--out", "{tmp}/o"], "'dt' must be a number"),
    "sweep base = 5": (["sweep", "{tmp}/base.toml", "--out", "{tmp}/o"], "'base' must be a table"),
    'sweep delay = ["yes", "no"]': (["sweep", "{tmp}/delay.toml", "--out", "{tmp}/o"], "true or false"),
    "sweep durration": (["sweep", "{tmp}/typo.toml", "--out", "{tmp}/o"], "did you mean 'duration'"),
    "sweep grid over gama": (["sweep", "{tmp}/gama.toml", "--out", "{tmp}/o"], "did you mean 'gamma'"),
    "sweep unknown controller": (["sweep", "{tmp}/ctrl.toml", "--out", "{tmp}/o"], "unknown controller 'foo'"),
    "sweep bad URDF": (["sweep", "{tmp}/urdf.toml", "--out", "{tmp}/o"], "a URDF is a tree"),
    "sweep n_samples = 1e11": (["sweep", "{tmp}/huge.toml", "--out", "{tmp}/o"], "more than the limit"),
    "sweep --dask notanaddress": (["sweep", "{tmp}/ctrl.toml", "--dask", "notanaddress"], "Dask scheduler"),
}

TOML = {
    "dt0.toml": "[base]\ndt = 0\n",
    "four.toml": 'n_samples = "four"\n[samples]\npayload_kg = ["uniform", 0, 1]\n',
    "frac.toml": 'n_samples = 1.9\n[samples]\npayload_kg = ["uniform", 0, 1]\n',
    "chunk.toml": "chunk_size = 2.7\n",
    "seed.toml": 'seed = 1.5\nn_samples = 1\n[samples]\npayload_kg = ["uniform", 0, 1]\n',
    "dtlist.toml": "[base]\ndt = [1e-4]\n",
    "base.toml": "base = 5\n",
    "delay.toml": '[grid]\ndelay = ["yes", "no"]\n',
    "typo.toml": "[base]\ndurration = 0.05\n",
    "gama.toml": "[grid]\ngama = [0.02, 0.03]\n",
    "ctrl.toml": '[base]\ncontroller = "foo"\n',
    "urdf.toml": '[base]\nrobot = "{tmp}/cyclic.urdf"\n',
    "huge.toml": 'n_samples = 100000000000\n[samples]\npayload_kg = ["uniform", 0, 1]\n',
}


@pytest.fixture
def files(tmp_path: Path) -> Path:
    (tmp_path / "cyclic.urdf").write_text(CYCLIC)
    (tmp_path / "limits.urdf").write_text(BAD_LIMITS)
    (tmp_path / "massless.urdf").write_text(MASSLESS)
    (tmp_path / "heavy.urdf").write_text(HEAVY)
    (tmp_path / "ill.urdf").write_text(ILL)
    (tmp_path / "no_effort.urdf").write_text(NO_EFFORT)
    (tmp_path / "cut.npz").write_bytes(b"PK\x03\x04" + bytes(300))  # the start of a zip, cut
    (tmp_path / "late.csv").write_text("t,q1,q2\n" + "".join(f"{2 + 0.1 * i},0,0\n" for i in range(11)))
    for name, text in TOML.items():
        (tmp_path / name).write_text(text.replace("{tmp}", str(tmp_path)))
    return tmp_path


@pytest.mark.parametrize("argv, expected", list(CASES.values()), ids=list(CASES))
def test_bad_input_exits_2_with_one_line(argv, expected, files, capsys):
    """Status 2, one line on stderr naming the problem, no traceback, within seconds."""
    argv = [a.replace("{tmp}", str(files)) for a in argv]
    start = time.perf_counter()
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    seconds = time.perf_counter() - start
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert expected in err, err
    assert not foreign_options(argv, err), f"the message names options {argv[0]} does not have: {err}"
    assert seconds < 20
    assert not (files / "o" / "rows.jsonl").exists()  # nothing ran


def test_torque_limit_none_works_in_simulate_and_analyze(capsys):
    """``--torque-limit none`` means no limit in every command that takes the option."""
    assert main([*S, "--torque-limit", "none", "--json"]) == 0
    capsys.readouterr()
    assert main([*G, "--torque-limit", "none", "--json"]) == 0


@pytest.mark.parametrize("command, hint", [(["analyze", "montecarlo"], True), (["simulate"], False)])
def test_a_process_limit_is_named_with_jobs_only_where_the_command_has_it(command, hint, monkeypatch, capsys):
    """EAGAIN from starting workers: 'a process or memory limit', and 'fewer --jobs' only for a command with --jobs."""
    import errno

    import pidrobust.cli.analyze as analyze
    import pidrobust.cli.simulate as simulate

    def limited(args):
        raise BlockingIOError(errno.EAGAIN, "Resource temporarily unavailable")

    monkeypatch.setattr(analyze, "cmd_montecarlo", limited)
    monkeypatch.setattr(simulate, "cmd_simulate", limited)
    assert main(command) == 2
    err = capsys.readouterr().err
    assert "cannot start a process or thread (a process or memory limit" in err and "cannot access" not in err
    assert ("fewer --jobs" in err) is hint
    assert not foreign_options(command, err)


def _gain_words(message: str) -> set[str]:
    """The gain names (spec spelling) a message's "softer gains (...)" hint suggests."""
    import re

    from pidrobust.control.gains import ALL_GAINS

    hint = re.search(r"softer gains \((.*?)\)(?:[;.]|$)", message.strip())
    assert hint, message
    return {word for word in re.findall(r"[A-Za-z_]+", hint.group(1)) if word in ALL_GAINS}


@pytest.mark.parametrize("command", ["simulate", "export"])
@pytest.mark.parametrize("law", ["robust-pid", "computed-torque", "paper-eq5", "nonlinear-hinf", "pid", "pd-gravity"])
def test_an_unstable_laws_hint_suggests_only_what_that_law_takes(command, law, tmp_path, capsys):
    """Too long a period for the gains: the hint names gains of that law only, and --auto-gains only
    for the law it designs (issue 33: pd-gravity was told to use --auto-gains, which it refuses)."""
    from pidrobust.control.gains import GAINS

    period = ["--dt", "0.25", "--duration", "1"] if command == "simulate" else ["--control-period", "0.25"]
    argv = [command, "--controller", law, *period, *(["--out", str(tmp_path / "x")] if command == "export" else [])]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert _gain_words(err) <= set(GAINS[law]), err
    assert ("--auto-gains" in err) == (law == "robust-pid"), err
    assert not foreign_options(argv, err), err
