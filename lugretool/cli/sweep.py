"""``lugretool sweep``: many simulations over parameter values, ranges or distributions."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lugretool.cli import options
from lugretool.cli.console import ConsoleProgress, announce_compile, echo, reports_errors, warn
from lugretool.cli.options import Workers


@reports_errors
def sweep(
    spec: Annotated[
        Path, typer.Argument(help="Sweep file (TOML): grid and/or Monte Carlo over parameters, gain sets, seeds.")
    ],
    out: Annotated[Path, options.out_directory("runs.parquet, runs.csv, report", "sweep-out")] = Path("sweep-out"),
    scheduler: Annotated[str | None, options.scheduler("runs")] = None,
    workers: Workers = None,
    max_runs: Annotated[
        int, typer.Option(help="Most runs the sweep file may ask for; a file that asks for more is refused.")
    ] = 1_000_000,  # lugretool.sweep.spec.MAX_RUNS (not imported here: it loads the simulator)
    figures: options.Figures = "none",
) -> None:
    """Run many simulations (the paper's protocol or a scenario) over parameter values, ranges or
    distributions; write one tidy table of runs and a sensitivity report."""
    from lugretool.commands.sweep import sweep_command

    announce_compile("sweep")
    summary = sweep_command(
        spec, out, scheduler or "local", workers, max_runs=max_runs, progress=ConsoleProgress(), figures=figures
    )
    for line in summary["warnings"]:
        warn(line)
    for line in summary["answer"]:
        echo(line)
    echo(summary["controller"])
    if summary["diverged"]:
        echo(f"{summary['diverged']} of {summary['runs']} runs diverged (status column of runs.csv)")
    echo(f"report: {summary['report']}")
    echo(f"wrote {len(summary['files'])} files under {out}")
