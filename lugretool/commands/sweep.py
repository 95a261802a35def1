"""``lugretool sweep``: run a sweep file on a scheduler and write its table and report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lugretool.progress import SILENT, Progress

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
    progress: Progress | None = None,
    figures: str = "none",
) -> dict[str, Any]:
    """Everything ``lugretool sweep`` does; returns a summary for the terminal.

    ``progress`` (:class:`lugretool.progress.Progress`) is told the estimate, a phase "runs"
    advanced per finished run (the CLI draws a bar) and that the report is written.
    ``max_runs`` (``--max-runs``) is the most runs the file may ask for (default
    :data:`lugretool.sweep.spec.MAX_RUNS`). ``figures`` (none, png, svg) adds static figures
    to the report.
    """
    from lugretool.commands._paths import output_directory, writing
    from lugretool.commands._scheduler import scheduler_options
    from lugretool.errors import UsageError
    from lugretool.report.reportpage import check_figures
    from lugretool.report.sweepreport import write_sweep_report
    from lugretool.sweep.entries import controller_provenance
    from lugretool.sweep.run import run_sweep
    from lugretool.sweep.sensitivity import summary_lines
    from lugretool.sweep.spec import MAX_RUNS, RunLimitError, load_spec

    check_figures(figures)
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
        outcome = run_sweep(spec, out, scheduler=scheduler, workers=workers, progress=progress)
        with (progress or SILENT).phase(f"writing the report under {out}", 0):
            write_sweep_report(outcome, out, figures)
    diverged = int((outcome.table["status"] != "ok").sum())
    return {
        "controller": controller_provenance(spec)["line"],
        "runs": total,
        "diverged": diverged,
        "question": spec.question,
        "answer": summary_lines(outcome.answer),
        "report": outcome.report,
        "files": outcome.files,
        "warnings": outcome.warnings,
    }
