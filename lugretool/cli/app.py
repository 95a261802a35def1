"""The ``lugretool`` command line: parse, call one command function, map errors to exit codes.

One module per command or command group (:mod:`~lugretool.cli.simulate`,
:mod:`~lugretool.cli.identify`, ...), the options they share defined once
(:mod:`~lugretool.cli.options`), and one mapping of errors to exit codes
(:func:`lugretool.cli.console.reports_errors`). The commands import the library only when they
run, so that ``--help`` stays quick.
"""

from __future__ import annotations

import contextlib
import gc
import logging
from collections.abc import Iterator
from typing import Annotated

import typer

from lugretool import __version__
from lugretool.cli.check import check
from lugretool.cli.console import DEBUG, WarningLines, echo
from lugretool.cli.identify import identify_app
from lugretool.cli.logs import logs_app
from lugretool.cli.monitor import monitor
from lugretool.cli.params import params_app
from lugretool.cli.replay import replay
from lugretool.cli.simulate import simulate
from lugretool.cli.sweep import sweep
from lugretool.cli.usage import Group
from lugretool.cli.validate import validate
from lugretool.cli.warmup import warmup

app = typer.Typer(
    cls=Group,
    name="lugretool",
    help=(
        "Identify, replay and simulate pneumatic servo positioners with the continuous LuGre "
        "friction model (Sobczyk et al., 2016).\n\n"
        "Exit codes: 0 success, 1 bad input, 2 bad usage."
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    # plain help: units such as [s] or [m/s] are not read as markup, and option names are
    # never cut (the mode and the -h option are inherited by every sub-command)
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(params_app, name="params")
app.add_typer(logs_app, name="logs", help="Inspect, convert and recover bench logs.")
app.add_typer(
    identify_app,
    name="identify",
    help="Identify friction (static map, dynamic), valve flows and grey-box plant parameters from bench logs.",
)
app.command()(simulate)
app.command()(replay)
app.command()(monitor)
app.command()(validate)
app.command()(sweep)
app.command()(check)
app.command()(warmup)


def _version(value: bool) -> None:
    if value:
        echo(f"lugretool {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    ctx: typer.Context,
    version: Annotated[
        bool | None,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = None,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show the traceback behind an error (before its one-line message).")
    ] = False,
) -> None:
    """lugretool."""
    ctx.with_resource(_command_scope(debug))


@contextlib.contextmanager
def _command_scope(debug: bool = False) -> Iterator[None]:
    """What the command line changes in the process for one command, restored after it.

    ``debug`` (``--debug``) shows the traceback behind an error (:data:`lugretool.cli.console.DEBUG`).
    SIGTERM and Ctrl-C remove the partial files of the writes in progress
    (:func:`lugretool._io.cleanup_on_signal`); what the library says as a logged warning (a
    cluster smaller than --workers asked for) is a ``warning: ...`` line on stderr; and a Dask
    cluster that closes under load can leave behind one of its internal timed-out futures,
    which asyncio would report on the terminal when it is collected ("Future exception was
    never retrieved"): the commands report their own errors, so the terminal stays clean.
    """
    from lugretool._io import cleanup_on_signal

    library, quiet = logging.getLogger("lugretool"), logging.getLogger("asyncio")
    handler, level = WarningLines(logging.WARNING), quiet.level
    library.addHandler(handler)
    quiet.setLevel(logging.CRITICAL)
    token = DEBUG.set(debug)
    try:
        with cleanup_on_signal():
            yield
    finally:
        DEBUG.reset(token)
        quiet.setLevel(level)
        library.removeHandler(handler)


def main() -> None:
    """The ``lugretool`` command: choose numba's cache directory (the one change the command line
    makes to the environment, :func:`lugretool._cache.configure_cache`), then run the app.

    asyncio's logger stays at critical for the rest of the process: a Dask future collected at
    exit would otherwise be reported on the terminal (see :func:`_command_scope`).

    The garbage collector looks for cycles every 50 000 allocations instead of 700: importing
    numba and loading its kernels allocates some 10^5 objects that live as long as the process,
    which the default walked 150-280 times (0.1-0.17 s of a small job; 0.05 s now). Once the app
    is done, the process only ends: :func:`gc.freeze` keeps the interpreter's shutdown from
    walking, collection after collection, the heap numba's compiler leaves (0.25-0.3 s). Every
    output is closed by then; the memory goes back at exit.
    """
    from lugretool import _cache

    _cache.configure_cache()
    gc.set_threshold(50_000, *gc.get_threshold()[1:])
    logging.getLogger("asyncio").setLevel(logging.CRITICAL)
    try:
        app()
    finally:
        gc.freeze()
