"""The ``lugretool`` command line: parse, call one library function, map errors to exit codes."""

from __future__ import annotations

import contextlib
import sys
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


@contextlib.contextmanager
def _progress(total: float):
    """A progress bar over simulated seconds (hidden when stderr is not a terminal)."""
    with typer.progressbar(length=max(int(round(total)), 1), label="simulating",
                           file=sys.stderr, show_pos=True) as bar:
        yield lambda seconds: bar.update(int(round(seconds)))


@app.command()
@reports_errors
def simulate(
    out: Annotated[Path, typer.Option(help="Output directory (logs, metrics.json, report).")] = Path("simulate-out"),
    scenario: Annotated[str, typer.Option(
        help="tracking (the paper's test), friction-sweep (static map logs for identify "
             "friction) or valve-test (blocked piston logs for identify valve).")] = "tracking",
    preset: Annotated[str, typer.Option(help="Built-in parameter set.")] = "sobczyk2016",
    plant: Annotated[Optional[Path], typer.Option(help="Plant parameter file (TOML), e.g. from identify.")] = None,  # noqa: UP045
    controller: Annotated[Optional[Path], typer.Option(help="Controller parameter file (TOML).")] = None,  # noqa: UP045
    gain_set: Annotated[str, typer.Option(help="Table 1 gain sets: all, or e.g. 1,3,5.")] = "all",
    duration: Annotated[Optional[float], typer.Option(help="Simulated seconds per run [s] (tracking default 300).")] = None,  # noqa: UP045
    seed: Annotated[int, typer.Option(help="Seed of the sensor noise.")] = 0,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal sensors: no noise, no quantization.")] = False,
    jobs: Annotated[int, typer.Option(help="Gain sets run in parallel processes.")] = 1,
    log_format: Annotated[str, typer.Option(help="Log format: mcap, csv or parquet.")] = "mcap",
    trajectory: Annotated[str, typer.Option(help="Tracking reference: sine, step (smoothed) or csv.")] = "sine",
    trajectory_file: Annotated[Optional[Path], typer.Option(help="CSV with time [s] and position_ref [m].")] = None,  # noqa: UP045
    speeds: Annotated[Optional[str], typer.Option(help="friction-sweep speeds [m/s], e.g. 0.01,0.05,0.2.")] = None,  # noqa: UP045
    commands: Annotated[Optional[str], typer.Option(help="valve-test command magnitudes in (0, 1].")] = None,  # noqa: UP045
) -> None:
    """Run the simulated bench: by default the paper's protocol (Table 1's five gain sets,
    300 s each, no compensation / fixed / adaptive schedule) with its report."""
    from lugretool.sim.protocol import simulate_command

    summary = simulate_command(
        out, scenario, preset, plant, controller, gain_set, duration, seed, not no_noise, jobs,
        log_format, trajectory, trajectory_file, speeds, commands, progress_factory=_progress)
    for finding in summary["findings"]:
        verdict = "holds" if finding["holds"] else "does not hold"
        echo(f"{finding['finding']}: {finding['simulated']} ({verdict})")
    if summary["report"] is not None:
        echo(f"report: {summary['report']}")
    echo(f"wrote {len(summary['files'])} files under {out}")


def main() -> None:
    app()
