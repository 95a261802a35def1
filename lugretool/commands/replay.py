"""``lugretool replay``: recorded logs through the adaptive observer, from the command's option values."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lugretool.commands._paths import output_directory, writing
from lugretool.commands._scheduler import scheduler_options
from lugretool.errors import LogError, UsageError
from lugretool.logs import mapping_from_options
from lugretool.params import Controller, Setup, load_setup, preset
from lugretool.progress import SILENT, Progress
from lugretool.replay import ReplayOutcome, ScheduleError, replay_logs
from lugretool.report.replayreport import output_files, write_replay_report


def _nonnegative(value: float | None, option: str, unit: str) -> None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise UsageError(f"{option} {value:g} {unit} must be a finite number >= 0")


@dataclass(frozen=True)
class ObserverOptions:
    """The option values ``replay`` and ``monitor`` share, checked and parsed."""

    setup: Setup
    controller: Controller | None
    laws: list[str] | None
    upper_bounds: tuple[float, float, float] | None
    mapping: Any
    schedule: tuple[float | None, float | None] | None


def observer_options(
    preset_name: str,
    plant_file: Path | None,
    controller_file: Path | None,
    law: str | None,
    compare: str | None,
    leakage_rate: float | None,
    deadzone_width: float | None,
    upper_bounds: str | None,
    window: float,
    mapping: Any,
    units: Any,
    mapping_file: Path | None,
    compensation_start: float | None,
    adaptation_start: float | None,
) -> ObserverOptions:
    """The parameters, laws, law options, mapping and schedule of ``replay`` and ``monitor``
    from their option values, each checked naming its option."""
    setup = preset(preset_name)
    if plant_file is not None:
        setup = load_setup(plant_file, base=setup)
    override = load_setup(controller_file, base=setup).controller if controller_file else None
    if law is not None and compare is not None:
        raise UsageError("give either --law or --compare, not both")
    laws = [part.strip() for part in compare.split(",") if part.strip()] if compare else ([law] if law else None)
    bounds = None
    if upper_bounds is not None:
        try:
            parts = tuple(float(part) for part in upper_bounds.split(","))
        except ValueError:
            raise UsageError(f"--upper-bounds {upper_bounds!r} must be three numbers") from None
        if len(parts) != 3 or any(math.isnan(b) for b in parts):
            raise UsageError(f"--upper-bounds {upper_bounds!r} must be three numbers")
        bounds = (parts[0], parts[1], parts[2])
    _nonnegative(leakage_rate, "--leakage-rate", "1/s")
    _nonnegative(deadzone_width, "--deadzone-width", "m/s")
    _nonnegative(compensation_start, "--compensation-start", "s")
    _nonnegative(adaptation_start, "--adaptation-start", "s")
    if compensation_start is not None and adaptation_start is not None and compensation_start > adaptation_start:
        raise UsageError(
            f"the schedule needs --compensation-start ({compensation_start:g} s) <= "
            f"--adaptation-start ({adaptation_start:g} s)"
        )
    schedule = None
    if compensation_start is not None or adaptation_start is not None:
        schedule = (compensation_start, adaptation_start)
    if not (math.isfinite(window) and window > 0):
        raise UsageError(f"--window {window:g} s must be > 0")
    mapping_spec = mapping_from_options(mapping, units, mapping_file)
    return ObserverOptions(setup, override, laws, bounds, mapping_spec, schedule)


def schedule_error(err: ScheduleError, what: str) -> LogError:
    """The error of a ``what`` (log, recording) that ends before adaptation and has no mode channel."""
    error = LogError(
        f"{err.source}: the {what} spans {err.duration:.4g} s and ends before adaptation starts at "
        f"{err.adaptation_start:g} s, so it would never adapt (it has no mode channel); give the schedule "
        "of the run with --compensation-start and --adaptation-start [s]"
    )
    error.notices = err.notices
    return error


def replay_command(
    logs: Sequence[Path],
    out: str | Path,
    preset_name: str = "sobczyk2016",
    plant_file: Path | None = None,
    controller_file: Path | None = None,
    law: str | None = None,
    compare: str | None = None,
    leakage_rate: float | None = None,
    deadzone_width: float | None = None,
    upper_bounds: str | None = None,
    window: float = 15.0,
    mapping: Any = (),
    units: Any = (),
    mapping_file: Path | None = None,
    jobs: int | None = None,
    use_log_parameters: bool = True,
    compensation_start: float | None = None,
    adaptation_start: float | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    ignore_crc: bool = False,
    figures: str = "none",
    progress: Progress | None = None,
) -> ReplayOutcome:
    """Everything ``lugretool replay`` does, from its option values.

    ``compare`` is comma-separated law names, ``upper_bounds`` three comma-separated numbers,
    ``mapping`` and ``units`` the ``name=channel`` and ``name=unit`` strings of the command
    (``mapping_file``: a TOML mapping file instead).
    ``compensation_start`` and ``adaptation_start`` [s] give the schedule (either alone is
    enough); a log with no schedule of its own that ends before the controller's adaptation
    start is an error naming both options. ``scheduler`` and ``workers`` (default: a local
    cluster of the machine's cores) or their shorthand ``jobs`` choose where each log and law
    is replayed; ``ignore_crc`` reads damaged MCAP logs past their CRC mismatches. ``figures``
    (none, png, svg) adds static figures to the reports; ``progress``
    (:class:`lugretool.progress.Progress`) is told the phases "replaying" (one unit per log and
    law) and "writing the report".
    """
    from lugretool.report.reportpage import check_figures

    check_figures(figures)
    o = observer_options(
        preset_name,
        plant_file,
        controller_file,
        law,
        compare,
        leakage_rate,
        deadzone_width,
        upper_bounds,
        window,
        mapping,
        units,
        mapping_file,
        compensation_start,
        adaptation_start,
    )
    where, size = scheduler_options(scheduler, workers, jobs)
    out = output_directory(out, "--out")
    inputs = [*logs, plant_file, controller_file, mapping_file]
    with writing(inputs, output_files(list(logs), out, o.laws or [None])):
        try:
            outcome = replay_logs(
                [Path(p) for p in logs],
                o.setup,
                laws=o.laws,
                controller=o.controller,
                mapping=o.mapping,
                window=window,
                use_log_parameters=use_log_parameters,
                schedule=o.schedule,
                scheduler=where,
                workers=size,
                ignore_crc=ignore_crc,
                leakage_rate=leakage_rate,
                deadzone_width=deadzone_width,
                upper_bounds=o.upper_bounds,
                progress=progress,
            )
        except ScheduleError as err:
            raise schedule_error(err, "log") from None
        with (progress or SILENT).phase("writing the report", 0):
            write_replay_report(outcome, out, figures)
        return outcome
