"""Replay of several logs with several laws: the per-log outputs and the overview."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lugretool.control import Mode
from lugretool.errors import LugretoolError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.params import ADAPTATION_LAWS, Controller, Setup
from lugretool.replay.inputs import prepare_inputs
from lugretool.replay.kernel import ESTIMATES
from lugretool.replay.schedule import MODE_NAMES
from lugretool.replay.statistics import ReplayResult, replay_inputs


@dataclass
class ReplayOutcome:
    results: dict[str, dict[str, ReplayResult]]  # log path -> law -> result
    overview: list[dict]
    files: list[Path]
    #: what the reader found suspicious in each log (:attr:`lugretool.logs.BenchLog.notices`),
    #: once per log, in the order of the logs
    notices: list = field(default_factory=list)


def _replay_law(args) -> tuple[ReplayResult, tuple]:
    """Read one log and replay it with one law (one task of :func:`replay_logs`); returns the
    result and the log's notices."""
    (path, mapping, setup, controller_override, law, law_options, window, use_log, schedule, ignore_crc) = args
    from lugretool.logs import read_log

    log = read_log(path, mapping, required=("position", "position_ref"), ignore_crc=ignore_crc)
    try:
        inputs = prepare_inputs(log, setup, use_log, controller_override, schedule)
        return replay_inputs(inputs, law, window, **law_options), log.notices
    except LugretoolError as err:
        err.notices = log.notices  # they may explain it
        raise


def output_directories(paths: Sequence[str | Path], out: str | Path) -> list[Path]:
    """Where the outputs of each log go: ``out`` for one log, ``out/<log stem>`` for several
    (numbered when two logs share a stem)."""
    out = Path(out)
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) != len(stems):
        stems = [f"{i + 1}_{stem}" for i, stem in enumerate(stems)]
    return [out if len(paths) == 1 else out / stem for stem in stems]


def result_logs(paths: Sequence[str | Path], out: str | Path, laws: Sequence[str | None]) -> list[Path]:
    """The results logs :func:`replay_logs` will write (a ``None`` law: the controller's own)."""
    from lugretool.report.replayreport import results_log_name

    named = [law or "own" for law in laws]
    return [d / results_log_name(law, len(named)) for d in output_directories(paths, out) for law in named]


def output_files(paths: Sequence[str | Path], out: str | Path, laws: Sequence[str | None]) -> list[Path]:
    """Every file :func:`replay_logs` may write under ``out`` (a ``None`` law: the controller's own)."""
    from lugretool.report.replayreport import overview_files, replay_files

    named = [law or "own" for law in laws]
    files = [f for d in output_directories(paths, out) for f in replay_files(d, named)]
    return files + (overview_files(Path(out)) if len(paths) > 1 else [])


def replay_logs(
    paths: Sequence[Path],
    out: Path,
    setup: Setup,
    laws: Sequence[str] | None = None,
    controller_override: Controller | None = None,
    mapping=None,
    window: float = 15.0,
    use_log_parameters: bool = True,
    schedule: tuple[float | None, float | None] | None = None,
    scheduler: str = SERIAL,
    workers: int | None = None,
    ignore_crc: bool = False,
    **law_options,
) -> ReplayOutcome:
    """Replay each log with each law; write per-log reports and one overview.

    With one log the outputs go to ``out``; with several, to ``out/<log stem>/`` each, and
    ``out/overview.md`` / ``overview.json`` compare them. Each log with each law is one task on
    ``scheduler`` (``serial``, the default, in this process; ``local``, a Dask cluster of
    ``workers`` threads here; or ``tcp://HOST:PORT``: see :func:`lugretool.executor.executor`; a
    single task always runs in this process); the outputs are written here. The results are the
    same on every scheduler. ``ignore_crc`` reads MCAP logs past CRC mismatches and damaged
    records (:func:`lugretool.logs.read_log`).
    """
    if not paths:
        raise UsageError("give at least one log to replay")
    law_list = list(laws) if laws else [None]
    for law in law_list:
        if law is not None and law not in ADAPTATION_LAWS:
            raise UsageError(f"unknown adaptation law {law!r}; expected one of {', '.join(ADAPTATION_LAWS)}")
    if window <= 0:
        raise UsageError(f"window {window:g} s must be > 0")
    out = Path(out)
    tasks, names = [], []
    for path in paths:
        for law in law_list:
            tasks.append(
                (
                    path,
                    mapping,
                    setup,
                    controller_override,
                    law,
                    law_options,
                    window,
                    use_log_parameters,
                    schedule,
                    ignore_crc,
                )
            )
            names.append(str(path))  # an error about the log names it, whichever law ran
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(tasks), threads=True) as ex:
        outputs = ex.map(_replay_law, tasks, names=names, keep_errors=True)
    from lugretool.report.replayreport import write_replay_outputs

    results: dict[str, dict[str, ReplayResult]] = {}
    files: list[Path] = []
    notices: list = []
    for index, (path, target) in enumerate(zip(paths, output_directories(paths, out), strict=True)):
        of_log = outputs[index * len(law_list) : (index + 1) * len(law_list)]
        per_law = {result.law: result for result, _ in of_log}
        notices.extend(of_log[0][1])  # each law read the same log
        source = str(path)
        # the same file given twice still gets two entries
        label = source if source not in results else f"{source}#{index + 1}"
        results[label] = per_law
        files.extend(write_replay_outputs(per_law, target))
    overview = []
    for label, per_law in results.items():
        for law, result in per_law.items():
            row: dict[str, Any] = {"log": label, "law": law, "samples": int(result.time.size)}
            for name in ESTIMATES:
                d = result.drift[name]
                row[f"{name}_initial"] = d["initial"]
                row[f"{name}_final"] = d["final"]
                row[f"{name}_monotonic"] = d["monotonic_drift"]
                row[f"{name}_at_bound"] = d["first_time_at_bound"]
            row["friction_rms_gap_adaptive"] = result.friction_rms_gap_adaptive
            row["adaptive_samples"] = result.by_mode.get(MODE_NAMES[Mode.ADAPTIVE], {}).get("samples", 0)
            overview.append(row)
    if len(paths) > 1:
        from lugretool.report.replayreport import write_overview

        files.extend(write_overview(overview, out))
    return ReplayOutcome(results, overview, files, notices)
