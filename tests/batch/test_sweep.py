"""Batches and sweeps: batch == one by one, failures recorded, resume, Dask equals local."""

import json

import numpy as np
import pytest

import pidrobust
import pidrobust.sim.result
from pidrobust.batch.sweep import expand_points, load_spec, sweep
from pidrobust.control.laws import RobustPID
from pidrobust.plant.disturbance import ConstantDisturbance, RandomDisturbance
from pidrobust.plant.friction import Dahl
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch
from pidrobust.studies import paper

BASE = {
    "robot": "paper",
    "friction": "dahl",
    "disturbance": ["constant:-10,20", "random:amp=1,2,hold=0.05"],
    "duration": 0.2,
    "dt": 1e-4,
}


def _scenario(i, plant):
    return Scenario(
        plant,
        RobustPID(gamma=0.0275 * (1 + 0.05 * i)),
        paper.trajectory(),
        duration=0.3,
        dt=1e-4,
        friction=Dahl(sigma0=[1, 1.2], sigma1=1, coulomb=[5, 1 + 0.1 * i]),
        disturbance=ConstantDisturbance([-10, 20]) + RandomDisturbance([1, 2], nv=2, seed=i),
        log_every=7,
    )


def test_batch_equals_each_scenario_alone(paper_robot):
    """Different payloads, gains, friction and seeds in one batch give bit-identical results to single runs."""
    plants = [
        paper_robot,
        paper_robot,
        paper_robot.with_mass_scale(1.1, ["link2"]),
        paper_robot.with_payload("link2", 0.3),
    ]
    scenarios = [_scenario(i, p) for i, p in enumerate(plants)]
    batch = simulate_batch(scenarios)
    for s, b in zip(scenarios, batch, strict=True):
        alone = simulate(s)
        for name in ("q", "v", "tau", "tau_friction", "tau_disturbance", "q_ref"):
            np.testing.assert_array_equal(getattr(alone, name), getattr(b, name))


def test_batch_on_aba_models_equals_single(ur5):
    """For ABA models the batch (abaInParallel) equals the single run (aba) exactly."""
    from pidrobust.control.laws import ComputedTorque
    from pidrobust.model.trajectory import default_reference

    ref = default_reference(ur5)
    scenarios = [
        Scenario(ur5, ComputedTorque(ur5.copy(), kp=100 + 10 * i, kv=20), ref, duration=0.2, dt=1e-3) for i in range(3)
    ]
    for s, b in zip(scenarios, simulate_batch(scenarios), strict=True):
        np.testing.assert_array_equal(simulate(s).q, b.q)


def test_batch_records_divergence_without_stopping_others(paper_robot):
    """With on_error='return' a diverging row gives its SimulationDiverged; the others complete."""
    good = Scenario(paper_robot, RobustPID(), paper.trajectory(), duration=0.2, dt=5e-4)
    bad = Scenario(paper_robot, RobustPID(gamma=0.01), paper.trajectory(), duration=0.2, dt=5e-4, stability_check=False)
    out = simulate_batch([good, bad], on_error="return")
    assert isinstance(out[1], pidrobust.SimulationDiverged) and out[1].partial_result is not None
    assert isinstance(out[0], pidrobust.sim.result.Result) and len(out[0].t) == 400


def test_batch_returns_refused_scenarios_and_runs_the_others(paper_robot):
    """With on_error='return' a scenario refused before running gives its error; the others run as alone."""
    good = Scenario(paper_robot, RobustPID(), paper.trajectory(), duration=0.2, dt=5e-4)
    unstable = Scenario(paper_robot, RobustPID(gamma=0.01), paper.trajectory(), duration=0.2, dt=5e-4)
    out = simulate_batch([unstable, good], on_error="return")
    assert isinstance(out[0], pidrobust.UnstableSettingsError)
    np.testing.assert_array_equal(out[1].q, simulate(good).q)
    with pytest.raises(pidrobust.UnstableSettingsError):
        simulate_batch([unstable, good])


def test_batch_rejects_mixed_timing(paper_robot):
    """Scenarios with different dt cannot share a batch; the message says to split it."""
    a = Scenario(paper_robot, RobustPID(), paper.trajectory(), duration=0.1, dt=1e-4)
    b = Scenario(paper_robot, RobustPID(), paper.trajectory(), duration=0.1, dt=2e-4)
    with pytest.raises(ValueError, match="split it"):
        simulate_batch([a, b])


def test_expand_points_grid_and_samples_are_seeded():
    """Grid x samples gives len(grid) * n points; the same seed gives the same draws."""
    grid = {"controller": ["robust-pid", "computed-torque"]}
    samples = {"payload_kg": ["uniform", 0, 1], "seed": ["integers", 0, 100]}
    a = expand_points(BASE, grid, samples, 3, seed=1)
    assert len(a) == 6 and a == expand_points(BASE, grid, samples, 3, seed=1)
    assert a != expand_points(BASE, grid, samples, 3, seed=2)
    with pytest.raises(ValueError, match="distribution"):
        expand_points(BASE, samples={"gamma": ["beta", 1, 2]}, n_samples=2)


def test_sweep_records_failures_and_resumes(tmp_path):
    """Bad points become error rows, not dropped; a resumed sweep recomputes only what is missing."""
    grid = {"gamma": [0.0275, 0.03, -1.0]}
    out = tmp_path / "sw"
    first = sweep(BASE, grid, out=out, chunk_size=1)
    assert [r["status"] for r in first.rows] == ["ok", "ok", "error"]
    assert "gamma must be > 0" in first.rows[2]["message"]
    lines = (out / "rows.jsonl").read_text().splitlines()
    (out / "rows.jsonl").write_text("\n".join(lines[:1]) + '\n{"index": 1, "trunc')  # interrupted mid-write
    calls = []
    import pidrobust.batch.sweep as sw

    original = sw.run_points
    sw.run_points = lambda chunk: calls.append([i for i, _ in chunk]) or original(chunk)
    try:
        again = sweep(BASE, grid, out=out, chunk_size=1)
    finally:
        sw.run_points = original
    assert sorted(i for c in calls for i in c) == [1, 2]
    assert again.rows == first.rows
    assert (out / "results.csv").read_text().count("\n") == 4
    with pytest.raises(ValueError, match="different sweep"):
        sweep(BASE, {"gamma": [0.04]}, out=out)


def test_sweep_statuses_unstable_and_diverged():
    """A point the stability check refuses is 'unstable', one that blows up 'diverged' (with its time)."""
    base = {**BASE, "disturbance": None, "friction": "none", "dt": 5e-4}
    grid = {"gamma": [0.0275, 0.01], "stability_check": [True, False]}
    rows = sweep(base, grid).rows
    assert [r["status"] for r in rows] == ["ok", "ok", "unstable", "diverged"]
    assert "unstable" in rows[2]["message"] and rows[2]["metrics"] is None and rows[2]["failed_at_s"] is None
    assert 0 < rows[3]["failed_at_s"] <= base["duration"]
    assert rows[0]["failed_at_s"] is None and rows[0]["metrics"]["max_abs_error"]


def test_mass_scale_and_exact_seed_keys(paper_robot):
    """mass_scale scales every body before the payload; a 64-bit random seed in a spec string stays exact."""
    from pidrobust.io.scenario_spec import build_scenario

    seed = 2**62 + 1
    s = build_scenario({**BASE, "mass_scale": 1.2, "payload": "link2:0.5", "disturbance": f"random:amp=1,seed={seed}"})
    masses = [paper_robot.model.inertias[j].mass for j in range(1, paper_robot.model.njoints)]
    assert sum(s.plant.model.inertias[j].mass for j in range(1, s.plant.model.njoints)) == pytest.approx(
        1.2 * sum(masses) + 0.5
    )
    assert s.disturbance.seed == seed
    with pytest.raises(ValueError, match="mass_scale' must be > 0"):
        build_scenario({**BASE, "mass_scale": -1.0})


def test_sweep_file_and_cli(tmp_path):
    """`pidrobust sweep FILE.toml --json` runs the file's points and reports counts."""
    spec = tmp_path / "s.toml"
    spec.write_text(
        'n_samples = 2\nseed = 3\n[base]\nrobot = "paper"\nduration = 0.1\n[samples]\npayload_kg = ["uniform", 0, 1]\n'
    )
    assert load_spec(spec)["n_samples"] == 2
    import contextlib
    import io

    from pidrobust.cli import main as cli

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--json"]) == 0
    data = json.loads(buf.getvalue())
    assert data["counts"] == {"ok": 2, "diverged": 0, "unstable": 0, "error": 0}
    bad = tmp_path / "bad.toml"
    bad.write_text("[base\n")
    assert cli.main(["sweep", str(bad)]) == 2


def test_dask_local_cluster_equals_local():
    """A sweep on a dask LocalCluster bound to 127.0.0.1 gives the same rows as the local run."""
    distributed = pytest.importorskip("dask.distributed")
    grid = {"gamma": [0.0275, 0.03], "controller": ["robust-pid"]}
    local = sweep(BASE, grid, chunk_size=1)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address="127.0.0.1:0", processes=True
    ) as cluster:
        with distributed.Client(cluster) as client:
            remote = sweep(BASE, grid, executor=client.get_executor(), chunk_size=1)
    assert remote.rows == local.rows


def test_batch_of_used_and_fresh_models_equals_single_runs(paper_robot):
    """Models that already ran (cached state) and fresh ones stack into a batch with the same results."""
    scenarios = [_scenario(i, paper_robot) for i in range(3)]
    alone = [simulate(s) for s in scenarios[:1]]  # scenario 0's controller and friction now hold state
    batch = simulate_batch(scenarios)
    np.testing.assert_array_equal(alone[0].q, batch[0].q)
    np.testing.assert_array_equal(simulate(scenarios[2]).q, batch[2].q)


def test_batch_with_per_row_smoothing_matches_single(paper_robot):
    """Friction smoothing that differs per scenario stacks and gives each scenario's own result."""
    from pidrobust.plant.friction import ViscousCoulomb

    scenarios = [
        Scenario(
            paper_robot,
            RobustPID(),
            paper.trajectory(),
            duration=0.05,
            dt=1e-4,
            friction=ViscousCoulomb(1.0, [5.0, 1.0], smoothing=sm),
        )
        for sm in (0.0, 0.01)
    ]
    for s, b in zip(scenarios, simulate_batch(scenarios), strict=True):
        np.testing.assert_array_equal(simulate(s).q, b.q)


def test_batch_refuses_different_encoder_resolutions(paper_robot):
    """Scenarios quantized with different encoder resolutions cannot share a batch."""
    from pidrobust.plant.measurement import Measurement

    a, b = (
        Scenario(paper_robot, RobustPID(), paper.trajectory(), duration=0.01, measurement=Measurement(q_resolution=r))
        for r in (1e-3, 1e-4)
    )
    with pytest.raises(ValueError, match="measurement resolution"):
        simulate_batch([a, b])


def test_paper_scenario_builds_every_controller():
    """paper.scenario passes each controller only the gains it takes (pid and pd-gravity included)."""
    for name in pidrobust.control.laws.CONTROLLERS:
        assert paper.scenario("case1", name, duration=0.01).controller.name == name


def test_saved_settings_rebuild_a_locked_arm(tmp_path):
    """A result's settings name the plant's source and locked joints, enough to rebuild the arm."""
    from pidrobust.control.laws import ComputedTorque
    from pidrobust.model.loader import load_robot
    from pidrobust.model.trajectory import default_reference

    arm = load_robot("panda", lock_fingers=True)
    res = simulate(Scenario(arm, ComputedTorque(arm.copy()), default_reference(arm), duration=0.01, dt=1e-3))
    loaded = pidrobust.sim.result.Result.load(res.save(tmp_path / "r.npz"))
    rebuilt = load_robot(loaded.settings["plant_source"], lock=dict(loaded.settings["locked_joints"]))
    assert rebuilt.nq == arm.nq == 7


def test_sweep_grid_over_armature():
    """A grid over 'armature' (one value, or JOINT=VALUE text) runs each point; rotor inertia lowers the error."""
    base = {"robot": "asr_twodof", "duration": 0.1, "friction": "static:coulomb=0.05"}
    result = sweep(base, {"armature": [0.0, 0.02, "J2=0.05"]}, chunk_size=3)
    assert [r["status"] for r in result.rows] == ["ok"] * 3
    errors = [max(r["metrics"]["max_abs_error"]) for r in result.rows]
    assert errors[1] < errors[0]


def test_a_sweep_with_the_old_control_dt_key_runs_and_warns():
    """`control_dt` (renamed `control_period`) is still a valid sweep key for one release: the point
    is built with a DeprecationWarning and gives the same row as the new key."""
    new = sweep({**BASE, "control_period": 2e-4}, {"gamma": [0.03]}).rows
    with pytest.warns(DeprecationWarning, match="control_period"):
        old = sweep({**BASE, "control_dt": 2e-4}, {"gamma": [0.03]}).rows
    assert [r["status"] for r in old] == ["ok"]
    assert old[0]["metrics"] == new[0]["metrics"]
