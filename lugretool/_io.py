"""Atomic output: write to a temporary file beside the target, then rename over it.

A crash, a full disk or an exception while writing never leaves a half-written file under the
final name, and never touches an existing file there until the new one is complete. JSON goes
through :func:`write_json`, whose :func:`json_safe` is the one sanitizer of the package.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from lugretool.errors import LugretoolError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temporary_beside(path: Path, error: type[LugretoolError]) -> tuple[int, Path]:
    directory = path.parent if str(path.parent) else Path(".")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=directory)
        # mkstemp creates the file private (0600); give it the permissions open() would
        os.chmod(name, 0o666 & ~_umask())
    except OSError as err:
        raise error(f"cannot write {path}: {err.strerror or err}") from None
    return handle, Path(name)


@contextlib.contextmanager
def atomic_path(path: Path, error: type[LugretoolError] = LugretoolError) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s directory; rename it to ``path`` on success.

    For writers that want a file name (matplotlib's ``savefig``). On any exception the
    temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    handle, temporary = _temporary_beside(path, error)
    os.close(handle)
    try:
        yield temporary
        os.replace(temporary, path)
    except OSError as err:
        temporary.unlink(missing_ok=True)
        raise error(f"cannot write {path}: {err.strerror or err}") from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def atomic_write_with(
    path: str | Path, write: Callable[[BinaryIO], object], error: type[LugretoolError] = LugretoolError
) -> Path:
    """Call ``write(f)`` on a temporary binary file beside ``path``, fsync it, then rename it
    onto ``path``. On any failure the temporary file is removed."""
    with atomic_path(Path(path), error) as temporary, open(temporary, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes, error: type[LugretoolError] = LugretoolError) -> Path:
    return atomic_write_with(path, lambda f: f.write(data), error)


def atomic_write_text(path: str | Path, text: str, error: type[LugretoolError] = LugretoolError) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"), error)


def json_safe(value: Any, infinity_as_text: bool = False) -> Any:
    """``value`` made JSON-compatible: dict keys as strings, tuples as lists, numpy scalars as
    Python numbers, and non-finite floats (JSON has none) as ``None``.

    With ``infinity_as_text``, +-inf become the strings ``"inf"``/``"-inf"`` instead, which
    :func:`lugretool.params.setup_from_dict` reads back (parameters carried by a log).
    """
    if isinstance(value, np.floating | np.integer | np.bool_):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        if infinity_as_text and math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return None
    if isinstance(value, dict):
        return {str(k): json_safe(v, infinity_as_text) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v, infinity_as_text) for v in value]
    return value


def write_json(data: Any, path: str | Path, error: type[LugretoolError] = LugretoolError) -> Path:
    """Write ``json_safe(data)`` atomically, indented, with a final newline."""
    return atomic_write_text(path, json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n", error)
