"""Recycled run memory: a buffer serves a new run only when nothing reads the old one, and runs on it
give the same numbers as on fresh memory."""

import gc

import numpy as np

from pidrobust.control.laws import make_controller
from pidrobust.model.trajectory import default_reference
from pidrobust.plant.friction import ViscousCoulomb
from pidrobust.sim import memory
from pidrobust.sim.memory import WorkspacePool
from pidrobust.sim.simulate import Scenario, simulate_batch

MB = 2**20


def test_a_buffer_returns_to_the_pool_only_when_its_last_view_is_gone():
    pool = WorkspacePool(max_bytes=512 * MB)
    a = pool.empty((64, MB // 8))  # 64 MB
    view = a[3, :10]
    del a
    gc.collect()
    assert pool.cached_bytes == 0, "a view still reads the buffer: it must not be handed out"
    del view
    assert pool.cached_bytes == 64 * MB
    b = pool.empty((60, MB // 8))  # fits: the same map again
    assert pool.cached_bytes == 0
    b[:] = 1.0
    c = pool.empty((60, MB // 8))  # the only map is in use: a new one
    c[:] = 2.0
    assert np.all(b == 1.0)


def test_the_pool_keeps_at_most_max_bytes_and_clear_releases_all():
    pool = WorkspacePool(max_bytes=100 * MB)
    arrays = [pool.empty((40 * MB // 8,)) for _ in range(3)]
    del arrays
    assert pool.cached_bytes == 80 * MB  # the third would exceed 100 MB: given back to the system
    too_big = pool.empty((200 * MB // 8,))
    del too_big
    assert pool.cached_bytes == 80 * MB
    pool.clear()
    assert pool.cached_bytes == 0


def test_small_requests_are_plain_numpy_and_not_pooled():
    pool = WorkspacePool(max_bytes=512 * MB)  # the default min_bytes
    small = pool.empty((10, 10))
    assert small.base is None
    del small
    assert pool.cached_bytes == 0


def test_runs_on_recycled_memory_equal_runs_on_fresh_memory_and_keep_earlier_results(monkeypatch):
    """A batch big enough to be pooled, run three times: the second and third reuse the first's
    memory once its Results are dropped; a Result kept alive is never overwritten."""
    from pidrobust.model.loader import load_robot

    ur5 = load_robot("ur5")
    reference = default_reference(ur5)
    scenarios = [
        Scenario(
            ur5,
            make_controller("robust-pid", kp=100.0, kv=20.0, gamma=1.0 + 0.01 * i, m_hat=0.1),
            reference,
            duration=0.5,
            dt=1e-3,
            friction=ViscousCoulomb(viscous=0.2, coulomb=1.0 + 0.1 * i),
        )
        for i in range(20)
    ]
    monkeypatch.setattr(memory, "POOL", WorkspacePool(max_bytes=512 * MB, min_bytes=0))
    kept = simulate_batch(scenarios)
    first_q = [r.q.copy() for r in kept]
    dropped = simulate_batch(scenarios)
    del dropped
    cached = memory.POOL.cached_bytes
    assert cached > 0, "the dropped run's memory should wait in the pool"
    again = simulate_batch(scenarios)  # on the dropped run's memory
    assert memory.POOL.cached_bytes < cached
    for r, q, k in zip(again, first_q, kept, strict=True):
        np.testing.assert_array_equal(r.q, q)
        np.testing.assert_array_equal(k.q, q)  # the kept run is untouched


def test_bad_sizes_are_refused_with_what_they_are():
    import pytest

    from pidrobust.exceptions import ParameterError

    with pytest.raises(ParameterError, match="max_bytes"):
        WorkspacePool(max_bytes="lots")
    with pytest.raises(ParameterError, match="min_bytes"):
        WorkspacePool(max_bytes=MB, min_bytes=-1)
