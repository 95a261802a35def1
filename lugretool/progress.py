"""How a long job reports what it is doing: one-line messages and phases with a known amount of work.

The library and the commands call a :class:`Progress`; the CLI passes one that draws a bar per
phase on stderr, each phase on its own line. The default does nothing, so library calls stay
silent.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator


class Progress:
    """Callbacks of a long job. Subclass and override both methods to show them.

    ``status(message)`` is a line of its own (e.g. a notice that the model is being compiled).
    ``phase(label, total, unit)`` is a context manager around one phase of ``total`` units of
    work (simulated seconds, files, figures); its value is called with each increment done.
    Phases do not overlap: a job ends one before it starts the next or says a status line.
    """

    def status(self, message: str) -> None:
        """Say one line."""

    @contextlib.contextmanager
    def phase(self, label: str, total: float, unit: str = "") -> Iterator[Callable[[float], None]]:
        """Run one phase of ``total`` units; the value is called with each increment."""
        yield _ignore


def _ignore(amount: float) -> None:
    return None


#: the silent default
SILENT = Progress()
