"""User trajectories from CSV: cubic spline interpolation, round trip, derivative consistency, bad files."""

import numpy as np
import pytest

from pidrobust.exceptions import DimensionError, ParameterError
from pidrobust.model.loader import load_robot
from pidrobust.model.trajectory import (
    CubicSpline,
    default_reference,
    load_trajectory_csv,
    reference_home,
    save_trajectory_csv,
)


@pytest.fixture(scope="module")
def ur5_arm():
    return load_robot("ur5")


def _finite_difference_errors(trajectory, t0, t1, n=20001):
    t = np.linspace(t0, t1, n)
    h = t[1] - t[0]
    q, v, a = trajectory.sample(t)
    dq = np.gradient(q, h, axis=0)[2:-2]
    dv = np.gradient(v, h, axis=0)[2:-2]
    return np.abs(dq - v[2:-2]).max() / max(np.abs(v).max(), 1e-12), np.abs(dv - a[2:-2]).max() / max(
        np.abs(a).max(), 1e-12
    )


def test_csv_round_trip(tmp_path, ur5_arm):
    """Samples saved to CSV load back exactly, and the spline passes through every sample."""
    reference = default_reference(ur5_arm, 4.0)
    t = np.linspace(0, 4.0, 81)
    q, _, _ = reference.sample(t)
    path = save_trajectory_csv(tmp_path / "ref.csv", t, q, ur5_arm.joint_names)
    spline = load_trajectory_csv(path, ur5_arm)
    np.testing.assert_array_equal(spline.times, t)
    np.testing.assert_array_equal(spline.positions, q)
    np.testing.assert_allclose(spline.sample(t)[0], q, atol=1e-13)
    assert spline.duration == 4.0 and spline.nq == 6
    # between the samples the spline follows the smooth original closely
    tt = np.linspace(0.3, 3.7, 997)
    assert np.abs(spline.sample(tt)[0] - reference.sample(tt)[0]).max() < 1e-3


@pytest.mark.parametrize("bc", ["clamped", "natural"])
def test_spline_derivatives_match_finite_differences(bc):
    """v and a are the derivatives of q (central differences), for uneven sample spacing."""
    t = np.cumsum(np.r_[0.0, np.random.default_rng(4).uniform(0.05, 0.3, 25)])
    y = np.c_[np.sin(2 * t), np.cos(t) * t, 0.1 * t**2]
    spline = CubicSpline(t, y, bc=bc)
    ev, ea = _finite_difference_errors(spline, t[0], t[-1])
    assert ev < 1e-5 and ea < 1e-3  # central differences: O(h^2) with h = span / 20000
    q, v, a = spline.sample(t[[0, -1]])
    if bc == "clamped":
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
    else:
        np.testing.assert_allclose(a, 0.0, atol=1e-12)


def test_spline_is_c2_at_the_knots():
    """Velocity and acceleration are continuous across every interior sample."""
    t = np.linspace(0, 2, 11)
    spline = CubicSpline(t, np.c_[np.sin(3 * t), t**3])
    eps = 1e-9
    for side in (v for v in t[1:-1]):
        _, v0, a0 = spline.sample([side - eps])
        _, v1, a1 = spline.sample([side + eps])
        np.testing.assert_allclose(v0, v1, atol=1e-6)
        np.testing.assert_allclose(a0, a1, atol=1e-6)


def test_spline_holds_outside_its_samples():
    """Before the first and after the last sample the reference holds it at rest."""
    spline = CubicSpline([0.5, 1.0, 2.0], [[0.0], [1.0], [0.5]])
    q, v, a = spline.sample([0.0, 3.0])
    np.testing.assert_allclose(q[:, 0], [0.0, 0.5])
    np.testing.assert_allclose(v, 0.0)
    np.testing.assert_allclose(a, 0.0)


def test_csv_columns_matched_by_header_name(tmp_path, ur5_arm):
    """A header naming the joints in another order is matched by name."""
    names = ur5_arm.joint_names
    home = reference_home(ur5_arm)
    q = np.vstack([home, home + 0.1 * np.arange(1, 7)])
    order = names[::-1]
    rows = ["t," + ",".join(order)]
    for ti, qi in zip((0.0, 1.0), q, strict=True):
        rows.append(",".join([repr(ti)] + [repr(float(qi[names.index(n)])) for n in order]))
    path = tmp_path / "named.csv"
    path.write_text("# a comment\n" + "\n".join(rows) + "\n")
    spline = load_trajectory_csv(path, ur5_arm)
    np.testing.assert_allclose(spline.positions, q)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,a\n0,1\n1,abc\n", r"line 3: .* not all numbers"),
        ("0,0,0,0,0,0,0\n1,0,0,0\n", r"line 2: 4 columns, expected 7"),
        ("0,0,0,0,0,0,0\n0,0,0,0,0,0,0\n", r"strictly increasing; sample 1 \(t = 0 s\)"),
        ("0,0,0,0\n1,0,0,0\n", r"3 position columns, robot 'ur5' has nq = 6"),
        ("0,0,0,0,0,0,0\n", r"at least 2 samples"),
        ("t,elbow,x\n0,0,0\n1,0,0\n", r"not joints of 'ur5'"),
        ("0,0,0,4,0,0,0\n1,0,0,4,0,0,0\n", r"position limits of 'ur5': joint 'elbow_joint' goes"),
    ],
)
def test_bad_csv_files(tmp_path, ur5_arm, text, message):
    """Each bad CSV raises ParameterError saying where and what."""
    if "elbow,x" in text:
        text = text.replace("elbow", "elbow_joint")
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=message):
        load_trajectory_csv(path, ur5_arm)


def test_missing_csv_file(tmp_path):
    """A missing file is named."""
    with pytest.raises(ParameterError, match="cannot read trajectory file"):
        load_trajectory_csv(tmp_path / "nope.csv")


def test_save_checks_shapes(tmp_path):
    """save_trajectory_csv refuses mismatched shapes."""
    with pytest.raises(DimensionError):
        save_trajectory_csv(tmp_path / "x.csv", [0, 1], np.zeros((3, 2)))
