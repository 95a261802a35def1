"""``lugretool replay``: recorded logs through the adaptive observer, from the command's option values."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lugretool.commands._paths import output_directory, writing
from lugretool.commands._scheduler import scheduler_options
from lugretool.errors import LogError, UsageError
from lugretool.logs import mapping_from_options
from lugretool.params import load_setup, preset
from lugretool.progress import SILENT, Progress
from lugretool.replay import ReplayOutcome, ScheduleError, replay_logs
from lugretool.report.replayreport import output_files, write_replay_report


def _rate(value: float | None, option: str, unit: str) -> None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise UsageError(f"{option} {value:g} {unit} must be a finite number >= 0")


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
            bounds = tuple(float(part) for part in upper_bounds.split(","))
        except ValueError:
            raise UsageError(f"--upper-bounds {upper_bounds!r} must be three numbers") from None
        if len(bounds) != 3 or any(math.isnan(b) for b in bounds):
            raise UsageError(f"--upper-bounds {upper_bounds!r} must be three numbers")
    _rate(leakage_rate, "--leakage-rate", "1/s")
    _rate(deadzone_width, "--deadzone-width", "m/s")
    mapping_spec = mapping_from_options(mapping, units, mapping_file)
    schedule = None
    if compensation_start is not None or adaptation_start is not None:
        for option, value in (("--compensation-start", compensation_start), ("--adaptation-start", adaptation_start)):
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise UsageError(f"{option} {value:g} s must be a number >= 0")
        if compensation_start is not None and adaptation_start is not None and compensation_start > adaptation_start:
            raise UsageError(
                f"the schedule needs --compensation-start ({compensation_start:g} s) <= "
                f"--adaptation-start ({adaptation_start:g} s)"
            )
        schedule = (compensation_start, adaptation_start)
    where, size = scheduler_options(scheduler, workers, jobs)
    if not (math.isfinite(window) and window > 0):
        raise UsageError(f"--window {window:g} s must be > 0")
    for value, option in ((compensation_start, "--compensation-start"), (adaptation_start, "--adaptation-start")):
        if value is not None and not math.isfinite(value):
            raise UsageError(f"{option} {value:g} s must be a finite number")
    out = output_directory(out, "--out")
    inputs = [*logs, plant_file, controller_file, mapping_file]
    with writing(inputs, output_files(list(logs), out, laws or [None])):
        try:
            outcome = replay_logs(
                [Path(p) for p in logs],
                setup,
                laws=laws,
                controller=override,
                mapping=mapping_spec,
                window=window,
                use_log_parameters=use_log_parameters,
                schedule=schedule,
                scheduler=where,
                workers=size,
                ignore_crc=ignore_crc,
                leakage_rate=leakage_rate,
                deadzone_width=deadzone_width,
                upper_bounds=(bounds[0], bounds[1], bounds[2]) if bounds is not None else None,
                progress=progress,
            )
        except ScheduleError as err:
            error = LogError(
                f"{err.source}: the log spans {err.duration:.4g} s and ends before adaptation starts at "
                f"{err.adaptation_start:g} s, so it would never adapt (it has no mode channel); give the schedule "
                "of the run with --compensation-start and --adaptation-start [s]"
            )
            error.notices = err.notices
            raise error from None
        with (progress or SILENT).phase("writing the report", 0):
            write_replay_report(outcome, out, figures)
        return outcome
