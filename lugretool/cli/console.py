"""What every command shares on the terminal: the one mapping of errors to exit codes, the lines
it prints, and the progress bars of a long job."""

from __future__ import annotations

import contextlib
import contextvars
import functools
import inspect
import logging
import math
import sys
import time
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
    """Each phase of a job on stderr: a bar redrawn in place on a terminal, else (a pipe, a CI
    log) the phase's label on a line of its own, then a percent line each time another tenth
    is done, at most one per ``every`` seconds. A phase of ``total`` 0 is work of unknown size:
    its label, then how long it took. Status lines go between phases.

    ``tty`` (default: whether stderr is a terminal) and ``clock`` [s] are for tests.
    """

    #: the bar's width on a terminal [characters]
    WIDTH = 24

    def __init__(
        self, tty: bool | None = None, clock: Callable[[], float] = time.monotonic, every: float = 2.0
    ) -> None:
        self._tty = tty
        self._clock = clock
        self._every = every
        self._bar: Callable[[], None] | None = None  # redraws the open phase's bar on a terminal

    def status(self, message: str) -> None:
        if self._bar is None:
            say(message)
            return
        sys.stderr.write("\r\x1b[K")  # a line of its own above the bar, which is drawn again
        say(message)
        self._bar()

    def _is_tty(self) -> bool:
        if self._tty is not None:
            return self._tty
        isatty = getattr(sys.stderr, "isatty", None)
        return bool(isatty and isatty())

    @contextlib.contextmanager
    def phase(self, label: str, total: float, unit: str = "") -> Iterator[Callable[[float], None]]:
        tty, started = self._is_tty(), self._clock()
        state = {"done": 0.0, "said": 0, "at": started, "drawn": -1.0}
        stream = sys.stderr

        def draw(final: bool = False) -> None:
            if total <= 0:
                text = f"{label} ..." + (f" done in {self._clock() - started:.1f} s" if final else "")
            else:
                fraction = min(max(state["done"] / total, 0.0), 1.0)
                filled = int(round(fraction * self.WIDTH))
                bar = "#" * filled + "-" * (self.WIDTH - filled)
                text = f"{label} [{bar}] {_count(state['done'], total, unit, pad=True)} {100 * fraction:3.0f}%"
            stream.write(f"\r{text}\x1b[K" + ("\n" if final else ""))
            stream.flush()

        def advance(amount: float) -> None:
            state["done"] += amount
            now = self._clock()
            if tty:
                if now - state["drawn"] >= 0.1:
                    state["drawn"] = now
                    draw()
                return
            if total <= 0:
                return
            tenths = int(10 * min(state["done"] / total, 1.0) + 1e-9)
            if tenths > state["said"] and now - state["at"] >= self._every:
                state["said"], state["at"] = tenths, now
                say(f"{label}: {10 * tenths}% ({_count(state['done'], total, unit)})")

        if tty:
            draw()
            self._bar = draw
        else:
            say(label)
        try:
            yield advance
        except BaseException:
            if tty:  # end the bar's line: the error is a line of its own
                stream.write("\n")
            raise
        finally:
            self._bar = None
        if tty:  # the phase is over: show it complete before the next line
            state["done"] = max(state["done"], total)
            draw(final=True)
        elif total <= 0 or self._clock() - started >= self._every:
            say(f"{label}: done in {self._clock() - started:.1f} s")


def _count(done: float, total: float, unit: str, pad: bool = False) -> str:
    """``12/300 s``: work done of the total, whole units done (``pad``: the done as wide as the
    total, so that a bar redrawn in place does not move)."""
    width = len(f"{total:.0f}") if pad else 0
    whole = math.floor(min(done, total) + 1e-9)  # (3.6 of 4 steps is 3 done)
    return f"{whole:{width}d}/{total:.0f}" + (f" {unit}" if unit else "")


def needs_compile(command: str) -> bool:
    """Whether ``command`` (a key of :data:`KERNELS`) will compile numba code first: any of its
    kernels is neither compiled in this process nor in numba's cache
    (:func:`lugretool._jit.needs_compile`). The kernels are imported only here, when the
    command runs."""
    import importlib

    from lugretool._jit import needs_compile as stale

    kernels = []
    for path in KERNELS[command]:
        module, name = path.split(":")
        kernels.append(getattr(importlib.import_module(module), name))
    return stale(*kernels)


def announce_compile(command: str) -> None:
    """Say :data:`COMPILING` on stderr before ``command`` when it will compile numba code."""
    if needs_compile(command):
        say(COMPILING)


_SIMULATOR = ("lugretool.sim.kernel:closed_loop", "lugretool.metrics:_s2_over_2g")
_FORCES = ("lugretool.model.pneumatics:pneumatic_force", "lugretool.model.pneumatics:measured_friction")
_REPLAY = ("lugretool.replay.kernel:replay_kernel",)
_VALIDATE = (
    "lugretool.validate.inverse:lugre_friction_kernel",
    "lugretool.validate.pressure:integrate_pressures_kernel",
    "lugretool.sim.kernel:closed_loop",
)
_FRICTION = ("lugretool.identify.staticmap:_map_into", "lugretool.identify.staticmap:_ripple_map_into")
_VALVE = (
    "lugretool.identify.valve:_flows_into",
    "lugretool.identify.valve:_normalized_into",
    "lugretool.identify.valvefit:_process_flow_into",
)
_DYNAMIC = ("lugretool.sim.mechanics:pressure_driven_motion",)
_PREDICTION = ("lugretool.sim.command_driven:command_driven",)
#: the spool's free speeds under a valve test's steps (whether they reach the rate limit)
_SPOOL_STEPS = ("lugretool.identify.spoolsteps:_free_speeds",)
_AXIS = ("lugretool.sim.axisloop:axis_loop_kernel",)
#: what reading a log may compile: MCAP message indexes, flat JSON messages, a CSV's line numbers
_READ = (
    "lugretool.logs.mcap.index:walk_indexes",
    "lugretool.logs.mcap.fastjson:_flat_json_kernel",
    "lugretool.logs.csv:_scan_lines",
)
_REPORT = ("lugretool.report.decimate:envelope_indices",)
_DERIVED = ("lugretool.filters.differentiator:_differentiate_series",)
_STATIC = ("lugretool.validate.inverse:static_friction_kernel",)
#: the zero-phase low-passes of identification and validation: sections, and polynomials (the
#: EMPS recipe, the dynamic fit's slip detector)
_SECTIONS = ("lugretool.filters.iir:_sos_filter",)
_POLYNOMIALS = ("lugretool.filters.iir:_linear_filter",)

#: the numba kernels (``module:function``) each command calls on every run, judged by
#: :func:`needs_compile`; every command that compiles is here
KERNELS: dict[str, tuple[str, ...]] = {
    "simulate": _SIMULATOR,
    "sweep": _SIMULATOR,
    "replay": _REPLAY,
    "monitor": _REPLAY,
    "validate": _VALIDATE,
    "identify friction": _FRICTION,
    "identify valve": (*_VALVE, *_SECTIONS),
    "identify dynamic": _DYNAMIC,
    "identify greybox": _PREDICTION,
    "check": tuple(dict.fromkeys((*_FRICTION, *_VALVE, *_SECTIONS, *_REPLAY, *_VALIDATE))),
}

#: the kernels a command reaches only on some inputs: the log readers' (by format), the report's
#: decimation of long lines, velocities derived from positions, the static map, a force-driven
#: axis, the spool fit's prediction. Not judged for the announcement (a kernel that a run may
#: never reach would announce a compile on every run); ``lugretool warmup`` compiles them.
#: Together with :data:`KERNELS`, every top-level compiled function of the package (one that no
#: compiled function calls) is named (``tests/cli/test_console_progress.py`` walks the modules).
INPUT_KERNELS: dict[str, tuple[str, ...]] = {
    "simulate": (*_REPORT, *_AXIS),
    "sweep": _REPORT,
    "replay": (*_READ, *_FORCES, *_DERIVED, *_REPORT),
    "monitor": (*_READ, *_FORCES, *_DERIVED),
    "validate": (*_READ, *_SIMULATOR, *_STATIC, *_AXIS, *_REPORT, *_SECTIONS, *_POLYNOMIALS),
    "identify friction": (*_READ, *_FORCES, *_SECTIONS, *_POLYNOMIALS),
    "identify valve": (*_READ, *_PREDICTION, *_SPOOL_STEPS),
    "identify dynamic": (*_READ, *_POLYNOMIALS),
    "identify greybox": _READ,
    "check": tuple(
        dict.fromkeys(
            (
                *_READ,
                *_SIMULATOR,
                *_FORCES,
                *_DERIVED,
                *_REPORT,
                *_STATIC,
                *_AXIS,
                *_PREDICTION,
                *_SPOOL_STEPS,
                *_DYNAMIC,
                *_POLYNOMIALS,
            )
        )
    ),
}
