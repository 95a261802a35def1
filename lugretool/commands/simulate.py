"""``lugretool simulate``: the simulated bench from the command's option values."""

from __future__ import annotations

import math
from pathlib import Path

from lugretool.commands._paths import output_directory, writing
from lugretool.commands._scheduler import scheduler_options
from lugretool.errors import ParameterError, UsageError
from lugretool.executor import SERIAL
from lugretool.params.axis import is_force_plant_file
from lugretool.params.describe import describe_gain_sets
from lugretool.params.presets import GAIN_SETS, parse_gain_sets
from lugretool.progress import Progress
from lugretool.sim import scenarios
from lugretool.sim.protocol import LOG_FORMATS, SimulateOutcome, load_run_setup, log_path, simulate_bench
from lugretool.sim.run import replace_substeps


def _floats(text: str | None, option: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise UsageError(f"{option} {text!r} must be comma-separated numbers") from None


def _planned_files(out: Path, protocol: bool, numbers: list[int] | None, log_format: str) -> list[Path]:
    """Every file the run writes (the logs first: they are written first)."""
    from lugretool.report.simreport import protocol_report_files

    if not protocol:
        return [log_path(out, log_format), out / "metrics.json"]
    sets = list(numbers) if numbers is not None else list(range(1, len(GAIN_SETS) + 1))
    files = [out / f"gain_set_{n}" / name for n in sets for name in (log_path(out, log_format).name, "metrics.json")]
    return [*files, out / "metrics.json", *protocol_report_files(out, sets)]


def _simulate_axis(
    plant_file: Path,
    controller_file: Path | None,
    out: str | Path,
    scenario: str,
    duration: float | None,
    trajectory: str,
    trajectory_file: Path | None,
    log_format: str,
) -> SimulateOutcome:
    """``simulate --plant <force-driven plant> --controller <position controller>``."""
    from lugretool.params.axis import is_position_controller_file, load_force_plant, load_position_controller
    from lugretool.sim.axisrun import simulate_axis_run

    if controller_file is None or not is_position_controller_file(controller_file):
        raise UsageError(
            f"--plant {plant_file} is force-driven: give --controller a position controller file "
            '([controller] kind = "position_pd", e.g. datasets/emps/controller.toml)'
        )
    if scenario != "tracking":
        raise UsageError(f"--scenario {scenario}: a force-driven plant runs the tracking scenario only")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"--duration {duration:g} s must be a positive number")
    if trajectory == "csv" and trajectory_file is None:
        raise UsageError("the csv trajectory needs a --trajectory-file")
    if log_format not in LOG_FORMATS:
        raise UsageError(f"unknown --log-format {log_format!r}; expected {', '.join(LOG_FORMATS)}")
    plant = load_force_plant(plant_file)
    controller = load_position_controller(controller_file)
    out = output_directory(out, "--out")
    planned = [log_path(out, log_format), out / "metrics.json"]
    with writing([plant_file, controller_file, trajectory_file], planned):
        files, metrics, _ = simulate_axis_run(
            plant,
            controller,
            out,
            trajectory=trajectory,
            duration=duration,
            trajectory_file=trajectory_file,
            log_format=log_format,
            labels=(str(plant_file), str(controller_file)),
        )
    finding = (
        f"force-driven run ({metrics['reference']}, {metrics['duration']:g} s): rms tracking error "
        f"{1e3 * metrics['rms_error']:.4g} mm, peak {1e3 * metrics['peak_error']:.4g} mm, peak command "
        f"{metrics['peak_command']:.3g} V; plant {plant_file}, controller {controller_file}"
    )
    return SimulateOutcome(None, files, [], {}, lines=[finding])


def simulate_command(
    out: str | Path,
    scenario: str = "tracking",
    preset_name: str = "sobczyk2016",
    plant_file: Path | None = None,
    controller_file: Path | None = None,
    gain_set: str = "all",
    duration: float | None = None,
    seed: int = 0,
    noise: bool = True,
    jobs: int | None = None,
    log_format: str = "mcap",
    trajectory: str = "sine",
    trajectory_file: Path | None = None,
    speeds: str | None = None,
    commands: str | None = None,
    progress: Progress | None = None,
    substeps: int | None = None,
    spool_steps: bool = True,
    scheduler: str | None = None,
    workers: int | None = None,
    figures: str = "none",
) -> SimulateOutcome:
    """Everything ``lugretool simulate`` does; returns what it wrote and found.

    ``scheduler`` and ``workers`` (``--scheduler``, ``--workers``) or their shorthand ``jobs``
    (``--jobs``) choose where the gain sets run; the default is serial, because the paper's
    protocol is five runs of under a second each, and starting a local cluster and sending each
    run's samples back from it take longer (``benchmarks/bench_scheduler.py``).

    ``gain_set`` is ``all`` or numbers like ``1,3,5``; ``speeds`` and ``commands`` are
    comma-separated numbers. ``progress`` (:class:`lugretool.progress.Progress`) is told every
    phase of the job in turn: simulating [s], writing the logs, writing the report (the CLI
    draws a bar per phase, and says its status lines, such as a compile notice, in between).
    ``figures`` (``--figures``: none, png or svg) adds static figures to the report.
    """
    from lugretool.report.reportpage import check_figures

    check_figures(figures)
    if plant_file is not None and is_force_plant_file(plant_file):
        return _simulate_axis(
            plant_file, controller_file, out, scenario, duration, trajectory, trajectory_file, log_format
        )
    setup = load_run_setup(preset_name, plant_file, controller_file)
    if substeps is not None:
        try:
            setup = replace_substeps(setup, substeps)
        except ParameterError as err:
            raise UsageError(f"--substeps {substeps}: {err}") from None
    period = setup.controller.control_period
    where, size = scheduler_options(scheduler, workers, jobs, default=SERIAL)
    if seed < 0:
        raise UsageError(f"--seed {seed} must be >= 0")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"--duration {duration:g} s must be a positive number")
    if scenario not in scenarios.SCENARIOS:
        raise UsageError(f"unknown scenario {scenario!r}; expected one of {', '.join(scenarios.SCENARIOS)}")
    numbers = parse_gain_sets(gain_set, "--gain-set") if scenario == "tracking" else None
    if scenario == "tracking" and trajectory == "csv" and trajectory_file is None:
        raise UsageError("the csv trajectory needs a --trajectory-file")
    if duration is not None and scenario != "tracking" and int(round(duration / period)) < 2:
        raise UsageError(f"--duration {duration:g} s is shorter than two control periods")
    if log_format not in LOG_FORMATS:
        raise UsageError(f"unknown --log-format {log_format!r}; expected {', '.join(LOG_FORMATS)}")
    out = output_directory(out, "--out")
    inputs = [plant_file, controller_file, trajectory_file]
    with writing(inputs, _planned_files(out, scenario == "tracking", numbers, log_format)):
        provenance = None
        if scenario == "tracking":
            provenance = describe_gain_sets(setup, preset_name, plant_file, controller_file, numbers)
        outcome = simulate_bench(
            setup,
            out,
            scenario,
            gain_sets=numbers,
            duration=duration,
            seed=seed,
            noise=noise,
            log_format=log_format,
            trajectory=trajectory,
            trajectory_file=trajectory_file,
            speeds=_floats(speeds, "--speeds") if scenario == "friction-sweep" else None,
            commands=_floats(commands, "--commands") if scenario == "valve-test" else None,
            spool_steps=spool_steps,
            progress=progress,
            scheduler=where,
            workers=size,
            provenance=provenance,
        )
        from lugretool.report.simreport import write_simulation_report

        write_simulation_report(outcome, progress, figures=figures)
        if provenance is not None:
            outcome.lines.append(provenance)
        return outcome
