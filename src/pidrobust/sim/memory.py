"""Recycled run memory: a run's workspace comes from the buffer of an earlier run whose Results are gone.

A run writes its log into fresh memory, and the first write to each fresh page makes the operating
system zero it. On this project's virtual machines that costs about 0.3 GB/s (``clear_page`` was
13 % of a 1000-row Panda batch's time, more than the compiled step): 0.8 us per row-step of a
7-joint log, a whole ``pinocchio.aba`` call. A study runs batch after batch (sweeps, Monte Carlo
chunks) and drops each batch's Results after measuring them, so the memory of the last batch can
serve the next one, already mapped.

`WorkspacePool.empty` hands out a float64 array over an anonymous memory map. The map returns to
the pool when the array and every view of it are gone (a ``weakref.finalize`` on the array that
owns the views: the Results' logs are views of the run's workspace), never while a Result still
reads it. The pool keeps at most ``max_bytes`` of maps (the default `POOL`: 2 GiB or 1/8 of the
machine's memory, whichever is smaller, read when a run first asks for pooled memory, not at
import; `WorkspacePool.clear` gives them back to the system). The
contents of a recycled buffer are undefined, as those of ``numpy.empty``: the workspace zeroes
what it reads before writing it.
"""

from __future__ import annotations

import math
import mmap
import os
import threading
import weakref

import numpy as np

from pidrobust._checks import integer

__all__ = ["POOL", "WorkspacePool"]

#: Requests below this size [bytes] use numpy.empty by default (small runs: nothing to gain).
MIN_POOLED_BYTES = 32 * 2**20


class WorkspacePool:
    """Memory maps of finished runs, handed out again as float64 arrays (thread-safe).

    Args:
        max_bytes: the most memory [bytes] the pool keeps while no run uses it; None: 2 GiB or
            1/8 of the machine's memory, whichever is smaller, worked out on first use.
        min_bytes: smaller requests [bytes] get a plain ``numpy.empty`` (nothing to gain).
    """

    def __init__(self, max_bytes: int | None = None, min_bytes: int = MIN_POOLED_BYTES):
        self._max_bytes = (
            None
            if max_bytes is None
            else integer(max_bytes, "max_bytes (the most memory the pool keeps) [bytes]", minimum=0)
        )
        self.min_bytes = integer(min_bytes, "min_bytes (the smallest request it serves) [bytes]", minimum=0)
        self._free: list[mmap.mmap] = []  # oldest first
        self._lock = threading.Lock()

    @property
    def max_bytes(self) -> int:
        """The most memory [bytes] the pool keeps (the machine's share, read on first use when not given)."""
        if self._max_bytes is None:
            self._max_bytes = _default_max_bytes()
        return self._max_bytes

    @property
    def cached_bytes(self) -> int:
        """Bytes held for later runs."""
        with self._lock:
            return sum(len(m) for m in self._free)

    def empty(self, shape: tuple[int, ...]) -> np.ndarray:
        """A C-contiguous float64 array of ``shape`` with undefined contents (as ``numpy.empty``),
        over a recycled map when one fits (at least as large, at most 4x), else over a new one."""
        nbytes = 8 * math.prod(shape)
        if nbytes < self.min_bytes:
            return np.empty(shape)
        buffer = self._take(nbytes)
        if buffer is None:
            buffer = mmap.mmap(-1, nbytes)
            if hasattr(mmap, "MADV_HUGEPAGE"):  # fewer page faults on first touch, as numpy asks
                buffer.madvise(mmap.MADV_HUGEPAGE)
        owner = np.frombuffer(buffer, dtype=np.float64, count=nbytes // 8)
        weakref.finalize(owner, self._give_back, buffer)
        return owner.reshape(shape)

    def clear(self) -> None:
        """Give every cached map back to the operating system."""
        with self._lock:
            free, self._free = self._free, []
        for buffer in free:
            _close(buffer)

    def _take(self, nbytes: int) -> mmap.mmap | None:
        with self._lock:
            fits = [m for m in self._free if nbytes <= len(m) <= 4 * nbytes]
            if not fits:
                return None
            best = min(fits, key=len)
            self._free.remove(best)
            return best

    def _give_back(self, buffer: mmap.mmap) -> None:
        if len(buffer) > self.max_bytes:
            _close(buffer)
            return
        with self._lock:
            self._free.append(buffer)
            while sum(len(m) for m in self._free) > self.max_bytes:
                _close(self._free.pop(0))


def _close(buffer: mmap.mmap) -> None:
    """Unmap now; a map something still exports (never ours: its array is gone) is left to the GC."""
    try:
        buffer.close()
    except BufferError:
        pass


def _default_max_bytes() -> int:
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        physical = 16 * 2**30
    return min(2 * 2**30, physical // 8)


#: The pool every run's workspace comes from (its size read on first use).
POOL = WorkspacePool()
