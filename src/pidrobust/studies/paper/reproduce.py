"""Reproduce the paper: run its cases, lay out Tables 1-3 beside the published values, check its
claims, draw its figures and write a self-contained report (``pidrobust reproduce``).
"""

from __future__ import annotations

import base64
import functools
import html
import json
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from pidrobust._checks import integer, run_steps, scalar
from pidrobust._files import write_folder
from pidrobust._text import format_table
from pidrobust.batch.runner import process_pool, run_scenarios
from pidrobust.exceptions import ParameterError
from pidrobust.sim.result import Result
from pidrobust.studies import paper

CONTROLLER_LABELS = {
    "paper-eq5": "Computed torque law (paper's Eq. 5, u = 0)",
    "computed-torque": "Classical computed torque",
    "robust-pid": "Robust PID (Eq. 8)",
}


@dataclass
class Study:
    """All runs of a reproduction: (case key, controller) -> Result, with its settings."""

    results: dict[tuple[str, str], Result]
    settings: dict
    seconds: float = 0.0
    cases: tuple[str, ...] = field(default_factory=tuple)
    controllers: tuple[str, ...] = field(default_factory=tuple)


def _keep(result: Result) -> Result:
    """The whole Result comes back from the worker (the tables and figures need its signals)."""
    return result


def _by_cost(tasks: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """Longest runs first, so the worker processes finish together (relative costs per step
    measured on the paper arm: Eq. 5 needs the Coriolis matrix, computed torque one RNEA)."""
    cost = {"paper-eq5": 2.0, "computed-torque": 1.5}
    friction_cost = {"dahl": 0.2, "static": 0.1}
    return sorted(tasks, key=lambda kc: -(cost.get(kc[1], 1.0) + friction_cost.get(paper.case(kc[0]).friction, 0.0)))


def select_cases(spec: str | Sequence[str] | None) -> tuple[str, ...]:
    """Case keys from ``None`` (all), ``"1,3"`` (tables), ``"case2-dahl"`` or a list of either."""
    if spec is None:
        return tuple(c.key for c in paper.CASES)
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    keys: list[str] = []
    for item in (i.strip() for i in items if i.strip()):
        table = item[4:] if item.startswith("case") and item[4:].isdigit() else item
        if table.isdigit():
            matched = [c.key for c in paper.CASES if c.table == int(table)]
            if not matched:
                raise ParameterError(f"the paper has Tables 1-3; got case/table {item!r}")
        else:
            matched = [paper.case(item).key]
        keys.extend(k for k in matched if k not in keys)
    if not keys:
        raise ParameterError(
            f"no paper case selected by {spec!r}; give tables '1,2,3' or case keys {', '.join(c.key for c in paper.CASES)}"
        )
    return tuple(k for k in (c.key for c in paper.CASES) if k in keys)


def run_study(
    cases=None,
    controllers: Sequence[str] = paper.CONTROLLERS,
    *,
    duration: float = paper.DURATION,
    dt: float = paper.DT,
    log_interval: float = paper.LOG_INTERVAL,
    jobs: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> Study:
    """Simulate every selected case with every controller.

    Args:
        cases: see `select_cases`; controllers: names (default the paper's study).
        duration, dt, log_interval: horizon, physics step and "2 norm" sampling [s].
        jobs: worker processes (default: one per core, at most the number of runs; 1 = in process).
        progress: called as progress(done, total, label) after each run.
    """
    keys = select_cases(cases)
    run_steps(duration, dt, "each paper case")  # duration and dt finite and > 0, the run of a bounded size
    scalar(log_interval, "log_interval [s]", positive=True)
    tasks = [(k, c) for k in keys for c in controllers]
    # validate everything before any long run (bad names, unstable settings)
    for k, c in tasks[: len(controllers)]:
        from pidrobust.sim.simulate import check_stability

        s = paper.scenario(k, c, duration=duration, dt=dt, log_interval=log_interval)
        check_stability(s, s.control_period or s.dt)
    jobs = min(os.cpu_count() or 1, len(tasks)) if jobs is None else integer(jobs, "jobs", minimum=1)
    start = time.perf_counter()
    ordered = _by_cost(tasks)
    factories = [
        functools.partial(paper.scenario, k, c, duration=duration, dt=dt, log_interval=log_interval) for k, c in ordered
    ]
    labels = iter(f"{k} / {c}" for k, c in ordered)

    def report(done: int, total: int) -> None:
        if progress:
            progress(done, total, next(labels, ""))

    with process_pool(jobs, work=len(tasks)) as executor:
        # one scenario per chunk: a scenario alone takes the compiled step's fastest route
        records = run_scenarios(factories, executor, measure=_keep, progress=report, chunk_size=1)
    results: dict[tuple[str, str], Result] = {}
    for key, record in zip(ordered, records, strict=True):
        if not record.ok:
            raise ParameterError(f"paper case {key[0]} with {key[1]}: {record.status}: {record.message}")
        results[key] = record.value
    results = {key: results[key] for key in tasks}
    settings = {
        "duration_s": duration,
        "dt_s": dt,
        "log_interval_s": log_interval,
        "kp": paper.KP,
        "kv": paper.KV,
        "gamma": paper.GAMMA,
        "Td": list(paper.TD),
        "sigma0": list(paper.SIGMA0),
        "sigma1": list(paper.SIGMA1),
        "Fc": list(paper.FC),
        "payload": f"{paper.PAYLOAD_LINK} mass and inertia x {1 + paper.PAYLOAD_FRACTION:g}",
        "random_torque": {
            "amplitude": list(paper.RANDOM_AMPLITUDE),
            "hold_s": paper.RANDOM_HOLD,
            "seed": paper.RANDOM_SEED,
        },
        "gravity": paper.GRAVITY,
    }
    return Study(results, settings, time.perf_counter() - start, keys, tuple(controllers))


# ----------------------------------------------------------------------------- tables
def table_rows(study: Study) -> list[dict]:
    """One row per (case, controller): our max |e|, 2-norm and L2 per joint, and the paper's."""
    rows = []
    for (k, c), result in study.results.items():
        m = result.metrics()
        published = paper.PUBLISHED.get((k, c))
        rows.append(
            {
                "table": paper.case(k).table,
                "case": k,
                "case_title": paper.case(k).title,
                "controller": c,
                "max_abs_error": m.max_abs_error.tolist(),
                "norm2": m.norm2.tolist(),
                "l2": m.l2.tolist(),
                "peak_torque": m.peak_torque.tolist(),
                "paper_max_abs_error": None if published is None else list(published[0]),
                "paper_norm2": None if published is None else list(published[1]),
            }
        )
    return rows


#: What "(-)" means in a table cell, and what "-" means in the claims' "published numbers" column.
NOT_PUBLISHED = "(-): not published, the paper gives no number for this cell"


def _cell(ours: float, theirs: float | None) -> str:
    return f"{ours:.4g} ({theirs:.4g})" if theirs is not None else f"{ours:.4g} (-)"


def unpublished_note(rows: list[dict], table: int) -> str | None:
    """The sentence under a table that says which of its cells have no published value and why
    (None when every cell has one)."""
    missing = [r for r in rows if r["table"] == table and r["paper_max_abs_error"] is None]
    if not missing:
        return None
    by_controller: dict[str, list[str]] = {}
    for r in missing:
        by_controller.setdefault(r["controller"], []).append(r["case"])
    cases = {r["case"] for r in rows if r["table"] == table}
    parts = []
    for c, keys in by_controller.items():
        label = CONTROLLER_LABELS.get(c, c)
        if c == "computed-torque":
            parts.append(f"{label} (not in the paper; shown beside its Eq. 5 law)")
        elif set(keys) == cases:
            parts.append(f"{label} (Table {table} has no row for it)")
        else:
            parts.append(f"{label} in {', '.join(keys)} (Table {table} gives it only for the other cases)")
    return f"{NOT_PUBLISHED}: {'; '.join(parts)}."


def _table_cells(r: dict, controller_label: str) -> tuple[str, ...]:
    """One table row as text cells: case, controller, then 'ours (paper)' max|e| and 2-norm per joint, L2."""
    pm, pn = r["paper_max_abs_error"] or (None, None), r["paper_norm2"] or (None, None)
    return (
        r["case"],
        controller_label,
        _cell(r["max_abs_error"][0], pm[0]),
        _cell(r["max_abs_error"][1], pm[1]),
        _cell(r["norm2"][0], pn[0]),
        _cell(r["norm2"][1], pn[1]),
        f"{r['l2'][0]:.4g}",
        f"{r['l2'][1]:.4g}",
    )


def format_tables(study: Study) -> str:
    """Tables 1-3 as text, like the paper's: each cell 'ours (paper)', plus our L2 norm."""
    lines = []
    header = ("case", "controller", "max|e1|", "max|e2|", "2-norm e1", "2-norm e2", "L2 e1", "L2 e2")
    rows = table_rows(study)
    for table in sorted({r["table"] for r in rows}):
        body = [header]
        for r in (r for r in rows if r["table"] == table):
            body.append(_table_cells(r, r["controller"]))
        lines.append(
            f"Table {table}: ours (paper) — max |e| [rad], 2-norm [rad] over samples every "
            f"{study.settings['log_interval_s']:g} s, L2 = sqrt(int e^2 dt) [rad s^0.5]"
        )
        lines.append(format_table(body, align="l", rule_after_header=True, strip=False))
        note = unpublished_note(rows, table)
        if note:
            lines.append(note)
        lines.append("")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- claims
@dataclass(frozen=True)
class Claim:
    """A claim of the paper checked on numbers: ours (``passed``) and the published ones (``paper_passed``)."""

    text: str
    passed: bool
    evidence: str
    paper_passed: bool | None
    figure: str


def _worst(values) -> float:
    return float(np.max(values))


def check_claims(study: Study, far_below: float = 0.1, about_same: float = 1.5) -> list[Claim]:
    """Evaluate the paper's claims from the computed (and the published) numbers.

    1. The robust PID's max |e| is far below (< ``far_below`` x) each computed-torque law's, in every case.
    2. The robust PID's max |e| stays about the same (max/min over cases < ``about_same``, per joint)
       with friction, disturbance and payload: once over the cases the paper publishes (ours and
       the published numbers on the same cases), once over every case run (ours only).
    3. Each computed-torque law's max |e| grows (exceeds its Case-1 value) with friction or payload.
    """
    ours = {key: r.metrics().max_abs_error for key, r in study.results.items()}
    published = {key: np.array(v[0]) for key, v in paper.PUBLISHED.items()}
    ct_laws = [c for c in ("paper-eq5", "computed-torque") if c in study.controllers]
    claims = []
    if "robust-pid" in study.controllers and ct_laws:
        claims.append(_far_below_claim(study.cases, ct_laws, ours, published, far_below))
    if "robust-pid" in study.controllers and len(study.cases) > 1:
        claims += _about_same_claims(study.cases, ours, published, about_same)
    others = [k for k in study.cases if k != "case1"]
    if "case1" in study.cases and others:
        claims += [_grows_claim(c, others, ours, published) for c in ct_laws]
    return claims


def _far_below_claim(cases, ct_laws, ours: dict, published: dict, far_below: float) -> Claim:
    """Claim 1: the robust PID's max |e| over each computed-torque law's, largest over the cases."""
    ratios, paper_ratios = [], []
    for k in cases:
        for c in ct_laws:
            ratios.append((k, c, _worst(ours[(k, "robust-pid")]) / _worst(ours[(k, c)])))
            if (k, "robust-pid") in published and (k, c) in published:
                paper_ratios.append(_worst(published[(k, "robust-pid")]) / _worst(published[(k, c)]))
    worst = max(ratios, key=lambda x: x[2])
    return Claim(
        f"The robust PID's max tracking error is far below (< {far_below:g} x) the computed torque's in every case.",
        worst[2] < far_below,
        f"largest ratio robust-PID / computed-torque max|e| = {worst[2]:.3g} ({worst[0]}, {worst[1]}); "
        f"published numbers: largest ratio {max(paper_ratios):.3g}"
        if paper_ratios
        else f"largest ratio {worst[2]:.3g}",
        (max(paper_ratios) < far_below) if paper_ratios else None,
        "compare_<case>_q1.png, compare_<case>_q2.png",
    )


def _about_same_claims(cases, ours: dict, published: dict, about_same: float) -> list[Claim]:
    """Claim 2: the robust PID's max/min over the cases, per joint.

    Like with like: the verdict on the published numbers and ours over the same cases (the paper
    publishes robust-PID numbers for four of the six); then ours over every case run.
    """
    claims = []
    common = [k for k in cases if (k, "robust-pid") in published]
    text = (
        f"The robust PID's error stays about the same (max/min over cases < {about_same:g}) with friction, "
        "disturbance and payload"
    )
    if len(common) > 1:
        ours_common = np.array([ours[(k, "robust-pid")] for k in common])
        pub = np.array([published[(k, "robust-pid")] for k in common])
        spread, pub_spread = ours_common.max(axis=0) / ours_common.min(axis=0), pub.max(axis=0) / pub.min(axis=0)
        claims.append(
            Claim(
                f"{text}: over the {len(common)} cases the paper publishes ({', '.join(common)}).",
                bool(np.all(spread < about_same)),
                f"max/min of robust-PID max|e| per joint over the same {len(common)} cases: ours "
                f"{np.round(spread, 3).tolist()}, published {np.round(pub_spread, 3).tolist()}",
                bool(np.all(pub_spread < about_same)),
                "fig05-06, fig09-10",
            )
        )
    if len(common) < len(cases):
        values = np.array([ours[(k, "robust-pid")] for k in cases])
        spread = values.max(axis=0) / values.min(axis=0)
        claims.append(
            Claim(
                f"{text}: over all {len(cases)} cases run.",
                bool(np.all(spread < about_same)),
                f"max/min of robust-PID max|e| over {len(cases)} cases per joint = "
                f"{np.round(spread, 3).tolist()} (the paper publishes no robust-PID numbers for "
                f"{', '.join(k for k in cases if k not in common)})",
                None,
                "fig05-06, fig09-10",
            )
        )
    return claims


def _grows_claim(c: str, others, ours: dict, published: dict) -> Claim:
    """Claim 3 for the computed-torque law ``c``: its max |e| in each other case above its Case-1 value."""
    grows = {k: _worst(ours[(k, c)]) > _worst(ours[("case1", c)]) for k in others}
    pub_keys = [k for k in others if (k, c) in published]
    paper_grows = (
        [_worst(published[(k, c)]) > _worst(published[("case1", c)]) for k in pub_keys]
        if ("case1", c) in published
        else []
    )
    return Claim(
        f"The {CONTROLLER_LABELS[c].lower()}'s max error grows with friction and payload (above its Case 1 value).",
        all(grows.values()),
        "; ".join(f"{k}: {_worst(ours[(k, c)]):.4g} vs case1 {_worst(ours[('case1', c)]):.4g}" for k in others),
        all(paper_grows) if paper_grows else None,
        "fig03-04, fig07-08" if c == "paper-eq5" else "compare_<case>_q*.png",
    )


# ----------------------------------------------------------------------------- figures
def _figures(study: Study) -> dict[str, object]:
    """File name -> matplotlib Figure: the paper's Figs. 1-10 and per-case comparisons."""
    from pidrobust.viz import plots

    figs: dict[str, object] = {}
    first = next(iter(study.results.values()))
    for j in range(2):
        figs[f"fig{j + 1:02d}_desired_q{j + 1}.png"] = plots.reference(
            first, joints=[j], title=f"Fig. {j + 1}: desired trajectory"
        )
    numbered = [
        (3, "paper-eq5", ("case2-static", "case2-dahl"), "with friction, computed torque law (Eq. 5)"),
        (5, "robust-pid", ("case2-static", "case2-dahl"), "with friction, robust PID"),
        (
            7,
            "paper-eq5",
            ("case3-none", "case3-static", "case3-dahl"),
            "friction + parametric variation, computed torque law (Eq. 5)",
        ),
        (9, "robust-pid", ("case3-none", "case3-static", "case3-dahl"), "friction + parametric variation, robust PID"),
    ]
    for number, controller, keys, text in numbered:
        runs = {k: study.results[(k, controller)] for k in keys if (k, controller) in study.results}
        if not runs:
            continue
        for j in range(2):
            figs[f"fig{number + j:02d}_error_q{j + 1}_{controller}.png"] = plots.tracking_error(
                runs, j, f"Fig. {number + j}: tracking error, joint {j + 1}, {text}"
            )
    for k in study.cases:
        runs = {CONTROLLER_LABELS.get(c, c): study.results[(k, c)] for c in study.controllers}
        for j in range(2):
            figs[f"compare_{k}_q{j + 1}.png"] = plots.tracking_error(
                runs, j, f"{paper.case(k).title}: |e{j + 1}|, all controllers", log=True
            )
    return figs


# ----------------------------------------------------------------------------- report
def _horizon_and_step(settings: dict) -> str:
    """The 'Horizon and step' choice as run: the paper study's defaults, or what this run used instead."""
    duration, dt = settings["duration_s"], settings["dt_s"]
    text = f"{duration:g} s; semi-implicit Euler at dt = {dt:g} s; controller every step. "
    if (duration, dt) == (paper.DURATION, paper.DT):
        return text + (
            "The robust PID's gains are unstable above 0.667 ms; at this step the numbers are converged "
            "(< 0.5 % change against 5e-5 s, checked by the test suite)."
        )
    return text + (
        f"This run differs from the paper study's {paper.DURATION:g} s at dt = {paper.DT:g} s "
        "(pidrobust reproduce without --duration / --dt), whose verdicts can differ."
    )


def _choices(settings: dict | None = None) -> list[tuple[str, str]]:
    return [
        (
            "Arm",
            "urdf/paper_two_link.urdf: Pinocchio's M, V, G equal the printed closed forms to 1e-14 with g = 9.8 "
            "(a geared rotor, a mimic joint at ratio 0.5, supplies the M12 term a bare chain cannot).",
        ),
        ("Typo in V", "the printed V has q2 and q1 + q2 where the velocities are meant; we use dq2, dq1 + dq2."),
        (
            "Sign of Td and friction",
            "as in Eq. 1: M a = tau - V v - G - F - Td, with Td = [-10, 20] N m in every case.",
        ),
        (
            "Computed torque law",
            "the paper's Eq. 5 with u = 0 (its tables' 'computed torque law'); the classical "
            "computed torque M^(a_d + kv de + kp e) + n^ is shown beside it, with no published value.",
        ),
        (
            "Robust PID",
            f"Eq. 8 with M^ = I, kp = {paper.KP:g}, kv = {paper.KV:g}, gamma = {paper.GAMMA:g} "
            "(k = 1/gamma^2 ≈ 1322, Kd ≈ 1342, Kp ≈ 26546, Ki ≈ 132231).",
        ),
        (
            "Static friction",
            f"Eq. 2 with Fv = sigma1 = {list(paper.SIGMA1)} (the paper gives no Fv) and Fc = {list(paper.FC)}; "
            "sgn(0) = 0.",
        ),
        (
            "Dynamic friction",
            f"Dahl: F = sigma1 v + z, dz/dt = sigma0 (v - |v| z / Fc), sigma0 = {list(paper.SIGMA0)}, z(0) = 0.",
        ),
        (
            "Payload (Case 3)",
            f"link 2's body mass and inertia x {1 + paper.PAYLOAD_FRACTION:g} (m2 1.26 -> 1.386 kg) in the plant "
            "through Pinocchio's inertia; the controllers keep the nominal m2.",
        ),
        (
            "Pseudo-random torque (Case 3)",
            f"piecewise constant, uniform in ±{list(paper.RANDOM_AMPLITUDE)} N m, new value every "
            f"{paper.RANDOM_HOLD:g} s, seed {paper.RANDOM_SEED}, added to Td.",
        ),
        (
            "Horizon and step",
            _horizon_and_step(settings or {"duration_s": paper.DURATION, "dt_s": paper.DT}),
        ),
        (
            "'2 norm'",
            f"sqrt of the sum of e^2 over samples every {paper.LOG_INTERVAL:g} s; it scales with 1/sqrt(interval), "
            "so we also give L2 = sqrt(integral e^2 dt), which does not depend on the sampling.",
        ),
        ("Initial state", "q(0) = q_d(0), dq(0) = dq_d(0), integral 0, Dahl state 0."),
    ]


def _differences(study: Study, readings=None) -> list[str]:
    """The report's "Where and why our numbers differ": only what a run measured.

    With ``readings`` (`Readings`) each explanation
    names the reading that supports it and its distance to the published tables; without,
    the measured growth of Eq. 5's error over the horizon and a pointer to the readings study.
    """
    notes = []
    if "paper-eq5" in study.controllers:
        for k in study.cases:
            r = study.results[(k, "paper-eq5")]
            e = np.abs(r.error)
            n = len(r.t)
            growth = [float(e[: max(1, n * f // 4)].max()) for f in (1, 2, 4)]
            notes.append(
                f"{k}, Eq. 5 (u = 0), this study's run: max|e| over the first quarter / half / whole horizon = "
                f"{growth[0]:.3g} / {growth[1]:.3g} / {growth[2]:.3g} rad: this law's error grows with the horizon, "
                "which the paper does not state."
            )
            break
    if readings is not None:
        notes += readings.explanations()
        notes.append(
            "Details, the five closest readings per law and the distance of every reading: "
            "[Which reading fits the paper's tables](readings.md) (readings.csv, readings.json, readings.png, "
            "readings_by_setting.png)."
        )
    else:
        notes.append(
            "Which reading of the text (computed-torque law, k = 1/gamma^2 or 1/gamma, where Td applies, horizon, "
            "initial state, integration, 2-norm sampling) comes closest to the published tables is measured by "
            "`pidrobust reproduce --readings`; this report was written without it."
        )
    return notes


def _html_table(rows: list[dict], table: int) -> str:
    head = (
        "<tr><th>case</th><th>controller</th><th>max|e1|</th><th>max|e2|</th><th>2-norm e1</th><th>2-norm e2</th>"
        "<th>L2 e1</th><th>L2 e2</th></tr>"
    )
    body = []
    for r in (r for r in rows if r["table"] == table):
        cells = _table_cells(r, CONTROLLER_LABELS.get(r["controller"], r["controller"]))
        body.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    note = unpublished_note(rows, table)
    return f"<table>{head}{''.join(body)}</table>" + (f"<p class='note'>{html.escape(note)}</p>" if note else "")


def _write_report_files(study: Study, folder: Path, readings=None) -> None:
    from pidrobust.viz import plots
    from pidrobust.viz.plots import PRINT_DPI

    rows = table_rows(study)
    claims = check_claims(study)
    (folder / "tables.json").write_text(
        json.dumps({"settings": study.settings, "rows": rows, "claims": [vars(c) for c in claims]}, indent=2),
        encoding="utf-8",
    )
    _write_tables_csv(rows, folder)
    figures = _figures(study)
    plots.save_figures(figures, folder, PRINT_DPI)
    images = {name: base64.b64encode((folder / name).read_bytes()).decode() for name in figures}
    text_tables = format_tables(study)
    (folder / "tables.txt").write_text(text_tables, encoding="utf-8")
    choices = _choices(study.settings)
    differences = _differences(study, readings)
    readings_html = "" if readings is None else _readings_html(readings, folder)
    report = _Report(study, rows, claims, choices, differences)
    (folder / "report.md").write_text(_report_markdown(report, text_tables, list(figures)), encoding="utf-8")
    (folder / "report.html").write_text(_report_html(report, images, readings_html), encoding="utf-8")


class _Report(NamedTuple):
    """What the report's Markdown and HTML pages both show."""

    study: Study
    rows: list
    claims: list
    choices: list
    differences: list


def _write_tables_csv(rows: list[dict], folder: Path) -> None:
    """tables.csv: one line per (case, controller), ours and the paper's per joint."""
    with open(folder / "tables.csv", "w", encoding="utf-8") as f:
        f.write(
            "table,case,controller,max_e1,max_e2,norm2_e1,norm2_e2,l2_e1,l2_e2,paper_max_e1,paper_max_e2,"
            "paper_norm2_e1,paper_norm2_e2\n"
        )
        for r in rows:
            pm, pn = r["paper_max_abs_error"] or ("", ""), r["paper_norm2"] or ("", "")
            values = [r["table"], r["case"], r["controller"], *r["max_abs_error"], *r["norm2"], *r["l2"], *pm, *pn]
            f.write(",".join(str(v) for v in values) + "\n")


def _report_markdown(report: _Report, text_tables: str, figures: list[str]) -> str:
    """report.md's text."""
    study, claims, choices, differences = report.study, report.claims, report.choices, report.differences
    md = [
        "# pidrobust: reproduction of the paper\n",
        f"{len(study.results)} runs in {study.seconds:.1f} s.\n",
        "## Claims\n",
        "| claim | ours | published numbers | evidence | figure |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        md.append(
            f"| {_md(c.text)} | {'PASS' if c.passed else 'FAIL'} | "
            f"{_published_verdict(c)} | {_md(c.evidence)} | {c.figure} |"
        )
    md += ["", "## Tables (ours (paper))", "", "```", text_tables, "```", "", "## Interpretation choices", ""]
    md += [f"- **{k}**: {v}" for k, v in choices]
    md += ["", "## Where and why our numbers differ", ""] + [f"- {d}" for d in differences]
    md += ["", "## Figures", ""] + [f"![{n}]({n})" for n in figures]
    return "\n".join(md) + "\n"


def _report_html(report: _Report, images: dict[str, str], readings_html: str) -> str:
    """report.html's page (self-contained: the figures inlined)."""
    study, rows, claims, choices, differences = report
    claim_rows = "".join(
        f"<tr><td>{html.escape(c.text)}</td><td class='{'pass' if c.passed else 'fail'}'>{'PASS' if c.passed else 'FAIL'}</td>"
        f"<td>{_published_verdict(c)}</td>"
        f"<td>{html.escape(c.evidence)}</td><td>{html.escape(c.figure)}</td></tr>"
        for c in claims
    )
    tables_html = "".join(f"<h3>Table {t}</h3>{_html_table(rows, t)}" for t in sorted({r["table"] for r in rows}))
    figs_html = "".join(
        f"<figure><img alt='{n}' src='data:image/png;base64,{b}'><figcaption>{n}</figcaption></figure>"
        for n, b in images.items()
    )
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>pidrobust: paper reproduction</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}}table{{border-collapse:collapse;margin:1em 0}}
td,th{{border:1px solid #ccc;padding:3px 8px;font-size:90%}}.pass{{color:#080;font-weight:bold}}.fail{{color:#b00;font-weight:bold}}
figure{{display:inline-block;margin:4px}}img{{max-width:520px}}</style></head><body>
<h1>Reproduction of "Tracking control of robots using decentralized robust PID control for friction and uncertainty compensation"</h1>
<p>{len(study.results)} runs in {study.seconds:.1f} s. Each table cell is <b>ours (paper)</b>.</p>
<h2>Claims</h2><table><tr><th>claim</th><th>ours</th><th>published numbers</th><th>evidence</th><th>figure</th></tr>{claim_rows}</table>
<h2>Tables</h2><p>max |e| [rad]; 2-norm over samples every {study.settings["log_interval_s"]:g} s [rad]; L2 = sqrt(∫e² dt).</p>{tables_html}
<h2>Interpretation choices</h2><ul>{"".join(f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>" for k, v in choices)}</ul>
<h2>Where and why our numbers differ</h2><ul>{"".join(f"<li>{_note_html(d)}</li>" for d in differences)}</ul>
{readings_html}
<h2>Figures</h2>{figs_html}
</body></html>"""
    return page


def _published_verdict(c: Claim) -> str:
    """The claims table's 'published numbers' cell: PASS / FAIL, or why there is none."""
    if c.paper_passed is None:
        return "not published (no published numbers for this check)"
    return "PASS" if c.paper_passed else "FAIL"


def _note_html(text: str) -> str:
    """A note as HTML: escaped, its Markdown links [text](readings.md) pointing into the page."""
    import re

    escaped = html.escape(text)
    return re.sub(r"\[([^\]]+)\]\(readings\.md\)", r"<a href='#readings'>\1</a>", escaped)


def _readings_html(readings, folder: Path) -> str:
    """Write the readings files into ``folder``; their section as HTML (tables, lists, the figure inlined)."""
    paths = readings.write(folder)
    out, table = ["<div id='readings'>"], []

    def flush():
        if table:
            cells = [[c.strip() for c in row.strip("|").split("|")] for row in table if not set(row) <= set("|-")]
            head, *body = cells
            out.append(
                "<table><tr>"
                + "".join(f"<th>{html.escape(c)}</th>" for c in head)
                + "</tr>"
                + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in body)
                + "</table>"
            )
            table.clear()

    for line in readings.section_markdown().splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("### "):
            out.append(f"<h3>{html.escape(line[4:])}</h3>")
        elif line.startswith("## "):
            out.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("- "):
            out.append(f"<p>&bull; {html.escape(line[2:]).replace('**', '')}</p>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    flush()
    for key in ("png", "png_by_setting"):
        image = base64.b64encode(paths[key].read_bytes()).decode()
        name = paths[key].name
        out.append(
            f"<figure><img alt='{name}' src='data:image/png;base64,{image}'><figcaption>{name}</figcaption></figure>"
        )
    return "".join(out) + "</div>"


def _md(text: str) -> str:
    """Text for a Markdown table cell (pipes escaped)."""
    return text.replace("|", "\\|")


def prepare_output(out: str | os.PathLike) -> Path:
    """Check that ``out`` can be written (before any simulation): returns its absolute path.

    Raises:
        ParameterError: ``out`` is a file, or its parent cannot be created or written.
    """
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {str(out)!r} is a file; give a directory for the report")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.mkdtemp(prefix=f".{out.name}.probe-", dir=out.parent)
        os.rmdir(probe)
    except OSError as exc:
        raise ParameterError(
            f"cannot write the report to {str(out)!r}: {exc.strerror or exc}; choose a writable --out"
        ) from None
    return out


def write_report(study: Study, out: str | os.PathLike, readings=None) -> Path:
    """Write the report into ``out`` atomically: built in a sibling temporary directory, then swapped in.

    With ``readings`` (`pidrobust.studies.paper.readings.run_readings`) the folder also holds
    readings.csv / .json / .png / .md and the report's differences are explained from them.

    An interrupted run leaves ``out`` as it was (the temporary directory is removed).
    """
    out = prepare_output(out)
    if readings is None:
        return write_folder(out, lambda tmp: _write_report_files(study, tmp))
    return write_folder(out, lambda tmp: _write_report_files(study, tmp, readings))
