"""pidrobust speed benchmark: each target of the speed issue, measured in one process.

    python benchmarks/bench.py [--repeat 5] [--json] [--quick]
    python benchmarks/bench.py --only identify [--json]   # the identification figures only (identify_bench)

Baselines are measured in the same process, interleaved with the measured runs, and every figure
is a median over ``--repeat`` repetitions:
- ``single_paper_ratio``: a full simulate() step on the paper arm (robust PID, Dahl friction,
  constant + pseudo-random disturbance, semi-implicit Euler, logging every step), divided by a
  bare ``pinocchio.aba`` loop step on example-robot-data's ``double_pendulum`` (2 joints).
- ``single_panda_ratio``: the same step on Panda with its fingers locked (7 joints, viscous +
  Coulomb friction), divided by a bare ``pinocchio.aba`` loop step on the same model.
- ``batch_paper_rate`` / ``batch_panda_rate``: scenario-steps per second of simulate_batch for
  1000 scenarios (10 plants with different payloads x 100 gain / friction / seed variations).
- ``batch_ct_panda_rate``: the same Panda batch with the classical computed torque (its nominal
  RNEA terms from one ``rneaInParallel`` call per nominal model per control tick).
- ``batch_panda_ratio``: the Panda batch above (10 plants x 100 rows) per row-step, divided by
  Pinocchio's own ``abaInParallel`` on the same groups (one call per plant per step, preallocated
  column-major arrays of each group's own, the same threads).
- ``batch_paper_ratio``: the paper batch above per row-step, divided by its mimic route in a plain
  loop (``crba`` + ``nonLinearEffects`` per row, each row on its plant's own Data).
- The floors run on the states a batch passes through (``reference_states``: its reference at
  1000 times spread over the run), each group on arrays of its own, as the batch's rows do. The
  former floors put every row at the neutral configuration, at rest, on one set of arrays, where
  Pinocchio's calls cost less (sin / cos of 0); ``batch_ratios_at_neutral_floor`` gives both
  ratios against them too. The floors make their calls step by step, every plant's at each step;
  the batch advances one plant group over a segment of steps (2048 by default: the whole run
  here) before the next (`pidrobust.sim.loop.Stepper.blocked`), which keeps a group's Data in
  cache. ``batch_ratios_at_blocked_floor`` divides by the same calls made in the batch's order:
  the cost of everything but Pinocchio's calls (for the paper arm, with a Data per row, the
  plain loop is about 2x slower than the blocked one, so its ratio can be below 1).
- ``batch_distinct_panda_ratio``: 1000 Panda scenarios each with its own payload (a Monte Carlo
  study's shape: every row its own plant, fresh plants each repetition so no cache helps), the
  whole ``simulate_batch`` call (setup included) per row-step, divided by a plain loop of
  ``pinocchio.aba`` per row on the same 1000 models (on the reference's states);
  ``distinct_setup_ms``: the setup per plant
  (the same call with one step, per row), also in units of one row's ``pinocchio.aba`` call
  (``distinct_setup_aba_calls``: 1 ms is about 450 of them at 2.2 us).
- How the three batch ratios are measured (`interleaved_ratio`): the batch runs with its default
  settings, and after each of its chunks (149 steps for 1000 Panda rows, 524 for the paper arm's)
  the floor runs as many steps; each chunk and the floor slice after it are a pair, the ratio the
  median of the pairs' ratios, times one plus the setup and Results over the chunks' time. This
  VM slows down by 2-3x for fractions of a second: a whole run against a floor measured just
  before and after it (the mean; ``batch_ratios_bracketed``, the figures before 2026-12-21) read
  0.87-1.83 for one Panda batch, where the pairs' median reads within a few percent run to run.
  The batch figures take ``--repeat // 2`` repetitions; ``batch_ratio_samples`` lists every
  repetition's ratio (``bracketed``: the whole-run ratios), the spread behind each median. The
  neutral and blocked floors are bracketed.
  Every batch is measured after a warm-up batch of the same size, as a study runs batch after
  batch: its workspace is the memory of the previous one (`pidrobust.sim.memory`); a process's
  first large batch also pays the system's zeroing of fresh pages (about 0.8 us per Panda
  row-step on this project's VMs).
- ``reproduce_seconds``: wall time of the whole ``pidrobust reproduce`` command (a subprocess, the
  numba cache warm); ``reproduce_cold_seconds``: the same with an empty numba cache (a fresh
  ``NUMBA_CACHE_DIR``), i.e. the first run after ``pip install .``.
- ``tuner_update_ratio``: one update of the interactive tuner (``Tuner("paper").set(gamma=...)``:
  the paper's case 1 over 10 s at dt = 1e-4 s, building the scenario, the stability check, the
  run, the design's predicted error, the figure's PNG and the live Meshcat view's new animation)
  over ``simulate()`` of the same scenario. ``--only tuner_update_ratio`` measures it alone.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as pidrobust sets them; before Pinocchio loads OpenMP
os.environ.setdefault("GOMP_SPINCOUNT", "100000")

import argparse
import json
import math
import platform
import statistics
import time

import numpy as np
import pinocchio as pin

import pidrobust
from pidrobust.control.laws import RobustPID
from pidrobust.model.trajectory import default_reference
from pidrobust.plant.disturbance import ConstantDisturbance, RandomDisturbance
from pidrobust.plant.friction import Dahl, ViscousCoulomb
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch
from pidrobust.studies import paper

TARGETS = {
    "single_paper_ratio": ("<=", 3.0),
    "single_panda_ratio": ("<=", 2.0),
    "batch_paper_rate": (">=", 1.0e6),
    "batch_panda_rate": (">=", 0.4e6),
    "batch_ct_panda_rate": (">=", 0.25e6),
    "batch_panda_ratio": ("<=", 1.3),
    "batch_paper_ratio": ("<=", 1.5),
    "batch_distinct_panda_ratio": ("<=", 1.5),
    "distinct_setup_ms": ("<=", 1.0),
    "reproduce_seconds": ("<=", 8.0),
    "reproduce_cold_seconds": ("<=", 20.0),
    "tuner_update_ratio": ("<=", 1.5),
}
#: The identification targets (``--only identify``, `identify_bench`).
IDENTIFY_TARGETS = {"identify_linear_seconds": ("<=", 5.0), "identify_consistent_seconds": ("<=", 30.0)}


def bare_aba_step(robot, steps: int) -> float:
    """Seconds per step of a loop that only calls pinocchio.aba."""
    model, data = robot.model, robot.data
    q, v, tau = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
    start = time.perf_counter()
    for _ in range(steps):
        pin.aba(model, data, q, v, tau)
    return (time.perf_counter() - start) / steps


def panda_locked():
    """Panda with both fingers locked (7 arm joints)."""
    from pidrobust.model.loader import load_robot

    return load_robot("panda", lock_fingers=True)


def paper_scenario(robot, i: int, steps: int, dt: float = 1e-4) -> Scenario:
    return Scenario(
        robot,
        RobustPID(gamma=paper.GAMMA * (1 + 0.001 * (i % 100))),
        paper.trajectory(),
        duration=steps * dt,
        dt=dt,
        friction=Dahl(sigma0=paper.SIGMA0, sigma1=paper.SIGMA1, coulomb=np.array(paper.FC) * (1 + 0.001 * i)),
        disturbance=ConstantDisturbance(paper.TD) + RandomDisturbance([1.0, 2.0], nv=2, seed=i),
    )


def panda_scenario(robot, reference, i: int, steps: int, dt: float = 1e-3) -> Scenario:
    return Scenario(
        robot,
        RobustPID(kp=100, kv=20, gamma=1.0 * (1 + 0.001 * (i % 100)), m_hat=0.1),
        reference,
        duration=steps * dt,
        dt=dt,
        friction=ViscousCoulomb(viscous=0.5, coulomb=0.5 * (1 + 0.001 * i)),
    )


def panda_ct_scenario(robot, plant, reference, i: int, steps: int, dt: float = 1e-3) -> Scenario:
    from pidrobust.control.laws import ComputedTorque

    return Scenario(
        plant,
        ComputedTorque(robot, kp=100.0 * (1 + 0.001 * (i % 100)), kv=20.0),
        reference,
        duration=steps * dt,
        dt=dt,
        friction=ViscousCoulomb(viscous=0.5, coulomb=0.5 * (1 + 0.001 * i)),
    )


def reference_states(reference, rows: int, duration: float) -> tuple:
    """(q, v, tau), each (rows, nv): the reference at ``rows`` times spread over a run of ``duration``
    [s], the states a batch's rows pass through (its acceleration stands in for a torque). A
    floor at q = 0 costs less: sin / cos of 0 (one paper-arm ``crba`` + ``nonLinearEffects`` read
    1.48 us there against 1.59 us at q = (0.7, -0.4))."""
    q, v, a = reference.sample(np.linspace(0.0, duration, rows))
    return tuple(np.ascontiguousarray(x) for x in (q, v, a))


def neutral_states(model, rows: int) -> tuple:
    """(q, v, tau), each (rows, nv): every row at the neutral configuration, at rest, no torque
    (the former floors' states)."""
    return np.repeat(pin.neutral(model)[None], rows, axis=0), np.zeros((rows, model.nv)), np.zeros((rows, model.nv))


def parallel_aba_floor(plants, rows: int, threads: int, states=None, blocked: bool = False):
    """A function ``run(steps) -> seconds`` of ``abaInParallel``, one call per plant per step on
    preallocated column-major (nv, rows) arrays: with ``states`` ((q, v, tau) of ``len(plants) *
    rows`` rows, `reference_states`), each plant's rows on arrays of their own, as a batch's groups;
    None (the former floor): all plants on one set of arrays, every row at the neutral configuration,
    at rest, no torque. Pinocchio's own batch route, the floor of a same-plant batch. ``blocked``:
    each plant's calls over all steps before the next plant's (the batch's order,
    `Stepper.blocked`), else every plant's call at each step."""
    model = plants[0].model
    pools = [pin.ModelPool(p.model, threads) for p in plants]
    if states is None:
        shared = (np.asfortranarray(np.repeat(pin.neutral(model)[:, None], rows, axis=1)),) + tuple(
            np.zeros((model.nv, rows), order="F") for _ in range(3)
        )
        groups = [shared] * len(plants)
    else:
        groups = [
            tuple(np.asfortranarray(x[g * rows : (g + 1) * rows].T) for x in states)
            + (np.zeros((model.nv, rows), order="F"),)
            for g in range(len(plants))
        ]

    def run(steps: int) -> float:
        start = time.perf_counter()
        if blocked:
            for pool, (q, v, tau, a) in zip(pools, groups, strict=True):
                for _ in range(steps):
                    pin.abaInParallel(threads, pool, q, v, tau, a)
        else:
            for _ in range(steps):
                for pool, (q, v, tau, a) in zip(pools, groups, strict=True):
                    pin.abaInParallel(threads, pool, q, v, tau, a)
        return time.perf_counter() - start

    return run


def parallel_aba_step(plants, rows: int, steps: int, threads: int, states=None, blocked: bool = False) -> float:
    """Seconds per row-step of `parallel_aba_floor` over ``steps`` steps."""
    return parallel_aba_floor(plants, rows, threads, states, blocked)(steps) / (steps * rows * len(plants))


def mimic_route_floor(plants, rows: int, states=None, blocked: bool = False):
    """A function ``run(steps) -> seconds`` of ``crba`` + ``nonLinearEffects`` per row in a plain
    loop (each row on its plant's own Data and its own q, v: ``states`` as `parallel_aba_floor`'s):
    the mimic plant's Pinocchio calls, the floor of a paper-arm batch. ``blocked``: one plant's rows
    over all steps before the next plant's (the batch's order, `Stepper.blocked`: 100 rows' Data
    stay in cache), else every row at each step (1000 Data pass through the cache per step)."""
    work = [(p.model, p.model.createData()) for p in plants for _ in range(rows)]
    states = neutral_states(plants[0].model, len(work)) if states is None else states
    args = [(model, data, states[0][b], states[1][b]) for b, (model, data) in enumerate(work)]
    crba, nle = pin.crba, pin.nonLinearEffects
    blocks = [args[g * rows : (g + 1) * rows] for g in range(len(plants))] if blocked else [args]

    def run(steps: int) -> float:
        start = time.perf_counter()
        for block in blocks:
            for _ in range(steps):
                for model, data, q, v in block:
                    crba(model, data, q)
                    nle(model, data, q, v)
        return time.perf_counter() - start

    return run


def mimic_route_step(plants, rows: int, steps: int, states=None, blocked: bool = False) -> float:
    """Seconds per row-step of `mimic_route_floor` over ``steps`` steps."""
    return mimic_route_floor(plants, rows, states, blocked)(steps) / (steps * rows * len(plants))


def aba_rows_floor(plants, states=None):
    """A function ``run(steps) -> seconds`` of a plain loop of ``pinocchio.aba`` over rows each on
    its own model (and its own q, v, tau: ``states`` as `parallel_aba_floor`'s)."""
    work = [(p.model, p.model.createData()) for p in plants]
    states = neutral_states(plants[0].model, len(work)) if states is None else states
    args = [(model, data, *(x[b] for x in states[:3])) for b, (model, data) in enumerate(work)]
    aba = pin.aba

    def run(steps: int) -> float:
        start = time.perf_counter()
        for _ in range(steps):
            for model, data, q, v, tau in args:
                aba(model, data, q, v, tau)
        return time.perf_counter() - start

    return run


def aba_rows_step(plants, steps: int, states=None) -> float:
    """Seconds per row-step of `aba_rows_floor` over ``steps`` steps."""
    return aba_rows_floor(plants, states)(steps) / (steps * len(plants))


def interleaved_ratio(batch, floor) -> tuple[float, int]:
    """(ratio, pairs): one ``simulate_batch(batch)`` against its floor (``floor(steps) -> seconds``,
    on as many rows as the batch), the floor's calls made between the batch's chunks: after each
    chunk (the batch's own, at its ``progress`` calls; its settings are the default ones), as many
    floor steps as the chunk had. Each chunk and the floor slice after it form a pair; the ratio is
    the median over the pairs of chunk / slice, times ``1 + (setup + results) / (all chunks)``, so
    the setup and the Results count as in the whole call. A slowdown of the machine that lasts
    less than a second (on this VM one Panda batch read 0.87-2.23 of a floor measured around it)
    hits a few pairs, and the median sets them aside."""
    done_before, after_slice, chunks, slices = [0], [], [], []

    def progress(done: int, total: int) -> None:
        now = time.perf_counter()
        if after_slice:  # a chunk just ended: its time, then the floor for as many steps
            chunks.append(now - after_slice[-1])
            slices.append(floor(done - done_before[-1]))
            done_before.append(done)
        after_slice.append(time.perf_counter())

    start = time.perf_counter()
    simulate_batch(batch, progress=progress)
    end = time.perf_counter()
    outside = (after_slice[0] - start) + (end - after_slice[-1])  # setup (before the first step), the Results
    pairs = [c / f for c, f in zip(chunks, slices, strict=True)]
    return statistics.median(pairs) * (1.0 + outside / sum(chunks)), len(pairs)


def distinct_panda(panda, reference, n: int, steps: int, rep: int) -> tuple[float, float, float, float]:
    """(batch s / row-step, plain aba loop s / row-step, setup s / plant, `interleaved_ratio`) for n
    Panda scenarios each on its own plant (payload 0.2 kg + a per-row, per-repetition offset: no
    cache of another call's plants helps); the loop on the reference's states (`reference_states`).
    The interleaved ratio runs plants of their own too."""
    states = reference_states(reference, n, steps * 1e-3)

    def plants(offset):
        return [panda.with_payload(panda.end_effector_frame, 0.2 + 1e-4 * i + offset) for i in range(n)]

    base, fresh = plants(0.3 + 0.01 * rep), plants(0.9 + 0.01 * rep)
    setup = [panda_scenario(p, reference, i, 1) for i, p in enumerate(plants(0.6 + 0.01 * rep))]
    run = [panda_scenario(p, reference, i, steps) for i, p in enumerate(base)]
    loop_before = aba_rows_step(base, steps, states)
    setup_s = per_step(lambda: simulate_batch(setup), n)
    batch = per_step(lambda: simulate_batch(run), n * steps)
    loop_after = aba_rows_step(base, steps, states)
    interleaved, _ = interleaved_ratio(
        [panda_scenario(p, reference, i, steps) for i, p in enumerate(fresh)], aba_rows_floor(fresh, states)
    )
    return batch, 0.5 * (loop_before + loop_after), setup_s, interleaved


def reproduce_command_seconds(cold: bool, quick: bool) -> float:
    """Wall time of ``pidrobust reproduce`` in a subprocess (cold: an empty numba cache)."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ)
        if cold:
            env["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba-cache")
        cmd = [sys.executable, "-m", "pidrobust", "reproduce", "--out", os.path.join(tmp, "report")]
        if quick:
            cmd += ["--duration", "2"]
        start = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - start


def tuner_update_ratio(repeat: int) -> tuple[float, float, float]:
    """(ratio, update [s], simulate [s]): medians of interleaved tuner updates and simulate() runs
    of the scenario each update built (the paper's case 1, 10 s, dt 1e-4 s)."""
    from pidrobust.viz.tuner import Tuner

    tuner = Tuner("paper", duration=10.0, dt=1e-4)  # the widget's view and figure included
    updates, runs = [], []
    for i in range(max(3, repeat)):
        start = time.perf_counter()
        tuner.set(gamma=paper.GAMMA * (1.0 + 0.01 * (i % 2)))
        updates.append(time.perf_counter() - start)
        scenario = tuner.scenario
        start = time.perf_counter()
        simulate(scenario)
        runs.append(time.perf_counter() - start)
    update, run = statistics.median(updates), statistics.median(runs)
    return update / run, update, run


def per_step(run, steps: int) -> float:
    start = time.perf_counter()
    run()
    return (time.perf_counter() - start) / steps


def measure(repeat: int, quick: bool, batches_only: bool = False) -> dict:
    single_steps = 5000 if quick else 20000
    batch_steps = 200 if quick else 2000
    paper_arm = pidrobust.load_robot("paper")
    pendulum = pidrobust.load_robot("double_pendulum")
    panda = panda_locked()
    panda_ref = default_reference(panda)
    samples = {k: [] for k in ("aba2", "aba7", "paper", "panda")}
    for _ in range(0 if batches_only else repeat):  # interleaved: baseline, run, baseline, run ...
        samples["aba2"].append(bare_aba_step(pendulum, single_steps))
        samples["paper"].append(per_step(lambda: simulate(paper_scenario(paper_arm, 0, single_steps)), single_steps))
        samples["aba7"].append(bare_aba_step(panda, single_steps))
        samples["panda"].append(
            per_step(lambda: simulate(panda_scenario(panda, panda_ref, 0, single_steps)), single_steps)
        )
    med = {k: statistics.median(v) if v else math.nan for k, v in samples.items()}
    n = 200 if quick else 1000
    paper_plants = [paper_arm.with_mass_scale(1 + 0.02 * j, ["link2"]) for j in range(10)]
    panda_plants = [panda.with_payload(panda.end_effector_frame, 0.2 * (j + 1)) for j in range(10)]
    paper_batch = [paper_scenario(paper_plants[i % 10], i, batch_steps) for i in range(n)]
    panda_batch = [panda_scenario(panda_plants[i % 10], panda_ref, i, batch_steps) for i in range(n)]
    ct_batch = [panda_ct_scenario(panda, panda_plants[i % 10], panda_ref, i, batch_steps) for i in range(n)]
    for batch in (paper_batch, panda_batch, ct_batch):  # compiled code loaded, caches and run memory warm
        simulate_batch(batch)
    rates = {"paper": [], "panda": [], "ct": []}
    ratios = {
        k: []
        for k in ("panda", "paper", "distinct", "panda_neutral", "paper_neutral", "panda_blocked", "paper_blocked")
        + ("panda_bracketed", "paper_bracketed", "distinct_bracketed", "setup", "setup_aba")
    }
    threads = min(os.cpu_count() or 1, 4)  # BatchDynamics' default
    paper_states = reference_states(paper.trajectory(), n, batch_steps * 1e-4)
    panda_states = reference_states(panda_ref, n, batch_steps * 1e-3)

    def bracketed(floors, run):
        """(run's seconds, each floor's mean per row-step measured just before and just after it)."""
        before = [floor() for floor in floors]
        seconds = per_step(run, 1)
        after = [floor() for floor in reversed(floors)][::-1]
        return seconds, [0.5 * (x + y) for x, y in zip(before, after, strict=True)]

    for rep in range(max(1, repeat // 2)):  # each ratio's floor brackets its run: load drifts cancel
        seconds, (floor, neutral, blocked) = bracketed(
            (
                lambda: mimic_route_step(paper_plants, n // 10, batch_steps, paper_states),
                lambda: mimic_route_step(paper_plants, n // 10, batch_steps),
                lambda: mimic_route_step(paper_plants, n // 10, batch_steps, paper_states, blocked=True),
            ),
            lambda: simulate_batch(paper_batch),
        )
        rates["paper"].append(n * batch_steps / seconds)
        for key, base in (("paper_bracketed", floor), ("paper_neutral", neutral), ("paper_blocked", blocked)):
            ratios[key].append(seconds / (n * batch_steps) / base)
        seconds, (floor, neutral, blocked) = bracketed(
            (
                lambda: parallel_aba_step(panda_plants, n // 10, batch_steps, threads, panda_states),
                lambda: parallel_aba_step(panda_plants, n // 10, batch_steps, threads),
                lambda: parallel_aba_step(panda_plants, n // 10, batch_steps, threads, panda_states, blocked=True),
            ),
            lambda: simulate_batch(panda_batch),
        )
        rates["panda"].append(n * batch_steps / seconds)
        for key, base in (("panda_bracketed", floor), ("panda_neutral", neutral), ("panda_blocked", blocked)):
            ratios[key].append(seconds / (n * batch_steps) / base)
        rates["ct"].append(n * batch_steps / (per_step(lambda: simulate_batch(ct_batch), 1)))
        batch, loop, setup, interleaved = distinct_panda(panda, panda_ref, n, batch_steps, rep)
        ratios["distinct_bracketed"].append(batch / loop)
        ratios["distinct"].append(interleaved)
        ratios["setup"].append(setup)
        ratios["setup_aba"].append(setup / loop)
        ratios["paper"].append(
            interleaved_ratio(paper_batch, mimic_route_floor(paper_plants, n // 10, paper_states))[0]
        )
        ratios["panda"].append(
            interleaved_ratio(panda_batch, parallel_aba_floor(panda_plants, n // 10, threads, panda_states))[0]
        )
    reproduce_cold_seconds = math.nan if batches_only else reproduce_command_seconds(True, quick)
    reproduce_seconds = (
        math.nan if batches_only else statistics.median(reproduce_command_seconds(False, quick) for _ in range(3))
    )
    tuner_ratio, tuner_update, tuner_simulate = (math.nan,) * 3 if batches_only else tuner_update_ratio(repeat)
    return {
        "single_paper_ratio": med["paper"] / med["aba2"],
        "single_panda_ratio": med["panda"] / med["aba7"],
        "batch_paper_rate": statistics.median(rates["paper"]),
        "batch_panda_rate": statistics.median(rates["panda"]),
        "batch_ct_panda_rate": statistics.median(rates["ct"]),
        "batch_panda_ratio": statistics.median(ratios["panda"]),
        "batch_paper_ratio": statistics.median(ratios["paper"]),
        "batch_ratios_at_neutral_floor": {  # the former floors: every row at q = 0, at rest
            "panda": statistics.median(ratios["panda_neutral"]),
            "paper": statistics.median(ratios["paper_neutral"]),
        },
        "batch_ratios_at_blocked_floor": {  # the floors' calls in the batch's order: plant by plant
            "panda": statistics.median(ratios["panda_blocked"]),
            "paper": statistics.median(ratios["paper_blocked"]),
        },
        "batch_ratios_bracketed": {  # the whole run over its floor measured just before and after it
            key: statistics.median(ratios[f"{key}_bracketed"]) for key in ("panda", "paper", "distinct")
        },
        "batch_ratio_samples": {  # each repetition's ratio, in run order: the spread behind each median
            key: [round(x, 3) for x in ratios[name]]
            for key, name in (
                ("batch_panda_ratio", "panda"),
                ("batch_paper_ratio", "paper"),
                ("batch_distinct_panda_ratio", "distinct"),
            )
        }
        | {
            "bracketed": {
                key: [round(x, 3) for x in ratios[f"{key}_bracketed"]] for key in ("panda", "paper", "distinct")
            }
        },
        "batch_distinct_panda_ratio": statistics.median(ratios["distinct"]),
        "distinct_setup_ms": statistics.median(ratios["setup"]) * 1e3,
        "distinct_setup_aba_calls": statistics.median(ratios["setup_aba"]),
        "reproduce_seconds": reproduce_seconds,
        "reproduce_cold_seconds": reproduce_cold_seconds,
        "tuner_update_ratio": tuner_ratio,
        "tuner_seconds": {"update": tuner_update, "simulate": tuner_simulate},
        "baseline_us": {"aba_double_pendulum": med["aba2"] * 1e6, "aba_panda": med["aba7"] * 1e6},
        "step_us": {"paper": med["paper"] * 1e6, "panda": med["panda"] * 1e6},
        "scenarios_per_batch": n,
        "quick": quick,
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}, {__import__('os').cpu_count()} cores",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--quick", action="store_true", help="shorter runs (rougher figures)")
    parser.add_argument(
        "--batches-only", action="store_true", help="only the batch figures (no single runs, no reproduce)"
    )
    parser.add_argument(
        "--only",
        choices=("tuner_update_ratio", "identify"),
        default=None,
        help="measure this figure alone (seconds, not minutes); identify: the identification figures (identify_bench)",
    )
    args = parser.parse_args()
    if args.only == "identify":
        return print_identify(args)
    if args.only == "tuner_update_ratio":
        ratio, update, run = tuner_update_ratio(args.repeat)
        figures = {"tuner_update_ratio": ratio, "tuner_seconds": {"update": update, "simulate": run}}
        op, goal = TARGETS["tuner_update_ratio"]
        print(json.dumps(figures) if args.json else f"tuner_update_ratio {ratio:.2f} ({op} {goal:g}): {figures}")
        return
    figures = measure(args.repeat, args.quick, args.batches_only)
    if args.json:
        print(json.dumps(figures))
        return
    print(f"{'target':<22}{'measured':>14}{'goal':>14}  met")
    for key, (op, goal) in TARGETS.items():
        value = figures[key]
        met = value <= goal if op == "<=" else value >= goal
        if math.isnan(value):
            continue
        fmt = (lambda x: f"{x:,.0f}") if "rate" in key else (lambda x: f"{x:.2f}")
        samples = figures["batch_ratio_samples"].get(key)
        spread = f"  (runs {min(samples):.2f}-{max(samples):.2f}, {len(samples)} of them)" if samples else ""
        print(f"{key:<22}{fmt(value):>14}{op + ' ' + fmt(goal):>14}  {'yes' if met else 'NO'}{spread}")
    print(f"whole runs against floors before and after them: {figures['batch_ratios_bracketed']}")
    print(f"baselines [us/step]: {figures['baseline_us']}; pidrobust steps [us]: {figures['step_us']}")
    print(f"machine: {figures['machine']}")


def print_identify(args) -> None:
    """``--only identify``: the identification timings against their targets and the real-Panda table."""
    import sys

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from identify_bench import measure_identify

    figures = measure_identify(max(1, min(args.repeat, 3)))
    if args.json:
        print(json.dumps(figures))
        return
    for key, (op, goal) in IDENTIFY_TARGETS.items():
        met = figures[key] <= goal
        print(f"{key:<30}{figures[key]:>10.2f}{op + ' ' + format(goal, '.0f'):>10}  {'yes' if met else 'NO'}")
    print(f"CPU seconds: {figures['identify_cpu_seconds']}")
    real = figures["real_panda"]
    if real is None:
        print("real Panda: data not found (../shared/data/panda-gaz-2019 or PIDROBUST_DATA)")
        return
    print("real Panda (Gaz et al. 2019, RA-L 4(4)), RMS residual per joint on the last 40 % [N m]:")
    for name, values in real.items():
        print(f"  {name:<14}" + " ".join(f"{x:6.3f}" for x in values))


if __name__ == "__main__":
    main()
