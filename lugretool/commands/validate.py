"""``lugretool validate``: score a plant file on recorded runs, from the command's option values."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lugretool.commands._paths import output_directory, writing
from lugretool.commands._scheduler import scheduler_options
from lugretool.errors import UsageError
from lugretool.logs import mapping_from_options
from lugretool.params import load_setup, preset
from lugretool.params.axis import (
    ForcePlant,
    is_force_plant_file,
    is_position_controller_file,
    load_force_plant,
    load_position_controller,
)
from lugretool.progress import SILENT, Progress
from lugretool.report.validatereport import output_files, write_validation_report
from lugretool.validate import DEFAULT_CUTOFF, DEFAULT_INIT_WINDOW, LEVELS
from lugretool.validate.runs import ValidationOutcome, validate_logs


def validate_command(
    logs: Sequence[Path],
    plant_file: Path | None = None,
    preset_name: str = "sobczyk2016",
    controller_file: Path | None = None,
    out: Path | None = None,
    min_fit: float | None = None,
    gate: str | None = None,
    init_window: float = DEFAULT_INIT_WINDOW,
    levels: str | None = None,
    friction: str = "lugre",
    cutoff: float = DEFAULT_CUTOFF,
    noise: str = "log",
    compensation_start: float | None = None,
    adaptation_start: float | None = None,
    mapping: Any = (),
    units: Any = (),
    mapping_file: Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    ignore_crc: bool = False,
    figures: str = "none",
    progress: Progress | None = None,
) -> ValidationOutcome:
    """Everything ``lugretool validate`` does, from its option values.

    ``levels`` is a comma-separated subset of :data:`lugretool.validate.LEVELS`, ``gate`` the
    comma-separated channels ``min_fit`` applies to (``pressure.pressure_1``, or ``position``
    for every level's); ``mapping`` and ``units`` are the ``name=channel`` and ``name=unit``
    strings of the command; ``scheduler`` and ``workers`` (default: a local cluster of the
    machine's cores) choose where each log is validated; ``ignore_crc`` reads damaged MCAP logs
    past their CRC mismatches; ``compensation_start`` and ``adaptation_start`` [s] give the
    closed loop's schedule (either alone is enough). A force-driven plant file
    (``[drive] kind = "force"``) is validated by :func:`lugretool.validate.axis.validate_axis`,
    with a position controller file for its closed loop. ``figures`` (none, png,
    svg) adds static figures to the reports; ``progress``
    (:class:`lugretool.progress.Progress`) is told the phase "validating" (one unit per log;
    one log: its steps, :func:`lugretool.validate.runs.validate_logs`) and "writing the report".
    """
    from lugretool.report.reportpage import check_figures

    check_figures(figures)
    if not logs:
        raise UsageError("give at least one log to validate")
    if min_fit is not None and not math.isfinite(min_fit):
        raise UsageError(f"--min-fit {min_fit!r} must be a number [%]")
    if not (math.isfinite(init_window) and init_window >= 0):
        raise UsageError(f"--init-window {init_window!r} must be a number of seconds >= 0")
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise UsageError(f"--cutoff {cutoff!r} must be a positive frequency [Hz]")
    if friction not in ("lugre", "static"):
        raise UsageError(f"--friction {friction!r}: expected lugre or static")
    if noise not in ("log", "off"):
        raise UsageError(f"--noise {noise!r}: expected log or off")
    gated = None
    if gate is not None:
        gated = tuple(part.strip() for part in gate.split(",") if part.strip())
        if not gated:
            raise UsageError(
                f"--gate {gate!r}: expected comma-separated channels, e.g. closed_loop.position,pressure_1"
            )
        if min_fit is None:
            raise UsageError("--gate names the channels of --min-fit: give --min-fit too")
    chosen = None
    if levels is not None:
        chosen = tuple(part.strip() for part in levels.split(",") if part.strip())
        if not chosen or any(name not in LEVELS for name in chosen):
            raise UsageError(f"--levels {levels!r}: expected a comma-separated subset of {', '.join(LEVELS)}")
    schedule = None
    if compensation_start is not None or adaptation_start is not None:
        for option, value in (("--compensation-start", compensation_start), ("--adaptation-start", adaptation_start)):
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise UsageError(f"{option} {value!r} must be a time >= 0 [s]")
        if compensation_start is not None and adaptation_start is not None and compensation_start > adaptation_start:
            raise UsageError(
                f"the schedule needs --compensation-start ({compensation_start:g} s) <= "
                f"--adaptation-start ({adaptation_start:g} s)"
            )
        schedule = (compensation_start, adaptation_start)
    where, size = scheduler_options(scheduler, workers)
    if out is not None:
        out = output_directory(out, "--out")
    inputs = [*logs, plant_file, controller_file, mapping_file]
    with writing(inputs, output_files(logs, out) if out is not None else []):
        base = preset(preset_name)
        plant: Any = base
        if plant_file is not None:
            plant = (
                load_force_plant(plant_file) if is_force_plant_file(plant_file) else load_setup(plant_file, base=base)
            )
        plant_label = str(plant_file) if plant_file is not None else f"preset {preset_name}"
        controller: Any = None
        if controller_file is not None and is_position_controller_file(controller_file):
            controller = load_position_controller(controller_file)
        elif controller_file is not None:
            if isinstance(plant, ForcePlant):
                raise UsageError(
                    f"--controller {controller_file}: a force-driven plant needs a position controller "
                    '([controller] kind = "position_pd")'
                )
            controller = load_setup(controller_file, base=base).controller
        outcome = validate_logs(
            [Path(p) for p in logs],
            plant,
            plant_label=plant_label,
            controller=controller,
            controller_label=str(controller_file),
            min_fit=min_fit,
            gated=gated,
            mapping=mapping_from_options(mapping, units, mapping_file),
            levels=chosen,
            init_window=init_window,
            friction=friction,
            cutoff=cutoff,
            noise=noise,
            schedule=schedule,
            scheduler=where,
            workers=size,
            ignore_crc=ignore_crc,
            progress=progress,
        )
        if out is not None:
            with (progress or SILENT).phase("writing the report", 0):
                write_validation_report(outcome, out, figures)
        return outcome
