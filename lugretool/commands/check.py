"""``lugretool check``: the regression gate, its reports and the manifest update."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from lugretool._io import STDOUT, atomic_write_text, write_json
from lugretool.check import (
    CheckOutcome,
    ManifestError,
    check,
    format_table,
    json_report,
    junit_xml,
    load_manifest,
    updated_manifest_text,
)
from lugretool.commands._paths import output_file, writing
from lugretool.commands._scheduler import scheduler_options
from lugretool.errors import UsageError


@dataclass
class CheckSummary:
    """What :func:`check_command` found: the outcome, and the text to print."""

    outcome: CheckOutcome
    text: str

    @property
    def exit_code(self) -> int:
        return self.outcome.exit_code


def manifest_inputs(manifest: Path, allow_outside: bool = False) -> list[Path]:
    """The manifest and every file its entries read: logs, mapping and parameter files."""
    inputs = [manifest]
    for entry in load_manifest(manifest, allow_outside):
        inputs.extend(entry.logs)
        for key in ("mapping", "plant", "controller"):
            value = entry.options.get(key)
            if isinstance(value, str):
                inputs.append(manifest.parent / value)
    return inputs


def check_command(
    manifest: Path,
    junit: Path | None = None,
    json_path: Path | None = None,
    update: bool = False,
    yes: bool = False,
    progress: Callable[[str], None] | None = None,
    allow_outside: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
) -> CheckSummary:
    """Everything ``lugretool check`` does: run the manifest, write the JUnit XML and JSON
    reports asked for and, with ``update``, show (``yes``: write) the new expected values.
    ``allow_outside`` lets the manifest name files outside its own folder; ``scheduler`` and
    ``workers`` choose where the entries run (:func:`lugretool.check.check`; None: a local
    cluster of the machine's cores)."""
    scheduler, workers = scheduler_options(scheduler, workers)
    manifest = Path(manifest)
    reports = ((junit, "--junit"), (json_path, "--json"))
    outputs = [output_file(path, option) for path, option in reports if path is not None]
    if [str(path) for path in outputs].count(STDOUT) > 1:
        raise UsageError("--junit - and --json - cannot both go to standard output: give one of them a file")
    inputs = manifest_inputs(manifest, allow_outside)
    with writing(inputs, outputs):  # (only --update --yes below rewrites the manifest)
        outcome = check(manifest, progress=progress, allow_outside=allow_outside, scheduler=scheduler, workers=workers)
        text = format_table(outcome)
        if junit is not None:
            atomic_write_text(Path(junit), junit_xml(outcome, manifest))
        if json_path is not None:
            write_json(json_report(outcome), Path(json_path))
    if update:
        if outcome.errors:
            raise ManifestError("not updating: " + "; ".join(outcome.errors.values()))
        new_text, changes = updated_manifest_text(manifest, outcome)
        if not changes:
            text += "\nupdate: every expected value already equals the current result"
        elif yes:
            atomic_write_text(Path(manifest), new_text)
            text += "\nupdate: wrote " + str(manifest) + "\n" + "\n".join(changes)
        else:
            text += "\nupdate: these expected values would change (pass --yes to write them):\n" + "\n".join(changes)
    return CheckSummary(outcome, text)
