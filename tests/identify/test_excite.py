"""``pidrobust excite``: a Fourier excitation inside every limit, checked on the file it writes, whose
base regressor is far better conditioned than the default reference's (issue 35)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pidrobust
from pidrobust.exceptions import ParameterError
from pidrobust.identify.excitation import condition_number, design_excitation
from pidrobust.model.trajectory import (
    FourierTrajectory,
    HermiteSamples,
    acceleration_limits,
    default_reference,
    load_trajectory_csv,
    velocity_limits,
)
from tests.cli.test_cli_options import run

#: A short motion and one start keep the test quick; the default (20 s, 4 starts) is measured by
#: ``benchmarks/bench.py excite`` (the issue's figures).
SHORT = ["--duration", "6", "--starts", "1", "--iterations", "30", "--time-limit", "40"]


@pytest.fixture(scope="module")
def excited(tmp_path_factory):
    """name -> (file, printed text) of ``pidrobust excite`` on UR5 and Panda (fingers locked)."""
    import contextlib
    import io

    from pidrobust.cli.main import main

    out = {}
    for name, extra in (("ur5", []), ("panda", ["--lock-fingers"])):
        path = tmp_path_factory.mktemp(name) / "excite.csv"
        text = io.StringIO()
        with contextlib.redirect_stdout(text):
            assert main(["excite", "--robot", name, *extra, *SHORT, "--out", str(path)]) == 0
        out[name] = (path, text.getvalue())
    return out


@pytest.mark.parametrize(("name", "extra"), [("ur5", []), ("panda", ["--lock-fingers"])])
def test_excitation_file_is_inside_every_limit_and_well_conditioned(excited, name, extra):
    """On the file's rows: q within the URDF limits, |v|, |a| within the velocity and acceleration
    limits, |RNEA torque| within the effort limits; the base regressor's condition number at least
    10x below the default reference's of the same duration on the same times."""
    path, text = excited[name]
    robot = pidrobust.load_robot(name, lock_fingers=bool(extra))
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    n = robot.nq
    t, q, v, a = table[:, 0], table[:, 1 : 1 + n], table[:, 1 + n : 1 + 2 * n], table[:, 1 + 2 * n :]
    assert t[0] == 0.0 and abs(t[-1] - 6.0) < 1e-12 and np.allclose(np.diff(t), 1e-3)
    assert np.all(q >= robot.lower_position_limit) and np.all(q <= robot.upper_position_limit)
    assert np.all(np.abs(v) <= velocity_limits(robot))
    assert np.all(np.abs(a) <= acceleration_limits(robot))
    model, data = robot.model, robot.model.createData()
    tau = np.stack([pin.rnea(model, data, q[i], v[i], a[i]) for i in range(len(t))])
    assert np.all(np.abs(tau) <= robot.effort_limit)
    # starts and ends at rest, at the reference home
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(q[0], q[-1], atol=1e-12)
    rows = slice(None, None, 4)
    ours = condition_number(robot, q[rows], v[rows], a[rows])
    rq, rv, ra = default_reference(robot, 6.0).sample(t[rows])
    theirs = condition_number(robot, rq, rv, ra)
    assert theirs >= 10 * ours, (ours, theirs)
    assert "condition number" in text and "least excited" in text and "limits that bind" in text


def test_excitation_file_is_a_trajectory_every_command_reads(excited, capsys, ur5):
    """The file loads as a reference through every sample exactly (q, v, a), and simulate runs it."""
    path = excited["ur5"][0]
    reference = load_trajectory_csv(path, ur5)
    assert isinstance(reference, HermiteSamples)
    q, v, a = reference.sample(reference.times)
    np.testing.assert_allclose(q, reference.positions, atol=1e-12)
    np.testing.assert_allclose(v, reference.velocities, atol=1e-7)  # Bernstein form: round-off
    np.testing.assert_allclose(a, reference.accelerations, atol=1e-6)
    code, out, err = run(["simulate", "--robot", "ur5", "--trajectory", str(path), "--duration", "0.2"], capsys)
    assert code == 0, err


def test_same_seed_same_excitation(ur5):
    """The same seed gives the same trajectory when the time limit does not cut the optimiser."""
    runs = [
        design_excitation(ur5, duration=4.0, starts=1, iterations=3, seed=7, time_limit=600, control_period=0.01)
        for _ in range(2)
    ]
    assert not runs[0].stopped_by_time
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    other = design_excitation(ur5, duration=4.0, starts=1, iterations=3, seed=8, time_limit=600, control_period=0.01)
    assert not np.array_equal(other.q, runs[0].q)


def test_selected_joints_move_the_others_hold_home(ur5):
    """With ``joints`` only those move; the others hold home all along."""
    ex = design_excitation(
        ur5, duration=4.0, joints=["shoulder_lift_joint", "elbow_joint"], starts=1, iterations=5, control_period=0.01
    )
    still = [0, 3, 4, 5]
    np.testing.assert_array_equal(ex.q[:, still], np.broadcast_to(ex.q[0, still], ex.q[:, still].shape))
    assert np.ptp(ex.q[:, 1]) > 0.1 and np.ptp(ex.q[:, 2]) > 0.1
    assert np.isfinite(ex.condition) and ex.condition < ex.reference_condition


def test_fourier_trajectory_derivatives_and_rest():
    """v and a are the derivatives of q (central differences); rest at home at both ends."""
    rng = np.random.default_rng(3)
    L, n = 4, 2
    a = rng.normal(size=(L, n))
    a[0] -= a.sum(axis=0)
    b = rng.normal(size=(L, n))
    b[0] -= (np.arange(1, L + 1)[:, None] * b).sum(axis=0)
    home = np.array([0.3, -0.2])
    tr = FourierTrajectory(5.0, a, b, rng.normal(size=n), home, blend=1.0, cycles=2)
    assert tr.duration == 12.0
    t = np.linspace(0.0, tr.duration, 120001)
    q, v, acc = tr.sample(t)
    h = t[1] - t[0]
    assert np.abs(np.gradient(q, h, axis=0) - v)[1:-1].max() < 1e-6
    assert np.abs(np.gradient(v, h, axis=0) - acc)[1:-1].max() < 1e-2  # jerk steps at the blends: O(h)
    np.testing.assert_allclose(q[[0, -1]], [home, home], atol=1e-12)
    np.testing.assert_allclose(np.r_[v[[0, -1]], acc[[0, -1]]], 0.0, atol=1e-12)


def test_fourier_trajectory_refuses_a_series_not_at_rest():
    """Coefficients whose series does not start at rest are refused, saying why."""
    with pytest.raises(ParameterError, match="start at rest"):
        FourierTrajectory(5.0, [[1.0], [0.0]], [[0.0], [0.0]], [0.0], [0.0])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--joints", "nope"], r"not joints of 'ur5'"),
        (["--period", "30"], r"period 30 s does not fit in duration 20 s"),
        (["--harmonics", "1"], r"--harmonics"),
        (["--duration", "1"], r"too short"),
    ],
)
def test_bad_excite_input(tmp_path, capsys, argv, message):
    """Bad options exit 2 with one line naming the problem, and write nothing."""
    import re

    out = tmp_path / "x.csv"
    code, _, err = run(["excite", "--robot", "ur5", *argv, "--out", str(out)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and re.search(message, err), err
    assert not out.exists()


def test_trajectory_csv_velocities_must_integrate_to_the_positions(tmp_path, ur5):
    """Velocity columns in degrees per second (or another joint's) are refused, naming the joint."""
    from pidrobust.model.trajectory import save_trajectory_csv

    ref = default_reference(ur5, 2.0)
    t = np.linspace(0, 2.0, 201)
    q, v, a = ref.sample(t)
    good = save_trajectory_csv(tmp_path / "good.csv", t, q, ur5.joint_names, v, a)
    np.testing.assert_allclose(load_trajectory_csv(good, ur5).sample(t)[1], v, atol=1e-12)
    bad = save_trajectory_csv(tmp_path / "bad.csv", t, q, ur5.joint_names, np.degrees(v), a)
    with pytest.raises(ParameterError, match=r"joint 'shoulder_pan_joint'.*velocities must be the positions"):
        load_trajectory_csv(bad, ur5)
    half = tmp_path / "half.csv"
    text = good.read_text().splitlines()
    keep = [k for k, c in enumerate(text[0].split(",")) if not c.startswith("a[")]
    half.write_text("\n".join(",".join(line.split(",")[k] for k in keep) for line in text) + "\n")
    with pytest.raises(ParameterError, match="must come together"):
        load_trajectory_csv(half, ur5)
