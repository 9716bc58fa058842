"""numba's ``njit`` that works where its cache cannot be written.

``@njit(cache=True)`` raises ``RuntimeError: cannot cache function ...: no locator available``
when neither the package's ``__pycache__`` nor the user's cache folder (``$HOME/.cache`` or
``NUMBA_CACHE_DIR``) can be written (a read-only install and HOME). This decorator compiles such
a function without the on-disk cache instead: the first run compiles, nothing else changes.
"""

from __future__ import annotations

import numba

__all__ = ["njit"]


def njit(**options):
    """``numba.njit(**options)``; with ``cache=True`` where no cache can be written, ``cache=False``."""

    def decorate(func):
        try:
            return numba.njit(**options)(func)
        except RuntimeError as exc:
            if not options.get("cache") or "cannot cache" not in str(exc):
                raise
            return numba.njit(**{**options, "cache": False})(func)

    return decorate
