"""The ``lugretool`` command line: parse, call one library function, map errors to exit codes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from lugretool import __version__
from lugretool._cli_util import echo, reports_errors

app = typer.Typer(
    name="lugretool",
    help=(
        "Identify, replay and simulate pneumatic servo positioners with the continuous LuGre "
        "friction model (Sobczyk et al., 2016).\n\n"
        "Exit codes: 0 success, 1 bad input, 2 bad usage."
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
params_app = typer.Typer(help="Show and write parameter files.", no_args_is_help=True)
app.add_typer(params_app, name="params")


def _version(value: bool) -> None:
    if value:
        echo(f"lugretool {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        Optional[bool],  # noqa: UP045 - typer needs Optional here
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = None,
) -> None:
    """lugretool."""


@params_app.command("show")
@reports_errors
def params_show(
    file: Annotated[Optional[Path], typer.Argument(help="Parameter file (TOML) to show.")] = None,  # noqa: UP045
    preset: Annotated[str, typer.Option(help="Built-in parameter set.")] = "sobczyk2016",
) -> None:
    """Print every parameter with its unit and source (paper / assumed / file)."""
    from lugretool.paramtools import describe_parameters

    echo(describe_parameters(file=file, preset_name=preset))


@params_app.command("init")
@reports_errors
def params_init(
    out: Annotated[Path, typer.Argument(help="Parameter file to write (TOML).")],
    preset: Annotated[str, typer.Option(help="Built-in parameter set to start from.")] = "sobczyk2016",
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
) -> None:
    """Write an editable parameter file, each value commented with unit and source."""
    from lugretool.paramtools import write_preset

    path = write_preset(out, preset_name=preset, overwrite=force)
    echo(f"wrote {path}")


def main() -> None:
    app()
