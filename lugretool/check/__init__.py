"""Regression gates on reference datasets: ``lugretool check MANIFEST.toml``.

A manifest lists entries; each names an operation, its input (a log, or a scenario for
``simulate``), options, and expected values with tolerances::

    [[entry]]
    name = "friction sweep"
    operation = "identify-friction"          # identify-friction | identify-valve | replay | simulate | validate
    logs = ["friction-sweep/log.mcap"]        # relative to the manifest
    options = { method = "plateau" }
    [entry.expect]
    coulomb_friction = { value = 64.28, rel = 0.01 }
    stribeck_velocity = { value = 0.0201, abs = 0.001 }

A quantity passes when ``|got - value| <= abs + rel * |value|`` (either term may be omitted; a
boolean expects equality). ``source = "..."`` marks a value taken from a truth or a paper:
updating a manifest leaves it alone. Exit codes: 0 all pass, 1 a regression, 2 a broken manifest or input
(the message names the entry).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from lugretool.check.manifest import (
    OPERATIONS,
    CheckOutcome,
    Entry,
    Expectation,
    ManifestError,
    Verdict,
    load_manifest,
)
from lugretool.check.reports import format_table, json_report, junit_xml
from lugretool.check.runners import _RUNNERS
from lugretool.check.update import updated_manifest_text
from lugretool.errors import DamagedLogError, LugretoolError
from lugretool.progress import SILENT, Progress

__all__ = [
    "OPERATIONS",
    "CheckOutcome",
    "Entry",
    "Expectation",
    "ManifestError",
    "Verdict",
    "check",
    "format_table",
    "json_report",
    "junit_xml",
    "load_manifest",
    "run_entry",
    "updated_manifest_text",
]


def run_entry(entry: Entry, manifest: Path) -> dict[str, Any]:
    """The quantities an entry's operation produced (outputs go to a scratch directory)."""
    return _run_entry(entry, manifest)[0]


def _run_entry(entry: Entry, manifest: Path) -> tuple[dict[str, Any], list[str]]:
    """:func:`run_entry`'s quantities, and the lines saying which controller and schedule the
    entry ran and where they came from (none for identification)."""
    where = f"{manifest} entry {entry.name!r}"
    for log in entry.logs:
        if not log.exists():
            raise ManifestError(f"{where}: log {log} does not exist")
    with tempfile.TemporaryDirectory(prefix="lugretool-check-") as scratch:
        return _RUNNERS[entry.operation](entry, Path(scratch), where, manifest.parent)


def _entry_outcome(task: tuple[Entry, Path]) -> tuple[dict[str, Any] | None, str | None, list[str]]:
    """:func:`_run_entry`, with a user error returned as its message: a broken entry is reported
    and the others still run (on any scheduler)."""
    entry, manifest = task
    try:
        got, provenance = _run_entry(entry, manifest)
        return got, None, provenance
    except DamagedLogError as err:  # (a manifest has no way to read past damage)
        return None, f"entry {entry.name!r}: {err.problem}", []
    except LugretoolError as err:
        return None, f"entry {entry.name!r}: {err}", []


def check(
    manifest: str | Path,
    *,
    progress: Progress | None = None,
    allow_outside: bool = False,
    scheduler: str = "serial",
    workers: int | None = None,
) -> CheckOutcome:
    """Run every entry of ``manifest`` and compare its quantities with the expectations
    (``allow_outside``: see :func:`load_manifest`). ``progress``
    (:class:`lugretool.progress.Progress`) is told, as status lines, the entry being checked
    (or, on a cluster, how many run where, then the phase "entries", one unit per entry).
    The outcome says, per entry that ran a controller, which one and which schedule, and
    where they came from (:attr:`CheckOutcome.provenance`).

    ``scheduler`` and ``workers`` choose where the entries run (:func:`lugretool.executor.executor`:
    ``serial`` in this process, the default; ``local`` a Dask cluster on this machine; or a
    ``tcp://`` address; one entry always runs in this process). The outcome is the same
    whatever the scheduler.
    """
    manifest = Path(manifest)
    say = (progress or SILENT).status
    entries = load_manifest(manifest, allow_outside)
    outcome = CheckOutcome()
    tasks = [(entry, manifest) for entry in entries]
    from lugretool.executor import SERIAL, executor, task_threads

    with executor(scheduler, workers, tasks=len(tasks)) as ex:
        if ex.scheduler == SERIAL:  # (also a manifest of one entry, whatever the scheduler)
            runs = []
            with task_threads():
                for task in tasks:
                    say(f"checking {task[0].name} ...")
                    runs.append(_entry_outcome(task))
        else:
            say(f"checking {len(tasks)} entries on {scheduler} ...")
            with (progress or SILENT).phase("entries", len(tasks), "entries") as advance:
                runs = ex.map(_entry_outcome, tasks, names=[entry.name for entry in entries], progress=advance)
    for entry, (got, error, provenance) in zip(entries, runs, strict=True):
        if provenance:
            outcome.provenance[entry.name] = provenance
        if got is None:
            outcome.errors[entry.name] = str(error)
            continue
        outcome.results[entry.name] = got
        unknown = [quantity for quantity in entry.expect if quantity not in got]
        if unknown:  # a broken manifest, not a regression: the entry asks for what it cannot give
            outcome.errors[entry.name] = (
                f"entry {entry.name!r}: {entry.operation} gives no quantity {unknown[0]!r}; it gives: "
                + ", ".join(sorted(got))
            )
        for quantity, expectation in entry.expect.items():
            if quantity not in got:
                continue
            value = got[quantity]
            passed = expectation.passes(value)
            message = (
                ""
                if passed
                else (f"{quantity}: expected {expectation.value!r} ({expectation.describe()}), got {value!r}")
            )
            outcome.verdicts.append(
                Verdict(entry.name, quantity, expectation.value, value, expectation.describe(), passed, message)
            )
    return outcome
