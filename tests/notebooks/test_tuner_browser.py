"""notebooks/05_interactive_tuning.ipynb in a real JupyterLab, driven by a headless Chromium.

JupyterLab runs on 127.0.0.1 (a token, a free port, its settings in a temporary folder); Playwright
opens the notebook, runs every cell, types a new gamma into the paper tuner's slider and checks
that the figure and the metrics table are redrawn from the new run.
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

from pidrobust._processes import die_with_parent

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
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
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
            gamma = tuner.locator(".widget-slider").filter(has=page.locator("label", has_text=re.compile(r"^gamma$")))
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
        finally:
            browser.close()
