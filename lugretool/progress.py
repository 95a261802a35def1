"""How a long job reports what it is doing: the one progress protocol of the library.

Every entry point that runs a long job (:func:`lugretool.sim.run.simulate`,
:func:`lugretool.sim.protocol.run_protocol`, :func:`lugretool.sweep.run.run_sweep`,
:func:`lugretool.check.check`, ...) takes ``progress``: an object with the two methods of
:class:`Progress`. ``status(message)`` is a line of its own (a notice that the model is being
compiled, the estimate of a sweep, the entry being checked); ``phase(label, total, unit)`` is a
context manager around one phase of ``total`` units of work (simulated seconds, runs, files,
figures) whose value, an :data:`Advance`, is called with each increment done. Phases do not
overlap: a job ends one before it starts the next or says a status line.

The CLI passes one that draws a bar per phase on stderr; the default, :data:`SILENT`, does
nothing, so library calls stay silent. :func:`within` makes the phases of a job that runs inside
a phase of another (the runs of a protocol inside its one "simulating" phase) advance that
phase.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

#: what a phase's context manager yields: called with each increment of work done [unit of the phase]
Advance = Callable[[float], None]


class Progress:
    """Callbacks of a long job. Subclass and override both methods to show them.

    ``status(message)`` is a line of its own. ``phase(label, total, unit)`` is a context
    manager around one phase of ``total`` units of work (simulated seconds, runs, files,
    figures); its value is called with each increment done.
    """

    def status(self, message: str) -> None:
        """Say one line."""

    @contextlib.contextmanager
    def phase(self, label: str, total: float, unit: str = "") -> Iterator[Advance]:
        """Run one phase of ``total`` units; the value is called with each increment."""
        yield _ignore


def _ignore(amount: float) -> None:
    return None


#: the silent default
SILENT = Progress()


class _Within(Progress):
    """A progress whose phases advance one phase of another (see :func:`within`)."""

    def __init__(self, advance: Advance, parent: Progress) -> None:
        self._advance = advance
        self._parent = parent

    def status(self, message: str) -> None:
        self._parent.status(message)

    @contextlib.contextmanager
    def phase(self, label: str, total: float, unit: str = "") -> Iterator[Advance]:
        yield self._advance


def within(advance: Advance, parent: Progress | None = None) -> Progress:
    """A :class:`Progress` for a job run inside an open phase of ``parent``: the job's phases
    advance that phase (through ``advance``) instead of opening their own; its status lines go
    to ``parent``."""
    return _Within(advance, parent or SILENT)
