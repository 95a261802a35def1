"""Replay of several logs with several laws: the per-log outputs and the overview."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lugretool._io import identities_protected, protected_inputs
from lugretool.control import Mode
from lugretool.errors import UsageError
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


def _replay_one(args):
    (path, mapping, setup, controller_override, laws, law_options, window, out, use_log, schedule, guarded) = args
    from lugretool.logs import read_log
    from lugretool.report.replayreport import write_replay_outputs

    with identities_protected(guarded):  # in a worker process too: no output onto an input
        log = read_log(path, mapping, required=("position", "position_ref"))
        inputs = prepare_inputs(log, setup, use_log, controller_override, schedule)
        results = {}
        for law in laws:
            result = replay_inputs(inputs, law, window, **law_options)
            results[result.law] = result
        files = write_replay_outputs(results, Path(out))
    return str(path), results, files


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


def replay_logs(
    paths: Sequence[Path],
    out: Path,
    setup: Setup,
    laws: Sequence[str] | None = None,
    controller_override: Controller | None = None,
    mapping=None,
    window: float = 15.0,
    jobs: int = 1,
    use_log_parameters: bool = True,
    schedule: tuple[float | None, float | None] | None = None,
    **law_options,
) -> ReplayOutcome:
    """Replay each log with each law; write per-log reports and one overview.

    With one log the outputs go to ``out``; with several, to ``out/<log stem>/`` each, and
    ``out/overview.md`` / ``overview.json`` compare them.
    """
    if not paths:
        raise UsageError("give at least one log to replay")
    if jobs < 1:
        raise UsageError(f"jobs = {jobs} must be >= 1")
    law_list = list(laws) if laws else [None]
    for law in law_list:
        if law is not None and law not in ADAPTATION_LAWS:
            raise UsageError(f"unknown adaptation law {law!r}; expected one of {', '.join(ADAPTATION_LAWS)}")
    if window <= 0:
        raise UsageError(f"window {window:g} s must be > 0")
    out = Path(out)
    guarded = protected_inputs()
    tasks = []
    for path, target in zip(paths, output_directories(paths, out), strict=True):
        tasks.append(
            (
                path,
                mapping,
                setup,
                controller_override,
                law_list,
                law_options,
                window,
                target,
                use_log_parameters,
                schedule,
                guarded,
            )
        )
    results: dict[str, dict[str, ReplayResult]] = {}
    files: list[Path] = []
    if jobs > 1 and len(tasks) > 1:
        from lugretool.executor import executor

        with executor("local", min(jobs, len(tasks))) as ex:
            outputs = ex.map(_replay_one, tasks, names=[str(p) for p in paths])
    else:  # in this process, errors as they are
        outputs = [_replay_one(task) for task in tasks]
    for index, (source, per_law, written) in enumerate(outputs):
        # the same file given twice still gets two entries
        label = source if source not in results else f"{source}#{index + 1}"
        results[label] = per_law
        files.extend(written)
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
    return ReplayOutcome(results, overview, files)
