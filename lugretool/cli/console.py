"""What every command shares on the terminal: the one mapping of errors to exit codes, the lines
it prints, and the progress bars of a long job."""

from __future__ import annotations

import contextlib
import contextvars
import functools
import inspect
import logging
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

import typer

from lugretool.errors import DamagedLogError, LugretoolError
from lugretool.progress import Progress

F = TypeVar("F", bound=Callable[..., Any])

#: the global ``--debug`` flag of the running command (set for its life by the app's callback)
DEBUG: contextvars.ContextVar[bool] = contextvars.ContextVar("lugretool_debug", default=False)
#: said once on stderr before a command whose numba kernel is not in the cache yet
COMPILING = "compiling the model (first run only)"


def reports_errors(command: F | None = None, *, input_error: int | None = None) -> Any:
    """Wrap a typer command in the one mapping of errors to exit codes every command uses.

    A :class:`~lugretool.errors.LugretoolError` prints ``error: ...`` (after the notices of the
    log it is about, as ``warning: ...``) and exits with its ``exit_code``: 1 bad input, 2 bad
    usage; ``input_error`` replaces the 1 (``check`` exits 2 on a broken manifest or input,
    keeping 1 for a regression). With the global ``--debug`` the traceback behind the error
    comes first. Ctrl-C exits 130. A command that returns an integer exits with it (``check``,
    ``validate``: 1 when the gate fails). Anything else is a bug in lugretool and keeps its
    traceback.
    """

    def wrap(function: F) -> F:
        has_ignore_crc = "ignore_crc" in inspect.signature(function).parameters

        @functools.wraps(function)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                code = function(*args, **kwargs)
            except LugretoolError as err:
                if debugging():
                    traceback.print_exception(err, file=sys.stderr)
                warn_notices(err.notices)
                typer.echo(f"error: {message(err, has_ignore_crc)}", err=True)
                exit_code = err.exit_code if input_error is None or err.exit_code != 1 else input_error
                raise typer.Exit(exit_code) from None
            except KeyboardInterrupt:
                typer.echo("interrupted", err=True)
                raise typer.Exit(130) from None
            if isinstance(code, int) and not isinstance(code, bool) and code:
                raise typer.Exit(code)
            return code

        return wrapper  # type: ignore[return-value]

    return wrap if command is None else wrap(command)


def debugging() -> bool:
    """Whether the global ``--debug`` flag was given to the running command."""
    return DEBUG.get()


def message(err: LugretoolError, has_ignore_crc: bool = False) -> str:
    """The line an error prints on the command line: a damaged log's remedy names the command's
    ``--ignore-crc`` where it has one, else the command that salvages the file."""
    if not isinstance(err, DamagedLogError):
        return str(err)
    if has_ignore_crc:
        return f"{err.problem}; pass --ignore-crc to {err.remedy}"
    return f"{err.problem} (the file is damaged: 'lugretool logs recover --ignore-crc IN OUT' writes what is readable)"


def to_stdout(paths: Iterable[Any]) -> bool:
    """Whether one of ``paths`` is standard output (``-``, ``/dev/stdout``): the command's own
    text then goes to stderr, so that the file can be piped."""
    from lugretool._io import standard_stream

    return any(path is not None and standard_stream(path) is sys.stdout for path in paths)


def echo(message: str = "") -> None:
    """A line of the command's output (stdout)."""
    typer.echo(message)


def say(message: str) -> None:
    """A status line on stderr."""
    typer.echo(message, err=True)


def warn(message: str) -> None:
    """``warning: message`` on stderr."""
    typer.echo(f"warning: {message}", err=True)


def warn_notices(notices: Iterable[Any]) -> None:
    """``warning: ...`` for each of a command's log notices (:class:`lugretool.logs.LogNotice`),
    in the order given: the logs' order, whichever worker read which log."""
    for notice in notices:
        warn(str(notice))


class WarningLines(logging.Handler):
    """Log records as ``warning: ...`` lines on the current stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        warn(record.getMessage())


class ConsoleProgress(Progress):
    """Each phase of a job as a bar of its own on stderr (its label alone when stderr is not a
    terminal); status lines between phases."""

    def status(self, message: str) -> None:
        say(message)

    @contextlib.contextmanager
    def phase(self, label: str, total: float, unit: str = "") -> Iterator[Callable[[float], None]]:
        length = max(int(round(total)), 1)
        done = [0.0]
        with typer.progressbar(length=length, label=label, file=sys.stderr, show_pos=True) as bar:

            def advance(amount: float) -> None:
                done[0] += amount
                step = min(int(round(done[0])), length) - bar.pos
                if step > 0:
                    bar.update(step)

            yield advance
            if bar.pos < length:  # the phase is over: show it complete before the next line
                bar.update(length - bar.pos)
