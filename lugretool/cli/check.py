"""``lugretool check``: the regression gate."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lugretool.cli import options
from lugretool.cli.console import ConsoleProgress, announce_compile, reports_errors, to_stdout
from lugretool.cli.options import Workers


@reports_errors(input_error=2)
def check(
    manifest: Annotated[Path, typer.Argument(help="Manifest (TOML) of reference datasets and expected values.")],
    junit: Annotated[
        Path | None, typer.Option(help="Write JUnit XML here (for CI systems; - for standard output).")
    ] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write the results as JSON here (- for standard output).")
    ] = None,
    update: Annotated[
        bool, typer.Option("--update", help="Show how the expected values would change to the current results.")
    ] = False,
    yes: Annotated[
        bool, typer.Option("--yes", help="With --update: write the new expected values into the manifest.")
    ] = False,
    allow_outside: Annotated[
        bool, typer.Option("--allow-outside", help="Let the manifest name logs and files outside its own folder.")
    ] = False,
    scheduler: Annotated[str | None, options.scheduler("entries")] = None,
    workers: Workers = None,
) -> int:
    """Regression gate: run each manifest entry (identify, replay, simulate, validate) and compare its
    results with the expected values. Exit 0 all pass, 1 a regression, 2 a broken manifest or
    input."""
    from lugretool.commands.check import check_command

    announce_compile("check")
    summary = check_command(
        manifest,
        junit,
        json_out,
        update,
        yes,
        progress=ConsoleProgress(),
        allow_outside=allow_outside,
        scheduler=scheduler,
        workers=workers,
    )
    # a report on standard output (--json - or --junit -) keeps it for the report alone
    typer.echo(summary.text, err=to_stdout([junit, json_out]))
    return summary.exit_code
