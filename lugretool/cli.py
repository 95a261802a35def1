"""The ``lugretool`` command line: parse, call one library function, map errors to exit codes."""

from __future__ import annotations

import contextlib
import logging
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from lugretool import __version__
from lugretool._cli_util import WORKERS_HELP, echo, reports_errors, scheduler_help, to_stdout, warn_notices
from lugretool.cli_identify import identify_app
from lugretool.cli_logs import logs_app
from lugretool.errors import LugretoolError, UsageError
from lugretool.progress import Progress

app = typer.Typer(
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
params_app = typer.Typer(help="Show and write parameter files.", no_args_is_help=True)
app.add_typer(params_app, name="params")
app.add_typer(logs_app, name="logs", help="Inspect, convert and recover bench logs.")
app.add_typer(
    identify_app,
    name="identify",
    help="Identify friction (static map, dynamic), valve flows and grey-box plant parameters from bench logs.",
)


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
    # a Dask cluster that closes under load can leave behind one of its internal timed-out
    # futures, which asyncio reports on the terminal when it is collected ("Future exception was
    # never retrieved"); the commands report their own errors, so the terminal stays clean
    logging.getLogger("asyncio").setLevel(logging.CRITICAL)
    # what the library says as a logged warning (a cluster smaller than --workers asked for) is
    # a "warning: ..." line on stderr
    library = logging.getLogger("lugretool")
    if not any(isinstance(h, _WarningLines) for h in library.handlers):
        library.addHandler(_WarningLines(logging.WARNING))


class _WarningLines(logging.Handler):
    """Log records as ``warning: ...`` lines on the current stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        typer.echo(f"warning: {record.getMessage()}", err=True)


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
    out: Annotated[Path, typer.Argument(help="Parameter file to write (TOML; - for standard output).")],
    preset: Annotated[str, typer.Option(help="Built-in parameter set to start from.")] = "sobczyk2016",
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Write an editable parameter file, each value commented with unit and source."""
    from lugretool._io import write_destination
    from lugretool.commands._paths import output_file
    from lugretool.paramtools import write_preset

    _, through = write_destination(output_file(out, "OUT"), UsageError)  # (-, a device: nothing to overwrite)
    if out.exists() and not (force or through):
        raise UsageError(f"{out} exists; pass --force to overwrite it")
    path = write_preset(out, preset_name=preset, overwrite=force or through)
    if not through:
        echo(f"wrote {path}")


#: said once on stderr before a command whose numba kernel is not in the cache yet
COMPILING = "compiling the model (first run only)"


class _ConsoleProgress(Progress):
    """Each phase of a job as a bar of its own on stderr (its label alone when stderr is not a
    terminal); status lines between phases."""

    def status(self, message: str) -> None:
        typer.echo(message, err=True)

    @contextlib.contextmanager
    def phase(self, label: str, total: float, unit: str = ""):
        length = max(int(round(total)), 1)
        done = [0.0]
        with typer.progressbar(length=length, label=label, file=sys.stderr, show_pos=True) as bar:

            def advance(amount: float) -> None:
                done[0] += amount
                step = min(int(round(done[0])), length) - bar.pos
                if step > 0:
                    bar.update(step)

            yield advance
            if bar.pos < length:  # the phase is over: show it complete before the next line
                bar.update(length - bar.pos)


@app.command()
@reports_errors
def simulate(
    out: Annotated[
        str, typer.Option(metavar="DIR", help="Output directory (logs, metrics.json, report).")
    ] = "simulate-out",
    scenario: Annotated[
        str,
        typer.Option(
            help="tracking (the paper's test), friction-sweep (static map logs for identify "
            "friction), valve-test (blocked piston logs for identify valve) or presliding (force ramps "
            "below and through break-away for identify dynamic)."
        ),
    ] = "tracking",
    preset: Annotated[str, typer.Option(help="Built-in parameter set.")] = "sobczyk2016",
    plant: Annotated[Optional[Path], typer.Option(help="Plant parameter file (TOML), e.g. from identify.")] = None,  # noqa: UP045
    controller: Annotated[Optional[Path], typer.Option(help="Controller parameter file (TOML).")] = None,  # noqa: UP045
    gain_set: Annotated[
        str, typer.Option(help="Table 1 gain sets of the tracking scenario: all, or e.g. 1,3,5.")
    ] = "all",
    duration: Annotated[
        float | None,
        typer.Option(help="Simulated seconds per run [s] (tracking: sine 300, step 30, csv the file's own)."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the sensor noise.")] = 0,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Ideal sensors: no noise, no quantization.")] = False,
    jobs: Annotated[
        int | None,
        typer.Option(help="Shorthand: --jobs N is --scheduler local --workers N; --jobs 1 is --scheduler serial."),
    ] = None,
    scheduler: Annotated[str | None, typer.Option(help=scheduler_help("gain sets", "serial"))] = None,
    workers: Annotated[int | None, typer.Option(help=WORKERS_HELP)] = None,
    log_format: Annotated[
        str,
        typer.Option(
            help="Log format: mcap (binary, ROS 2 CDR, every bit), mcap-float32 (the same with "
            "float32 fields: about half the size, 7 significant digits), mcap-json, csv or parquet."
        ),
    ] = "mcap",
    trajectory: Annotated[
        str, typer.Option(help="Tracking reference: sine (the paper's), step (smoothed) or csv; each with the report.")
    ] = "sine",
    trajectory_file: Annotated[Optional[Path], typer.Option(help="CSV with time [s] and position_ref [m].")] = None,  # noqa: UP045
    speeds: Annotated[Optional[str], typer.Option(help="friction-sweep speeds [m/s], e.g. 0.01,0.05,0.2.")] = None,  # noqa: UP045
    commands: Annotated[Optional[str], typer.Option(help="valve-test command magnitudes in (0, 1].")] = None,  # noqa: UP045
    substeps: Annotated[
        int | None,
        typer.Option(
            help="RK4 steps of the plant per control period (default: the parameter file's simulation.substeps)."
        ),
    ] = None,
) -> None:
    """Run the simulated bench: by default the paper's protocol (Table 1's five gain sets,
    300 s each, no compensation / fixed / adaptive schedule) with its report."""
    from lugretool.commands.simulate import simulate_command
    from lugretool.sim.run import needs_compile

    if needs_compile():
        typer.echo(COMPILING, err=True)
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
        progress=_ConsoleProgress(),
        substeps=substeps,
        scheduler=scheduler,
        workers=workers,
    )
    from lugretool.sim.protocol import format_finding

    for finding in summary.findings:
        echo(format_finding(finding))
    if summary.report is not None:
        echo(f"report: {summary.report}")
    echo(f"wrote {len(summary.files)} files under {out}")


@app.command()
@reports_errors
def replay(
    logs: Annotated[list[Path], typer.Argument(help="Bench logs (MCAP, CSV, Parquet) to replay.")],
    out: Annotated[
        str, typer.Option(metavar="DIR", help="Output directory (report, replay.json, results MCAP).")
    ] = "replay-out",
    controller: Annotated[
        Path | None, typer.Option(help="Controller parameter file (TOML); overrides the log's own.")
    ] = None,
    plant: Annotated[
        Path | None, typer.Option(help="Plant parameter file (area, mass, sensors) for logs that carry none.")
    ] = None,
    preset: Annotated[
        str, typer.Option(help="Built-in parameter set used for what neither the log nor a file gives.")
    ] = "sobczyk2016",
    law: Annotated[
        str | None,
        typer.Option(
            help="Adaptation law: paper (eq. 25, estimates >= lower bounds), projection (lower and upper bounds), leakage (sigma-modification toward the nominal values at --leakage-rate), deadzone (no adaptation while |s| < --deadzone-width). Every law but paper also holds the estimates under the upper bounds."
        ),
    ] = None,
    compare: Annotated[str | None, typer.Option(help="Several laws side by side, e.g. paper,leakage,deadzone.")] = None,
    leakage_rate: Annotated[Optional[float], typer.Option(help="Leakage law rate [1/s].")] = None,  # noqa: UP045
    deadzone_width: Annotated[Optional[float], typer.Option(help="Deadzone law width on |s| [m/s].")] = None,  # noqa: UP045
    upper_bounds: Annotated[
        str | None,
        typer.Option(help="Projection law upper bounds: sigma0 [N/m], sigma1, sigma2 [N s/m], e.g. 2e4,500,200."),
    ] = None,
    window: Annotated[float, typer.Option(help="Window of the statistics [s].")] = 15.0,
    map_: Annotated[
        list[str] | None,
        typer.Option("--map", help="Channel mapping, e.g. position=/joint_states.position[0] (repeatable)."),
    ] = None,
    unit: Annotated[
        list[str] | None, typer.Option(help="Unit of a channel, e.g. pressure_1=bar_gauge (repeatable).")
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option(help="Shorthand: --jobs N is --scheduler local --workers N; --jobs 1 is --scheduler serial."),
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help=scheduler_help("logs (one task per log and law)", "local"))
    ] = None,
    workers: Annotated[int | None, typer.Option(help=WORKERS_HELP)] = None,
    ignore_log_parameters: Annotated[
        bool, typer.Option("--ignore-log-parameters", help="Do not use the parameters a log carries.")
    ] = False,
    compensation_start: Annotated[
        float | None,
        typer.Option(
            help="Schedule: compensation from this time [s]; with --adaptation-start it replaces the log's mode channel."
        ),
    ] = None,
    adaptation_start: Annotated[Optional[float], typer.Option(help="Schedule: adaptation from this time [s].")] = None,  # noqa: UP045
    ignore_crc: Annotated[
        bool, typer.Option("--ignore-crc", help="Read MCAP logs past CRC mismatches and damaged records.")
    ] = False,
) -> None:
    """Run recorded logs through the adaptive LuGre friction observer and report how the
    estimates sigma0_hat, sigma1_hat, sigma2_hat drift."""
    from lugretool.commands.replay import replay_command
    from lugretool.replay import needs_compile

    if needs_compile():
        typer.echo(COMPILING, err=True)
    outcome = replay_command(
        logs,
        out,
        preset_name=preset,
        plant_file=plant,
        controller_file=controller,
        law=law,
        compare=compare,
        leakage_rate=leakage_rate,
        deadzone_width=deadzone_width,
        upper_bounds=upper_bounds,
        window=window,
        mapping=map_ or [],
        units=unit or [],
        jobs=jobs,
        use_log_parameters=not ignore_log_parameters,
        compensation_start=compensation_start,
        adaptation_start=adaptation_start,
        scheduler=scheduler,
        workers=workers,
        ignore_crc=ignore_crc,
    )
    warn_notices(outcome.notices)
    for row in outcome.overview:
        drifting = [n for n in ("sigma0_hat", "sigma1_hat", "sigma2_hat") if row[f"{n}_monotonic"]]
        echo(
            f"{row['log']} [{row['law']}]: final sigma0_hat {row['sigma0_hat_final']:.5g} N/m, "
            f"sigma1_hat {row['sigma1_hat_final']:.5g} N s/m, sigma2_hat "
            f"{row['sigma2_hat_final']:.5g} N s/m; monotonic drift: {', '.join(drifting) or 'none'}"
        )
        gap = row.get("friction_rms_gap_adaptive")
        if gap is not None:
            echo(f"  rms(friction_hat - measured) over the adaptive phase: {gap:.4g} N")
    notes = [note for per_law in outcome.results.values() for r in per_law.values() for note in r.notes]
    for note in dict.fromkeys(notes):
        echo(f"note: {note}")
    echo(f"wrote {len(outcome.files)} files under {out}")


@app.command()
@reports_errors
def validate(
    logs: Annotated[list[Path], typer.Argument(metavar="LOG...", help="Recorded runs (MCAP, CSV, Parquet).")],
    plant: Annotated[
        Optional[Path],  # noqa: UP045
        typer.Option(help="Plant parameter file (TOML) to validate, e.g. from identify (default: the preset's)."),
    ] = None,
    preset: Annotated[str, typer.Option(help="Built-in parameter set for what --plant does not give.")] = "sobczyk2016",
    controller: Annotated[
        Optional[Path],  # noqa: UP045
        typer.Option(help="Controller parameter file (TOML) for the closed loop; overrides the log's own."),
    ] = None,
    out: Annotated[
        Optional[Path],  # noqa: UP045
        typer.Option(help="Output directory (report, validation.json, predictions.mcap)."),
    ] = None,
    min_fit: Annotated[
        Optional[float],  # noqa: UP045
        typer.Option(help="CI gate: exit 1 when a channel's fit is below this [%]."),
    ] = None,
    gate: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            help="Channels --min-fit applies to, e.g. closed_loop.position,pressure.pressure_1 or pressure_1 "
            "(every level's); default all."
        ),
    ] = None,
    init_window: Annotated[float, typer.Option(help="Seconds at the start of each log left out of the scores.")] = 1.0,
    levels: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(help="Levels to run: inverse,pressure,closed_loop (default: all the log has channels for)."),
    ] = None,
    friction: Annotated[
        str, typer.Option(help="Inverse model friction: lugre (dynamic, driven by the velocity) or static (map).")
    ] = "lugre",
    cutoff: Annotated[float, typer.Option(help="Zero-phase low-pass before differentiating the position [Hz].")] = 50.0,
    noise: Annotated[
        str, typer.Option(help="Closed-loop sensor noise: log (a simulated log's own seed) or off.")
    ] = "log",
    map_: Annotated[
        list[str] | None,
        typer.Option("--map", help="Channel mapping, e.g. position=/joint_states.position[0] (repeatable)."),
    ] = None,
    unit: Annotated[
        list[str] | None, typer.Option(help="Unit of a channel, e.g. pressure_1=bar_gauge (repeatable).")
    ] = None,
    mapping: Annotated[Optional[Path], typer.Option(help="TOML mapping file (instead of --map/--unit).")] = None,  # noqa: UP045
    scheduler: Annotated[str | None, typer.Option(help=scheduler_help("logs", "local"))] = None,
    workers: Annotated[int | None, typer.Option(help=WORKERS_HELP)] = None,
    ignore_crc: Annotated[
        bool, typer.Option("--ignore-crc", help="Read MCAP logs past CRC mismatches and damaged records.")
    ] = False,
) -> None:
    """Score a plant on recorded runs: inverse model (force), pressure model and closed loop,
    each with RMSE, NRMSE, fit % and relative error per channel."""
    from lugretool.commands.validate import validate_command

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
        mapping=map_ or [],
        units=unit or [],
        mapping_file=mapping,
        scheduler=scheduler,
        workers=workers,
        ignore_crc=ignore_crc,
    )
    warn_notices(outcome.notices)
    echo(outcome.summary())
    for line in outcome.failures:
        typer.echo(f"error: {line}", err=True)
    raise typer.Exit(outcome.exit_code)


@app.command()
@reports_errors
def sweep(
    spec: Annotated[
        Path, typer.Argument(help="Sweep file (TOML): grid and/or Monte Carlo over parameters, gain sets, seeds.")
    ],
    out: Annotated[Path, typer.Option(help="Output directory (runs.parquet, runs.csv, report).")] = Path("sweep-out"),
    scheduler: Annotated[str, typer.Option(help=scheduler_help("runs"))] = "local",
    workers: Annotated[int | None, typer.Option(help=WORKERS_HELP)] = None,
    max_runs: Annotated[
        int, typer.Option(help="Most runs the sweep file may ask for; a file that asks for more is refused.")
    ] = 1_000_000,  # lugretool.sweep.spec.MAX_RUNS (not imported here: it loads the simulator)
) -> None:
    """Run many simulations (the paper's protocol or a scenario) over parameter values, ranges or
    distributions; write one tidy table of runs and a sensitivity report."""
    from lugretool.commands.sweep import sweep_command

    @contextlib.contextmanager
    def runs_bar(total: int):
        # drawn from the first finished run on, after the count and estimate of the runs
        with contextlib.ExitStack() as stack:
            bars: list = []

            def advance(amount: int) -> None:
                if not bars:
                    bar = typer.progressbar(length=max(total, 1), label="runs", file=sys.stderr, show_pos=True)
                    bars.append(stack.enter_context(bar))
                bars[0].update(amount)

            yield advance

    summary = sweep_command(
        spec,
        out,
        scheduler,
        workers,
        max_runs=max_runs,
        progress_factory=runs_bar,
        status=lambda m: typer.echo(m, err=True),
    )
    for line in summary["answer"]:
        echo(line)
    if summary["diverged"]:
        echo(f"{summary['diverged']} of {summary['runs']} runs diverged (status column of runs.csv)")
    echo(f"report: {summary['report']}")
    echo(f"wrote {len(summary['files'])} files under {out}")


@app.command()
def check(
    manifest: Annotated[Path, typer.Argument(help="Manifest (TOML) of reference datasets and expected values.")],
    junit: Annotated[
        Optional[Path],  # noqa: UP045
        typer.Option(help="Write JUnit XML here (for CI systems; - for standard output)."),
    ] = None,
    json_out: Annotated[
        Optional[Path],  # noqa: UP045
        typer.Option("--json", help="Write the results as JSON here (- for standard output)."),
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
    scheduler: Annotated[str | None, typer.Option(help=scheduler_help("entries", "local"))] = None,
    workers: Annotated[int | None, typer.Option(help=WORKERS_HELP)] = None,
) -> None:
    """Regression gate: run each manifest entry (identify, replay, simulate, validate) and compare its
    results with the expected values. Exit 0 all pass, 1 a regression, 2 a broken manifest or
    input."""
    from lugretool.commands.check import check_command

    try:
        summary = check_command(
            manifest,
            junit,
            json_out,
            update,
            yes,
            progress=lambda name: typer.echo(f"checking {name} ...", err=True),
            allow_outside=allow_outside,
            scheduler=scheduler,
            workers=workers,
        )
    except LugretoolError as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(2) from None
    # a report on standard output (--json - or --junit -) keeps it for the report alone
    typer.echo(summary.text, err=to_stdout([junit, json_out]))
    raise typer.Exit(summary.exit_code)


from lugretool.cli_monitor import monitor as _monitor  # noqa: E402

app.command("monitor")(reports_errors(_monitor))


def main() -> None:
    app()
