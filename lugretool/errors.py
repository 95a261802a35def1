"""The exceptions lugretool raises for anything a user can cause.

Every error carries one line that says what went wrong, where (file, field, channel, row or
time) and what was expected. The CLI prints that line and exits with ``exit_code``.
"""

from __future__ import annotations


class LugretoolError(Exception):
    """Base of every error a user can cause. The CLI turns it into a message and exit code."""

    #: process exit code the CLI uses: 1 for bad input, 2 for bad usage
    exit_code = 1
    #: what the reader found suspicious in the log the error is about
    #: (:class:`lugretool.logs.LogNotice`; a position that "looks like mm" explains many errors)
    notices: tuple = ()

    def __reduce__(self):
        # whatever a subclass's __init__ takes: an error raised in a worker process reaches the
        # caller with its type, message and fields
        return (_rebuilt, (type(self), self.args, dict(self.__dict__)))


def _rebuilt(cls: type[LugretoolError], args: tuple, state: dict) -> LugretoolError:
    """A :class:`LugretoolError` of type ``cls`` with ``args`` and fields ``state``, without calling
    its ``__init__`` (for unpickling)."""
    err = cls.__new__(cls, *args)
    err.args = args
    err.__dict__.update(state)
    return err


class UsageError(LugretoolError):
    """Options that contradict each other or name something that does not exist."""

    exit_code = 2


class ParameterError(LugretoolError):
    """A parameter value or a parameter file is invalid."""


class LogError(LugretoolError):
    """A bench log cannot be read, mapped or validated."""


class DamagedLogError(LogError):
    """A log whose CRC does not match or whose records are damaged: reading on past the damage
    (``ignore_crc``) is the caller's choice. ``problem`` says what is wrong and ``remedy`` what
    reading on does; the message is ``"<problem>; pass ignore_crc to <remedy>"``."""

    def __init__(self, problem: str, remedy: str = "read it anyway"):
        super().__init__(f"{problem}; pass ignore_crc to {remedy}")
        self.problem = problem
        self.remedy = remedy


class SimulationError(LugretoolError):
    """A simulation diverged or could not be set up."""


class IdentificationError(LugretoolError):
    """The data cannot determine what was asked to be identified."""
