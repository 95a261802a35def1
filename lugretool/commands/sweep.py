"""``lugretool sweep``: run a sweep file on a scheduler and write its table and report."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: the files of a sweep beside its report (:func:`lugretool.sweep.run.run_sweep`)
TABLE_FILES = ("runs.parquet", "runs.csv", "sensitivity.csv", "answer.json")


def sweep_files(out: Path) -> list[Path]:
    """Every file a sweep may write under ``out``."""
    from lugretool.report.sweepreport import sweep_report_files

    return [*(Path(out) / name for name in TABLE_FILES), *sweep_report_files(out)]


def sweep_command(
    spec_path: Path,
    out: Path,
    scheduler: str = "local",
    workers: int | None = None,
    max_runs: int | None = None,
    progress_factory: Callable[[int], Any] | None = None,
    status: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Everything ``lugretool sweep`` does; returns a summary for the terminal.

    ``progress_factory(total_runs)`` returns a context manager whose value is called with 1 per
    finished run (the CLI passes a progress bar). ``max_runs`` (``--max-runs``) is the most
    runs the file may ask for (default :data:`lugretool.sweep.spec.MAX_RUNS`).
    """
    from lugretool.commands._paths import output_directory, writing
    from lugretool.commands._scheduler import scheduler_options
    from lugretool.errors import UsageError
    from lugretool.sweep.run import run_sweep
    from lugretool.sweep.sensitivity import summary_lines
    from lugretool.sweep.spec import MAX_RUNS, RunLimitError, load_spec

    scheduler, workers = scheduler_options(scheduler, workers)
    limit = MAX_RUNS if max_runs is None else max_runs
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise UsageError(f"--max-runs {max_runs!r} must be an integer >= 1")
    out = output_directory(out, "--out")
    try:
        spec = load_spec(spec_path, max_runs=limit)
    except RunLimitError as err:
        raise RunLimitError(f"{err}; --max-runs {err.runs} allows them", err.runs, err.limit) from None
    with writing([spec_path, spec.parameters], sweep_files(out)):  # before any run
        total = spec.runs
        bar = progress_factory(total) if progress_factory is not None else contextlib.nullcontext(None)
        with bar as advance:
            outcome = run_sweep(spec, out, scheduler, workers, progress=advance, status=status)
    diverged = int((outcome.table["status"] != "ok").sum())
    return {
        "runs": total,
        "diverged": diverged,
        "question": spec.question,
        "answer": summary_lines(outcome.answer),
        "report": outcome.report,
        "files": outcome.files,
    }
