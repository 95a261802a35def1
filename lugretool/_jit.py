"""Numba set-up: whether the compiled functions are cached, and the one decorator used everywhere.

Numba caches compiled functions beside the source files (``__pycache__``) and, where that
directory cannot be written (a read-only install: system site-packages, a container image), in
a per-user directory of its own. Importing lugretool changes nothing in the process and
writes nothing: whether caching is possible at all is judged from the permissions of those
directories (:data:`CACHE`; off when neither can be written). Where the cache goes is chosen by
:func:`lugretool._cache.configure_cache`, which the command line calls first thing.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast, overload

import numba

from lugretool._cache import PACKAGE_DIR, _writable


def _numba_user_dir() -> Path:
    """The per-user directory numba falls back to when the package directory is read-only."""
    from numba.misc.appdirs import AppDirs

    return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def _cache_possible() -> bool:
    """Whether numba can cache: a directory of the user's, the package's or numba's own per-user
    one can be written (judged, not tried)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return True
    return _writable(PACKAGE_DIR / "__pycache__") or _writable(_numba_user_dir())


#: whether compiled functions are cached (see the module docstring)
CACHE = _cache_possible()

F = TypeVar("F", bound=Callable[..., Any])


@overload
def jit(function: F, *, inline: bool = False) -> F: ...


@overload
def jit(function: None = None, *, inline: bool = False) -> Callable[[F], F]: ...


def jit(function: F | None = None, *, inline: bool = False) -> F | Callable[[F], F]:
    """Compile ``function`` in nopython mode; the plain Python version stays at ``.py_func``.

    Compiled functions release the GIL while they run (``nogil``): they touch no Python
    object, and a local cluster whose workers are threads of one process
    (:func:`lugretool.executor.executor` with ``threads=True``) runs its simulations side by
    side. Numba's cache keys a compiled function on its source file and signature, not on these
    options: after changing them, clear the cache (the ``*.nbi``/``*.nbc`` files) or numba loads
    code compiled with the old ones.

    ``inline=True`` inlines the function into jitted callers at numba's IR level, which
    removes the per-call overhead (argument structs, array reference counting) from the
    innermost loops; use it for the small scalar equations.

    For type checkers the compiled function keeps the signature of ``function`` (a numba
    dispatcher is called like the function it compiles).
    """

    def compile_(f: F) -> F:
        dispatcher = numba.njit(
            cache=CACHE, nogil=True, fastmath=False, error_model="numpy", inline="always" if inline else "never"
        )(f)
        return cast(F, dispatcher)

    if function is None:
        return compile_
    return compile_(function)


def _cache_index(dispatcher: Any) -> dict | None:
    """The entries of ``dispatcher``'s numba cache index ({} when missing, stale or from another
    numba), or None when caching is off or the index is unreadable (numba recompiles then too)."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None:  # caching is off: every process compiles
        return None
    try:
        return cache_file._load_index()
    except Exception:
        return None


def needs_compile(*dispatchers: object) -> bool:
    """Whether calling any of ``dispatchers`` (jitted functions) will compile first.

    Cheap: a function compiled in this process, or with an up-to-date entry in numba's cache
    index (same source stamp and numba version), does not compile. A caller that wants to
    announce a slow first run asks this before the call.
    """
    return any(
        not getattr(dispatcher, "overloads", None) and not _cache_index(dispatcher) for dispatcher in dispatchers
    )


def needs_compile_for(dispatcher: Any, *args: object) -> bool:
    """Whether calling the jitted function ``dispatcher`` with ``args`` will compile first: no
    code for the argument types these make, neither in this process nor in numba's cache (where
    :func:`needs_compile` asks for any code of the function: a function compiled for one set of
    types compiles again for another)."""
    try:
        types = tuple(dispatcher.typeof_pyval(arg) for arg in args)
    except Exception:  # a value numba cannot type: the call would fail itself
        return True
    if types in dispatcher.overloads:
        return False
    index = _cache_index(dispatcher)
    return index is None or dispatcher._cache._index_key(types, dispatcher.targetctx.codegen()) not in index
