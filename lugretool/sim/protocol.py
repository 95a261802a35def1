"""The paper's test protocol and single scenario runs, with their files on disk.

``run_protocol`` runs the tracking test for Table 1's gain sets under the schedule and writes,
per gain set, a bench log and ``metrics.json``; its report (HTML, Markdown, PNGs) is written
from the outcome by :func:`lugretool.report.simreport.write_protocol_report`.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import json_safe, write_json
from lugretool._staged import Staged
from lugretool.errors import UsageError
from lugretool.executor import SERIAL, available_cores, check_scheduler, executor, task_threads
from lugretool.params import Setup, load_setup, preset, setup_to_dict
from lugretool.params.presets import GAIN_SETS, with_gain_set
from lugretool.progress import SILENT, Advance, Progress, within
from lugretool.results import ResultMethods
from lugretool.sim import scenarios
from lugretool.sim.findings import paper_findings
from lugretool.sim.run import SimulationResult, compile_simulator, simulate
from lugretool.sim.runmetrics import run_metrics, scenario_metrics

#: --log-format -> (file suffix, MCAP message encoding, float type): "mcap" is binary (ROS 2 CDR,
#: see lugretool.logs.cdr) and keeps every bit; "mcap-float32" is the same with float32 fields,
#: about half the size, values to 7 significant digits (a replay of it reproduces the estimates
#: to that precision, not bit for bit); "mcap-json" keeps JSON messages
LOG_FORMATS = {
    "mcap": ("mcap", "cdr", "float64"),
    "mcap-float32": ("mcap", "cdr", "float32"),
    "mcap-json": ("mcap", "json", "float64"),
    "csv": ("csv", "", "float64"),
    "parquet": ("parquet", "", "float64"),
}


def log_path(directory: Path, log_format: str) -> Path:
    """Where a run's log of ``log_format`` goes: ``<directory>/log.<suffix>``."""
    return Path(directory) / f"log.{LOG_FORMATS[log_format][0]}"


def log_parameters(result: SimulationResult, gain_set: int | None = None) -> dict:
    """What a simulated log carries: every parameter group, and how the run was made."""
    parameters = json_safe(setup_to_dict(result.setup), infinity_as_text=True)
    parameters["run"] = {
        "scenario": result.scenario.name,
        "description": result.scenario.description,
        "seed": result.seed,
        "noise": result.noise,
        "kind": int(result.scenario.kind),
        "pi_gains": [float(g) for g in result.scenario.pi_gains],
    }
    if gain_set is not None:
        parameters["run"]["gain_set"] = gain_set
    return parameters


#: the log time of a simulated run's first sample in an MCAP log: 2016-01-01T00:00:00Z (the
#: paper's year), the same for every run, so that a viewer shows a date rather than 1970 and a
#: log written twice is the same file; stored as the run's ``start_time``. CSV and Parquet logs
#: keep their time from 0 s (a CSV keeps ``time [s]``). [ns]
SIMULATED_START_NS = 1_451_606_400 * 10**9
SIMULATED_START = "2016-01-01T00:00:00Z"


def write_run_log(result: SimulationResult, path: Path, gain_set: int | None = None, log_format: str = "mcap") -> Path:
    """Write a run as a bench log in the canonical signals (format from the suffix; MCAP
    messages as ``log_format`` says; an MCAP log starts at :data:`SIMULATED_START_NS`)."""
    from lugretool.logs import write_log

    parameters = log_parameters(result, gain_set)
    columns: dict[str, Any] = {"time": result.time, **result.data}
    if Path(path).suffix.lower() == ".mcap":
        stamps = np.rint(np.asarray(result.time, dtype=np.float64) * 1e9).astype(np.int64)
        columns = {"time_ns": SIMULATED_START_NS + stamps, **result.data}
        parameters["run"]["start_time"] = SIMULATED_START
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    _, encoding, float_type = LOG_FORMATS[log_format]
    return write_log(
        columns,
        path,
        parameters=parameters,
        message_encoding=encoding or "cdr",
        float_type=float_type,
    )


@dataclass
class ProtocolOutcome(ResultMethods):
    """What :func:`run_protocol` produced (``report``: the report written for it, if any)."""

    results: dict[int, SimulationResult]
    metrics: dict[int, dict]
    findings: list[dict]
    report: Path | None
    files: list[Path]
    #: the directory of the logs
    out: Path | None = None
    #: which controller and schedule the runs used and where they came from (a line)
    provenance: str | None = None

    def summary(self) -> str:
        """The peak and rms error of each gain set, then each finding of the paper."""
        from lugretool.sim.findings import format_finding

        lines = [
            f"gain set {n}: peak |error| {1e3 * m['peak_error']:.3g} mm, rms {1e3 * m['rms_error']:.3g} mm"
            for n, m in self.metrics.items()
        ]
        return "\n".join(lines + [format_finding(f) for f in self.findings])

    def to_pandas(self) -> Any:
        """One row per gain set: its errors and the final estimates."""
        import pandas as pd

        rows = []
        for n, m in self.metrics.items():
            row: dict[str, Any] = {"gain_set": n, "peak_error": m["peak_error"], "rms_error": m["rms_error"]}
            row.update({f"{k}_final": v["final"] for k, v in m["estimates"].items()})
            rows.append(row)
        return pd.DataFrame(rows)


def _simulate_gain_set(args: Any, advance: Advance | None = None, progress: Progress | None = None) -> Any:
    """One gain set of the protocol (one task of :func:`run_protocol`); ``advance`` is the open
    phase of ``progress`` the run's simulated seconds go to (its status lines to ``progress``)."""
    setup, number, duration, seed, noise, trajectory, trajectory_file = args
    scenario = scenarios.tracking(
        duration=duration, period=setup.controller.control_period, trajectory=trajectory, csv_path=trajectory_file
    )
    progress = within(advance, progress) if advance is not None else None
    return number, simulate(with_gain_set(setup, number), scenario, seed=seed, noise=noise, progress=progress)


def run_protocol(
    setup: Setup,
    out: Path,
    *,
    gain_sets: Any = None,
    duration: float = 300.0,
    seed: int = 0,
    noise: bool = True,
    log_format: str = "mcap",
    trajectory: str = "sine",
    progress: Progress | None = None,
    trajectory_file: Path | None = None,
    scheduler: str = SERIAL,
    workers: int | None = None,
    provenance: str | None = None,
) -> ProtocolOutcome:
    """Run the paper's tracking test for ``gain_sets`` (default all of Table 1) on the bench of
    ``setup`` and write its logs under ``out``.

    ``duration`` [s] is each run's length, ``seed`` and ``noise`` the sensor noise,
    ``log_format`` one of :data:`LOG_FORMATS`.

    ``trajectory`` is the paper's ``sine``, smoothed ``step`` or ``csv`` (from
    ``trajectory_file``); the paper's findings are judged on the sine only. Files:
    ``<out>/gain_set_<n>/log.<format>``, ``<out>/gain_set_<n>/metrics.json`` and
    ``<out>/metrics.json`` (all runs and the findings). ``progress`` is told each phase
    (simulating, writing the logs) in turn. The report (``<out>/report.html`` / ``report.md``
    with figures) is :func:`lugretool.report.simreport.write_protocol_report`'s.

    Each gain set is one task on ``scheduler``: ``serial`` (the default; in this process, with
    progress per simulated chunk), ``local`` (a Dask cluster of ``workers`` threads of this process) or
    ``tcp://HOST:PORT`` (see :func:`lugretool.executor.executor`; one gain set always runs in
    this process). The results are the same on every scheduler. ``provenance``, the line that
    says which controller and schedule the runs used and where they came from, goes into
    ``<out>/metrics.json`` as ``controller``.

    Each gain set's log and metrics are written on a thread as soon as it has run, while the
    next one simulates, byte for byte what writing them one after the other gives; they are put
    in place (renamed over their paths) only once every gain set has run and been written, so a
    run that fails leaves ``out`` as it was (:mod:`lugretool._staged`).
    """
    progress = progress or SILENT
    if log_format not in LOG_FORMATS:
        raise UsageError(f"unknown log format {log_format!r}; expected {', '.join(LOG_FORMATS)}")
    numbers = list(range(1, len(GAIN_SETS) + 1)) if gain_sets is None else list(gain_sets)
    for n in numbers:
        with_gain_set(setup, n)  # validates the number
    out = Path(out)
    tasks = [(setup, n, duration, seed, noise, trajectory, trajectory_file) for n in numbers]
    results: dict[int, SimulationResult] = {}
    written: dict[int, Future] = {}
    existed = {n: (out / f"gain_set_{n}").exists() for n in numbers}
    # each gain set's log and metrics are written on a thread while the next one simulates
    # (the kernel, zstd and numpy's copies release the GIL), staged: they are put in place
    # only once every run has succeeded (see _write_gain_set)
    with ThreadPoolExecutor(max_workers=_writer_threads(len(numbers))) as pool:
        try:
            with progress.phase("simulating", duration * len(numbers), "s") as advance:
                with executor(scheduler, workers, tasks=len(tasks), threads=True) as ex:
                    if ex.scheduler == SERIAL:  # in this process: progress per simulated chunk
                        with task_threads():
                            for task in tasks:
                                number, result = _simulate_gain_set(task, advance, progress)
                                results[number] = result
                                # one coding thread while the next gain set simulates beside it
                                limit = 1 if number != numbers[-1] else None
                                written[number] = _submit(pool, result, number, out, log_format, limit)
                    else:
                        compile_simulator(setup, progress)  # once, here, not by each worker
                        names = [f"gain set {n}" for n in numbers]
                        outputs = ex.map(
                            _simulate_gain_set, tasks, names=names, progress=lambda count: advance(count * duration)
                        )
                        for number, result in outputs:
                            results[number] = result
                            written[number] = _submit(pool, result, number, out, log_format, None)
            count = f"{len(numbers)} log{'s' if len(numbers) != 1 else ''}"
            done = {}
            with progress.phase(f"writing {count} ({log_format})", len(numbers), "logs") as advance:
                for n in numbers:
                    done[n] = written[n].result()
                    advance(1)
            for n in numbers:
                done[n][2].commit()
            files = [path for n in numbers for path in done[n][0]]
            metrics = {n: done[n][1] for n in numbers}
        except BaseException:
            _discard(written, out, existed)
            raise
    findings = paper_findings(metrics, results) if trajectory == "sine" else []
    summary = {"runs": {str(n): metrics[n] for n in numbers}, "findings": findings}
    if provenance is not None:
        summary["controller"] = provenance
    files.append(write_json(summary, out / "metrics.json"))
    return ProtocolOutcome(results, metrics, findings, None, files, out, provenance)


def _writer_threads(logs: int) -> int:
    """Threads that write logs at once (at most two); each log also compresses its chunks on a
    few threads (:mod:`lugretool.logs.mcap.threads`), on one while the next gain set simulates,
    so that the simulation keeps a core to itself."""
    return max(1, min(logs, 2, available_cores()))


def _write_gain_set(
    result: SimulationResult, number: int, out: Path, log_format: str, limit: int | None = None
) -> tuple[list[Path], dict, Staged]:
    """Write gain set ``number``'s log and ``metrics.json`` under ``out``, staged (renamed into
    place by the caller's :meth:`Staged.commit`); return the two paths, the metrics and the
    staged files (a CSV log's parameter file too). ``limit``: the most threads its chunks are
    compressed on (:func:`lugretool.logs.mcap.threads.coding_threads`). The bytes depend on the
    run only, not on the threads or on what runs beside them."""
    from lugretool.logs.mcap.threads import coding_threads

    staged = Staged()
    with staged.active(), coding_threads(limit):
        directory = out / f"gain_set_{number}"
        log = write_run_log(result, log_path(directory, log_format), gain_set=number, log_format=log_format)
        metrics = run_metrics(result, gain_set=number)
        files = [log, write_json(metrics, directory / "metrics.json")]
    return files, metrics, staged


def _submit(
    pool: ThreadPoolExecutor, result: SimulationResult, number: int, out: Path, log_format: str, limit: int | None
) -> Future:
    """Start writing gain set ``number``'s files on ``pool``, in a copy of this thread's context
    (the inputs the command protects, :func:`lugretool._io.inputs_protected`, stay protected)."""
    context = contextvars.copy_context()
    return pool.submit(context.run, _write_gain_set, result, number, out, log_format, limit)


def _discard(written: dict[int, Future], out: Path, existed: dict[int, bool]) -> None:
    """After a failure: stop the writes not started, wait for the others and remove what they
    staged, and the gain-set directories the run created (when empty)."""
    for future in written.values():
        future.cancel()
    for future in written.values():
        if not future.cancelled():
            with contextlib.suppress(BaseException):
                future.result()[2].discard()
    for n, was in existed.items():
        if not was:
            with contextlib.suppress(OSError):
                (out / f"gain_set_{n}").rmdir()


def run_scenario(
    setup: Setup,
    scenario: scenarios.Scenario,
    out: Path,
    *,
    seed: int = 0,
    noise: bool = True,
    log_format: str = "mcap",
    progress: Progress | None = None,
) -> tuple[SimulationResult, list[Path]]:
    """Run ``scenario`` on the bench of ``setup`` and write ``<out>/log.<format>`` and
    ``<out>/metrics.json`` (``out``, a directory); return the run and the files.

    ``seed`` and ``noise`` set the sensor noise, ``log_format`` is one of :data:`LOG_FORMATS`,
    and ``progress`` (:class:`lugretool.progress.Progress`) is told the phases "simulating" and
    "writing the log".
    """
    progress = progress or SILENT
    if log_format not in LOG_FORMATS:
        raise UsageError(f"unknown log format {log_format!r}; expected {', '.join(LOG_FORMATS)}")
    period = setup.controller.control_period
    with progress.phase("simulating", scenario.times.size * period, "s") as advance:
        result = simulate(setup, scenario, seed=seed, noise=noise, progress=within(advance, progress))
    out = Path(out)
    with progress.phase(f"writing the log ({log_format})", 1, "logs") as advance:
        files = [write_run_log(result, log_path(out, log_format), log_format=log_format)]
        metrics = run_metrics(result) if scenario.name == "tracking" else scenario_metrics(result)
        files.append(write_json(metrics, out / "metrics.json"))
        advance(1)
    return result, files


def load_run_setup(
    preset_name: str = "sobczyk2016", plant_file: Path | None = None, controller_file: Path | None = None
) -> Setup:
    """The preset with the plant groups of ``plant_file`` and the controller of
    ``controller_file`` (either may hold any groups; the controller file is read last)."""
    setup = preset(preset_name)
    for path in (plant_file, controller_file):
        if path is not None:
            setup = load_setup(path, base=setup)
    return setup


@dataclass
class SimulateOutcome(ResultMethods):
    """What :func:`simulate_bench` produced (``report``: the report written for it, if any).

    ``metrics`` maps each gain set of a protocol run to its metrics (empty for a single
    scenario); ``result`` is the run of a single scenario (None for a protocol run, whose runs
    are in ``protocol.results``).
    """

    report: Path | None
    files: list[Path]
    findings: list[dict]
    metrics: dict[int, dict]
    result: SimulationResult | None = None
    protocol: ProtocolOutcome | None = None
    #: what the terminal says of a run that has no findings (a force-driven run)
    lines: list[str] = dataclasses.field(default_factory=list)
    #: what the run did not do that the user may expect (a schedule it never reached)
    warnings: tuple[str, ...] = ()

    def summary(self) -> str:
        """The protocol's summary, or the single run's."""
        inner = self.protocol if self.protocol is not None else self.result
        return inner.summary() if inner is not None else ""

    def to_pandas(self) -> Any:
        """The protocol's table (a row per gain set), or the single run's signals."""
        inner = self.protocol if self.protocol is not None else self.result
        return inner.to_pandas() if inner is not None else super().to_pandas()


def step_duration(setup: Setup) -> float:
    """Default length of a run on smoothed steps: 15 s of adaptation (the controller's
    ``adaptation_start`` + 15 s), at least 30 s. [s]"""
    return max(30.0, setup.controller.adaptation_start + 15.0)


def _never_adapts(setup: Setup, length: float, given: bool, kind: str) -> tuple[str, ...]:
    """The warning of a tracking run of ``length`` [s] that ends before adaptation starts."""
    start = setup.controller.adaptation_start
    if length > start:
        return ()
    source = "as asked" if given else ("the trajectory file's" if kind == "csv" else "the default")
    return (
        f"the run lasts {length:g} s ({source}) and adaptation starts at {start:g} s "
        "(controller.adaptation_start): the estimates never adapt; run it longer, or with a "
        "controller whose adaptation_start is earlier",
    )


def simulate_bench(
    setup: Setup,
    out: Path,
    scenario: str = "tracking",
    *,
    gain_sets: list[int] | None = None,
    duration: float | None = None,
    seed: int = 0,
    noise: bool = True,
    log_format: str = "mcap",
    trajectory: str = "sine",
    trajectory_file: Path | None = None,
    speeds: tuple[float, ...] | None = None,
    commands: tuple[float, ...] | None = None,
    spool_steps: bool = True,
    progress: Progress | None = None,
    scheduler: str = SERIAL,
    workers: int | None = None,
    provenance: str | None = None,
) -> SimulateOutcome:
    """Run a scenario on the simulated bench of ``setup`` and write its files under ``out``.

    The ``tracking`` scenario runs the paper's protocol (:func:`run_protocol`) over
    ``gain_sets`` (None: all of Table 1), ``duration`` [s] each: on the
    paper's sine (default 300 s), on smoothed steps (``trajectory="step"``, default
    :func:`step_duration`: 15 s past the adaptation start, at least 30 s) or on the reference
    of a CSV file (``trajectory_file``, default the file's own duration). A run that ends before
    the controller's adaptation start never adapts: the outcome's ``warnings`` say so.
    ``friction-sweep`` holds the piston at ``speeds`` [m/s] and ``valve-test`` steps the
    blocked valve through ``commands`` in (0, 1], then (``spool_steps``) through
    :func:`lugretool.sim.scenarios.spool_block`; for them ``duration`` cuts the programme
    short. ``progress`` (:class:`lugretool.progress.Progress`) is told each phase of the job.
    ``scheduler`` and ``workers`` choose where the gain sets of ``tracking`` run
    (:func:`run_protocol`); the other scenarios are one run, in this process.
    """
    check_scheduler(scheduler, workers)
    period = setup.controller.control_period
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"duration {duration:g} s must be a positive number")
    if scenario not in scenarios.SCENARIOS:
        raise UsageError(f"unknown scenario {scenario!r}; expected one of {', '.join(scenarios.SCENARIOS)}")
    if scenario == "tracking":
        kind = "csv" if trajectory_file is not None else trajectory
        if kind not in scenarios.TRAJECTORIES:
            raise UsageError(f"unknown trajectory {trajectory!r}; expected one of {', '.join(scenarios.TRAJECTORIES)}")
        if kind == "csv" and trajectory_file is None:
            raise UsageError("the csv trajectory needs a trajectory file (time [s], position_ref [m])")
        numbers = list(range(1, len(GAIN_SETS) + 1)) if gain_sets is None else list(gain_sets)
        if duration is not None:
            length = duration
        elif kind == "csv":
            assert trajectory_file is not None
            length = scenarios.csv_duration(Path(trajectory_file), period)
        else:
            length = 300.0 if kind == "sine" else step_duration(setup)
        scenarios.check_run_size(length / period, period)  # before any progress starts
        outcome = run_protocol(
            setup,
            out,
            gain_sets=numbers,
            duration=length,
            seed=seed,
            noise=noise,
            log_format=log_format,
            trajectory=kind,
            progress=progress,
            trajectory_file=trajectory_file,
            scheduler=scheduler,
            workers=workers,
            provenance=provenance,
        )
        said = _never_adapts(setup, length, duration is not None, kind)
        return SimulateOutcome(
            outcome.report, outcome.files, outcome.findings, outcome.metrics, protocol=outcome, warnings=said
        )
    if scenario == "friction-sweep":
        program = scenarios.friction_sweep(speeds or scenarios.DEFAULT_SWEEP_SPEEDS, period=period)
    elif scenario == "presliding":
        program = scenarios.presliding(setup.plant.friction.static_friction, setup.plant.cylinder.area, period=period)
    else:
        program = scenarios.valve_test(
            commands or scenarios.DEFAULT_VALVE_COMMANDS,
            period=period,
            spool_steps=scenarios.DEFAULT_SPOOL_STEPS if spool_steps else (),
        )
    if duration is not None:
        keep = int(round(duration / period))
        if keep < 2:
            raise UsageError(f"duration {duration:g} s is shorter than two control periods")
        program = dataclasses.replace(
            program,
            times=program.times[:keep],
            references=program.references[:keep],
            segments=[s for s in program.segments if s[1] <= keep],
        )
    result, files = run_scenario(setup, program, out, seed=seed, noise=noise, log_format=log_format, progress=progress)
    return SimulateOutcome(None, files, [], {}, result=result)
