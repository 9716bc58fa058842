"""Matplotlib figures of results (object-oriented API: no pyplot state, no GUI backend needed).

Every function returns a ``matplotlib.figure.Figure``; in a notebook it displays inline, and
``fig.savefig(path)`` writes it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence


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
        ax.set_title(f"{title}: {result.joint_names[j]}")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def tracking_error(results: Mapping[str, object], joint: int, title: str, log: bool = False):
    """e_j(t) = q_ref - q [rad] of several labelled results on one axis (the paper's Figs. 3-10).

    Args:
        results: label -> Result; joint: joint index; title: axis title; log: plot |e| on a log scale.
    """
    fig, axes = _figure()
    ax = axes[0, 0]
    for label, result in results.items():
        e = result.error[:, joint]
        if log:
            ax.semilogy(result.t, abs(e) + 1e-16, label=label)
        else:
            ax.plot(result.t, e, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{'|e' if log else 'e'}{joint + 1}{'|' if log else ''} [rad]")
    ax.set_title(title)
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
    axes[0, 0].set_title(title)
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", ncol=2)
    return fig
