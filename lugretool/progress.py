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
phase. :func:`follow` runs a job on a thread of its own and draws its progress from the thread
that called it: the job's code only puts each increment on a queue, so that code meant for
worker threads (which must not write to the terminal) can still show how far it is.
"""

from __future__ import annotations

import contextlib
import contextvars
import queue
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")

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


#: how often the thread that follows a job looks whether it ended [s]
_POLL = 0.05


def follow(job: Callable[[Advance], T], progress: Progress, label: str, total: float, unit: str = "") -> T:
    """Run ``job(advance)`` on a thread of its own while this thread shows its progress: the phase
    ``label`` of ``total`` units of ``progress``, advanced by each increment the job reports.

    The job's ``advance`` only puts the increment on a thread-safe queue (no I/O, no state of
    the process): this thread takes them off and advances the phase, so that only the calling
    (main) thread writes to the terminal. The job's result is returned, and its exception
    raised, here; the progress shown changes nothing in the result.
    """
    increments: queue.SimpleQueue[float] = queue.SimpleQueue()
    outcome: dict[str, Any] = {}

    def run() -> None:
        try:
            outcome["value"] = job(increments.put)
        except BaseException as err:  # raised on the calling thread
            outcome["error"] = err

    context = contextvars.copy_context()  # (the command's context variables, as on this thread)
    thread = threading.Thread(target=context.run, args=(run,), name=f"lugretool: {label}", daemon=True)
    with progress.phase(label, total, unit) as advance:
        thread.start()
        while thread.is_alive():
            with contextlib.suppress(queue.Empty):
                advance(increments.get(timeout=_POLL))
        thread.join()
        while not increments.empty():  # (what it reported as it ended)
            advance(increments.get())
        if "error" in outcome:
            raise outcome["error"]
    return outcome["value"]
