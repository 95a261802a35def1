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
    mapping: Any = (),
    units: Any = (),
    mapping_file: Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    ignore_crc: bool = False,
    progress: Progress | None = None,
) -> ValidationOutcome:
    """Everything ``lugretool validate`` does, from its option values.

    ``levels`` is a comma-separated subset of :data:`lugretool.validate.LEVELS`, ``gate`` the
    comma-separated channels ``min_fit`` applies to (``pressure.pressure_1``, or ``position``
    for every level's); ``mapping`` and ``units`` are the ``name=channel`` and ``name=unit``
    strings of the command; ``scheduler`` and ``workers`` (default: a local cluster of the
    machine's cores) choose where each log is validated; ``ignore_crc`` reads damaged MCAP logs
    past their CRC mismatches; ``progress`` (:class:`lugretool.progress.Progress`) is told the
    phase "validating" (one unit per log) and "writing the report".
    """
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
    where, size = scheduler_options(scheduler, workers)
    if out is not None:
        out = output_directory(out, "--out")
    inputs = [*logs, plant_file, controller_file, mapping_file]
    with writing(inputs, output_files(logs, out) if out is not None else []):
        base = preset(preset_name)
        plant = load_setup(plant_file, base=base) if plant_file is not None else base
        plant_label = str(plant_file) if plant_file is not None else f"preset {preset_name}"
        controller = load_setup(controller_file, base=base).controller if controller_file is not None else None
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
            scheduler=where,
            workers=size,
            ignore_crc=ignore_crc,
            progress=progress,
        )
        if out is not None:
            with (progress or SILENT).phase("writing the report", 0):
                write_validation_report(outcome, out)
        return outcome
