"""``lugretool params``: show and write parameter files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lugretool.cli.console import echo, reports_errors
from lugretool.cli.options import Preset
from lugretool.cli.usage import Group

params_app = typer.Typer(cls=Group, help="Show and write parameter files.", no_args_is_help=True)


@params_app.command("show")
@reports_errors
def show(
    file: Annotated[Path | None, typer.Argument(help="Parameter file (TOML) to show.")] = None,
    preset: Preset = "sobczyk2016",
) -> None:
    """Print every parameter with its unit and source (paper / assumed / file)."""
    from lugretool.params.show import describe_parameters

    echo(describe_parameters(file=file, preset_name=preset))


@params_app.command("init")
@reports_errors
def init(
    out: Annotated[Path, typer.Argument(help="Parameter file to write (TOML; - for standard output).")],
    preset: Preset = "sobczyk2016",
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Write an editable parameter file, each value commented with unit and source."""
    from lugretool._io import write_destination
    from lugretool.commands._paths import output_file
    from lugretool.errors import UsageError
    from lugretool.params.show import write_preset

    _, through = write_destination(output_file(out, "OUT"), UsageError)  # (-, a device: nothing to overwrite)
    if out.exists() and not (force or through):
        raise UsageError(f"{out} exists; pass --force to overwrite it")
    path = write_preset(out, preset_name=preset, overwrite=force or through)
    if not through:
        echo(f"wrote {path}")
