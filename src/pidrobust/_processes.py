"""Worker processes that behave: the one initializer every pool of pidrobust's uses."""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["die_with_parent"]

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
