"""The ``--scheduler``, ``--workers`` and ``--jobs`` options of the commands, as the scheduler and
worker count the library takes (:func:`lugretool.executor.executor`)."""

from __future__ import annotations

from lugretool.errors import UsageError
from lugretool.executor import LOCAL, SERIAL, check_scheduler


def scheduler_options(
    scheduler: str | None, workers: int | None, jobs: int | None = None, default: str = LOCAL
) -> tuple[str, int | None]:
    """``(scheduler, workers)`` for the library from the options a command was given.

    ``scheduler`` None means the command's ``default``. ``jobs`` (``simulate`` and ``replay``) is
    a shorthand: ``--jobs N`` is ``--scheduler local --workers N``, ``--jobs 1`` the serial
    scheduler; it cannot be combined with ``--scheduler`` or ``--workers``.

    Raises
    ------
    UsageError
        For a scheduler or worker count that makes no sense, naming the option.
    """
    if jobs is not None:
        given = [flag for flag, value in (("--scheduler", scheduler), ("--workers", workers)) if value is not None]
        if given:
            raise UsageError(
                f"--jobs and {' and '.join(given)} cannot be combined: --jobs N is short for "
                "--scheduler local --workers N (--jobs 1: --scheduler serial)"
            )
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise UsageError(f"--jobs {jobs} must be >= 1")
        return (SERIAL, None) if jobs == 1 else (LOCAL, jobs)
    chosen = default if scheduler is None else scheduler
    try:
        check_scheduler(chosen, workers)
    except UsageError as err:
        text = str(err)
        for word in ("scheduler", "workers"):
            if text.startswith(word + " "):
                text = "--" + text
        raise UsageError(text) from None
    return chosen, workers
