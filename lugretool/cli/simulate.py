"""``lugretool simulate``: the simulated bench."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lugretool.cli import options
from lugretool.cli.console import ConsoleProgress, announce_compile, echo, reports_errors, warn
from lugretool.cli.options import Jobs, Preset, Workers
from lugretool.cli.usage import complete_gain_set, complete_log_format, complete_scenario, complete_trajectory


@reports_errors
def simulate(
    out: Annotated[str, options.out_directory("logs, metrics.json, report", "simulate-out")] = "simulate-out",
    scenario: Annotated[
        str,
        typer.Option(
            autocompletion=complete_scenario,
            help="tracking (the paper's test), friction-sweep (static map logs for identify "
            "friction), valve-test (blocked piston logs for identify valve) or presliding (force ramps "
            "below and through break-away for identify dynamic).",
        ),
    ] = "tracking",
    preset: Preset = "sobczyk2016",
    plant: Annotated[Path | None, options.plant("the simulated bench, e.g. from identify")] = None,
    controller: Annotated[Path | None, options.controller("the controller of the runs")] = None,
    gain_set: Annotated[
        str,
        typer.Option(
            autocompletion=complete_gain_set, help="Table 1 gain sets of the tracking scenario: all, or e.g. 1,3,5."
        ),
    ] = "all",
    duration: Annotated[
        float | None,
        typer.Option(
            help="Simulated seconds per run [s] (tracking: sine 300, step 15 past the adaptation start, csv the file's own)."
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the sensor noise.")] = 0,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal sensors: no noise, no quantization.")] = False,
    jobs: Jobs = None,
    scheduler: Annotated[str | None, options.scheduler("gain sets", "serial")] = None,
    workers: Workers = None,
    log_format: Annotated[
        str,
        typer.Option(
            autocompletion=complete_log_format,
            help="Log format: mcap (binary, ROS 2 CDR, every bit), mcap-float32 (the same with "
            "float32 fields: about half the size, 7 significant digits), mcap-json, csv or parquet.",
        ),
    ] = "mcap",
    trajectory: Annotated[
        str,
        typer.Option(
            autocompletion=complete_trajectory,
            help="Tracking reference: sine (the paper's), step (smoothed) or csv; each with the report.",
        ),
    ] = "sine",
    trajectory_file: Annotated[Path | None, typer.Option(help="CSV with time [s] and position_ref [m].")] = None,
    speeds: Annotated[str | None, typer.Option(help="friction-sweep speeds [m/s], e.g. 0.01,0.05,0.2.")] = None,
    commands: Annotated[str | None, typer.Option(help="valve-test command magnitudes in (0, 1].")] = None,
    spool_steps: Annotated[
        bool,
        typer.Option(
            help="valve-test: append the spool block (fast changes between open-valve levels, 20 ms holds, "
            "4.8 s) that determines the spool's dynamics and the loop delay."
        ),
    ] = True,
    substeps: Annotated[
        int | None,
        typer.Option(
            help="RK4 steps of the plant per control period (default: the parameter file's simulation.substeps)."
        ),
    ] = None,
    figures: options.Figures = "none",
) -> None:
    """Run the simulated bench: by default the paper's protocol (Table 1's five gain sets,
    300 s each, no compensation / fixed / adaptive schedule) with its report."""
    from lugretool.commands.simulate import simulate_command
    from lugretool.sim.findings import format_finding

    announce_compile("simulate")
    summary = simulate_command(
        out,
        scenario,
        preset,
        plant,
        controller,
        gain_set,
        duration,
        seed,
        not no_noise,
        jobs,
        log_format,
        trajectory,
        trajectory_file,
        speeds,
        commands,
        progress=ConsoleProgress(),
        substeps=substeps,
        spool_steps=spool_steps,
        scheduler=scheduler,
        workers=workers,
        figures=figures,
    )
    for message in summary.warnings:
        warn(message)
    for finding in summary.findings:
        echo(format_finding(finding))
    for line in summary.lines:
        echo(line)
    if summary.report is not None:
        echo(f"report: {summary.report}")
    echo(f"wrote {len(summary.files)} files under {out}")
