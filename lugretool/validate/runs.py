"""Validation of a plant on several log files: read, validate, write the outputs, apply a gate.

:func:`validate_logs` is what ``lugretool validate`` and the ``validate`` operation of
``lugretool check`` run: for each file it reads the log, builds the setup it is validated with
(:func:`validation_setup`), calls :func:`lugretool.validate.validate`, writes the outputs and
lists every channel whose fit is below a minimum.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lugretool.errors import LogError, LugretoolError, ParameterError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.params import Controller, Setup, checked_log_parameters, setup_from_dict
from lugretool.validate import DEFAULT_CUTOFF, DEFAULT_INIT_WINDOW, ValidationResult, validate


@dataclass
class ValidationOutcome:
    """What :func:`validate_logs` produced: per-log results, files and the gate's verdict."""

    results: dict[str, ValidationResult]
    files: list[Path]
    #: one line per channel below ``min_fit``: log, level, channel and fit
    failures: list[str] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)
    out: Path | None = None
    #: what the reader found suspicious in each log (a channel that looks like mm...), in the
    #: order of the logs (:attr:`lugretool.logs.BenchLog.notices`)
    notices: list = field(default_factory=list)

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
    log, plant: Setup, plant_label: str, controller: Controller | None = None, controller_label: str = ""
) -> tuple[Setup, list[str], str]:
    """The setup a log is validated with: the plant under test, the run's controller.

    The physical plant (cylinder, air, valve, friction) is always ``plant``'s. How the run was
    recorded and controlled is the log's when it carries it: the sensors (noise, quantization,
    the controller's differentiator) and the simulation settings, else ``plant``'s; the
    controller is ``controller``'s when given, else the log's, else ``plant``'s. Returns the
    setup, one line per source and where the controller came from.
    """
    sources = [f"plant from {plant_label}"]
    checked_log_parameters(log, plant)  # every group the log carries, also those not used here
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
        setup = dataclasses.replace(setup, controller=controller)
        where = controller_label
    elif "controller" in carried:
        where = "log's parameters"
    else:
        where = plant_label
    sources.append(f"controller from {where}")
    for group, what in (("sensors", "sensors"), ("simulation", "simulation settings")):
        sources.append(f"{what} from " + ("the log's parameters" if group in carried else plant_label))
    return setup, sources, where


def _validate_one(task) -> tuple[ValidationResult, list[str], tuple]:
    """Read one log and validate the plant on it (one task of :func:`validate_logs`); returns the
    result, where its parameters came from and the log's notices."""
    from lugretool.logs import read_log

    path, mapping, plant, plant_label, controller, controller_label, options, ignore_crc = task
    log = read_log(path, mapping, required=("position",), ignore_crc=ignore_crc)
    try:
        setup, sources, where = validation_setup(log, plant, plant_label, controller, controller_label)
        return validate(log, setup, schedule_source=f"controller ({where})", **options), sources, log.notices
    except LugretoolError as err:
        err.notices = log.notices  # they may explain it
        raise


def _stems(files_in: Sequence[Path]) -> list[str]:
    """The sub-directory of each log's outputs when there are several (numbered when two share a stem)."""
    stems = [p.stem for p in files_in]
    if len(set(stems)) != len(stems):
        stems = [f"{i + 1}_{stem}" for i, stem in enumerate(stems)]
    return stems


def output_files(paths: Sequence[str | Path], out: str | Path) -> list[Path]:
    """Every file :func:`validate_logs` may write under ``out`` for ``paths``."""
    from lugretool.report.validatereport import validation_files

    files_in = [Path(p) for p in paths]
    targets = [Path(out)] if len(files_in) == 1 else [Path(out) / stem for stem in _stems(files_in)]
    return [f for target in targets for f in validation_files(target)]


def validate_logs(
    paths: Sequence[str | Path],
    plant: Setup,
    plant_label: str = "the given plant",
    controller: Controller | None = None,
    controller_label: str = "the given controller",
    out: Path | None = None,
    min_fit: float | None = None,
    gated: tuple[str, ...] | None = None,
    mapping=None,
    levels: tuple[str, ...] | None = None,
    init_window: float = DEFAULT_INIT_WINDOW,
    friction: str = "lugre",
    cutoff: float = DEFAULT_CUTOFF,
    noise: str = "log",
    scheduler: str = SERIAL,
    workers: int | None = None,
    ignore_crc: bool = False,
) -> ValidationOutcome:
    """Validate ``plant`` on each log file; write the outputs when ``out`` is given.

    Each log (read, validated) is one task on ``scheduler``; the outputs are written here, in
    the order of ``paths``.

    Parameters
    ----------
    paths : sequence of path
        Log files (MCAP, CSV, Parquet).
    plant : Setup
        The plant under test (and the defaults of what the logs do not carry).
    plant_label, controller_label : str
        Where the plant and the controller came from, for the notes.
    controller : Controller, optional
        Replaces the controller the logs carry, in the closed loop.
    out : path, optional
        Output directory: with one log the outputs go there, with several to ``out/<log stem>/``.
    min_fit : float, optional
        Every scored channel whose fit is below it is a failure. [%]
    gated : tuple of str, optional
        The channels ``min_fit`` applies to, as ``<level>.<channel>`` or ``<channel>``; by default
        all. A name that no log scores is an error.
    mapping
        Channel mapping for :func:`lugretool.logs.read_log`.
    levels, init_window, friction, cutoff, noise
        See :func:`lugretool.validate.validate`.
    scheduler : str
        ``serial`` (the default: in this process), ``local`` (a Dask cluster on this machine)
        or ``tcp://HOST:PORT`` (see :func:`lugretool.executor.executor`; one log always runs in
        this process). The results are the same on every scheduler.
    workers : int, optional
        Worker threads of the local cluster (default: the cores).
    ignore_crc : bool
        Read MCAP logs past CRC mismatches and damaged records (:func:`lugretool.logs.read_log`).
    """
    from lugretool.report.validatereport import write_validation_outputs

    if not paths:
        raise UsageError("give at least one log to validate")
    if min_fit is not None and not math.isfinite(min_fit):
        raise UsageError(f"the minimum fit {min_fit!r} must be a number [%]")
    files_in = [Path(p) for p in paths]
    stems = _stems(files_in)
    results: dict[str, ValidationResult] = {}
    files: list[Path] = []
    failures: list[str] = []
    all_sources: list[str] = []
    notices: list = []
    options = {"levels": levels, "init_window": init_window, "friction": friction, "cutoff": cutoff, "noise": noise}
    labels = (plant_label, controller, controller_label)
    tasks = [(path, mapping, plant, *labels, options, ignore_crc) for path in files_in]
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(tasks), threads=True) as ex:
        outputs = ex.map(_validate_one, tasks, names=[str(p) for p in files_in], keep_errors=True)
    for index, (path, stem, (result, sources, found)) in enumerate(zip(files_in, stems, outputs, strict=True)):
        label = str(path) if str(path) not in results else f"{path}#{index + 1}"
        results[label] = result
        notices.extend(found)
        all_sources.extend(s for s in sources if s not in all_sources)
        if out is not None:
            target = Path(out) if len(files_in) == 1 else Path(out) / stem
            files.extend(write_validation_outputs(result, target, {"sources": sources, "min_fit": min_fit}))
        if min_fit is not None:
            for row in result.below(min_fit, gated):
                if math.isnan(row["fit_percent"]):
                    failures.append(
                        f"{path}: {row['level']} {row['channel']} fit is undefined (the measured channel is "
                        f"constant), so it cannot show the minimum of {min_fit:g} %; leave the channel out of the gate"
                    )
                    continue
                failures.append(
                    f"{path}: {row['level']} {row['channel']} fit {row['fit_percent']:.6g} % is below the "
                    f"minimum of {min_fit:g} %"
                )
    if gated is not None:
        scored = {
            name
            for result in results.values()
            for r in result.rows()
            for name in (r["channel"], f"{r['level']}.{r['channel']}")
        }
        unknown = [name for name in gated if name not in scored]
        if unknown:
            raise UsageError(
                f"the gated channel {unknown[0]!r} is not scored on these logs; they score "
                + ", ".join(sorted(n for n in scored if "." in n))
            )
    return ValidationOutcome(results, files, failures, all_sources, None if out is None else Path(out), notices)
