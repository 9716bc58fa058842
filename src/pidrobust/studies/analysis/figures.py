"""Figures of the four studies (matplotlib's object-oriented API, like `pidrobust.viz.plots`).

Every function returns a ``matplotlib.figure.Figure``: it displays inline in a notebook and
``fig.savefig(path)`` writes it; no pyplot state, no GUI backend.
"""

from __future__ import annotations

import math

import numpy as np

from pidrobust.viz.plots import _figure

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def gamma_figure(sweep, selection=None):
    """Error and torque against gamma, per joint: max |e| (top) and peak / RMS torque with the limits (bottom)."""
    fig, axes = _figure(2, 1, size=(7.0, 3.0))
    ax_e, ax_t = axes[0, 0], axes[1, 0]
    ok = [p for p in sweep.points if p.status == "ok"]
    g = np.array([p.gamma for p in ok])
    limits = sweep.torque_limit if selection is None else selection.torque_limit
    for j, name in enumerate(sweep.joint_names):
        color = _COLORS[j % len(_COLORS)]
        if ok:
            ax_e.loglog(g, [p.max_abs_error[j] for p in ok], "o-", color=color, label=f"{name} max|e|")
            ax_e.loglog(g, [p.l2[j] for p in ok], "s:", color=color, ms=3, label=f"{name} L2")
            ax_t.loglog(g, [p.peak_torque[j] for p in ok], "o-", color=color, label=f"{name} peak")
            ax_t.loglog(g, [p.rms_torque[j] for p in ok], "s:", color=color, ms=3, label=f"{name} RMS")
        if math.isfinite(limits[j]):
            ax_t.axhline(limits[j], color=color, ls="--", lw=1, label=f"{name} limit")
    bad = [p for p in sweep.points if p.status != "ok"]
    for p in bad:
        ax_e.axvline(p.gamma, color="red", alpha=0.3, lw=6)
    if selection is not None:
        ax_e.axhline(selection.target_error, color="black", ls="--", lw=1, label="target")
        extra = [p for p in selection.tried if p.status == "ok"]
        if extra:
            tg = [p.gamma for p in extra]
            ax_e.loglog(tg, [p.error(selection.metric) for p in extra], "k.", label="refinement")
            ax_t.loglog(tg, [float(np.max(p.peak_torque)) for p in extra], "k.", label="refinement (max joint)")
        if selection.found:
            for ax in (ax_e, ax_t):
                ax.axvline(selection.gamma, color="black", lw=1.5, alpha=0.6)
            ax_e.set_title(f"selected gamma = {selection.gamma:.4g}")
        else:
            ax_e.set_title("no gamma meets the target within the torque limit")
    else:
        ax_e.set_title(f"{sweep.settings.get('robot', '')} {sweep.settings.get('controller', '')}: error vs gamma")
    ax_e.set_ylabel("error [rad] / L2 [rad s^0.5]")
    ax_t.set_ylabel("torque [N m]")
    ax_t.set_xlabel("gamma")
    for ax in (ax_e, ax_t):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="x-small", ncol=3, loc="best")
    return fig


def sampling_figure(study):
    """The sampling study: largest stable period against gamma (left, gamma laws) and the bisection (right).

    Left: the lambda rule, the sampled linear loop (where its frozen continuous loop is stable)
    and the simulated bracket per gamma. Right: every simulated period of the chosen gains,
    stable or not, against the predictions.
    """
    curve, point = study.curve, study.point
    fig, axes = _figure(1, 2 if curve is not None else 1, size=(10.0 if curve is not None else 6.0, 3.8))
    if curve is not None:
        ax = axes[0, 0]
        pts = list(curve.points)
        g = np.array([p.gamma for p in pts])
        ax.loglog(
            g, [p.predicted_period_s for p in pts], "-", color="tab:blue", label="predicted: 2 / max lambda(M^-1 D)"
        )
        refined = [(p.gamma, p.refined_period_s) for p in pts if p.frozen_unstable_fraction == 0]
        if refined:
            rg, rh = zip(*refined, strict=True)
            ax.loglog(rg, rh, "--", color="tab:green", label="sampled linear loop (P, I, D)")
        lo = np.array([p.simulated_period_s for p in pts])
        hi = np.array([p.simulated_unstable_period_s for p in pts])
        top = np.where(np.isfinite(hi), hi, lo)
        mid = np.sqrt(lo * top)
        ax.errorbar(g, mid, yerr=[mid - lo, top - mid], fmt="o", color="tab:red", capsize=3, label="simulated bracket")
        for p in pts:
            if p.frozen_unstable_fraction > 0:
                ax.annotate(
                    f"frozen loop unstable\nat {p.frozen_unstable_fraction:.0%} of q",
                    (p.gamma, p.simulated_period_s),
                    fontsize="x-small",
                    textcoords="offset points",
                    xytext=(-70, 12),
                )
        ax.axvline(point.gamma, color="gray", lw=1, ls=":")
        ax.set_xlabel("gamma")
        ax.set_ylabel("largest stable control period [s]")
        ax.set_title(f"{study.robot}, {point.controller}: sampling limit vs gamma", fontsize="medium")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="x-small")
    ax = axes[0, -1]
    stable = [t.period_s * 1e3 for t in point.trials if t.stable]
    unstable = [t.period_s * 1e3 for t in point.trials if not t.stable]
    ax.plot(stable, [1] * len(stable), "o", color="tab:green", label="stable")
    ax.plot(unstable, [0] * len(unstable), "x", color="tab:red", ms=8, label="diverged")
    ax.axvline(point.predicted_period_s * 1e3, color="tab:blue", label="predicted")
    if math.isfinite(point.refined_period_s) and point.frozen_unstable_fraction == 0:
        ax.axvline(point.refined_period_s * 1e3, color="tab:green", ls="--", label="sampled linear loop")
    ax.set_yticks([0, 1], ["diverged", "stable"])
    ax.set_ylim(-0.5, 1.5)
    ax.set_xlabel("control period [ms]")
    gamma = "" if point.gamma is None else f", gamma = {point.gamma:.4g}"
    ax.set_title(
        f"bisection{gamma}: limit in [{point.simulated_period_s * 1e3:.4g}, "
        f"{point.simulated_unstable_period_s * 1e3:.4g}) ms",
        fontsize="medium",
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small", loc="center right")
    return fig


def attenuation_figure(study):
    """Measured gain / gamma^2 per signal against its frequency (top); the worst run's w and s (bottom)."""
    fig, axes = _figure(2, 1, size=(7.0, 3.2))
    ax, ax_t = axes[0, 0], axes[1, 0]
    floor = 1.0 / max(study.settings.get("duration_s", 1.0), 1e-9) / 10
    groups: dict[str, list] = {}
    for x in study.samples:
        if x.status == "ok":
            groups.setdefault(x.source, []).append(x)
    markers = {"search": "x", "power-iteration": "*"}
    ratios = [x.gain / study.bound for x in study.samples if x.status == "ok"]
    if not study.exact_model:
        ratios += [x.a_posteriori / study.bound for x in study.samples if x.status == "ok"]
    bottom = max(min(ratios) - 0.005, 0.9)
    top = max(max(ratios), 1.0) + 0.2 * (max(max(ratios), 1.0) - bottom)

    def shown(values):
        values = np.asarray(values)
        return np.maximum(values, bottom), values < bottom

    for i, (source, xs) in enumerate(sorted(groups.items())):
        f = np.array([max(x.centroid_hz, floor) for x in xs])
        y, clipped = shown([x.gain / study.bound for x in xs])
        color = _COLORS[i % len(_COLORS)]
        size = 10 if source == "power-iteration" else 5
        ax.semilogx(f[~clipped], y[~clipped], markers.get(source, "o"), color=color, ms=size, label=source)
        if np.any(clipped):
            ax.semilogx(f[clipped], y[clipped], "v", color=color, ms=size)
    ax.axhline(1.0, color="black", lw=1.2, label="bound gamma^2 = 1/k")
    if not study.exact_model:
        ap = [x for x in study.samples if x.status == "ok"]
        y, _ = shown([x.a_posteriori / study.bound for x in ap])
        ax.semilogx([max(x.centroid_hz, floor) for x in ap], y, ".", color="black", ms=3, label="||s|| / ||w + delta||")
    ax.set_ylim(bottom, top)
    ax.set_ylabel("||s|| / ||w||  /  gamma^2")
    ax.set_xlabel("power-weighted mean frequency of w [Hz] (v: below the axis)")
    ax.set_title(
        f"{study.controller}, gamma = {study.gamma:.4g}: worst ||s||/||w|| = {study.measured_gain / study.bound:.4f} "
        f"gamma^2\n(the paper's 'L2 gain' gamma itself is {study.gamma / study.bound:.3g} gamma^2, off the axis)",
        fontsize="medium",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="x-small", ncol=3, loc="lower right")
    series = study.worst_signals
    if series:
        t, w, s = series["t"], series["w"], series["s"]
        for j in range(w.shape[1]):
            color = _COLORS[j % len(_COLORS)]
            ax_t.plot(t, w[:, j] * study.bound, color=color, lw=1, label=f"w{j + 1} / k")
            ax_t.plot(t, s[:, j], color=color, lw=1, ls="--", label=f"s{j + 1}")
        ax_t.set_ylabel("[rad/s]")
        ax_t.set_xlabel("t [s]")
        ax_t.set_title(f"worst signal ({study.worst.source}): w / k and s(w) - s(0)")
        ax_t.grid(True, alpha=0.3)
        ax_t.legend(fontsize="x-small", ncol=4)
    return fig


def montecarlo_figure(study):
    """Distribution per controller of the worst joint's max |e| (log) and peak torque, with failure fractions."""
    fig, axes = _figure(1, 2, size=(9.0, 3.8))
    ax_e, ax_t = axes[0, 0], axes[0, 1]
    names = list(study.controllers)
    errors = [study.values(c, "max_abs_error") for c in names]
    torques = [study.values(c, "peak_torque") for c in names]
    positions = np.arange(1, len(names) + 1)
    rows = {r["controller"]: r for r in study.summary_rows()}
    labels = [
        f"{c}\ndiverged {rows[c]['diverged_fraction']:.0%}\nsaturated {rows[c]['saturated_fraction']:.0%}"
        for c in names
    ]
    for ax, data in ((ax_e, errors), (ax_t, torques)):
        shown = [d if d.size else np.array([np.nan]) for d in data]
        ax.boxplot(shown, positions=positions, whis=(5, 95), showfliers=True)
        ax.set_xticks(positions, labels, fontsize="x-small")
        ax.grid(True, axis="y", which="both", alpha=0.3)
    ax_e.set_yscale("log")
    ax_e.set_ylabel("max |e| over joints [rad]")
    ax_t.set_ylabel("peak |tau| over joints [N m]")
    finite = [d.max() for d in torques if d.size]
    if study.torque_limit is not None:
        limit = max(study.torque_limit)
        if finite and limit < 3 * max(finite):
            ax_t.axhline(limit, color="red", ls="--", lw=1, label="largest torque limit")
            ax_t.legend(fontsize="x-small")
        else:
            ax_t.set_title(
                f"torque limits {', '.join(f'{x:g}' for x in study.torque_limit)} N m (off the axis)", fontsize="small"
            )
    n = len(study.samples)
    fig.suptitle(
        f"Monte Carlo, {study.settings.get('robot', '')}: {n} samples x {len(names)} controllers (whiskers 5-95 %)"
    )
    return fig
