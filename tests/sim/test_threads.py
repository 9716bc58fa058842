"""Simulations on several threads at once change nothing of one another: no run state in module
globals, on the caller's objects or in the garbage collector's switch."""

from __future__ import annotations

import gc
import threading

import numpy as np

import pidrobust
from pidrobust.control.laws import PID, make_controller
from pidrobust.dynamics import stability
from pidrobust.plant.friction import Dahl, ViscousCoulomb
from pidrobust.sim.memory import WorkspacePool
from pidrobust.sim.simulate import Scenario, simulate, simulate_batch
from pidrobust.studies.paper import cases


class _UserPID(PID):
    """A user's law (a subclass, even of a built-in law, runs through the generic path): the run's
    period and limit come from ``reset``."""

    name = "user-pid"


def _scenarios(robot):
    """Scenarios that differ in law, friction, period and limit; one user law object shared by two."""
    ref = cases.trajectory()
    shared = _UserPID(Kp=300.0, Ki=0.0, Kd=30.0)
    return [
        Scenario(robot, make_controller("robust-pid"), ref, duration=0.3, friction=Dahl(sigma0=50.0, coulomb=0.5)),
        Scenario(robot, shared, ref, duration=0.3, control_period=2e-4, torque_limit=[30.0, 10.0]),
        Scenario(robot, shared, ref, duration=0.3, control_period=5e-4),
        Scenario(
            robot,
            make_controller("computed-torque", nominal=robot.copy()),
            ref,
            duration=0.3,
            friction=ViscousCoulomb(viscous=0.1, coulomb=0.3),
        ),
    ]


def _arrays(result):
    return [np.array(getattr(result, name)) for name in ("t", "q", "v", "tau", "tau_friction")]


def _same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(_arrays(a), _arrays(b), strict=True))


def test_runs_on_worker_threads_equal_their_runs_alone_bit_for_bit():
    """Worker threads running simulate and simulate_batch of other scenarios while this thread runs
    simulate: every result equals the same run made alone, bit for bit, and the caller's law object
    and the garbage collector's switch are as they were."""
    robot = pidrobust.load_robot("paper")
    scenarios = _scenarios(robot)
    alone = [simulate(s) for s in scenarios]
    batch_alone = simulate_batch([scenarios[0], scenarios[0]])
    shared = scenarios[1].controller
    assert "_period" not in vars(shared) or vars(shared)["_period"] is None, "reset wrote on the caller's object"
    enabled = gc.isenabled()
    out: dict = {}
    errors: list = []

    def worker(name, fn):
        try:
            out[name] = [fn() for _ in range(3)]
        except BaseException as exc:  # noqa: BLE001 - reported by the main thread
            errors.append(exc)

    threads = [
        threading.Thread(target=worker, args=(f"single{i}", lambda i=i: simulate(scenarios[i]))) for i in (1, 2, 3)
    ]
    threads.append(threading.Thread(target=worker, args=("batch", lambda: simulate_batch([scenarios[0]] * 2))))
    for t in threads:
        t.start()
    here = [simulate(scenarios[0]) for _ in range(3)]
    for t in threads:
        t.join()
    assert not errors, errors
    assert all(_same(r, alone[0]) for r in here)
    for i in (1, 2, 3):
        assert all(_same(r, alone[i]) for r in out[f"single{i}"]), f"scenario {i} moved on its thread"
    assert all(_same(r, b) for rs in out["batch"] for r, b in zip(rs, batch_alone, strict=True))
    assert gc.isenabled() == enabled
    assert vars(shared).get("_period") is None and vars(shared).get("_limit") is None


def test_the_model_cache_is_one_bounded_object_with_clear():
    """The stability queries keep their model-derived values in stability.CACHE: bounded tables,
    emptied by clear(), answered the same after it."""
    robot = pidrobust.load_robot("paper")
    s = _scenarios(robot)[0]
    before = stability.stability_limit(robot, s.controller, s.trajectory, 0.3)
    assert stability.CACHE.lengths()["mass"] >= 1
    stability.CACHE.clear()
    assert set(stability.CACHE.lengths().values()) == {0}
    assert stability.stability_limit(robot, s.controller, s.trajectory, 0.3) == before
    small = stability.ModelCache({"limit": 2, "families": 1})
    for k in range(5):
        small.put("limit", k, float(k))
        small.add_member(("family", k), (k,))
        small.add_member(("family", k), (k + 1,))
    assert small.lengths()["limit"] == 2 and small.get("limit", 4) == 4.0 and small.get("limit", 0) is None
    assert small.members(("family", 4)) == [(4,), (5,)] and small.members(("family", 0)) == []


def test_the_memory_pool_reads_the_machines_size_on_first_use():
    """A pool made without a size works it out when first asked, not when made."""
    pool = WorkspacePool()
    assert pool._max_bytes is None
    assert 0 < pool.max_bytes <= 2 * 2**30 and pool._max_bytes == pool.max_bytes
