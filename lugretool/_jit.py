"""Numba set-up: where the compiled-function cache lives, and the one decorator used everywhere.

Numba writes its cache beside the source files. In a read-only install (system site-packages,
a container image) that fails, so before numba is imported we point ``NUMBA_CACHE_DIR`` to a
per-user cache directory; if that is not writable either, caching is switched off. A user who
sets ``NUMBA_CACHE_DIR`` themselves is left alone.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast, overload


def _writable(directory: Path) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory):
            pass
    except OSError:
        return False
    return True


def _configure_cache() -> bool:
    """Return whether numba may cache compiled functions."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return True
    package_dir = Path(__file__).resolve().parent
    if _writable(package_dir / "__pycache__"):
        return True
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    user_dir = Path(base) / "lugretool" / "numba"
    if _writable(user_dir):
        os.environ["NUMBA_CACHE_DIR"] = str(user_dir)
        return True
    return False


CACHE = _configure_cache()

import numba  # noqa: E402  (must come after the cache directory is chosen)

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


def needs_compile(*dispatchers: object) -> bool:
    """Whether calling any of ``dispatchers`` (jitted functions) will compile first.

    Cheap: a function compiled in this process, or with an up-to-date entry in numba's cache
    index (same source stamp and numba version), does not compile. A caller that wants to
    announce a slow first run asks this before the call.
    """
    for dispatcher in dispatchers:
        if getattr(dispatcher, "overloads", None):
            continue
        cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
        if cache_file is None:  # caching is off: every process compiles
            return True
        try:
            if not cache_file._load_index():  # {} when missing, stale or from another numba
                return True
        except Exception:  # an unreadable index is recompiled by numba as well
            return True
    return False
