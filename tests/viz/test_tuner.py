"""The interactive tuner (pidrobust.viz.tuner): runs equal simulate(), sliders, coalescing, failures, the live
view by deltas, the layout's labels, and what goes out of it (spec files, ros2_control gains)."""

from __future__ import annotations

import numpy as np
import pytest

from pidrobust.exceptions import DimensionError, ParameterError, SimulationDiverged, UnstableSettingsError
from pidrobust.io.scenario_spec import build_scenario
from pidrobust.sim.simulate import simulate

pytest.importorskip("ipywidgets", reason="the tuner needs ipywidgets (pip install ipywidgets)")

from pidrobust.viz.tuner import Tuner  # noqa: E402

SHORT = {"duration": 2.0}


def _same_metrics(a, b) -> bool:
    ma, mb = a.metrics(), b.metrics()
    return all(np.array_equal(getattr(ma, k), getattr(mb, k)) for k in vars(ma))


@pytest.fixture(scope="module")
def paper_tuner():
    return Tuner("paper", **SHORT)


def test_set_equals_simulate_of_the_same_scenario():
    """Tuner("paper").set(gamma=0.02).metrics() equals simulate() of the paper's case 1 spec with that gamma."""
    tuner = Tuner("paper", view=False)
    result = tuner.set(gamma=0.02)
    spec = {"robot": "paper", "gamma": 0.02, "disturbance": "constant:-10,20", "duration": 10.0}
    assert _same_metrics(result, simulate(build_scenario(spec)))
    assert tuner.result is result and np.all(tuner.scenario.controller.gamma == 0.02)
    assert result.t[-1] == pytest.approx(10.0, abs=0.02)


def test_every_setting_reaches_the_scenario(paper_tuner):
    """Period, friction, its level, payload and disturbance land in the run, per joint where given."""
    result = paper_tuner.set(
        control_period=2e-4, friction="dahl", friction_level=[4.0, 0.5], payload_kg=0.3, disturbance=[-5.0, 8.0]
    )
    s = paper_tuner.scenario
    assert s.control_period == pytest.approx(2e-4)
    assert type(s.friction).__name__ == "Dahl" and np.allclose(s.friction.coulomb, [4.0, 0.5])
    assert np.allclose(s.disturbance.value, [-5.0, 8.0])
    mass = lambda robot: sum(inertia.mass for inertia in robot.model.inertias)  # noqa: E731
    assert mass(s.plant) == pytest.approx(mass(build_scenario({"robot": "paper"}).plant) + 0.3)
    assert _same_metrics(result, simulate(build_scenario(paper_tuner.spec())))
    paper_tuner.set(control_period=1e-4, friction="none", payload_kg=0.0, disturbance=[-10.0, 20.0])


def test_a_list_sets_one_joint_and_a_number_all(paper_tuner):
    """gamma=[a, b] is per joint; gamma=x sets every joint."""
    paper_tuner.set(gamma=[0.02, 0.05])
    assert paper_tuner.scenario.controller.gamma.tolist() == [0.02, 0.05]
    paper_tuner.set(gamma=0.03)
    assert np.all(paper_tuner.values["gamma"] == 0.03)


def test_unstable_setting_shows_the_reason_and_keeps_the_last_good_run(paper_tuner):
    """A period above the stable one raises, is shown (stable period against the chosen one) and keeps the run."""
    good = paper_tuner.set(gamma=0.0275, control_period=1e-4)
    with pytest.raises(UnstableSettingsError):
        paper_tuner.set(control_period=1e-3)
    assert paper_tuner.result is good
    status = paper_tuner.widget.children[1].children[1].children[0].value
    assert "unstable" in status and "largest stable period 0.6" in status and "control period 1 ms" in status
    assert paper_tuner.stable_period == pytest.approx(6.7e-4, rel=0.02)
    assert paper_tuner.values["control_period"] == pytest.approx(1e-3)  # the setting stays on the sliders
    again = paper_tuner.set(control_period=1e-4)
    assert paper_tuner.error is None and again is not good


def test_diverged_run_keeps_the_last_good_run():
    """A run that diverges (stability check off) shows SimulationDiverged and keeps the last good run."""
    tuner = Tuner("paper", duration=1.0, stability_check=False, view=False)
    good = tuner.result
    with pytest.raises(SimulationDiverged):
        tuner.set(control_period=2e-3)
    assert tuner.result is good and "diverged" in tuner.status


def test_invalid_values_are_refused_and_change_nothing(paper_tuner):
    """Bad values raise ParameterError / DimensionError naming the setting; the settings stay."""
    before = paper_tuner.values
    for values, error in (
        ({"gamma": -1.0}, ParameterError),
        ({"gamma": [0.1, 0.2, 0.3]}, DimensionError),
        ({"control_period": 1.5e-4}, ParameterError),
        ({"friction": "lugre"}, ParameterError),
        ({"payload_kg": -1}, ParameterError),
        ({"Kp": 1.0}, ParameterError),
    ):
        with pytest.raises(error):
            paper_tuner.set(**values)
    after = paper_tuner.values
    assert all(np.array_equal(before[k], after[k]) for k in before)


def test_slider_moves_during_a_run_coalesce_to_the_latest(paper_tuner):
    """Moves made while a run holds the tuner give one run, with the last value."""
    runs = paper_tuner.runs
    slider = paper_tuner.sliders["gamma"]
    with paper_tuner._run_lock:  # a run in progress
        for value in (0.021, 0.022, 0.023, 0.024):
            slider.value = value
    assert paper_tuner.wait(60)
    assert paper_tuner.runs == runs + 1
    assert np.allclose(paper_tuner.scenario.controller.gamma, 0.024, rtol=1e-9)


def test_per_joint_mode_moves_one_joint(paper_tuner):
    """With a joint selected, its slider changes that joint's gain only."""
    paper_tuner.set(kv=20.0)
    paper_tuner._joint_choice.value = paper_tuner.joint_names[1]
    try:
        paper_tuner.sliders["kv"].value = 25.0
        assert paper_tuner.wait(60)
        assert paper_tuner.scenario.controller.kv.tolist() == pytest.approx([20.0, 25.0])
    finally:
        paper_tuner._joint_choice.value = "all joints"


def test_redraw_changes_plot_metrics_and_view(paper_tuner):
    """A new setting redraws the PNG, the metrics table (with the design's predicted error) and the view."""
    paper_tuner.set(gamma=0.0275)
    png, table, view = paper_tuner._image.value, paper_tuner._metrics.value, paper_tuner._meshcat.value
    paper_tuner.set(gamma=0.1)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and paper_tuner._image.value != png
    assert paper_tuner._metrics.value != table and "predicted max |e|" in table
    predicted = paper_tuner.design.predicted_error
    assert predicted.shape == (2,) and np.all(predicted > 0)
    assert f"{predicted[0]:.3g}" in paper_tuner._metrics.value
    # the live view: the page (an iframe of the loopback server) stays; the server got the new animation
    assert f'src="{paper_tuner.view.url}"' in view and paper_tuner._meshcat.value == view
    assert paper_tuner.view.url.startswith("http://127.0.0.1:")


def test_static_html_and_mimebundle(paper_tuner):
    """Shown in a notebook: the widget view, plus static HTML with the PNG figure and the Meshcat view."""
    bundle = paper_tuner._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert "data:image/png;base64," in bundle["text/html"] and "<iframe srcdoc=" in bundle["text/html"]
    assert "pidrobust-metrics" in bundle["text/html"]


def test_ur5_gains_are_designed_and_tuned():
    """On UR5 the starting gains are designed for the period; the predicted error sits beside the run."""
    tuner = Tuner("ur5", duration=1.0, dt=5e-4, view=False)
    design = build_scenario({"robot": "ur5", "duration": 1.0, "dt": 5e-4}, with_design=True)[1]
    assert np.allclose(tuner.values["gamma"], design.gamma)
    result = tuner.set(gamma=1.2 * design.gamma)
    assert result.nv == 6 and tuner.design.predicted_error.shape == (6,)
    assert _same_metrics(result, simulate(build_scenario(tuner.spec())))


def test_pid_law_has_its_gains_and_no_design():
    """Another law: its own gains as sliders, no predicted error."""
    tuner = Tuner("paper", "pid", duration=1.0, view=False)
    assert set(tuner.sliders) >= {"Kp", "Ki", "Kd"} and tuner.design is None
    assert "<td>-</td>" in tuner.metrics_html()


def test_control_dt_is_the_deprecated_spelling_of_control_period(paper_tuner):
    """Tuner.set(control_dt=...) and Tuner(control_dt=...) still set the period, with a DeprecationWarning naming
    control_period; both at once are refused naming both; control_period warns nothing."""
    import warnings

    with pytest.warns(DeprecationWarning, match="'control_dt' is deprecated.*use 'control_period'"):
        paper_tuner.set(control_dt=2e-4)
    assert paper_tuner.scenario.control_period == pytest.approx(2e-4)
    with pytest.raises(ParameterError, match="'control_dt' and 'control_period'"):
        paper_tuner.set(control_dt=2e-4, control_period=1e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paper_tuner.set(control_period=1e-4)
    assert paper_tuner.scenario.control_period is None  # = dt: the spec leaves it out
    with pytest.warns(DeprecationWarning, match="'control_dt' is deprecated"):
        started = Tuner("paper", view=False, duration=0.2, control_dt=2e-4)
    assert started.values["control_period"] == pytest.approx(2e-4) and "control_dt" not in started.values


def test_a_tuner_of_an_arm_with_locked_joints_tunes_the_locked_arm():
    """Tuner(robot, lock=...) holds the arm as the spec locks it: its joints are the scenario's."""
    tuner = Tuner("ur5", view=False, duration=0.2, dt=5e-4, lock="wrist_3_joint=0.1", controller="pid")
    assert tuner.robot.nv == tuner.scenario.plant.nv == 5
    assert tuner.joint_names == tuple(tuner.scenario.plant.joint_names)


@pytest.mark.parametrize(
    "setting",
    [
        {"gamma": True},
        {"gamma": [0.02, True]},
        {"kp": "100"},
        {"m_hat": None},
        {"control_period": True},
        {"control_period": float("nan")},
        {"control_period": float("inf")},
        {"payload_kg": True},
        {"payload_kg": "1"},
        {"payload_kg": float("nan")},
        {"friction_level": False},
        {"disturbance": [True, 0.0]},
    ],
    ids=repr,
)
def test_set_refuses_a_bool_or_text_for_a_number_and_changes_nothing(paper_tuner, setting):
    """Tuner.set(gamma=True) used to run with gamma = 1: a bool (or text, None, nan) is never a
    number; the ParameterError names the setting and the tuner keeps its values (issue 33)."""
    before = paper_tuner.values
    (key,) = setting
    with pytest.raises(ParameterError, match=key):
        paper_tuner.set(**setting)
    after = paper_tuner.values
    assert after.keys() == before.keys()
    assert all(np.array_equal(np.asarray(after[k]), np.asarray(before[k])) for k in before if k != "friction")


RESULT_ARRAYS = ("t", "q", "v", "q_ref", "v_ref", "a_ref", "tau", "tau_friction", "tau_disturbance", "torque_limit")


def test_the_spec_builds_the_tuners_run_bit_for_bit(paper_tuner):
    """build_scenario(tuner.set(...).spec()) simulates to the tuner's Result, every logged array equal bit for bit."""
    result = paper_tuner.set(gamma=[0.02, 0.03], friction="dahl", payload_kg=0.2, disturbance=[-4.0, 6.0])
    try:
        again = simulate(build_scenario(paper_tuner.spec()))
        for name in RESULT_ARRAYS:
            assert np.array_equal(getattr(result, name), getattr(again, name)), name
        assert result.joint_names == again.joint_names
    finally:
        paper_tuner.set(gamma=0.0275, friction="none", payload_kg=0.0, disturbance=[-10.0, 20.0])


def test_save_spec_runs_with_simulate_spec_to_the_same_metrics(paper_tuner, tmp_path, capsys):
    """The TOML of save_spec runs with `pidrobust simulate --spec` (and as a sweep's [base]) to the tuner's metrics."""
    import json

    from pidrobust.batch.sweep import load_spec
    from pidrobust.cli.main import main
    from pidrobust.io.spec_file import load_scenario_spec

    result = paper_tuner.set(gamma=0.021, friction="dahl", friction_level=[3.0, 0.7], disturbance=[-5.0, 7.5])
    try:
        path = paper_tuner.save_spec(tmp_path / "tuned.toml")
        assert "[base]" in path.read_text() and load_spec(path)["base"] == load_scenario_spec(path)
        assert main(["simulate", "--spec", str(path), "--json"]) == 0
        metrics = json.loads(capsys.readouterr().out)["metrics"]
        for key, value in result.metrics().to_dict().items():
            assert np.array_equal(np.asarray(metrics[key], dtype=float), np.asarray(value, dtype=float)), key
        # an option given on the command line overrides the file's key
        assert main(["simulate", "--spec", str(path), "--gamma", "0.03", "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["metrics"] != metrics
        # the file goes on as a tuner of the same setting
        tuner = Tuner.from_spec(load_scenario_spec(path), view=False)
        assert tuner.spec() == paper_tuner.spec()
    finally:
        paper_tuner.set(gamma=0.0275, friction="none", disturbance=[-10.0, 20.0])


def test_spec_files_refuse_what_they_cannot_hold(tmp_path):
    """A sweep with [grid] is not a spec file; a Robot object cannot be written; a bad key names the file."""
    from pidrobust import load_robot
    from pidrobust.io.spec_file import load_scenario_spec, spec_toml

    sweep = tmp_path / "sweep.toml"
    sweep.write_text('[base]\nrobot = "paper"\n[grid]\ngamma = [0.02, 0.03]\n')
    with pytest.raises(ParameterError, match="is a sweep file.*pidrobust sweep"):
        load_scenario_spec(sweep)
    bad = tmp_path / "bad.toml"
    bad.write_text("[base]\ngama = 0.02\n")
    with pytest.raises(ParameterError, match="bad.toml.*gama"):
        load_scenario_spec(bad)
    with pytest.raises(ParameterError, match="by its source"):
        spec_toml({"robot": load_robot("paper")})


def test_from_spec_refuses_what_the_sliders_cannot_hold():
    """Friction keys beyond coulomb, or a disturbance that is no constant torque, are refused naming them."""
    with pytest.raises(ParameterError, match="Coulomb level.*sigma0"):
        Tuner.spec_settings({"robot": "paper", "friction": "dahl:sigma0=3"})
    with pytest.raises(ParameterError, match="constant disturbance.*random"):
        Tuner.spec_settings({"robot": "paper", "disturbance": "random:amp=1"})


@pytest.mark.parametrize("distro", ["humble", "jazzy", "kilted", "rolling"])
def test_export_writes_the_gains_pidrobust_export_would(paper_tuner, tmp_path, distro):
    """Tuner.export writes a ros2_control file that passes the release's schema check, with both errors."""
    from tests.io.test_ros2_schema import validate

    paper_tuner.set(gamma=0.03)
    try:
        export = paper_tuner.export(tmp_path / "gains.yaml", ros_distro=distro)
        params = validate((tmp_path / "gains.yaml").read_text(), distro)
        assert params["dof_names"] == list(paper_tuner.joint_names)
        ctrl = paper_tuner.scenario.controller
        assert [params["gains"][n]["p"] for n in paper_tuner.joint_names] == pytest.approx(
            np.broadcast_to(ctrl.Kp, (2,))
        )
        assert export.as_exported.shape == export.full_law.shape == (2,)
        assert np.all(np.isfinite(export.full_law)) and np.all(export.full_law > 0)
        assert np.allclose(export.full_law, paper_tuner.result.metrics().max_abs_error, rtol=0.05)
    finally:
        paper_tuner.set(gamma=0.0275)


def test_save_buttons_write_both_files(paper_tuner, tmp_path, monkeypatch):
    """The Save buttons write <name>.toml and <name>-ros2-control.yaml in the working directory and say so."""
    monkeypatch.chdir(tmp_path)
    paper_tuner._save_name.value = "mine"
    paper_tuner._buttons["spec"].click()
    assert (tmp_path / "mine.toml").is_file() and "wrote mine.toml" in paper_tuner._saved.value
    paper_tuner._buttons["export"].click()
    assert (tmp_path / "mine-ros2-control.yaml").is_file() and "as exported" in paper_tuner._saved.value


def test_labels_keep_their_units_whole(paper_tuner):
    """Every slider label fits the description column sized from the longest; units hold no breaking space."""
    width = float(paper_tuner.sliders["gamma"].style.description_width.removesuffix("em"))
    for name, slider in paper_tuner.sliders.items():
        label = slider.description
        assert width >= 0.62 * len(label), name
        if "[" in label:
            assert " " not in label[label.index("[") - 1 :], f"{name}: {label!r}"
    assert "peak |tau|\u00a0[N\u00a0m]" in paper_tuner.metrics_html()
    # the table is the figure's legend: each joint's name beside its line's colour
    for color in paper_tuner._colors:
        assert f'<span style="color: {color}">' in paper_tuner.metrics_html()
        assert color.startswith("#") and len(color) == 7


def test_updates_send_the_animation_only_on_ur5():
    """UR5: after the first view an update sends no geometry and <= 100 kB (animation, figure, table, status);
    a payload changes no geometry either; the camera is framed once."""
    tuner = Tuner("ur5", dt=5e-4)  # the app's default horizon, 10 s
    try:
        window = tuner.view._window
        sent = []
        pack = window._pack

        def recording(command):
            data, packed = pack(command)
            sent.append((data["type"], data["path"], len(packed)))
            return data, packed

        window._pack = recording
        for values in ({"gamma": 1.2 * tuner.values["gamma"]}, {"payload_kg": 1.0}):
            sent.clear()
            tuner.set(**values)
            kinds = {kind for kind, path, _ in sent if kind == "set_object" and "/visuals/" in path}
            assert not kinds, values  # no arm geometry again
            assert not any("Cameras" in path for _, path, _ in sent)  # the user's camera stays
            meshcat = sum(n for _, _, n in sent)
            page = meshcat + len(tuner._png) + len(tuner._metrics.value) + len(tuner._status.value)
            assert page <= 100_000, (values, meshcat, len(tuner._png))
    finally:
        tuner.close()


def test_recorded_view_sends_the_whole_page_and_bad_modes_are_refused():
    """view="recorded" shows the whole self-contained page again at each run; an unknown mode names the valid ones."""
    tuner = Tuner("paper", duration=0.5, view="recorded")
    page = tuner._meshcat.value
    tuner.set(gamma=0.03)
    assert "MeshCat.Viewer" in page and tuner._meshcat.value != page and tuner.view.url is None
    with pytest.raises(ParameterError, match="'live' or 'recorded'"):
        Tuner("paper", duration=0.5, view="3d")


def test_a_live_view_that_cannot_start_falls_back_to_the_recorded_page(monkeypatch):
    """Where no Meshcat server starts (a sandbox), the tuner warns and shows the recorded page instead."""
    from pidrobust.exceptions import ViewerError
    from pidrobust.viz import meshcat

    def refuse(*args, **kwargs):
        raise ViewerError("no server here")

    monkeypatch.setattr(meshcat, "MeshcatServer", refuse)
    with pytest.warns(RuntimeWarning, match="no server here"):
        tuner = Tuner("paper", duration=0.5)
    assert tuner.view.url is None and "MeshCat.Viewer" in tuner._meshcat.value
