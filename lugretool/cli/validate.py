"""``lugretool validate``: score a plant on recorded runs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lugretool.cli import options
from lugretool.cli.console import ConsoleProgress, announce_compile, echo, reports_errors, warn_notices
from lugretool.cli.options import IgnoreCrc, Logs, Map, MappingFile, Preset, Unit, Workers
from lugretool.cli.usage import complete_friction_model, complete_levels, complete_noise


@reports_errors
def validate(
    logs: Logs,
    plant: Annotated[
        Path | None, options.plant("the plant to validate, e.g. from identify (default: the preset's)")
    ] = None,
    preset: Preset = "sobczyk2016",
    controller: Annotated[Path | None, options.controller("for the closed loop; overrides the log's own")] = None,
    out: Annotated[Path | None, options.out_directory("report, validation.json, predictions.mcap")] = None,
    min_fit: Annotated[
        float | None, typer.Option(help="CI gate: exit 1 when a channel's fit is below this [%].")
    ] = None,
    gate: Annotated[
        str | None,
        typer.Option(
            help="Channels --min-fit applies to, e.g. closed_loop.position,pressure.pressure_1 or pressure_1 "
            "(every level's); default all."
        ),
    ] = None,
    init_window: Annotated[float, typer.Option(help="Seconds at the start of each log left out of the scores.")] = 1.0,
    levels: Annotated[
        str | None,
        typer.Option(
            autocompletion=complete_levels,
            help="Levels to run: inverse,pressure,closed_loop (default: all the log has channels for).",
        ),
    ] = None,
    friction: Annotated[
        str,
        typer.Option(
            autocompletion=complete_friction_model,
            help="Inverse model friction: lugre (dynamic, driven by the velocity) or static (map).",
        ),
    ] = "lugre",
    cutoff: Annotated[float, typer.Option(help="Zero-phase low-pass before differentiating the position [Hz].")] = 50.0,
    noise: Annotated[
        str,
        typer.Option(
            autocompletion=complete_noise, help="Closed-loop sensor noise: log (a simulated log's own seed) or off."
        ),
    ] = "log",
    compensation_start: options.CompensationStart = None,
    adaptation_start: options.AdaptationStart = None,
    map_: Map = None,
    unit: Unit = None,
    mapping: MappingFile = None,
    scheduler: Annotated[str | None, options.scheduler("logs")] = None,
    workers: Workers = None,
    ignore_crc: IgnoreCrc = False,
    figures: options.Figures = "none",
) -> int:
    """Score a plant on recorded runs: inverse model (force), pressure model and closed loop,
    each with RMSE, NRMSE, fit % and relative error per channel."""
    from lugretool.commands.validate import validate_command

    announce_compile("validate")
    outcome = validate_command(
        logs,
        plant_file=plant,
        preset_name=preset,
        controller_file=controller,
        out=out,
        min_fit=min_fit,
        gate=gate,
        init_window=init_window,
        levels=levels,
        friction=friction,
        cutoff=cutoff,
        noise=noise,
        compensation_start=compensation_start,
        adaptation_start=adaptation_start,
        mapping=map_ or [],
        units=unit or [],
        mapping_file=mapping,
        scheduler=scheduler,
        workers=workers,
        ignore_crc=ignore_crc,
        figures=figures,
        progress=ConsoleProgress(),
    )
    warn_notices(outcome.notices)
    echo(outcome.summary())
    for line in outcome.failures:
        typer.echo(f"error: {line}", err=True)
    return outcome.exit_code
