"""Meshcat view without a browser: the recorded scene, the HTML export, the inline view, errors."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
import umsgpack

import pidrobust
import pidrobust.studies.paper.cases
from pidrobust.control.laws import make_controller
from pidrobust.exceptions import DimensionError, ParameterError, ViewerError
from pidrobust.sim.simulate import Scenario, simulate
from pidrobust.viz import meshcat as mv
from pidrobust.viz._window import LiveWindow, RecordingWindow


@pytest.fixture(scope="module")
def paper_result(paper_robot):
    return simulate(
        Scenario(
            paper_robot,
            make_controller("robust-pid"),
            pidrobust.studies.paper.cases.trajectory(),
            duration=4.0,
            dt=1e-4,
            log_every=100,
        )
    )


def _commands(view) -> list[dict]:
    return [umsgpack.unpackb(c) for c in view._window.commands()]


def _animation(view) -> list[dict]:
    (anim,) = [c for c in _commands(view) if c["type"] == "set_animation"]
    return anim["animations"]


def test_export_is_self_contained(paper_robot, paper_result, tmp_path):
    """The exported page inlines the viewer and references no external script, style or URL."""
    path = mv.MeshcatView(paper_robot).animate(paper_result).save_html(tmp_path / "paper.html")
    page = path.read_text()
    assert "MeshCat.Viewer" in page and "handle_command_bytearray" in page
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", page)
    assert not re.search(r"https?://[^\s\"']*\.(js|css)", page)
    assert [p.name for p in tmp_path.iterdir()] == ["paper.html"]  # atomic: no temporary file left


def test_animation_lasts_duration_over_speed(paper_robot, paper_result):
    """At speed s the last keyframe is at (t_end - t_0) / s seconds of animation time."""
    for speed in (1.0, 0.5, 4.0):
        view = mv.MeshcatView(paper_robot).animate(paper_result, speed=speed)
        clips = _animation(view)
        last = max(key["time"] for c in clips for track in c["clip"]["tracks"] for key in track["keys"])
        fps = clips[0]["clip"]["fps"]
        expected = (paper_result.t[-1] - paper_result.t[0]) / speed
        assert last / fps == pytest.approx(expected)
        assert view.duration == pytest.approx(expected)


def test_animation_moves_arm_ghost_and_markers(paper_robot, paper_result):
    """The animation has one clip per moving visual of the arm and of the ghost (the base, which stays put,
    none: it keeps its placed pose), and one per path marker."""
    view = mv.MeshcatView(paper_robot).animate(paper_result)
    paths = {c["path"] for c in _animation(view)}
    moving = {name.rsplit("/", 1)[1] for name in view.node_names} - {"base_link_0"}
    for root in ("robot", "reference"):
        assert {p.rsplit("/", 1)[1] for p in paths if f"/{root}/visuals/" in p} == moving
    assert {"/meshcat/paths/actual/marker", "/meshcat/paths/reference/marker"} <= paths


def test_animation_keyframes_follow_result(paper_robot, paper_result):
    """The arm's tip marker keyframes are the tip positions of the simulated q (forward kinematics)."""
    view = mv.MeshcatView(paper_robot).animate(paper_result)
    (clip,) = [c["clip"] for c in _animation(view) if c["path"] == "/meshcat/paths/actual/marker"]
    keys = clip["tracks"][0]["keys"]
    k = len(keys) // 2
    i = int(np.argmin(np.abs(paper_result.t - keys[k]["time"] / clip["fps"])))
    expected = paper_robot.frame_position(paper_result.q[i], "tool")
    np.testing.assert_allclose(keys[k]["value"], expected, atol=1e-9)


def test_ghost_and_paths_can_be_left_out(paper_robot, paper_result):
    """ghost=False, paths=False animate the arm alone."""
    view = mv.MeshcatView(paper_robot).animate(paper_result, ghost=False, paths=False)
    assert all("/robot/" in c["path"] for c in _animation(view))


def test_ur5_meshes_sent_as_triangles(ur5):
    """UR5's meshes reach the viewer as triangle buffers, not as .dae / .stl files."""
    view = mv.show(ur5, np.array([0.0, -1.0, 1.2, -1.0, -1.57, 0.0]))
    objects = [c for c in _commands(view) if c["type"] == "set_object" and "/robot/visuals/" in c["path"]]
    assert len(objects) == len(view.node_names) == 7
    for c in objects:
        (geometry,) = c["object"]["geometries"]
        assert geometry["type"] == "BufferGeometry" and "resources" not in geometry
        assert geometry["data"]["attributes"]["position"]["array"]  # the vertices themselves


def test_show_places_visuals_by_forward_kinematics(paper_robot):
    """show(q) puts link2's cylinder where Pinocchio's placement of it is."""
    q = np.array([0.4, -0.9])
    view = mv.show(paper_robot, q)
    (cmd,) = [c for c in _commands(view) if c["type"] == "set_transform" and c["path"].endswith("/link2_0")]
    T = np.array(cmd["matrix"]).reshape(4, 4).T  # meshcat sends column-major
    expected = view._kin.placements(q)[view._geom.getGeometryId("link2_0")]
    np.testing.assert_allclose(T, expected, atol=1e-6)


def test_camera_set_before_the_model(paper_robot):
    """The camera commands precede every robot object, so the viewer frames the arm from the start."""
    kinds = [(c["type"], c["path"]) for c in _commands(mv.show(paper_robot))]
    camera = kinds.index(("set_property", "/Cameras/default/rotated/<object>"))
    first_object = next(i for i, (t, p) in enumerate(kinds) if t == "set_object")
    assert camera < first_object


def test_inline_view_is_an_iframe(paper_robot):
    """A recorded view renders inline as an iframe holding the whole page (srcdoc)."""
    html = mv.show(paper_robot)._repr_html_()
    assert html.count("<iframe") == 1 and "srcdoc=" in html and "MeshCat.Viewer" in html


def test_live_inline_view_points_at_the_loopback_server(paper_robot):
    """A live view renders inline as an iframe of its 127.0.0.1 URL."""
    with mv.MeshcatView(paper_robot, live=True, port=0) as view:
        view.show()
        assert view.url.startswith("http://127.0.0.1:")
        assert f'src="{view.url}"' in view._repr_html_()
    assert not view.server.alive


def test_wrong_shapes_are_refused(paper_robot, ur5, paper_result):
    """A q or a result that does not fit the robot raises DimensionError naming the sizes."""
    with pytest.raises(DimensionError, match=r"nq = 2"):
        mv.show(paper_robot, [0.1, 0.2, 0.3])
    with pytest.raises(DimensionError, match=r"does not fit robot 'ur5'"):
        mv.MeshcatView(ur5).animate(paper_result)


@pytest.mark.parametrize("kwargs", [{"speed": 0}, {"speed": float("nan")}, {"fps": -1}, {"repetitions": 0}])
def test_bad_animation_settings_are_refused(paper_robot, paper_result, kwargs):
    """Non-positive speed / fps or repetitions raise ParameterError."""
    with pytest.raises(ParameterError):
        mv.MeshcatView(paper_robot).animate(paper_result, **kwargs)


def test_recorded_window_never_waits_for_a_browser():
    """get_image / wait raise at once instead of blocking as meshcat's do without a browser."""
    window = RecordingWindow()
    for call in (window.get_image, window.wait):
        start = time.monotonic()
        with pytest.raises(ViewerError):
            call()
        assert time.monotonic() - start < 1.0


def test_live_window_times_out_when_no_server_answers():
    """Commands to a server that is gone fail with ViewerError after the timeout, not forever."""
    import meshcat.commands
    import meshcat.path

    window = LiveWindow("tcp://127.0.0.1:9", "http://127.0.0.1:9/static/", timeout=0.3)
    start = time.monotonic()
    with pytest.raises(ViewerError, match="did not answer"):
        window.send(meshcat.commands.Delete(meshcat.path.Path(("meshcat",))))
    assert time.monotonic() - start < 3.0
    window.close()


def test_export_html_function_writes_result_or_configuration(paper_robot, paper_result, tmp_path):
    """export_html writes an animation for a result and a still scene for q; not both."""
    a = mv.export_html(tmp_path / "a.html", paper_robot, result=paper_result, speed=2.0)
    b = mv.export_html(tmp_path / "b.html", "paper", q=[0.3, 0.3])
    assert a.stat().st_size > 100_000 and b.stat().st_size > 100_000
    with pytest.raises(ParameterError):
        mv.export_html(tmp_path / "c.html", paper_robot, result=paper_result, q=[0.0, 0.0])


def test_case_option_runs_a_paper_case(tmp_path, capsys):
    """`pidrobust view --case ... --html` simulates the paper arm and exports its animation."""
    from pidrobust.cli.main import main

    out = tmp_path / "case.html"
    assert main(["view", "--case", "case1", "--duration", "0.5", "--html", str(out)]) == 0
    assert out.stat().st_size > 100_000 and "wrote" in capsys.readouterr().out


def test_view_result_file_infers_the_robot(paper_result, tmp_path):
    """`pidrobust view --result FILE --html` loads the robot the result names and exports it."""
    from pidrobust.cli.main import main

    saved = paper_result.save(tmp_path / "run.npz")
    assert main(["view", "--result", str(saved), "--speed", "2", "--html", str(tmp_path / "run.html")]) == 0
    assert main(["view", "--robot", "ur5", "--result", str(saved), "--html", str(tmp_path / "x.html")]) == 2


def test_open_needs_a_live_view(paper_robot):
    """open() on a recorded view says to use live=True or save_html instead of failing obscurely."""
    with pytest.raises(ViewerError, match="live=True"):
        mv.show(paper_robot).open()


def test_recording_follows_meshcat_server_semantics():
    """The recorded tree replaces objects, appends properties and deletes subtrees as meshcat's server does."""
    import meshcat
    import meshcat.geometry as g

    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    vis["a/b"].set_object(g.Box([1, 1, 1]))
    vis["a/b"].set_property("visible", False)
    vis["a/b"].set_object(g.Sphere(1.0))  # replaces the object and clears its properties
    vis["a/c"].set_object(g.Box([1, 2, 3]))
    vis["a/c"].delete()
    kinds = [(c["type"], c["path"]) for c in map(umsgpack.unpackb, window.commands())]
    assert kinds == [("set_object", "/meshcat/a/b")]
    assert umsgpack.unpackb(window.commands()[0])["object"]["geometries"][0]["type"] == "SphereGeometry"
