"""The tuner in a real browser (headless Chromium driven by Playwright): notebook 05 in JupyterLab, and
the ``pidrobust tune`` app (Voila).

JupyterLab runs on 127.0.0.1 (a token, a free port, its settings in a temporary folder); Playwright
opens the notebook, runs every cell, types a new gamma into the paper tuner's slider and checks
that the figure and the metrics table are redrawn from the new run and that every slider label is
whole at 1400 px and 800 px. ``pidrobust tune`` runs as a user starts it (``--no-browser``, its
printed URL opened): a move of gamma redraws the figure, the table and the 3D view; on UR5 the bytes
the page receives per update (every websocket frame: the kernel's and the Meshcat viewer's) are
counted and the camera set before a move is the camera after; SIGTERM ends the command with 143 and
none of its processes (Voila, the kernel, the kernel's Meshcat server) is left.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from pidrobust._processes import alive, descendants, die_with_parent, stop_tree

CHROMIUM = "/usr/bin/chromium"
NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "05_interactive_tuning.ipynb"
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--disable-background-networking",
]

pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM), reason=f"{CHROMIUM} not installed (apt-get install chromium)"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def lab(tmp_path):
    """(base URL, token) of a JupyterLab serving a copy of the notebook; stopped afterwards."""
    pytest.importorskip("jupyterlab", reason="JupyterLab not installed (pip install jupyterlab)")
    pytest.importorskip("ipywidgets", reason="ipywidgets not installed (pip install ipywidgets)")
    root = tmp_path / "root"
    root.mkdir()
    shutil.copy(NOTEBOOK, root / NOTEBOOK.name)
    token, port = secrets.token_hex(16), _free_port()
    env = dict(os.environ)
    env.update(
        PIDROBUST_NB_DURATION="3",
        JUPYTER_CONFIG_DIR=str(tmp_path / "config"),
        JUPYTER_RUNTIME_DIR=str(tmp_path / "runtime"),
        JUPYTERLAB_SETTINGS_DIR=str(tmp_path / "settings"),
        JUPYTERLAB_WORKSPACES_DIR=str(tmp_path / "workspaces"),
        MPLBACKEND="Agg",
    )
    log = open(tmp_path / "lab.log", "w")  # noqa: SIM115 - closed below
    cmd = [
        sys.executable,
        "-m",
        "jupyterlab",
        "--no-browser",
        "--allow-root",
        "--ServerApp.ip=127.0.0.1",
        f"--ServerApp.port={port}",
        "--ServerApp.port_retries=0",
        f"--ServerApp.token={token}",
        f"--ServerApp.root_dir={root}",
        "--LabApp.news_url=",
        "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
    ]
    proc = subprocess.Popen(
        cmd, env=env, stdout=log, stderr=subprocess.STDOUT, preexec_fn=lambda: die_with_parent(os.getppid())
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2).read()
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    log.flush()
                    pytest.fail(f"JupyterLab did not start: {(tmp_path / 'lab.log').read_text()[-2000:]}")
                time.sleep(0.5)
        yield base, token
    finally:
        stop_tree(proc, timeout=30)  # SIGTERM, SIGKILL after 30 s; its kernels too
        log.close()


def test_moving_a_slider_redraws_plot_and_metrics(lab, tmp_path):
    """Run the notebook in JupyterLab, type gamma = 0.05 into the paper tuner: figure and metrics change."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (pip install playwright)")
    base, token = lab
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.set_default_timeout(180_000)
            page.goto(f"{base}/lab/tree/{NOTEBOOK.name}?token={token}")
            page.wait_for_selector(".jp-Notebook .jp-Cell")
            # the kernel connects a moment after the page shows its status as idle: run all cells
            # until one of them starts (at most five tries)
            started = "() => [...document.querySelectorAll('.jp-CodeCell .jp-InputPrompt')].some(x => /\\[(\\*|\\d+)\\]/.test(x.textContent))"
            for _ in range(5):
                page.keyboard.press("Escape")  # a menu left open by the previous try
                page.wait_for_selector('.jp-Notebook-ExecutionIndicator[data-status="idle"]')
                page.wait_for_timeout(2000)
                page.locator(".lm-MenuBar-item", has_text=re.compile(r"^Run$")).click(timeout=30_000)
                page.locator(".lm-Menu-item", has_text=re.compile(r"^Run All Cells")).first.click(timeout=30_000)
                try:
                    page.wait_for_function(started, timeout=20_000)
                    break
                except sync_api.TimeoutError:
                    continue
            # every cell ran: the prompts are numbered and the tuners' images and tables are drawn
            page.wait_for_function(
                "() => { const p = [...document.querySelectorAll('.jp-Cell.jp-CodeCell .jp-InputPrompt')];"
                " return p.length > 0 && p.every(x => /\\[\\d+\\]/.test(x.textContent)); }"
            )
            assert "Traceback" not in page.locator(".jp-Notebook").text_content()
            page.wait_for_selector("img.widget-image")
            tuner = page.locator(".jp-OutputArea-output").filter(has=page.locator(".pidrobust-metrics")).first
            image = tuner.locator("img.widget-image").first
            before_src, before_table = image.get_attribute("src"), tuner.locator(".pidrobust-metrics").text_content()
            assert before_src and "gamma = 0.015," in tuner.text_content()  # where the notebook left it
            _labels_whole(page, tuner)
            gamma = tuner.locator(".widget-slider").filter(has=page.locator("label", has_text=re.compile(r"^γ$")))
            tuner.scroll_into_view_if_needed()
            gamma.locator(".widget-readout").click()
            page.keyboard.press("Control+A")
            page.keyboard.type("0.05")
            page.keyboard.press("Enter")
            # the output area stays; the table inside it is replaced by the new run's
            page.wait_for_function(
                """([area, src, table]) => area.querySelector("img.widget-image").getAttribute("src") !== src
                    && area.querySelector(".pidrobust-metrics").textContent !== table
                    && /gamma = 0.05,/.test(area.textContent)""",
                arg=[tuner.element_handle(), before_src, before_table],
            )
            page.screenshot(path=str(tmp_path / "tuner.png"))
            assert tuner.locator(".pidrobust-metrics").text_content() != before_table
            assert "Traceback" not in tuner.text_content()
            page.set_viewport_size({"width": 800, "height": 1000})
            page.wait_for_timeout(500)
            _labels_whole(page, tuner)
        finally:
            browser.close()


def _labels_whole(page, root) -> None:
    """Every widget label under ``root`` shows whole: its scrollWidth <= its clientWidth (nothing cut)."""
    labels = root.locator("label.widget-label")
    assert labels.count() >= 8
    cut = labels.evaluate_all(
        "els => els.filter(e => e.offsetParent !== null && e.textContent.trim())"
        ".filter(e => e.scrollWidth > e.clientWidth || e.clientWidth === 0)"
        ".map(e => [e.textContent, e.scrollWidth, e.clientWidth])"
    )
    assert not cut, f"labels cut at {page.viewport_size['width']} px: {cut}"


# ---------------------------------------------------------------------- pidrobust tune
@pytest.fixture
def tune(tmp_path):
    """start(*options) -> (process, URL) of ``pidrobust tune --no-browser``; stopped afterwards."""
    pytest.importorskip("voila", reason="Voila not installed (pip install 'pidrobust[app]')")
    procs = []

    def start(*options: str):
        log = open(tmp_path / f"tune{len(procs)}.log", "w")  # noqa: SIM115 - the process writes it
        proc = subprocess.Popen(
            [sys.executable, "-m", "pidrobust", "tune", *options, "--no-browser"],
            cwd=tmp_path,
            env={**os.environ, "MPLBACKEND": "Agg"},
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
            preexec_fn=lambda: die_with_parent(os.getppid()),
        )
        procs.append(proc)
        line = proc.stdout.readline()  # the URL line, printed once Voila listens
        match = re.search(r"(http://127\.0\.0\.1:\d+/\?token=\S+)", line)
        if not match:
            proc.kill()
            pytest.fail(
                f"no URL printed: {line!r}; log: {(tmp_path / f'tune{len(procs) - 1}.log').read_text()[-2000:]}"
            )
        return proc, match.group(1)

    yield start
    for proc in procs:
        stop_tree(proc, timeout=30)


class Frames:
    """Every websocket frame the page receives (the kernel's and the Meshcat viewer's), with its size."""

    def __init__(self, page):
        self.frames: list[tuple[str, bytes]] = []
        page.on("websocket", self._socket)

    def _socket(self, ws) -> None:
        ws.on("framereceived", lambda payload: self.frames.append((ws.url, _bytes(payload))))

    def since(self, start: int) -> list[tuple[str, bytes]]:
        return self.frames[start:]

    def meshcat(self, start: int = 0) -> list[bytes]:
        return [p for url, p in self.since(start) if "/api/kernels/" not in url]


def _bytes(payload) -> bytes:
    return payload.encode() if isinstance(payload, str) else bytes(payload)


def _open_app(browser, url: str, meshes: int, width: int = 1400):
    """The app's page, once the tuner shows its figure, table and 3D view and the viewer holds at least
    ``meshes`` meshes (the arm's and the ghost's visuals: its whole scene)."""
    page = browser.new_page(viewport={"width": width, "height": 1100})
    page.set_default_timeout(240_000)
    frames = Frames(page)
    page.goto(url)
    page.wait_for_selector(".pidrobust-tuner img.widget-image")
    page.wait_for_selector(".pidrobust-tuner .pidrobust-metrics")
    page.wait_for_selector(".pidrobust-tuner iframe")
    viewer = _viewer(page)
    viewer.wait_for_function(
        "n => { if (typeof viewer === 'undefined') return false; let k = 0;"
        " viewer.scene.traverse(o => { if (o.isMesh) k++; }); return k >= n; }",
        arg=meshes,
    )
    _settle(page, frames)
    return page, frames, viewer


def _viewer(page):
    """The Meshcat viewer's frame (the iframe of the kernel's loopback Meshcat server)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        for frame in page.frames:
            if frame.url.endswith("/static/") and frame.url.startswith("http://127.0.0.1:"):
                return frame
        page.wait_for_timeout(200)
    pytest.fail(f"no Meshcat viewer frame among {[f.url for f in page.frames]}")


def _settle(page, frames, quiet_ms: int = 1500) -> None:
    """Wait until no websocket frame has arrived for ``quiet_ms``."""
    count = -1
    while count != len(frames.frames):
        count = len(frames.frames)
        page.wait_for_timeout(quiet_ms)


def _move_gamma(page, value: str) -> None:
    gamma = page.locator(".pidrobust-tuner .widget-slider").filter(
        has=page.locator("label", has_text=re.compile(r"^γ$"))
    )
    gamma.locator(".widget-readout").click()
    page.keyboard.press("Control+A")
    page.keyboard.type(value)
    page.keyboard.press("Enter")


def _wait_redrawn(page, frames, start: int, before_src: str, before_table: str) -> None:
    """Wait for the new run: a new figure, a new table and a new animation in the viewer."""
    page.wait_for_function(
        """([src, table]) => document.querySelector(".pidrobust-tuner img.widget-image").getAttribute("src") !== src
            && document.querySelector(".pidrobust-tuner .pidrobust-metrics").textContent !== table""",
        arg=[before_src, before_table],
    )
    deadline = time.monotonic() + 60
    while not any(b"set_animation" in p for p in frames.meshcat(start)):
        assert time.monotonic() < deadline, "the viewer got no new animation"
        page.wait_for_timeout(200)
    _settle(page, frames)


def _state(page) -> tuple[str, str]:
    return (
        page.locator(".pidrobust-tuner img.widget-image").get_attribute("src"),
        page.locator(".pidrobust-tuner .pidrobust-metrics").text_content(),
    )


def test_tune_app_moves_gamma_and_stops_on_sigterm(tune, tmp_path):
    """`pidrobust tune --robot paper --no-browser`: the printed URL shows the tuner; gamma redraws the figure, the
    table and the 3D view; labels are whole at 1400 and 800 px, figure and view side by side, then stacked;
    SIGTERM exits 143 and leaves none of Voila, the kernel, the Meshcat server."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (pip install playwright)")
    proc, url = tune("--robot", "paper", "--duration", "3")
    assert "token=" in url
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        try:
            page, frames, _ = _open_app(browser, url, meshes=12)  # 6 visuals, arm and ghost
            tree = descendants(proc.pid)
            assert len(tree) >= 3, tree  # Voila, its kernel, the kernel's Meshcat server
            _labels_whole(page, page.locator(".pidrobust-tuner"))
            image, view = page.locator(".pidrobust-tuner img.widget-image"), page.locator(".pidrobust-tuner iframe")
            assert abs(image.bounding_box()["y"] - view.bounding_box()["y"]) < 5  # side by side
            before_src, before_table = _state(page)
            start = len(frames.frames)
            _move_gamma(page, "0.05")
            _wait_redrawn(page, frames, start, before_src, before_table)
            assert "gamma = 0.05" in page.locator(".pidrobust-tuner").text_content()
            assert "Traceback" not in page.content()
            page.screenshot(path=str(tmp_path / "tune-1400.png"))
            page.set_viewport_size({"width": 800, "height": 1400})
            page.wait_for_timeout(500)
            _labels_whole(page, page.locator(".pidrobust-tuner"))
            box = image.bounding_box()
            assert view.bounding_box()["y"] >= box["y"] + box["height"] - 1  # stacked
            page.screenshot(path=str(tmp_path / "tune-800.png"))
        finally:
            browser.close()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 143
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in tree) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in tree if alive(pid)], "processes left after SIGTERM"


def test_tune_app_ur5_updates_send_under_100_kb_and_keep_the_camera(tune, tmp_path):
    """UR5 in `pidrobust tune` (10 s): after the first view, one update of gamma reaches the page in <= 100 kB of
    websocket frames (kernel and viewer together), and the camera set before the move is the camera after."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (pip install playwright)")
    proc, url = tune("--robot", "ur5", "--dt", "5e-4")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        try:
            page, frames, viewer = _open_app(browser, url, meshes=14)  # 7 visuals, arm and ghost
            first = sum(len(p) for _, p in frames.frames)
            camera = viewer.evaluate(
                "() => { viewer.camera.position.set(1.7, 0.9, 2.3); viewer.controls.update();"
                " return viewer.camera.position.toArray(); }"
            )
            sizes = []
            for value in ("0.5", "0.8"):  # relative to nothing: any new gamma is a new run
                before_src, before_table = _state(page)
                start = len(frames.frames)
                _move_gamma(page, value)
                _wait_redrawn(page, frames, start, before_src, before_table)
                sizes.append(sum(len(p) for _, p in frames.since(start)))
                after = viewer.evaluate("() => viewer.camera.position.toArray()")
                assert after == pytest.approx(camera, abs=1e-9)
            page.screenshot(path=str(tmp_path / "tune-ur5.png"))
        finally:
            browser.close()
    print(f"UR5: first view {first / 1e6:.2f} MB, then {[round(x / 1e3, 1) for x in sizes]} kB per update")
    assert first > 1_000_000  # the geometry came once, with the first view
    assert max(sizes) <= 100_000, sizes
