"""Matplotlib figures of results (object-oriented API: no pyplot state, no GUI backend needed).

Every function returns a ``matplotlib.figure.Figure``; in a notebook it displays inline, and
``fig.savefig(path, dpi=PRINT_DPI)`` writes it at print resolution.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from pidrobust._processes import die_with_parent

__all__ = ["PRINT_DPI", "error_and_torque", "log_floor", "reference", "save_figures", "tracking_error"]

#: Resolution of saved figures [dots per inch]: a 7-inch-wide figure is 1050 px, enough for print.
PRINT_DPI = 150


def _figure(rows: int = 1, cols: int = 1, size=(7.0, 3.2)):
    try:
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("pidrobust's plots need matplotlib: pip install matplotlib") from None
    fig = Figure(figsize=(size[0], size[1] * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def reference(result, joints: Sequence[int] | None = None, title: str = "Desired trajectory"):
    """q_ref(t) [rad] per joint, one panel each (the paper's Figs. 1-2)."""
    joints = range(result.nv) if joints is None else joints
    fig, axes = _figure(len(joints), 1)
    for ax, j in zip(axes[:, 0], joints, strict=True):
        ax.plot(result.t, result.q_ref[:, j], color="black")
        ax.set_ylabel(f"q{j + 1}_d [rad]")
        _title(ax, f"{title}: {result.joint_names[j]}")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    return fig


#: Line styles of overlaid results, widest first: a curve drawn on top of an identical one stays visible.
_STYLES = (("-", 2.4), ("--", 1.8), (":", 1.8), ("-.", 1.4), ((0, (5, 1, 1, 1)), 1.2), ((0, (1, 2)), 1.0))
#: Characters per title line of a default-width figure (longer titles wrap instead of being cut off).
_TITLE_WIDTH = 75


def _title(ax, title: str, width: int = _TITLE_WIDTH) -> None:
    import textwrap

    ax.set_title(textwrap.fill(title, width), fontsize="medium")


def log_floor(values) -> float | None:
    """Bottom of a log axis that starts where the data does [same unit as ``values``]: the power of
    ten below the 1st percentile of the positive values (an exact zero such as e(0) = 0, or round-off
    residues just after it, would otherwise stretch the axis to 1e-16). None without positive values."""
    import numpy as np

    v = np.abs(np.asarray(values, dtype=float)).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    if not v.size:
        return None
    return float(10.0 ** np.floor(np.log10(np.percentile(v, 1.0))))


def tracking_error(results: Mapping[str, object], joint: int, title: str, log: bool = False):
    """e_j(t) = q_ref - q [rad] of several labelled results on one axis (the paper's Figs. 3-10).

    Overlaid curves differ in line style and width (the first widest), so that identical results
    stay distinguishable; long titles wrap. With ``log`` the axis shows |e| from where the data
    starts (`log_floor`), not from the zero at t = 0.

    Args:
        results: label -> Result; joint: joint index; title: axis title; log: plot |e| on a log scale.
    """
    import numpy as np

    fig, axes = _figure(size=(7.0, 3.6))
    ax = axes[0, 0]
    positive = []
    for n, (label, result) in enumerate(results.items()):
        e = result.error[:, joint]
        style, width = _STYLES[n % len(_STYLES)]
        if log:
            magnitude = np.abs(e)
            positive.append(magnitude[magnitude > 0])
            ax.semilogy(result.t, np.where(magnitude > 0, magnitude, np.nan), ls=style, lw=width, label=label)
        else:
            ax.plot(result.t, e, ls=style, lw=width, label=label)
    if log and positive:
        floor = log_floor(np.concatenate(positive))
        if floor is not None:
            ax.set_ylim(bottom=floor)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{'|e' if log else 'e'}{joint + 1}{'|' if log else ''} [rad]")
    _title(ax, title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig


def error_and_torque(result, title: str = ""):
    """Tracking error and joint torque of one result, all joints (two panels)."""
    fig, axes = _figure(2, 1)
    for j, name in enumerate(result.joint_names):
        axes[0, 0].plot(result.t, result.error[:, j], label=name)
        axes[1, 0].plot(result.t, result.tau[:, j], label=name)
    axes[0, 0].set_ylabel("e [rad]")
    axes[1, 0].set_ylabel("tau [N m]")
    axes[1, 0].set_xlabel("t [s]")
    _title(axes[0, 0], title)
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", ncol=2)
    return fig


#: In a forked worker of `save_figures` (set by `_start_worker` in that process only): the figures
#: it draws, their folder and dpi. The calling process never sets it.
_WORKER: tuple[Mapping[str, object], Path, int] | None = None


def _start_worker(parent: int, figures, folder: Path, dpi: int) -> None:
    """A forked worker's start: die with ``parent``; keep what the fork handed over (nothing pickled)."""
    global _WORKER
    die_with_parent(parent)
    _WORKER = (figures, folder, dpi)


def _save_one(name: str) -> None:
    figures, folder, dpi = _WORKER
    figures[name].savefig(folder / name, dpi=dpi)


def save_figures(figures: Mapping[str, object], folder, dpi: int = PRINT_DPI, jobs: int | None = None) -> None:
    """Write each figure to ``folder / name`` (the format from the name's suffix) at ``dpi``.

    Rendering is most of a report's time (about 0.15 s per figure at 150 dpi), so with ``jobs`` > 1
    (default: one per core, at most 4) and where processes can be forked, the figures are drawn in
    forked worker processes, which inherit them (nothing is pickled); otherwise one by one here.
    """
    folder = Path(folder)
    names = list(figures)
    jobs = min(os.cpu_count() or 1, 4) if jobs is None else int(jobs)
    jobs = min(jobs, len(names) // 2)
    if jobs <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        for name in names:
            figures[name].savefig(folder / name, dpi=dpi)
        return
    # a forked worker inherits its initializer's arguments (nothing is pickled)
    pool = multiprocessing.get_context("fork").Pool(
        jobs, initializer=_start_worker, initargs=(os.getpid(), figures, folder, dpi)
    )
    try:
        pool.map(_save_one, names, chunksize=1)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
