"""What every CLI command shares: turning a LugretoolError into one line and an exit code."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from typing import TypeVar

import typer

from lugretool.errors import LugretoolError

F = TypeVar("F", bound=Callable)


def reports_errors(command: F) -> F:
    """Wrap a typer command so that a ``LugretoolError`` prints ``error: ...`` and exits.

    Exit 1 is bad input, 2 bad usage (the error's ``exit_code``); the notices of the log the
    error is about come first, as ``warning: ...``. Anything else is a bug in lugretool and
    keeps its traceback.
    """

    import inspect

    has_ignore_crc = "ignore_crc" in inspect.signature(command).parameters

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except LugretoolError as err:
            warn_notices(err.notices)
            typer.echo(f"error: {message(err, has_ignore_crc)}", err=True)
            raise typer.Exit(err.exit_code) from None
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]


def message(err: LugretoolError, has_ignore_crc: bool = False) -> str:
    """The line an error prints on the command line: a damaged log's remedy names the command's
    ``--ignore-crc`` where it has one, else the command that salvages the file."""
    from lugretool.errors import DamagedLogError

    if not isinstance(err, DamagedLogError):
        return str(err)
    if has_ignore_crc:
        return f"{err.problem}; pass --ignore-crc to {err.remedy}"
    return f"{err.problem} (the file is damaged: 'lugretool logs recover --ignore-crc IN OUT' writes what is readable)"


def to_stdout(paths) -> bool:
    """Whether one of ``paths`` is standard output (``-``, ``/dev/stdout``): the command's own
    text then goes to stderr, so that the file can be piped."""
    import sys

    from lugretool._io import standard_stream

    return any(path is not None and standard_stream(path) is sys.stdout for path in paths)


def echo(message: str = "") -> None:
    typer.echo(message)


def warn(message: str) -> None:
    typer.echo(f"warning: {message}", err=True)


def warn_notices(notices: Iterable) -> None:
    """``warning: ...`` for each of a command's log notices (:class:`lugretool.logs.LogNotice`),
    in the order given: the logs' order, whichever worker read which log."""
    for notice in notices:
        warn(str(notice))


def scheduler_help(what: str, default: str | None = None) -> str:
    """The help of ``--scheduler`` for a command whose tasks are ``what`` (e.g. "logs"); ``default``
    for an option whose default typer does not show."""
    said = f"; default {default}" if default is not None else ""
    return (
        f"Scheduler for the {what}: local (a Dask cluster on this machine), serial (in this process) or "
        f"tcp://HOST:PORT (an existing Dask cluster){said}. A batch of one always runs in this process. "
        "The results are the same on each."
    )


#: the help of ``--workers``
WORKERS_HELP = (
    "Workers of the local cluster (default: the cores); at most one per task and 4 threads or 2 processes per core."
)
