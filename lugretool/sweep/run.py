"""Run a sweep on an executor and gather one tidy table: one row per run.

Each row holds the run's number, its gain set and seed, the value of every swept parameter,
whether the run finished (``status`` ``ok`` or ``diverged``, with ``message``), and every metric
of the run's report flattened to dotted column names (``peak_error``,
``windows.2.rms_error``, ``last_window.peak_error``, ``estimates.sigma1_hat.final``,
``stability.bench_truth.damping_condition_holds``, ...), with each finding of the paper as a
boolean column ``finding.<id>`` (empty where the finding does not apply to the run).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import SimulationError
from lugretool.params import Setup
from lugretool.progress import SILENT, Progress
from lugretool.results import ResultMethods
from lugretool.sweep.entries import controller_provenance
from lugretool.sweep.runs import Runs, build_scenario, setup_of
from lugretool.sweep.spec import SweepSpec

#: short column ids of the paper's findings, by the first words of their text
FINDING_IDS = {
    "without compensation, stiction stops": "stiction_stops_short",
    "compensation with the nominal estimates": "nominal_overcompensates",
    "with adaptation, the smallest peak error": "peak_error_2.9cm",
    "largest errors occur at reversals": "errors_at_reversals",
    "sigma1_hat rises monotonically": "sigma1_hat_rises",
    "for gain set 5, sigma2_hat falls": "sigma2_hat_to_lower_bound",
}
ESTIMATES = ("sigma0_hat", "sigma1_hat", "sigma2_hat")
#: metrics of ``run_metrics`` that repeat the run's settings (already columns of the row)
_SETTINGS = ("scenario", "description", "gain_set", "seed", "noise")


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs; picklable, so that any worker can run it.

    ``parts`` are the run's records (cylinder, air, valve, friction, sensors, controller,
    simulation), shared with the other runs that have the same values; the run's :attr:`setup`
    is put together from them where the run runs (a million setups would keep the main process
    busy for seconds before the first run)."""

    index: int
    parts: tuple
    scenario: str
    duration: float | None
    gain_set: int
    seed: int
    noise: bool

    @property
    def setup(self) -> Setup:
        """The run's parameters."""
        return setup_of(self.parts)


def finding_id(text: str) -> str:
    """The column id of a finding: a short name for the known ones, else a slug of the text."""
    for start, name in FINDING_IDS.items():
        if text.startswith(start):
            return name
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")[:60]


def _flatten(prefix: str, value: Any, row: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), item, row)
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _flatten(f"{prefix}.{i}", item, row)
    elif value is None:
        row[prefix] = math.nan
    else:
        row[prefix] = value


def metrics_row(result: Any, gain_set: int) -> dict[str, Any]:
    """Every metric of a run's report as flat columns, with the paper's findings."""
    from lugretool.sim.findings import paper_findings
    from lugretool.sim.runmetrics import run_metrics, scenario_metrics

    row: dict[str, Any] = {}
    if result.scenario.name != "tracking":
        metrics = scenario_metrics(result)
        _flatten("", {k: v for k, v in metrics.items() if k not in _SETTINGS}, row)
        return row
    metrics = run_metrics(result, gain_set=gain_set)
    _flatten("", {k: v for k, v in metrics.items() if k not in _SETTINGS}, row)
    _flatten("last_window", metrics["windows"][-1], row)
    for name in ESTIMATES:
        estimate = metrics["estimates"][name]
        initial = estimate["initial"]
        row[f"estimates.{name}.final_over_initial"] = estimate["final"] / initial if initial != 0 else math.nan
    for finding in paper_findings({gain_set: metrics}, {gain_set: result}):
        row[f"finding.{finding_id(finding['finding'])}"] = bool(finding["holds"])
    return row


def run_one(task: RunTask) -> dict[str, Any]:
    """Simulate one run and return its row (its settings are added by :func:`sweep_table`).

    A run that diverges is a result of the sweep, not an error: its row has status
    ``diverged`` and the simulator's message.
    """
    from lugretool.sim.run import simulate

    program = build_scenario(task.scenario, task.duration, task.setup.controller.control_period)
    try:
        result = simulate(task.setup, program, seed=task.seed, noise=task.noise)
    except SimulationError as err:
        return {"status": "diverged", "message": str(err)}
    return {"status": "ok", "message": "", **metrics_row(result, task.gain_set)}


def never_adapting(spec: SweepSpec, tasks: list[RunTask]) -> tuple[str, ...]:
    """The warning of a tracking sweep some of whose runs end before their controller's
    ``adaptation_start``: their estimates never adapt, so their adaptive metrics say nothing."""
    if spec.scenario != "tracking":
        return ()
    controllers = {id(t.parts[5]): t.parts[5] for t in tasks}  # runs share their records
    lengths = {
        id(c): build_scenario(spec.scenario, spec.duration, c.control_period).times.size * c.control_period
        for c in controllers.values()
    }
    late = [t for t in tasks if lengths[id(t.parts[5])] <= t.parts[5].adaptation_start]
    if not late:
        return ()
    start = min(t.parts[5].adaptation_start for t in late)
    length = max(lengths[id(t.parts[5])] for t in late)
    return (
        f"{len(late)} of {len(tasks)} runs last {length:g} s or less and start adapting at "
        f"{start:g} s or later (controller.adaptation_start): their estimates never adapt; "
        "give [run] duration past the adaptation start",
    )


def sweep_tasks(spec: SweepSpec) -> tuple[list[RunTask], list[dict[str, Any]]]:
    """The runs of ``spec`` as tasks, and the settings columns of each run's row (the setups
    built per parameter group, :class:`~lugretool.sweep.runs.Runs`)."""
    runs = Runs.of(spec)
    gain_sets, seeds = runs.gain_sets_and_seeds()
    tasks = [
        RunTask(index, parts, spec.scenario, spec.duration, gain_set, seed, spec.noise)
        for index, (parts, gain_set, seed) in enumerate(zip(runs.parts(), gain_sets, seeds, strict=True))
    ]
    return tasks, runs.settings()


#: simulated seconds per second that one worker reaches in a sweep, runs' metrics included, for
#: the estimate said before the runs start: the shipped example sweep
#: (examples/sweeps/paper-realism.toml, 288 runs of 120 s of the paper's protocol) took 31 s on
#: two idle cores, about 560x real time per worker; rounded down for a machine that is not idle
REAL_TIME_FACTOR = 500.0


def estimate_line(runs: int, simulated: float, workers: int, scheduler: str) -> str:
    """What a sweep says before its runs start: how many, and how long they should take at
    :data:`REAL_TIME_FACTOR` per worker (``simulated`` [s] per run)."""
    seconds = runs * simulated / (REAL_TIME_FACTOR * max(workers, 1))
    if seconds < 90:
        took = f"{max(seconds, 1):.0f} s"
    elif seconds < 5400:
        took = f"{seconds / 60:.0f} min"
    elif seconds < 2 * 86400:
        took = f"{seconds / 3600:.1f} h"
    else:
        took = f"{seconds / 86400:.1f} days"
    plural = "s" if workers != 1 else ""
    return (
        f"{runs} runs of {simulated:g} s simulated on {workers} worker{plural} ({scheduler} scheduler): about "
        f"{took} (estimated at {REAL_TIME_FACTOR:g}x real time per worker, a little below the example sweep's "
        "rate; more substeps or a busy machine take longer)"
    )


def warm_up(spec: SweepSpec, progress: Progress | None = None) -> None:
    """Compile (or load from numba's cache) the simulator in this process before workers start,
    so that worker processes load the compiled code from the shared cache instead of each
    compiling it: once for each valve model the runs have (the instant valve, the spool's
    dynamics: two signatures of the closed loop), with the first run of each. ``progress``
    hears a compile of a signature other than those compiled."""
    from lugretool.errors import LugretoolError
    from lugretool.params import PLANT_GROUPS
    from lugretool.sim.run import compile_simulator

    valve = PLANT_GROUPS.index("valve")
    first: dict[bool, tuple] = {}  # spool dynamics or not -> the first run's records
    for parts in Runs.of(spec).parts():
        first.setdefault(math.isfinite(parts[valve].spool_frequency), parts)
        if len(first) == 2:
            break
    for parts in first.values():
        try:
            compile_simulator(setup_of(parts), progress)
        except LugretoolError:  # that run reports its own error; a worker compiles it then
            pass


def sweep_table(settings: list[dict[str, Any]], rows: list[dict[str, Any]]) -> Any:
    """The tidy table: settings and metrics of each run, in run order (a pandas DataFrame).

    Columns whose values are all booleans (findings, stability verdicts) become pandas'
    nullable ``boolean``: empty where the metric does not apply or the run diverged.
    """
    import pandas as pd

    records = [{**s, **r} for s, r in zip(settings, rows, strict=True)]
    frame = pd.DataFrame.from_records(records)
    for column in frame.columns:
        values = frame[column].dropna()
        if len(values) and all(isinstance(v, bool | np.bool_) for v in values):
            frame[column] = frame[column].astype("boolean")
    return frame


@dataclass
class SweepOutcome(ResultMethods):
    """What :func:`run_sweep` produced (``report``: the report written for it, if any)."""

    spec: SweepSpec
    table: Any  # pandas.DataFrame
    files: list[Path]
    answer: list[dict]
    report: Path | None
    #: each metric's sensitivity to each parameter (a pandas DataFrame, ``sensitivity.csv``)
    sensitivity: Any = None
    #: the directory of the table
    out: Path | None = None
    #: what the runs' settings make of the answer, said before it (:func:`never_adapting`)
    warnings: tuple[str, ...] = ()

    def summary(self) -> str:
        """How many runs, how many diverged, and the answer to the sweep's question."""
        from lugretool.sweep.sensitivity import summary_lines

        diverged = int((self.table["status"] != "ok").sum())
        return "\n".join([f"{len(self.table)} runs, {diverged} diverged", *summary_lines(self.answer)])

    def to_dict(self) -> dict[str, Any]:
        """The sweep file's settings, the runs (one dict per row), the sensitivity, the answer and
        the controller the runs start from (:func:`lugretool.sweep.entries.controller_provenance`)."""
        from lugretool._io import json_safe
        from lugretool.results import plain

        return dict(
            json_safe(
                {
                    "spec": plain(self.spec),
                    "runs": plain(self.table.to_dict(orient="records")),
                    "sensitivity": plain(self.sensitivity.to_dict(orient="records"))
                    if self.sensitivity is not None
                    else [],
                    "answer": plain(self.answer),
                    "controller": plain(controller_provenance(self.spec)),
                    "files": [str(f) for f in self.files],
                    "report": None if self.report is None else str(self.report),
                }
            )
        )

    def to_pandas(self) -> Any:
        """The tidy table of the runs."""
        return self.table


def write_table(table: Any, out: Path) -> list[Path]:
    """Write ``runs.parquet`` and ``runs.csv`` under ``out`` (atomically)."""
    import io

    from lugretool._io import atomic_write_bytes, atomic_write_text

    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False)
    parquet = atomic_write_bytes(Path(out) / "runs.parquet", buffer.getvalue())
    csv = atomic_write_text(Path(out) / "runs.csv", table.to_csv(index=False, float_format="%.17g"))
    return [parquet, csv]


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    scheduler: str = "local",
    workers: int | None = None,
    progress: Progress | None = None,
) -> SweepOutcome:
    """Run every run of ``spec`` on ``scheduler`` (``local``, ``serial`` or ``tcp://HOST:PORT``,
    :func:`lugretool.executor.executor`; ``workers`` sizes a local cluster) and write the table.

    Files under ``out``: ``runs.parquet`` and ``runs.csv`` (the tidy table),
    ``sensitivity.csv`` (each metric's sensitivity to each parameter) and ``answer.json``.
    ``progress`` (:class:`lugretool.progress.Progress`) is told the estimate as a status line,
    then the phase "runs", advanced by 1 per finished run. The
    report (``report.html`` / ``report.md`` with its PNGs in ``figures/``) is
    :func:`lugretool.report.sweepreport.write_sweep_report`'s, from the outcome.
    """
    from lugretool._io import atomic_write_text
    from lugretool.executor import check_scheduler, executor
    from lugretool.sweep.sensitivity import answer, answer_json, sensitivity_table

    progress = progress or SILENT
    check_scheduler(scheduler, workers)
    tasks, settings = sweep_tasks(spec)
    warnings = never_adapting(spec, tasks)
    warm_up(spec, progress)
    # the runs' time is in the GIL-free simulator: a local cluster of threads (executor docstring)
    with executor(scheduler, workers, tasks=len(tasks), threads=True) as ex:
        progress.status(estimate_line(len(tasks), Runs.of(spec).simulated, ex.workers, ex.scheduler))
        with progress.phase("runs", len(tasks), "runs") as advance:
            rows = ex.map(run_one, tasks, names=[f"run {t.index}" for t in tasks], progress=advance)
    table = sweep_table(settings, rows)
    out = Path(out)
    files = write_table(table, out)
    parameters = list(spec.swept)
    sensitivity = sensitivity_table(table, parameters, spec)
    files.append(atomic_write_text(out / "sensitivity.csv", sensitivity.to_csv(index=False, float_format="%.6g")))
    verdicts = answer(table, parameters, spec)
    files.append(atomic_write_text(out / "answer.json", answer_json(spec, verdicts)))
    return SweepOutcome(spec, table, files, verdicts, None, sensitivity, out, warnings)
