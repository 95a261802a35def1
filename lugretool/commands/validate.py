"""``lugretool validate``: score a plant file on recorded runs, from the command's option values."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lugretool.errors import LogError, ParameterError, UsageError
from lugretool.params import Setup, load_setup, preset, setup_from_dict
from lugretool.validate import DEFAULT_CUTOFF, DEFAULT_INIT_WINDOW, LEVELS, ValidationResult, validate


@dataclass
class ValidateOutcome:
    """What :func:`validate_command` produced: per-log results, files and the gate's verdict."""

    results: dict[str, ValidationResult]
    files: list[Path]
    #: one line per channel below ``min_fit``: log, level, channel and fit
    failures: list[str] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)
    out: Path | None = None

    @property
    def exit_code(self) -> int:
        return 1 if self.failures else 0

    def summary(self) -> str:
        """What the terminal shows: where the parameters came from, the score table, the files."""
        from lugretool.report.validatereport import format_table

        lines = [*self.sources, format_table(self.results)]
        if self.out is not None:
            lines.append(f"wrote {len(self.files)} files under {self.out}")
        return "\n".join(lines)


def validation_setup(
    log, plant: Setup, plant_label: str, controller: Setup | None, controller_label: str = ""
) -> tuple[Setup, list[str], str]:
    """The setup a log is validated with: the plant under test, the run's controller.

    The physical plant (cylinder, air, valve, friction) is always ``plant``'s. How the run was
    recorded and controlled is the log's when it carries it: the sensors (noise, quantization,
    the controller's differentiator) and the simulation settings, else ``plant``'s; the
    controller is ``controller``'s when given, else the log's, else ``plant``'s. Returns the
    setup, one line per source and where the controller came from.
    """
    sources = [f"plant from {plant_label}"]
    carried = {k: v for k, v in (log.parameters or {}).items() if k in ("controller", "simulation", "sensors")}
    setup = plant
    if carried:
        try:
            from_log = setup_from_dict(carried, plant, f"{log.source} parameters")
        except ParameterError as err:
            raise LogError(f"{log.source}: the parameters stored in the log are invalid: {err}") from None
        setup = dataclasses.replace(
            plant,
            plant=dataclasses.replace(plant.plant, sensors=from_log.plant.sensors),
            controller=from_log.controller,
            simulation=from_log.simulation,
        )
    if controller is not None:
        setup = dataclasses.replace(setup, controller=controller.controller)
        where = controller_label
    elif "controller" in carried:
        where = "log's parameters"
    else:
        where = plant_label
    sources.append(f"controller from {where}")
    for group, what in (("sensors", "sensors"), ("simulation", "simulation settings")):
        sources.append(f"{what} from " + ("the log's parameters" if group in carried else plant_label))
    return setup, sources, where


def validate_command(
    logs: Sequence[Path],
    plant_file: Path | None = None,
    preset_name: str = "sobczyk2016",
    controller_file: Path | None = None,
    out: Path | None = None,
    min_fit: float | None = None,
    init_window: float = DEFAULT_INIT_WINDOW,
    levels: str | None = None,
    friction: str = "lugre",
    cutoff: float = DEFAULT_CUTOFF,
    noise: str = "log",
    mapping=(),
    units=(),
    mapping_file: Path | None = None,
) -> ValidateOutcome:
    """Everything ``lugretool validate`` does: read each log, validate the plant, write the
    outputs (with one log into ``out``, with several into ``out/<log stem>/``), apply the gate.

    ``levels`` is a comma-separated subset of :data:`lugretool.validate.LEVELS`; ``min_fit``
    [%] fails every scored channel whose fit is below it.
    """
    from lugretool.logs import mapping_from_options, read_log
    from lugretool.report.validatereport import write_validation_outputs

    if not logs:
        raise UsageError("give at least one log to validate")
    if min_fit is not None and not math.isfinite(min_fit):
        raise UsageError(f"--min-fit {min_fit!r} must be a number [%]")
    chosen = None
    if levels is not None:
        chosen = tuple(part.strip() for part in levels.split(",") if part.strip())
        unknown = [name for name in chosen if name not in LEVELS]
        if unknown or not chosen:
            raise UsageError(f"--levels {levels!r}: expected a comma-separated subset of {', '.join(LEVELS)}")
    base = preset(preset_name)
    plant = load_setup(plant_file, base=base) if plant_file is not None else base
    plant_label = str(plant_file) if plant_file is not None else f"preset {preset_name}"
    controller = load_setup(controller_file, base=base) if controller_file is not None else None
    mapping_spec = mapping_from_options(mapping, units, mapping_file)
    paths = [Path(p) for p in logs]
    stems = [p.stem for p in paths]
    if len(set(stems)) != len(stems):
        stems = [f"{i + 1}_{stem}" for i, stem in enumerate(stems)]
    results: dict[str, ValidationResult] = {}
    files: list[Path] = []
    failures: list[str] = []
    all_sources: list[str] = []
    for index, (path, stem) in enumerate(zip(paths, stems, strict=True)):
        log = read_log(path, mapping_spec, required=("position",))
        setup, sources, where = validation_setup(log, plant, plant_label, controller, str(controller_file))
        result = validate(
            log,
            setup,
            levels=chosen,
            init_window=init_window,
            friction=friction,
            cutoff=cutoff,
            noise=noise,
            schedule_source=f"controller ({where})",
        )
        label = str(path) if str(path) not in results else f"{path}#{index + 1}"
        results[label] = result
        all_sources.extend(s for s in sources if s not in all_sources)
        if out is not None:
            target = Path(out) if len(paths) == 1 else Path(out) / stem
            files.extend(write_validation_outputs(result, target, {"sources": sources, "min_fit": min_fit}))
        if min_fit is not None:
            for row in result.below(min_fit):
                failures.append(
                    f"{path}: {row['level']} {row['channel']} fit {row['fit_percent']:.3f} % is below "
                    f"--min-fit {min_fit:g} %"
                )
    return ValidateOutcome(results, files, failures, all_sources, None if out is None else Path(out))
