"""Validation of a plant on several log files: read, validate, apply a gate.

:func:`validate_logs` is what ``lugretool validate`` and the ``validate`` operation of
``lugretool check`` run: for each file it reads the log, builds the setup it is validated with
(:func:`validation_setup`), calls :func:`lugretool.validate.validate` and lists every channel
whose fit is below a minimum. The outputs are written from the outcome by
:func:`lugretool.report.validatereport.write_validation_report`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lugretool.errors import LogError, LugretoolError, ParameterError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.params import Controller, Setup, checked_log_parameters, preset, setup_from_dict
from lugretool.params.axis import ForcePlant, PositionController, is_position_controller_file, load_position_controller
from lugretool.params.describe import describe_controller
from lugretool.progress import SILENT, Advance, Progress, follow
from lugretool.results import ResultMethods
from lugretool.validate import DEFAULT_CUTOFF, DEFAULT_INIT_WINDOW, LEVELS, ValidationResult, validate


@dataclass
class ValidationOutcome(ResultMethods):
    """What :func:`validate_logs` produced: per-log results, files and the gate's verdict."""

    results: dict[str, ValidationResult]
    #: the files written for it (:func:`lugretool.report.validatereport.write_validation_report`)
    files: list[Path]
    #: one line per channel below ``min_fit``: log, level, channel and fit
    failures: list[str] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)
    #: where the outputs were written, if they were
    out: Path | None = None
    #: what the reader found suspicious in each log (a channel that looks like mm...), in the
    #: order of the logs (:attr:`lugretool.logs.BenchLog.notices`)
    notices: list = field(default_factory=list)
    #: the logs validated, in the order given
    paths: list[Path] = field(default_factory=list)
    #: where each log's parameters came from, by its label in ``results``
    log_sources: dict[str, list[str]] = field(default_factory=dict)
    #: the minimum fit of the gate [%], if any
    min_fit: float | None = None

    @property
    def exit_code(self) -> int:
        return 1 if self.failures else 0

    def to_pandas(self) -> Any:
        """Every score of every log: one row per log, level and channel."""
        import pandas as pd

        return pd.DataFrame([{"log": label, **row} for label, result in self.results.items() for row in result.rows()])

    def summary(self) -> str:
        """What the terminal shows: where the parameters came from, the score table, the files."""
        from lugretool.validate.table import format_table

        lines = [*self.sources, format_table(self.results)]
        if self.out is not None:
            lines.append(f"wrote {len(self.files)} files under {self.out}")
        return "\n".join(lines)


def validation_setup(
    log: Any, plant: Setup, plant_label: str, controller: Controller | None = None, controller_label: str = ""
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
        where = "the log's parameters"
    elif plant.controller == preset("sobczyk2016").controller:
        where = "preset sobczyk2016 (" + (
            "the log carries none)"
            if plant_label.startswith("preset")
            else f"neither the log nor {plant_label} carries one)"
        )
    else:
        where = plant_label
    sources.append(f"controller from {where}")
    for group, what in (("sensors", "sensors"), ("simulation", "simulation settings")):
        sources.append(f"{what} from " + ("the log's parameters" if group in carried else plant_label))
    return setup, sources, where


def _validate_one(task: Any) -> tuple[ValidationResult, list[str], tuple]:
    """Read one log and validate the plant on it (one task of :func:`validate_logs`); returns the
    result, where its parameters came from and the log's notices. An optional ninth item of the
    task is told 1 when the log is read and then each level's share of work done
    (:func:`validate`; it only records them: :func:`lugretool.progress.follow`)."""
    from lugretool.logs import read_log

    path, mapping, plant, plant_label, controller, controller_label, options, ignore_crc, *told = task
    advance = told[0] if told else None
    log = read_log(path, mapping, required=("position",), ignore_crc=ignore_crc)
    if advance is not None:
        advance(1.0)
    if isinstance(plant, ForcePlant):
        from lugretool.validate.axis import validate_axis

        axis_controller = controller if isinstance(controller, PositionController) else None
        sources = [f"plant from {plant_label} (force-driven)"]
        sources.append(
            describe_controller(axis_controller, controller_label)
            if axis_controller is not None
            else "controller: none given (a force-driven plant file holds none): no closed loop"
        )
        levels = options.get("levels")
        try:
            return validate_axis(log, plant, axis_controller, levels=levels), sources, log.notices
        except LugretoolError as err:
            err.notices = log.notices
            raise
    if isinstance(controller, PositionController):
        raise UsageError(
            f"{controller_label} is a position controller of a force-driven axis; {plant_label} is pneumatic"
        )
    try:
        setup, sources, where = validation_setup(log, plant, plant_label, controller, controller_label)
        schedule = options.get("schedule")
        if schedule is not None:
            c = setup.controller
            start = c.compensation_start if schedule[0] is None else schedule[0]
            adapt = max(c.adaptation_start, start) if schedule[1] is None else schedule[1]
            if adapt < start:
                raise UsageError(f"the schedule needs compensation start {start:g} s <= adaptation start {adapt:g} s")
            setup = dataclasses.replace(
                setup, controller=dataclasses.replace(c, compensation_start=start, adaptation_start=adapt)
            )
            options = {**options, "schedule": (start, adapt)}
        sources = [s for s in sources if not s.startswith("controller from")]
        sources.insert(1, describe_controller(setup.controller, where, _schedule_text(log, options.get("schedule"))))
        options = {k: v for k, v in options.items() if k != "schedule" or v is not None}
        result = validate(log, setup, schedule_source=f"controller ({where})", advance=advance, **options)
        return result, sources, log.notices
    except LugretoolError as err:
        err.notices = log.notices  # they may explain it
        raise


def _schedule_text(log: Any, schedule: tuple[float, float] | None) -> str:
    if schedule is not None:
        return f"schedule {schedule[0]:g}/{schedule[1]:g} s (given: --compensation-start/--adaptation-start)"
    if "mode" in log.columns:
        return "schedule from the log's mode channel"
    return ""


def validate_logs(
    logs: Sequence[str | Path],
    setup: Setup,
    *,
    plant_label: str = "the given plant",
    controller: str | Path | Controller | PositionController | None = None,
    controller_label: str = "the given controller",
    min_fit: float | None = None,
    gated: tuple[str, ...] | None = None,
    mapping: Any = None,
    levels: tuple[str, ...] | None = None,
    init_window: float = DEFAULT_INIT_WINDOW,
    friction: str = "lugre",
    cutoff: float = DEFAULT_CUTOFF,
    noise: str = "log",
    schedule: tuple[float | None, float | None] | None = None,
    scheduler: str = SERIAL,
    workers: int | None = None,
    ignore_crc: bool = False,
    progress: Progress | None = None,
) -> ValidationOutcome:
    """Validate ``plant`` on each log file and apply the gate ``min_fit``.

    Each log (read, validated) is one task on ``scheduler``. Nothing is written:
    :func:`lugretool.report.validatereport.write_validation_report` writes the outputs.

    Parameters
    ----------
    logs : sequence of path
        Log files (MCAP, CSV, Parquet).
    setup : Setup
        The plant under test (and the defaults of what the logs do not carry).
    plant_label, controller_label : str
        Where the plant and the controller came from, for the notes.
    controller : path or Controller, optional
        A controller parameter file, or a :class:`~lugretool.params.Controller`, that replaces
        the controller the logs carry, in the closed loop.
    min_fit : float, optional
        Every scored channel whose fit is below it is a failure. [%]
    gated : tuple of str, optional
        The channels ``min_fit`` applies to, as ``<level>.<channel>`` or ``<channel>``; by default
        all. A name that no log scores is an error.
    mapping
        Channel mapping for :func:`lugretool.logs.read_log`.
    levels, init_window, friction, cutoff, noise
        See :func:`lugretool.validate.validate`.
    schedule : (float or None, float or None), optional
        Compensation and adaptation start [s] of the closed loop, replacing the controller's and
        the log's mode channel (None keeps the controller's value of that one).
    scheduler : str
        ``serial`` (the default: in this process), ``local`` (a Dask cluster on this machine)
        or ``tcp://HOST:PORT`` (see :func:`lugretool.executor.executor`; one log always runs in
        this process). The results are the same on every scheduler.
    workers : int, optional
        Worker threads of the local cluster (default: the cores).
    ignore_crc : bool
        Read MCAP logs past CRC mismatches and damaged records (:func:`lugretool.logs.read_log`).
    progress : Progress, optional
        Told the phase "validating" of one unit per log, advanced as each ends
        (:mod:`lugretool.progress`); for one log, the phase "validating" of its steps (reading
        it, then each level, the closed loop as its simulation advances), the validation on a
        thread of its own (:func:`lugretool.progress.follow`).
    """
    paths, plant = list(logs), setup
    if isinstance(controller, str | Path):
        from lugretool.params import load_setup

        controller_label = controller_label if controller_label != "the given controller" else str(controller)
        if is_position_controller_file(controller):
            controller = load_position_controller(controller)
        else:
            if isinstance(setup, ForcePlant):
                raise UsageError(f'{controller} is not a position controller ([controller] kind = "position_pd")')
            controller = load_setup(controller, base=setup).controller
    if not paths:
        raise UsageError("give at least one log to validate")
    if min_fit is not None and not math.isfinite(min_fit):
        raise UsageError(f"the minimum fit {min_fit!r} must be a number [%]")
    files_in = [Path(p) for p in paths]
    results: dict[str, ValidationResult] = {}
    log_sources: dict[str, list[str]] = {}
    failures: list[str] = []
    all_sources: list[str] = []
    notices: list = []
    options = {
        "levels": levels,
        "init_window": init_window,
        "friction": friction,
        "cutoff": cutoff,
        "noise": noise,
        "schedule": schedule,
    }
    labels = (plant_label, controller, controller_label)
    tasks = [(path, mapping, plant, *labels, options, ignore_crc) for path in files_in]
    names = [str(p) for p in files_in]
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(tasks), threads=True) as ex:
        if progress is not None and len(tasks) == 1:  # one log: its steps (the docstring)
            steps = 1 + len(levels or LEVELS)

            def one(advance: Advance) -> list:
                return ex.map(_validate_one, [(*tasks[0], advance)], names=names, keep_errors=True)

            outputs = follow(one, progress, "validating", steps, "steps")
        else:
            with (progress or SILENT).phase("validating", len(tasks), "logs") as advance:
                outputs = ex.map(_validate_one, tasks, names=names, keep_errors=True, progress=advance)
    for index, (path, (result, sources, found)) in enumerate(zip(files_in, outputs, strict=True)):
        label = str(path) if str(path) not in results else f"{path}#{index + 1}"
        results[label] = result
        log_sources[label] = sources
        notices.extend(found)
        all_sources.extend(s for s in sources if s not in all_sources)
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
    return ValidationOutcome(results, [], failures, all_sources, None, notices, files_in, log_sources, min_fit)
