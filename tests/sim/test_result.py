"""Result: metrics against closed forms, lossless save / load, CSV export, atomic writes, bad files."""

import csv
import json

import numpy as np
import pytest

from pidrobust import ResultFileError
from pidrobust.control.laws import make_controller
from pidrobust.plant.disturbance import ConstantDisturbance, RandomDisturbance
from pidrobust.plant.measurement import Measurement
from pidrobust.sim.result import ARRAYS, Result
from pidrobust.sim.simulate import Scenario, simulate
from pidrobust.studies import paper

GROUPS = ("q", "v", "q_ref", "v_ref", "a_ref", "tau", "tau_friction", "tau_disturbance")


@pytest.fixture(scope="session")
def result(paper_robot):
    """A short real run where every logged channel is non-trivial (Dahl, Td + random torque, noise, URDF limits)."""
    return simulate(
        Scenario(
            paper_robot,
            make_controller("robust-pid"),
            paper.trajectory(),
            duration=0.1,
            friction=paper.dahl_friction(),
            disturbance=ConstantDisturbance(paper.TD) + RandomDisturbance([1, 2], nv=2, hold=0.01, seed=4),
            measurement=Measurement(q_noise=1e-6, seed=2),
            torque_limit="urdf",
            log_every=np.int64(5),  # e.g. from a NumPy sweep grid
            label="result fixture",
        )
    )


def _synthetic(error, tau, log_interval, limit=np.inf):
    n, nv = error.shape
    zeros = np.zeros((n, nv))
    return Result(
        t=np.arange(n) * log_interval,
        q=zeros.copy(),
        v=zeros.copy(),
        q_ref=error,
        v_ref=zeros.copy(),
        a_ref=zeros.copy(),
        tau=tau,
        tau_friction=zeros.copy(),
        tau_disturbance=zeros.copy(),
        torque_limit=np.broadcast_to(limit, (nv,)).astype(float),
        joint_names=tuple(f"j{i}" for i in range(nv)),
        log_interval=log_interval,
    )


# ---------------------------------------------------------------- metrics
def test_metrics_closed_forms():
    """For e = (c1, c2) on N samples every h s: max |e|, norm2 = |c| sqrt(N), l2 = |c| sqrt(N h), rms = |c|; torque stats."""
    n, h = 400, 0.01
    error = np.column_stack([np.full(n, 0.2), np.full(n, -0.05)])
    tau = np.column_stack([np.where(np.arange(n) % 2, 3.0, -4.0), np.full(n, 10.0)])
    m = _synthetic(error, tau, h, limit=[np.inf, 10.0]).metrics()
    np.testing.assert_allclose(m.max_abs_error, [0.2, 0.05], rtol=1e-15)
    np.testing.assert_allclose(m.norm2, [0.2 * np.sqrt(n), 0.05 * np.sqrt(n)], rtol=1e-14)
    np.testing.assert_allclose(m.l2, [0.2 * np.sqrt(n * h), 0.05 * np.sqrt(n * h)], rtol=1e-14)
    np.testing.assert_allclose(m.rms_error, [0.2, 0.05], rtol=1e-14)
    np.testing.assert_allclose(m.peak_torque, [4.0, 10.0])
    np.testing.assert_allclose(m.rms_torque, [np.sqrt((9 + 16) / 2), 10.0], rtol=1e-14)
    np.testing.assert_array_equal(m.saturated_fraction, [0.0, 1.0])
    assert m.log_interval == h


def test_l2_is_independent_of_log_interval_norm2_is_not(paper_robot):
    """Logging every 10th step leaves l2 (integral of e^2 dt) about unchanged and divides norm2 by about sqrt(10)."""

    def metrics(log_every):
        scenario = Scenario(
            paper_robot,
            make_controller("robust-pid"),
            paper.trajectory(),
            duration=0.5,
            disturbance=ConstantDisturbance(paper.TD),
            log_every=log_every,
        )
        return simulate(scenario).metrics()

    every, tenth = metrics(1), metrics(10)
    np.testing.assert_allclose(tenth.l2, every.l2, rtol=0.02)
    np.testing.assert_allclose(every.norm2 / tenth.norm2, np.sqrt(10), rtol=0.02)


def test_metrics_json_has_per_joint_lists(result):
    """metrics().to_json() is a JSON object with one value per joint for each metric."""
    data = json.loads(result.metrics().to_json())
    for key in ("max_abs_error", "norm2", "l2", "rms_error", "peak_torque", "rms_torque", "saturated_fraction"):
        assert isinstance(data[key], list) and len(data[key]) == 2
    assert data["log_interval"] == pytest.approx(5e-4)


# ---------------------------------------------------------------- save / load
def test_save_load_round_trip_is_exact(result, tmp_path):
    """Result.load(Result.save(path)) has every array bit for bit (values, dtype, shape), the names and the settings."""
    path = result.save(tmp_path / "run.npz")
    loaded = Result.load(path)
    for name in ARRAYS:
        a, b = getattr(result, name), getattr(loaded, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert loaded.joint_names == result.joint_names == ("joint1", "joint2")
    assert loaded.settings == result.settings
    assert loaded.settings["label"] == "result fixture" and loaded.settings["log_every"] == 5
    assert loaded.log_interval == result.log_interval
    assert loaded.metrics().to_dict() == result.metrics().to_dict()


def test_save_adds_npz_suffix(result, tmp_path):
    """save('run') and save('run.dat') write run.npz and run.dat.npz and return that path."""
    assert result.save(tmp_path / "run") == tmp_path / "run.npz"
    assert result.save(tmp_path / "run.dat") == tmp_path / "run.dat.npz"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.dat.npz", "run.npz"]


def test_saving_leaves_no_temporary_file(result, tmp_path):
    """A successful save or CSV export leaves only the target file (the temporary one was renamed)."""
    result.save(tmp_path / "a.npz")
    result.save(tmp_path / "a.npz")  # overwrite
    result.to_csv(tmp_path / "a.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.npz"]


def test_failed_save_keeps_the_old_file(result, tmp_path, monkeypatch):
    """When writing fails half-way the previous file is intact and no temporary file is left."""
    path = result.save(tmp_path / "run.npz")
    original = path.read_bytes()

    def broken_savez(file, **arrays):
        file.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        result.save(path)
    assert path.read_bytes() == original
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]


def test_failed_csv_export_keeps_the_old_file(result, tmp_path, monkeypatch):
    """A CSV export that fails while writing rows leaves the previous CSV intact and no temporary file."""
    path = result.to_csv(tmp_path / "run.csv")
    original = path.read_text()

    class BrokenWriter:
        def __init__(self, f):
            self.f = f

        def writerow(self, row):
            self.f.write("partial\n")

        def writerows(self, rows):
            raise OSError("disk full")

    monkeypatch.setattr(csv, "writer", BrokenWriter)
    with pytest.raises(OSError, match="disk full"):
        result.to_csv(path)
    assert path.read_text() == original
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]


@pytest.mark.parametrize("content", [None, b"not a zip", "npz-without-meta", "wrong-format"])
def test_load_rejects_what_is_not_a_result(tmp_path, content):
    """Loading a missing file, garbage, an unrelated .npz or another format raises ResultFileError."""
    path = tmp_path / "bad.npz"
    if content == "npz-without-meta":
        np.savez(path, t=np.zeros(3))
    elif content == "wrong-format":
        meta = json.dumps({"format": "something-else", "joint_names": [], "settings": {}, "log_interval": 1.0})
        np.savez(path, meta=np.array(meta), **{name: np.zeros(1) for name in ARRAYS})
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(ResultFileError, match="bad.npz"):
        Result.load(path)


# ---------------------------------------------------------------- CSV
def test_csv_has_header_and_one_exact_row_per_sample(result, tmp_path):
    """The CSV header is t then each logged channel per joint name; each row holds that sample's values exactly."""
    path = result.to_csv(tmp_path / "run.csv")
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    header = ["t"] + [f"{g}[{name}]" for g in GROUPS for name in ("joint1", "joint2")]
    assert rows[0] == header
    assert len(rows) == 1 + len(result.t)
    table = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(table[:, 0], result.t)
    for i, g in enumerate(GROUPS):
        np.testing.assert_array_equal(table[:, 1 + 2 * i : 3 + 2 * i], getattr(result, g), err_msg=g)


def test_a_truncated_result_file_is_refused_at_every_length(tmp_path):
    """A .npz cut at any length (a full disk, an interrupted copy) is a ResultFileError, never a zipfile traceback."""
    from pidrobust.exceptions import ResultFileError
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.sim.simulate import simulate

    path = simulate(build_scenario({"duration": 0.05})).save(tmp_path / "run.npz")
    data = path.read_bytes()
    for n in sorted({0, 1, 30, len(data) // 3, len(data) // 2, len(data) - 22, len(data) - 1}):
        (tmp_path / "cut.npz").write_bytes(data[:n])
        with pytest.raises(ResultFileError, match="not a pidrobust result file"):
            Result.load(tmp_path / "cut.npz")


def test_batch_results_share_their_time_axis_read_only_and_no_settings(paper_robot):
    """A batch's Results of one log length share one time axis, read-only and equal to n dt log_every;
    a row that diverged early has its own, shorter one. Each Result's settings equal its scenario's
    describe() and share no dict or list with another's (the batch describes a shared plant and
    reference once): editing one Result's settings changes no other."""
    from pidrobust.sim.simulate import simulate_batch

    base = Scenario(paper_robot, make_controller("robust-pid"), paper.trajectory(), duration=0.05, log_every=2)
    blown = Scenario(
        paper_robot,
        make_controller("robust-pid"),
        paper.trajectory(),
        duration=0.05,
        log_every=2,
        disturbance=ConstantDisturbance([1e9, 0.0]),
        stability_check=False,
    )
    rows = [base, Scenario(**{**vars(base), "label": "second"}), blown]
    first, second, diverged = simulate_batch(rows, on_error="return")
    diverged = diverged.partial_result
    np.testing.assert_array_equal(first.t, np.arange(len(first.t)) * 2 * base.dt)
    assert first.t is second.t and not first.t.flags.writeable
    assert len(diverged.t) < len(first.t) and diverged.t is not first.t
    np.testing.assert_array_equal(diverged.t, first.t[: len(diverged.t)])
    for res, s in ((first, rows[0]), (second, rows[1])):
        assert res.settings == json.loads(json.dumps(s.describe()))
    first.settings["trajectory"]["type"] = "edited"
    first.settings["armature"].append(1.0)
    assert second.settings["trajectory"] == rows[1].trajectory.describe()
    assert second.settings["armature"] == rows[1].describe()["armature"]


def test_describe_refuses_a_shared_memo_that_is_no_dict(paper_robot):
    """Scenario.describe(shared) takes None or a dict; anything else is a ParameterError naming the type."""
    from pidrobust import ParameterError

    s = Scenario(paper_robot, make_controller("robust-pid"), paper.trajectory(), duration=0.01)
    assert s.describe({}) == s.describe(None) == s.describe()
    with pytest.raises(ParameterError, match="shared must be None or a dict.*got list"):
        s.describe([])
