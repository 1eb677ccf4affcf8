"""numba's ``njit`` with an on-disk cache where one can be written, compiled in memory elsewhere.

Every compiled function of ``uavsurv_envs`` and ``baselines`` is decorated with :func:`njit`
(never ``numba.njit(cache=True)`` directly). numba caches compiled code beside the source file
(``__pycache__``), in ``NUMBA_CACHE_DIR`` or in the user's cache directory; where none of them
is writable (a read-only install, a sandbox) ``numba.njit(cache=True)`` raises at *decoration*,
that is when the module is imported: ``RuntimeError: cannot cache function ...: no locator
available``. :func:`njit` then decorates with ``cache=False`` instead: the function works the
same and is compiled at its first call in each process, and one :class:`NumbaCacheWarning`
per process says so.

numba stays optional here: without it the functions are returned undecorated (plain Python,
as the numpy references that call them expect).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

_warned = False


class NumbaCacheWarning(RuntimeWarning):
    """numba found no writable cache location: compiled code is not kept between processes."""


def _is_no_locator(error: RuntimeError) -> bool:
    return "no locator available" in str(error)


def _warn_once(error: RuntimeError, func: Callable) -> None:
    """Warn (once per process), at the decorated function's definition."""
    global _warned
    if _warned:
        return
    _warned = True
    code = func.__code__
    warnings.warn_explicit(
        f"numba cannot cache compiled code ({error}); compiling in memory instead, so every "
        "process compiles again. Set NUMBA_CACHE_DIR to a writable directory to keep it.",
        NumbaCacheWarning,
        code.co_filename,
        code.co_firstlineno,
        module=func.__module__,
    )


def njit(func: Callable | None = None, /, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)``, or ``cache=False`` with one warning where numba
    has no writable cache location (module docstring).

    Used bare (``@njit``) or with numba's options (``@njit(inline="always", nogil=True)``);
    ``cache`` defaults to True.
    """
    if func is None:
        return lambda f: njit(f, **options)
    try:
        import numba
    except ImportError:  # numba is a core dependency; the numpy references run without it
        return func
    options.setdefault("cache", True)
    try:
        return numba.njit(**options)(func)
    except RuntimeError as error:
        if not (options["cache"] and _is_no_locator(error)):
            raise
        _warn_once(error, func)
        return numba.njit(**{**options, "cache": False})(func)
