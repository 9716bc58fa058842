"""`pidrobust.studies.analysis`: sampling limits, the attenuation check, gamma selection, Monte Carlo, the CLI."""

import dataclasses
import json
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from pidrobust.cli import main as cli
from pidrobust.control.laws import RobustPID
from pidrobust.exceptions import ParameterError
from pidrobust.sim.simulate import simulate
from pidrobust.studies import paper
from pidrobust.studies.analysis import (
    attenuation_study,
    gamma_sweep,
    monte_carlo,
    run_scenarios,
    sampling_limit,
    select_gamma,
)
from pidrobust.studies.analysis._common import jsonable, robot_source
from pidrobust.studies.analysis.gamma import DEFAULT_SENSOR
from pidrobust.studies.analysis.sampling import linear_feedback, sampled_loop_matrix


def run_cli(argv, capsys):
    """(exit status, stdout, stderr) of ``pidrobust <argv>``, argparse exits included."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


# ----------------------------------------------------------------------------- sampling limit
@pytest.fixture(scope="module")
def paper_limit():
    return sampling_limit("paper", "robust-pid")


def test_predicted_sampling_limit_agrees_with_simulation(paper_limit):
    """For the paper's gains the lambda-rule period is within 10 % of the bisected simulated limit."""
    p = paper_limit
    assert p.simulated_period_s < p.simulated_unstable_period_s <= p.simulated_period_s * (1 + p.rtol) * (1 + 1e-12)
    assert abs(p.relative_difference) < 0.10
    assert abs(p.simulated_period_s / p.predicted_period_s - 1) < 0.10
    assert any(not t.stable for t in p.trials) and any(t.stable for t in p.trials)


def test_robust_pid_prediction_is_two_lambda_min_over_kd(paper_limit):
    """For the robust PID (D = Kd I) the predicted period is 2 lambda_min(M) / Kd along the reference."""
    kd = RobustPID(kp=paper.KP, kv=paper.KV, gamma=paper.GAMMA).Kd
    assert paper_limit.predicted_period_s == pytest.approx(2 * paper_limit.lambda_min_M / kd, rel=1e-9)
    assert paper_limit.lambda_min_M == pytest.approx(0.448, abs=0.002)


def test_sampled_loop_radius_crosses_one_at_refined_limit(paper_limit, paper_robot):
    """The sampled linear loop is stable just below the refined period and unstable just above it."""
    controller = RobustPID(kp=paper.KP, kv=paper.KV, gamma=paper.GAMMA)
    q = paper.trajectory().sample([paper_limit.lambda_min_t_s])[0][0]
    P, Ki, D = linear_feedback(controller, q)
    M = paper_robot.mass_matrix(q)
    h = paper_limit.refined_period_s

    def radius(period):
        return np.max(np.abs(np.linalg.eigvals(sampled_loop_matrix(period, M, P, Ki, D, 10))))

    assert radius(h * 0.999) < 1 < radius(h * 1.001)
    assert h == pytest.approx(paper_limit.predicted_period_s, rel=0.01)


# ----------------------------------------------------------------------------- attenuation
@pytest.fixture(scope="module", params=[0, 1], ids=["seed0", "seed1"])
def full_model_study(request):
    return attenuation_study(
        "paper",
        "nonlinear-hinf",
        signals=8,
        search_starts=2,
        search_steps=3,
        power_iterations=4,
        duration=0.5,
        seed=request.param,
    )


def test_full_model_gain_never_exceeds_gamma_squared(full_model_study):
    """For the full-model law every measured ||s(w) - s(0)|| / ||w|| stays below gamma^2 = 1/k."""
    st = full_model_study
    assert st.exact_model
    assert st.bound == pytest.approx(paper.GAMMA**2)
    gains = [x.gain for x in st.samples if x.status == "ok"]
    assert len(gains) == len(st.samples)
    assert max(gains) <= st.bound and st.holds


def test_search_finds_at_least_the_random_worst_case(full_model_study):
    """The worst-case search reaches a gain at least as large as the best random signal, close to gamma^2."""
    st = full_model_study
    assert st.search_gain >= st.random_gain
    assert st.search_gain > 0.999 * st.bound
    assert st.measured_gain < 0.05 * st.gamma  # the gain from w to s is gamma^2, 36x below gamma


def test_tracking_error_gain_within_gamma_squared_over_kv(full_model_study):
    """||e(w) - e(0)|| / ||w|| stays below gamma^2 / kv (the s -> e filter has H-infinity norm 1/kv)."""
    st = full_model_study
    assert max(x.e_gain for x in st.samples if x.status == "ok") <= st.e_bound


def test_robust_pid_bound_holds_on_w_plus_mismatch():
    """For the robust PID ||s|| / ||w + delta|| stays below gamma^2 (delta: the mismatch the PID ignores)."""
    st = attenuation_study(
        "paper", "robust-pid", signals=5, search_starts=1, search_steps=2, power_iterations=2, duration=0.5, seed=3
    )
    assert not st.exact_model
    assert all(x.a_posteriori <= st.bound for x in st.samples if x.status == "ok")
    assert all(x.mismatch_ratio > 0 for x in st.samples if x.status == "ok")


def test_attenuation_rejects_laws_without_reference_error():
    """Only the reference-error laws have an s and a k; others are refused with the valid names."""
    with pytest.raises(ParameterError, match="robust-pid, nonlinear-hinf"):
        attenuation_study("paper", "computed-torque", signals=1)


# ----------------------------------------------------------------------------- gamma selection
@pytest.fixture(scope="module")
def sweep():
    return gamma_sweep("paper", [0.02, 0.04, 0.08, 0.16], duration=1.0)


def _resimulate(gamma, sweep):
    """The selected gamma, simulated again through the paper's scenario (not the sweep's code path)."""
    s = paper.scenario("case1", "robust-pid", duration=1.0, dt=sweep.settings["dt_s"], log_interval=0.01)
    s = dataclasses.replace(s, controller=RobustPID(gamma=gamma), measurement=DEFAULT_SENSOR)
    return simulate(s).metrics()


def test_error_grows_and_torque_need_shrinks_with_gamma(sweep):
    """Across the sweep the worst max |e| increases with gamma and the RMS torque (noise-driven) decreases."""
    errors = [p.error() for p in sweep.points]
    rms = [float(np.max(p.rms_torque)) for p in sweep.points]
    assert all(p.status == "ok" for p in sweep.points)
    assert errors == sorted(errors) and rms == sorted(rms, reverse=True)


def test_selected_gamma_meets_target_within_torque_limit(sweep):
    """A target between two grid errors yields a gamma whose re-simulated error and torque meet the request."""
    errors = [p.error() for p in sweep.points]
    target = math.sqrt(errors[1] * errors[2])
    limit = [500.0, 500.0]
    sel = select_gamma(target, limit, sweep=sweep, refine=3)
    assert sel.found and sel.gamma >= sweep.points[1].gamma
    m = _resimulate(sel.gamma, sweep)
    assert np.max(m.max_abs_error) <= target
    assert np.all(m.peak_torque <= limit)
    assert np.allclose(m.max_abs_error, sel.point.max_abs_error)


def test_no_gamma_meets_an_impossible_target(sweep):
    """An unreachable error target or torque limit gives found=False, a one-sentence reason and the closest gamma."""
    sel = select_gamma(1e-9, "urdf", sweep=sweep, refine=0)
    assert not sel.found and sel.gamma is None
    assert sel.message.startswith("no gamma in [0.02, 0.16] meets")
    assert sel.closest.gamma == 0.02  # the smallest error of the grid
    sel = select_gamma(1.0, 1.0, sweep=sweep, refine=0)  # 1 N m cannot hold the arm against gravity
    assert not sel.found and "peak torque" in sel.message
    assert sel.closest is not None


def test_select_gamma_validates_its_inputs(sweep):
    """Non-positive targets and unknown metrics are refused with the valid values."""
    with pytest.raises(ParameterError, match="> 0"):
        select_gamma(-1.0, sweep=sweep)
    with pytest.raises(ParameterError, match="max_abs_error, norm2, l2"):
        select_gamma(1e-3, sweep=sweep, metric="peak")


# ----------------------------------------------------------------------------- runner and Monte Carlo
def test_runner_records_failures_in_order(paper_robot):
    """Diverged and refused runs are recorded with their reason, in input order, with or without an executor."""
    for executor in (None, ThreadPoolExecutor(max_workers=2)):
        # each scenario has its own plant and controller: stateful objects are not shared across threads
        good = paper.scenario("case1", "robust-pid", duration=0.05)
        unstable = dataclasses.replace(paper.scenario("case1", "robust-pid", duration=0.05), control_period=2e-3)
        diverging = dataclasses.replace(
            paper.scenario("case1", "robust-pid", duration=0.5),
            control_period=2e-3,
            stability_check=False,
            divergence_bound=100.0,
        )
        records = run_scenarios([good, unstable, diverging], executor)
        assert [r.status for r in records] == ["ok", "unstable", "diverged"]
        assert records[0].metrics is not None and records[2].failed_at_s < 0.5
        assert "unstable" in records[1].message and "diverged" in records[2].message
    with pytest.raises(ParameterError, match="mimic"):
        robot_source(paper_robot)


def _final_q(result):
    return result.q[-1].tolist()


def test_runner_batches_like_single_runs_and_applies_measure():
    """Chunks simulated batched give the same records as one run per chunk; measure(result) lands in value."""
    base = paper.scenario("case1", "robust-pid", duration=0.05)
    items = [dataclasses.replace(base, controller=RobustPID(gamma=g)) for g in (0.0275, 0.03, 0.04)]
    batched = run_scenarios(items, measure=_final_q)
    alone = run_scenarios(items, measure=_final_q, chunk_size=1)
    assert [r.index for r in batched] == [0, 1, 2] and all(r.ok for r in batched)
    assert [r.value for r in batched] == [r.value for r in alone] == [simulate(s).q[-1].tolist() for s in items]
    assert [r.metrics.to_dict() for r in batched] == [r.metrics.to_dict() for r in alone]


def test_monte_carlo_sample_spec_carries_the_draw(paper_robot):
    """A sample's spec builds its plant (mass scale, then payload), friction and disturbance, seed included."""
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.studies.analysis.montecarlo import draw_samples, sample_spec

    robot_mass = sum(paper_robot.model.inertias[j].mass for j in range(1, paper_robot.model.njoints))
    samples = draw_samples(paper_robot, 40, seed=4)
    for sample in samples:
        s = build_scenario({"robot": "paper", "duration": 0.1, **sample_spec(paper_robot, sample)})
        mass = sum(s.plant.model.inertias[j].mass for j in range(1, s.plant.model.njoints))
        assert mass == pytest.approx(sample.mass_scale * robot_mass + sample.payload_mass, rel=1e-12)
        expected = "none" if sample.friction_scale == 0 else sample.friction
        assert s.friction.name == expected
        terms = s.disturbance.describe().get("terms", [s.disturbance.describe()])
        assert terms[0]["value"] == list(sample.td)
        if len(terms) > 1:
            assert terms[1]["seed"] == sample.random_seed and terms[1]["hold"] == sample.random_hold
    assert {x.friction for x in samples} == {"none", "static", "dahl", "lugre", "stribeck"}


def test_monte_carlo_on_worker_processes_equals_local(paper_robot):
    """Workers get specs (the paper arm's mimic model never travels): same statistics as in process."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    kwargs = dict(samples=2, controllers=("robust-pid", "nonlinear-hinf"), duration=0.1, seed=2)
    local = monte_carlo("paper", **kwargs)
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as executor:
        remote = monte_carlo("paper", executor=executor, **kwargs)
        with pytest.raises(ParameterError, match="mimic"):
            monte_carlo(paper_robot, executor=executor, **kwargs)
    assert remote.summary_rows() == local.summary_rows()
    assert jsonable(remote.run_rows()) == jsonable(local.run_rows())


def test_monte_carlo_is_seeded_and_shares_samples():
    """The same seed gives the same statistics; every controller runs on the same drawn samples."""
    kwargs = dict(samples=2, controllers=("robust-pid", "computed-torque"), duration=0.2, seed=5)
    a, b = monte_carlo("paper", **kwargs), monte_carlo("paper", **kwargs)
    assert a.summary_rows() == b.summary_rows()
    rows = a.run_rows()
    assert [r["payload_mass"] for r in rows[:2]] == [r["payload_mass"] for r in rows[2:]]
    pid, ct = a.summary_rows()
    assert pid["finished"] == 2 and pid["max_abs_error_p50"] < ct["max_abs_error_p50"]


# ----------------------------------------------------------------------------- command line
def test_cli_sampling_json(capsys):
    """`analyze sampling --json` prints the predicted and simulated periods of the paper's gains."""
    code, out, _ = run_cli(["analyze", "sampling", "--json", "--gammas", "none"], capsys)
    data = json.loads(out)
    assert code == 0 and data["gamma"] == paper.GAMMA
    assert abs(data["simulated_period_s"] / data["predicted_period_s"] - 1) < 0.1


def test_cli_attenuation_json(capsys):
    """`analyze attenuation --json` prints the measured gain and the bound it is compared with."""
    argv = ["analyze", "attenuation", "--json", "--signals", "3", "--search-starts", "1", "--search-steps", "1"]
    code, out, _ = run_cli(argv + ["--power-steps", "2", "--duration", "0.3"], capsys)
    data = json.loads(out)
    assert code == 0 and 0 < data["measured_gain"] <= data["bound"]
    assert data["bound"] == pytest.approx(paper.GAMMA**2)


def test_cli_gamma_and_montecarlo_json_and_files(capsys, tmp_path):
    """`analyze gamma` and `analyze montecarlo` print JSON and write their CSV, JSON and PNG files."""
    code, out, _ = run_cli(
        ["analyze", "gamma", "--json", "--gammas", "0.05,0.1", "--duration", "0.3", "--out", str(tmp_path / "g")],
        capsys,
    )
    assert code == 0 and [p["gamma"] for p in json.loads(out)["points"]] == [0.05, 0.1]
    assert {"gamma.csv", "gamma.json", "gamma.png"} <= {p.name for p in (tmp_path / "g").iterdir()}
    code, out, _ = run_cli(
        ["analyze", "montecarlo", "--json", "--samples", "2", "--controllers", "robust-pid", "--duration", "0.2"]
        + ["--out", str(tmp_path / "m")],
        capsys,
    )
    summary = json.loads(out)["summary"][0]
    assert code == 0 and summary["runs"] == 2 and "max_abs_error_p95" in summary
    assert (tmp_path / "m" / "montecarlo.png").stat().st_size > 0


def test_cli_no_gamma_exits_1(capsys):
    """`analyze gamma --target-error` exits 1 and says so when no gamma meets the target."""
    argv = ["analyze", "gamma", "--gammas", "0.1,0.2", "--duration", "0.2", "--target-error", "1e-9", "--refine", "0"]
    code, out, _ = run_cli(argv, capsys)
    assert code == 1 and "no gamma in [0.1, 0.2] meets" in out


@pytest.mark.parametrize(
    "argv",
    [
        ["analyze"],
        ["analyze", "gamma", "--gammas", "abc"],
        ["analyze", "gamma", "--gammas", "0.3:0.1:4"],
        ["analyze", "sampling", "--rtol", "-1"],
        ["analyze", "attenuation", "--controller", "computed-torque"],
        ["analyze", "attenuation", "--amplitude", "5,1"],
        ["analyze", "montecarlo", "--controllers", "nope"],
        ["analyze", "montecarlo", "--samples", "0"],
        ["analyze", "sampling", "--robot", "no_such_robot"],
        ["analyze", "gamma", "--controller", "nonlinear-hinf", "--m-hat", "1"],
    ],
    ids=lambda a: " ".join(a[1:]) or "analyze",
)
def test_cli_bad_arguments_exit_2_with_one_line(argv, capsys):
    """Bad arguments exit with status 2 and a one-line message on stderr, before any long run."""
    code, out, err = run_cli(argv, capsys)
    assert code == 2 and out == ""
    assert err.strip() and err.strip().count("\n") == 0


def test_monte_carlo_takes_the_torque_limit_as_an_array():
    """monte_carlo accepts per-joint torque limits as a NumPy array, like a list."""
    from pidrobust import analysis

    mc = analysis.monte_carlo("paper", samples=1, duration=0.1, torque_limit=np.array([80.0, 60.0]))
    assert mc.summary_rows()[0]["runs"] == 1
