"""``lugretool monitor``: the adaptive observer on a recording while it is being written."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from lugretool._cli_util import echo, warn_notices


def monitor(
    log: Annotated[
        Path, typer.Argument(metavar="LOG", help="MCAP file or rosbag2 directory being recorded (or finished).")
    ],
    out: Annotated[
        str, typer.Option(metavar="DIR", help="Output directory (report, replay.json, results MCAP).")
    ] = "monitor-out",
    rules: Annotated[Path | None, typer.Option(help="Alarm rules (TOML), e.g. examples/monitor/rules.toml.")] = None,
    alarms: Annotated[
        Path | None, typer.Option(help="Append each alarm to this file as one JSON line, as it fires.")
    ] = None,
    idle: Annotated[
        float | None, typer.Option(help="Stop after this many seconds [s] without growth (default: wait).")
    ] = None,
    controller: Annotated[Path | None, typer.Option(help="Controller parameter file (TOML).")] = None,
    plant: Annotated[Path | None, typer.Option(help="Plant parameter file for logs that carry none.")] = None,
    preset: Annotated[str, typer.Option(help="Built-in parameter set.")] = "sobczyk2016",
    law: Annotated[str | None, typer.Option(help="Adaptation law (as replay: paper, projection, ...).")] = None,
    leakage_rate: Annotated[float | None, typer.Option(help="Leakage law rate [1/s].")] = None,
    deadzone_width: Annotated[float | None, typer.Option(help="Deadzone law width on |s| [m/s].")] = None,
    upper_bounds: Annotated[
        str | None, typer.Option(help="Projection law upper bounds, e.g. 2e4,500,200 (as replay).")
    ] = None,
    window: Annotated[float, typer.Option(help="Window of the statistics and alarms [s].")] = 15.0,
    map_: Annotated[list[str] | None, typer.Option("--map", help="Channel mapping (repeatable).")] = None,
    unit: Annotated[list[str] | None, typer.Option(help="Unit of a channel (repeatable).")] = None,
    mapping: Annotated[Path | None, typer.Option(help="TOML mapping file (instead of --map/--unit).")] = None,
    ignore_log_parameters: Annotated[
        bool, typer.Option("--ignore-log-parameters", help="Do not use the parameters a log carries.")
    ] = False,
    compensation_start: Annotated[float | None, typer.Option(help="Schedule: compensation from [s].")] = None,
    adaptation_start: Annotated[float | None, typer.Option(help="Schedule: adaptation from [s].")] = None,
) -> None:
    """Follow a recording while it is being written (MCAP, rosbag2), run replay's observer on
    it live, fire alarms, and write replay's outputs when it ends. Exit codes: 0 no alarm,
    1 an alarm fired or bad input, 2 bad usage, 130 Ctrl-C (outputs written)."""
    from lugretool.commands.monitor import exit_code, monitor_command, summary_lines
    from lugretool.monitor.status import ConsoleView
    from lugretool.replay import needs_compile

    if needs_compile():
        typer.echo("compiling the model (first run only)", err=True)
    outcome = monitor_command(
        log,
        out,
        rules,
        alarms,
        idle,
        preset,
        plant,
        controller,
        law,
        leakage_rate,
        deadzone_width,
        upper_bounds,
        window,
        map_ or [],
        unit or [],
        mapping,
        not ignore_log_parameters,
        compensation_start,
        adaptation_start,
        view=ConsoleView(sys.stdout, sys.stderr),
    )
    warn_notices(outcome.notices)
    for line in summary_lines(outcome, log):
        echo(line)
    echo(f"wrote {len(outcome.files)} files under {out}")
    raise typer.Exit(exit_code(outcome))
