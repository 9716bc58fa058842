"""The Meshcat view in a real headless Chromium: the HTML export offline, and the live server page.

Pictures at two animation times are taken by driving the viewer's own animation controls (what
the "Animations" panel's play / pause / time scrubber call): ``animator.play(); pause();
seek(t)``. "The arm is drawn" compares with a picture of the same page with the robot's scene
node hidden (background, grid and axes only).
"""

from __future__ import annotations

import io
import os

import numpy as np
import pytest

import pidrobust
import pidrobust.studies.paper.cases
from pidrobust.control.laws import make_controller
from pidrobust.sim.simulate import Scenario, simulate
from pidrobust.viz import meshcat as mv

CHROMIUM = "/usr/bin/chromium"
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SIZE = {"width": 640, "height": 480}
TIMES = (0.5, 3.5)  # [s] of animation time
MIN_ARM_FRACTION = 0.01  # the arm covers at least 1 % of the picture
MIN_CHANGE_FRACTION = 0.005  # and moves enough to change at least 0.5 % of it

pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM), reason=f"{CHROMIUM} not installed (apt-get install chromium)"
)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (pip install playwright)")
    with sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")),
            executable_path=CHROMIUM,
            headless=True,
            args=FLAGS,
            viewport=SIZE,
        )
        yield context
        context.close()


@pytest.fixture(scope="module")
def paper_result(paper_robot):
    scenario = Scenario(
        paper_robot,
        make_controller("robust-pid"),
        pidrobust.studies.paper.cases.trajectory(),
        duration=4.0,
        dt=1e-4,
        log_every=100,
    )
    return simulate(scenario)


def _open(browser, url: str, n_visuals: int):
    """A page at url once the scene holds the robot's n_visuals meshes and the animation."""
    page = browser.new_page()
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(url)
    page.wait_for_function(
        """n => {
            if (typeof viewer === "undefined" || !(viewer.animator.duration > 0)) return false;
            const visuals = viewer.scene_tree.find(["meshcat", "robot", "visuals"]).children;
            const meshes = Object.values(visuals).filter(c => c.children["<object>"] && c.children["<object>"].object.isMesh);
            return meshes.length === n;
        }""",
        arg=n_visuals,
        timeout=30_000,
    )
    return page, requests


def _picture(page, t: float | None = None, hide_robot: bool = False) -> np.ndarray:
    from PIL import Image

    page.evaluate(
        """([t, hide]) => {
            const a = viewer.animator;
            if (t !== null) { a.play(); a.pause(); a.seek(t); }
            viewer.scene_tree.find(["meshcat"]).object.visible = !hide;
            viewer.set_dirty();
        }""",
        [t, hide_robot],
    )
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)


def _differing(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels whose colour differs by more than 30 / 255 in some channel."""
    return float((np.abs(a - b).max(axis=2) > 30).mean())


def _check_two_times(page) -> dict:
    shots = [_picture(page, t) for t in TIMES]
    background = _picture(page, TIMES[0], hide_robot=True)
    numbers = {
        "arm_at_t1": _differing(shots[0], background),
        "arm_at_t2": _differing(shots[1], background),
        "t1_vs_t2": _differing(shots[0], shots[1]),
    }
    print(numbers)
    assert numbers["arm_at_t1"] > MIN_ARM_FRACTION and numbers["arm_at_t2"] > MIN_ARM_FRACTION, numbers
    assert numbers["t1_vs_t2"] > MIN_CHANGE_FRACTION, numbers
    return numbers


def test_exported_html_draws_the_moving_arm_offline(browser, paper_robot, paper_result, tmp_path):
    """The HTML export, opened from disk, draws the arm, differently at two animation times, fetching nothing."""
    view = mv.MeshcatView(paper_robot).animate(paper_result, play=False)
    path = view.save_html(tmp_path / "paper.html")
    page, requests = _open(browser, path.as_uri(), len(view.node_names))
    try:
        assert page.evaluate("viewer.animator.duration") == pytest.approx(view.duration, rel=1e-6)
        _check_two_times(page)
        assert requests == [path.as_uri()]  # no network, no other file
    finally:
        page.close()


def test_live_page_draws_the_moving_arm(browser, paper_robot, paper_result):
    """The live server's page receives the scene over its websocket and draws the arm moving."""
    with mv.MeshcatView(paper_robot, live=True, port=0) as view:
        view.animate(paper_result, play=False)  # set before any browser connects
        page, requests = _open(browser, view.url, len(view.node_names))
        try:
            _check_two_times(page)
            assert all(r.startswith("http://127.0.0.1:") for r in requests), requests
        finally:
            page.close()


def test_live_page_matches_the_export(browser, paper_robot, paper_result, tmp_path):
    """The live page and the HTML export show the same picture at the same animation time."""
    with mv.MeshcatView(paper_robot, live=True, port=0) as view:
        view.animate(paper_result, play=False)
        export = view.save_html(tmp_path / "same.html")
        live_page, _ = _open(browser, view.url, len(view.node_names))
        file_page, _ = _open(browser, export.as_uri(), len(view.node_names))
        try:
            assert _differing(_picture(live_page, 2.0), _picture(file_page, 2.0)) < 0.002
        finally:
            live_page.close()
            file_page.close()
