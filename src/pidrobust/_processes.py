"""Worker processes that behave: the one initializer every pool of pidrobust's uses, and the
stop of a server's whole process tree (``pidrobust tune``: Voila, its kernels, their viewers)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

__all__ = ["alive", "descendants", "die_with_parent", "stop_tree"]

#: Linux prctl option: the signal a process gets when its parent dies.
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Worker initializer: SIGKILL when the parent dies (Linux), even by SIGKILL; Ctrl-C is the
    parent's to handle (the workers would each print a traceback); SIGTERM ends a worker quietly
    (not the command's handler, which a forked worker inherits)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)


def descendants(pid: int) -> list[int]:
    """The process ids of every descendant of ``pid`` (children first), read from Linux's /proc;
    empty where there is no /proc."""
    children: dict[int, list[int]] = {}
    try:
        entries = os.listdir("/proc")
    except OSError:
        return []
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="utf-8", errors="replace") as f:
                stat = f.read()
        except OSError:  # exited meanwhile
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])  # the name in parentheses may hold spaces
        children.setdefault(ppid, []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(0), []):
            out.append(child)
            todo.append(child)
    return out


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, exited but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="utf-8", errors="replace") as f:
            return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False
    except OSError:  # no /proc: ask the kernel
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True


def stop_tree(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """Stop ``proc`` and every process it started: SIGTERM to ``proc`` (a server shuts its
    children down), then SIGTERM and after ``timeout`` [s] SIGKILL to whatever of the tree still
    runs. The tree is read before the first signal, so children started in sessions of their own
    (Jupyter kernels) are found by their process ids."""
    tree = descendants(proc.pid)
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    for sig in (signal.SIGTERM, signal.SIGKILL):
        left = [pid for pid in tree if alive(pid)]
        for pid in left:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + timeout
        while left and time.monotonic() < deadline:
            time.sleep(0.05)
            left = [pid for pid in left if alive(pid)]
        if not left:
            return
