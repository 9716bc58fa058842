"""Matplotlib figures for print: titles that fit, log axes from the data, distinguishable overlays."""

import struct

import numpy as np
import pytest

from pidrobust import Scenario, load_robot, make_controller, simulate
from pidrobust.studies import paper
from pidrobust.viz import plots


@pytest.fixture(scope="module")
def run():
    robot = load_robot("paper")
    return simulate(Scenario(robot, make_controller("robust-pid"), paper.trajectory(), duration=0.3, log_every=10))


def _png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    return struct.unpack(">II", head[16:24])


def test_saved_figures_are_print_resolution(run, tmp_path):
    """At PRINT_DPI (>= 150) a default figure is >= 1050 px wide."""
    fig = plots.tracking_error({"a": run}, 0, "title")
    fig.savefig(tmp_path / "f.png", dpi=plots.PRINT_DPI)
    width, height = _png_size(tmp_path / "f.png")
    assert plots.PRINT_DPI >= 150 and width >= 1050 and height >= 500


def test_long_titles_wrap_inside_the_figure(run):
    """A title longer than the axis is wrapped onto several lines and drawn inside the figure."""
    title = "Case 3: dynamic (Dahl) friction, m2 + 10 %, pseudo-random torque: |e1|, all controllers, and more"
    fig = plots.tracking_error({"a": run}, 0, title, log=True)
    fig.canvas.draw()
    text = fig.axes[0].title
    assert "\n" in text.get_text()
    box = text.get_window_extent()
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width


def test_log_axis_starts_where_the_data_does(run):
    """The log axis of |e| starts at the power of ten below the data's 1st percentile, not at 1e-16 (e(0) = 0)."""
    fig = plots.tracking_error({"a": run}, 0, "t", log=True)
    bottom = fig.axes[0].get_ylim()[0]
    e = np.abs(run.error[:, 0])
    assert run.error[0, 0] == 0.0
    assert bottom == plots.log_floor(e[e > 0]) and bottom > 1e-12
    assert plots.log_floor([0.0, 0.0]) is None


def test_overlaid_identical_results_stay_distinguishable(run):
    """Two identical curves get different line styles, the first one wider, so both remain visible."""
    fig = plots.tracking_error({"a": run, "b": run}, 1, "t")
    first, second = fig.axes[0].get_lines()[:2]
    assert first.get_linestyle() != second.get_linestyle()
    assert first.get_linewidth() > second.get_linewidth()


def test_figures_saved_by_worker_processes_equal_those_saved_here(run, tmp_path):
    """save_figures in forked workers writes exactly the bytes of one-by-one saving, and every file."""
    figures = {
        f"e{j}_{k}.png": plots.tracking_error({"a": run}, j, f"joint {j}, copy {k}") for j in range(2) for k in range(3)
    }
    (tmp_path / "one").mkdir()
    (tmp_path / "many").mkdir()
    plots.save_figures(figures, tmp_path / "one", dpi=60, jobs=1)
    plots.save_figures(figures, tmp_path / "many", dpi=60, jobs=2)
    for name in figures:
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "many" / name).read_bytes()
    assert plots._WORKER is None  # set in the workers only: this process keeps no state of the call


def test_figure_workers_end_quietly_under_a_command_signal_handler(run, tmp_path, capfd):
    """Forked figure workers do not inherit a command's SIGTERM handler: no traceback at the end."""
    import signal

    def loud(signum, frame):
        raise RuntimeError("the command's handler ran in a worker")

    previous = signal.signal(signal.SIGTERM, loud)
    try:
        figures = {f"e{k}.png": plots.tracking_error({"a": run}, 0, f"copy {k}") for k in range(4)}
        plots.save_figures(figures, tmp_path, dpi=50, jobs=2)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(figures)
    assert "Traceback" not in capfd.readouterr().err
