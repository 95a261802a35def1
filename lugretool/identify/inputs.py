"""The logs an identification reads: each read as one task of an executor, in the order given,
and refused when the reader would have to guess a channel's unit."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from lugretool.errors import LogError
from lugretool.executor import SERIAL, Executor


class UnitGuessError(LogError):
    """A channel looks like another unit than assumed and its unit is not stated."""

    def __init__(self, channel: str, unit: str, message: str) -> None:
        super().__init__(message)
        self.channel, self.unit = channel, unit


def per_log(ex: Executor | None, function: Callable[[Any], Any], tasks: Sequence[Any], paths: Sequence[str]) -> list:
    """``[function(task) for task in tasks]``, one task per log of ``paths``, on the executor
    ``ex`` (None: in this process), in order; a log's error is raised as itself, named by the log
    (:meth:`lugretool.executor.Executor.map` with ``keep_errors``)."""
    ex = ex if ex is not None else Executor(SERIAL)
    return ex.map(function, list(tasks), names=[str(p) for p in paths], keep_errors=True)


def _read_one(task: tuple[str, Any, dict]) -> tuple[Any, list[str]]:
    """One log of :func:`read_logs` and the messages of its reader's notices."""
    from lugretool.logs import read_log
    from lugretool.logs.benchlog import UNIT

    path, mapping, stated = task
    log = read_log(path, mapping)
    for notice in log.notices:
        if notice.kind == UNIT and notice.channel not in stated:
            name, unit = notice.channel, notice.unit
            raise UnitGuessError(
                name,
                unit,
                f"{notice.message}; the identification will not guess: state the unit of {name!r} in "
                f"the mapping (e.g. {name}={unit}, or {name}={log.units.get(name, '')} if it is right)",
            )
    return log, log.warnings


def read_logs(paths: Sequence[str], mapping: Any, ex: Executor | None = None) -> tuple[list, list[str]]:
    """Read every log, one task per log on the executor ``ex`` (None: in this process); returns
    the logs and the messages of the reader's notices (:attr:`~lugretool.logs.BenchLog.notices`),
    in the order of ``paths``.

    Raises
    ------
    LogError
        When the reader judges a channel to be in another unit than the one assumed (a position
        that "looks like mm") and the mapping does not state that channel's unit: an
        identification does not guess.
    """
    from lugretool.logs.mapping import load_mapping

    stated = dict(getattr(load_mapping(mapping), "units", {}) or {})
    outputs = per_log(ex, _read_one, [(path, mapping, stated) for path in paths], paths)
    return [log for log, _ in outputs], [note for _, notes in outputs for note in notes]
