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

A cached function is valid only while the compiled code it calls is unchanged: numba keys its
cache on the function's own source file, yet the compiled steps are composed of helpers
inlined from other modules (``search.stage_kernels`` and ``merge_kernels`` into
``search.kernels``, ``_core.reflection`` into the multi-scale step, ``_core.pcg64`` into DCS's
kernels), so an edited helper would leave the callers' cached code stale. :func:`njit` therefore
adds to every cache's stamp a digest of all the modules with compiled code of the function's
package and of ``uavsurv_envs`` (:func:`compiled_sources_digest`): an edit of any of them
compiles again.
"""

from __future__ import annotations

import functools
import hashlib
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

_warned = False
_stamp_warned = False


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


def _package_root(path: Path) -> Path:
    """The top folder of the package ``path`` is in (the last parent with an ``__init__.py``)."""
    root = path.parent
    while (root.parent / "__init__.py").exists():
        root = root.parent
    return root


@functools.cache
def _folder_digest(root: Path) -> str:
    """SHA-256 over the names and contents of the modules under ``root`` with compiled code."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" in text:
            digest.update(str(path.relative_to(root)).encode() + b"\0" + text + b"\0")
    return digest.hexdigest()


def compiled_sources_digest(source_file: str | Path) -> str:
    """The digest of the compiled modules of ``source_file``'s package and of ``uavsurv_envs``
    (module docstring), computed once per process and folder."""
    roots = {_package_root(Path(__file__).resolve()), _package_root(Path(source_file).resolve())}
    return "+".join(_folder_digest(root) for root in sorted(roots))


def _stamp_dependencies(dispatcher: Any, func: Callable) -> None:
    """Add :func:`compiled_sources_digest` to the dispatcher's cache stamp (numba's
    ``IndexDataCacheFile`` compares the stamp it saved with the current one when it loads)."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    stamp = getattr(cache_file, "_source_stamp", None)
    if cache_file is None or stamp is None:  # numba's internals moved: say so, never silently
        global _stamp_warned
        if not _stamp_warned:
            _stamp_warned = True
            warnings.warn(
                "numba's cache stamp was not found (numba's internals changed): cached code of "
                "functions that inline helpers from other modules may be stale after an edit; "
                "clear the __pycache__ folders after editing compiled code",
                NumbaCacheWarning,
                stacklevel=3,
            )
        return
    cache_file._source_stamp = (stamp, compiled_sources_digest(func.__code__.co_filename))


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
        dispatcher = numba.njit(**options)(func)
    except RuntimeError as error:
        if not (options["cache"] and _is_no_locator(error)):
            raise
        _warn_once(error, func)
        return numba.njit(**{**options, "cache": False})(func)
    if options["cache"]:
        _stamp_dependencies(dispatcher, func)
    return dispatcher
