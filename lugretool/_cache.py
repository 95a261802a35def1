"""Where numba caches lugretool's compiled functions: the one choice that changes the process.

Numba caches compiled functions beside the source files and, where the package directory
cannot be written (a read-only install: system site-packages, a container image), in a
per-user directory of its own. :func:`configure_cache` sends the cache of a read-only install
to ``~/.cache/lugretool/numba`` instead (``$XDG_CACHE_HOME/lugretool/numba``) by setting
``NUMBA_CACHE_DIR``; a ``NUMBA_CACHE_DIR`` the user set is left alone. The command line calls
it first thing (:func:`lugretool.cli.main`); a script that wants the same calls
``lugretool.configure_cache()`` before it imports the modules that compile (``lugretool.sim``,
``lugretool.replay``, ...). Importing lugretool does not call it. This module imports no numba,
so that the command line's start stays quick.
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping
from pathlib import Path

#: the package directory, beside whose sources numba caches by default
PACKAGE_DIR = Path(__file__).resolve().parent


def _writable(directory: Path) -> bool:
    """Whether ``directory`` can be written, or created under its nearest existing ancestor;
    judged from permissions, without writing anything."""
    for candidate in (directory, *directory.parents):
        if candidate.exists():
            return candidate.is_dir() and os.access(candidate, os.W_OK | os.X_OK)
    return False


def user_cache_dir(environ: MutableMapping[str, str] | None = None) -> Path:
    """The per-user cache of lugretool's compiled functions: ``$XDG_CACHE_HOME/lugretool/numba``,
    by default ``~/.cache/lugretool/numba``."""
    environ = os.environ if environ is None else environ
    base = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "lugretool" / "numba"


def configure_cache(environ: MutableMapping[str, str] | None = None) -> bool:
    """Choose where numba caches lugretool's compiled functions; return whether it can cache.

    A ``NUMBA_CACHE_DIR`` the user set is kept; a writable package directory keeps the cache
    beside the sources; otherwise ``NUMBA_CACHE_DIR`` becomes :func:`user_cache_dir` when that
    can be created (the only change lugretool makes to ``os.environ``), and numba rereads it.
    It applies to the compiled functions of the modules imported after the call: the command
    line calls it before it imports any. ``environ`` (default ``os.environ``) is the
    environment to read and change.
    """
    environ = os.environ if environ is None else environ
    if environ.get("NUMBA_CACHE_DIR"):
        return True
    if _writable(PACKAGE_DIR / "__pycache__"):
        return True
    user_dir = user_cache_dir(environ)
    if _writable(user_dir):
        environ["NUMBA_CACHE_DIR"] = str(user_dir)
        config = sys.modules.get("numba.core.config")
        if environ is os.environ and config is not None:
            config.reload_config()
        return True
    return False
