"""``report.html`` of an identification, with its PNGs: measured vs predicted torque per joint on the
fitted and the validation data, each joint's friction curve over the binned friction torque the rest
of the model leaves, the condition number, the active constraints and the standard errors."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from pidrobust.identify.result import Identification

__all__ = ["write_report"]


def _torque_figure(ident: Identification, role: str, path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = ident.samples.get(role) or []
    if not samples:
        return False
    s = samples[0]
    pred = ident.fitted.predict(ident.robot, s)
    nv = pred.shape[1]
    fig, axes = plt.subplots(nv, 1, figsize=(9, 1.6 * nv), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(s.t, s.tau_raw[:, j], lw=0.6, color="0.6", label="measured")
        ax.plot(s.t, pred[:, j], lw=0.9, color="C0", label="identified model")
        ax.set_ylabel(f"{ident.fitted.layout.joints[j]}\n[N m]", fontsize=7)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"joint torque, {role} data")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def _friction_figure(ident: Identification, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f, robot = ident.fitted, ident.robot
    s = ident.samples["fit"][0]
    seen = s.tau_raw - f.predict(robot, s) + f.friction_torque(s.v)  # the friction the rest leaves
    nv = s.v.shape[1]
    cols = min(nv, 4)
    rows = int(np.ceil(nv / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    for j in range(nv):
        ax = axes[j // cols, j % cols]
        v = s.v[:, j]
        edges = np.linspace(v.min(), v.max(), 41)
        idx = np.clip(np.digitize(v, edges) - 1, 0, 39)
        centre = 0.5 * (edges[1:] + edges[:-1])
        mean = np.array([seen[idx == k, j].mean() if np.any(idx == k) else np.nan for k in range(40)])
        ax.plot(centre, mean, ".", color="0.4", ms=4, label="binned data")
        grid = np.linspace(v.min(), v.max(), 400)
        curve = f.friction_torque(np.tile(grid[:, None], (1, nv)))[:, j] + f.offset[j]
        ax.plot(grid, curve, color="C3", lw=1.2, label=f.settings.friction)
        ax.set_title(f.layout.joints[j], fontsize=8)
        ax.set_xlabel("v [rad/s]", fontsize=7)
        ax.set_ylabel("friction [N m]", fontsize=7)
    for k in range(nv, rows * cols):
        axes[k // cols, k % cols].axis("off")
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _rows(header, rows) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _g(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.4g}"


def _refinement_section(ident: Identification) -> list[str]:
    """The closed-loop refinement's iterations and output errors per joint (nothing without one)."""
    r = ident.refinement
    if r is None:
        return []
    rows = [
        (
            joint,
            _g(r.torque_error_before[j]),
            _g(r.torque_error_after[j]),
            _g(r.position_error_before[j]),
            _g(r.position_error_after[j]),
        )
        for j, joint in enumerate(ident.fitted.layout.joints)
    ]
    return [
        "<h2>Closed-loop refinement (output error, DIDIM)</h2>",
        f"<p>{r.iterations} iteration(s) kept; total torque output error per simulated model "
        f"{html.escape(', '.join(f'{e:.4g}' for e in r.torque_error))} N m (the least-squares fit's first); "
        f"{html.escape(r.stopped)}.</p>",
        _rows(("joint", "torque error before [N m]", "after", "q error before [rad]", "after"), rows),
    ]


def write_report(ident: Identification, folder: str | Path) -> Path:
    """Write ``report.html`` and its PNGs into ``folder`` (which exists); returns the HTML's path."""
    folder = Path(folder)
    f = ident.fitted
    figures = [
        name
        for role, name in (("fit", "torque_fit.png"), ("validation", "torque_validation.png"))
        if _torque_figure(ident, role, folder / name)
    ]
    _friction_figure(ident, folder / "friction.png")
    figures.append("friction.png")
    joints = f.layout.joints
    res_rows = []
    for role, res in ident.residuals.items():
        for j, name in enumerate(joints):
            res_rows.append((role, name, _g(res["rms"][j]), f"{res['relative'][j]:.1%}", _g(res["rms_moving"][j])))
    names = [n for n in ident.parameters]
    params, ses = ident.parameters, ident.standard_errors
    par_rows = [(n, _g(params[n]), _g(ses.get(n))) for n in names]
    parts = [
        "<!doctype html><meta charset='utf-8'><title>pidrobust identify</title>",
        "<style>body{font-family:sans-serif;max-width:70em;margin:auto}td,th{padding:2px 8px;"
        "border-bottom:1px solid #ddd;font-size:90%}</style>",
        f"<h1>Identification of {html.escape(ident.robot.name)}</h1>",
        f"<p>friction: {f.settings.friction}; armature fitted: {f.settings.armature}; "
        f"{'physically consistent' if f.settings.constrained else 'plain least squares'} "
        f"(regularisation {f.settings.regularization:g} towards the URDF inertias), "
        f"{'each joint weighted by 1 / its' if f.settings.weighted else 'unweighted; per joint the'} equation-error std "
        f"{', '.join(_g(x) for x in f.joint_sigma)} N m; dead band {f.settings.dead_band:g} "
        f"rad/s ({', '.join(str(int(x)) for x in f.excluded)} rows left out per joint); condition number of the "
        f"scaled base regressor {f.condition_number:.4g}; residual std {f.sigma:.4g} N m.</p>",
        f"<p>active constraints: {html.escape(', '.join(f.active) or 'none')}</p>",
        "<h2>Residuals [N m]</h2>",
        _rows(("data", "joint", "RMS", "relative", "RMS outside the dead band"), res_rows),
        *[f"<p><img src='{name}' style='max-width:100%'></p>" for name in figures],
        *_refinement_section(ident),
        "<h2>Parameters and standard errors</h2>",
        "<p>Standard errors from the residual variance and the information matrix (white residuals assumed:"
        " filtered data make them optimistic). '-': not identifiable alone (see the base parameters).</p>",
        _rows(("parameter", "value", "standard error"), par_rows),
        "<h2>Data</h2>",
        _rows(("file", "SHA-256", "role"), ident.sources),
    ]
    path = folder / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
