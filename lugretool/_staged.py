"""Atomic writes held back until a whole job has succeeded.

Inside :meth:`Staged.active`, every atomic write of a regular file
(:func:`lugretool._io.atomic_path` and the helpers built on it) leaves its finished, fsynced
temporary file beside its path instead of renaming it over the path; :meth:`Staged.commit`
renames them all, in the order they were written, and :meth:`Staged.discard` removes them.
The protocol writes each gain set's files on a thread while the next gain set simulates, and
puts them in place only once every gain set has run: a run that fails leaves the output
directory as it was.

The scope is a context variable, so it covers the thread (or copied context) that entered it
and nothing else in the process. One :class:`Staged` is filled by one thread at a time; the
thread that commits or discards it must have waited for that thread first (e.g. through its
future).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from lugretool.errors import LugretoolError

#: the scope of the running thread's atomic writes (None: writes are put in place at once)
_STAGED: contextvars.ContextVar[Staged | None] = contextvars.ContextVar("staged_writes", default=None)


@dataclass(frozen=True)
class _File:
    temporary: Path
    target: Path
    path: Path
    error: type[LugretoolError]
    #: the set of temporary files the signal handler removes (None: no handler active)
    live: set[Path] | None


def current() -> Staged | None:
    """The scope the running thread's atomic writes are staged in, if any."""
    return _STAGED.get()


class Staged:
    """Files written to temporary names, put in place together by :meth:`commit`."""

    def __init__(self) -> None:
        self._files: list[_File] = []

    @contextlib.contextmanager
    def active(self) -> Iterator[Staged]:
        """Stage the atomic writes of the block; on an exception, discard what it staged."""
        token = _STAGED.set(self)
        try:
            yield self
        except BaseException:
            self.discard()
            raise
        finally:
            _STAGED.reset(token)

    def add(
        self, temporary: Path, target: Path, path: Path, error: type[LugretoolError], live: set[Path] | None
    ) -> None:
        """Hold ``temporary`` (complete) for ``target``, the regular file ``path`` names;
        ``live``: the signal handler's set, which keeps ``temporary`` until it is committed."""
        self._files.append(_File(temporary, target, path, error, live))

    @property
    def paths(self) -> list[Path]:
        """The paths written so far, in order."""
        return [f.path for f in self._files]

    def commit(self) -> list[Path]:
        """Rename every staged file over its path, in order; return the paths. On a failure
        the files not yet renamed are removed and the error names the path."""
        done = []
        while self._files:
            f = self._files.pop(0)
            try:
                os.replace(f.temporary, f.target)
            except OSError as err:
                _remove(f)
                self.discard()
                raise f.error(f"cannot write {f.path}: {err.strerror or err}") from None
            if f.live is not None:
                f.live.discard(f.temporary)
            done.append(f.path)
        return done

    def discard(self) -> None:
        """Remove every staged file that was not committed."""
        while self._files:
            _remove(self._files.pop())


def _remove(f: _File) -> None:
    f.temporary.unlink(missing_ok=True)
    if f.live is not None:
        f.live.discard(f.temporary)
