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
from lugretool.errors import LugretoolError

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
    where = f"{manifest} entry {entry.name!r}"
    for log in entry.logs:
        if not log.exists():
            raise ManifestError(f"{where}: log {log} does not exist")
    with tempfile.TemporaryDirectory(prefix="lugretool-check-") as scratch:
        return _RUNNERS[entry.operation](entry, Path(scratch), where, manifest.parent)


def check(manifest: Path, progress=None, allow_outside: bool = False) -> CheckOutcome:
    """Run every entry of ``manifest`` and compare its quantities with the expectations
    (``allow_outside``: see :func:`load_manifest`)."""
    manifest = Path(manifest)
    entries = load_manifest(manifest, allow_outside)
    outcome = CheckOutcome()
    for entry in entries:
        if progress is not None:
            progress(entry.name)
        try:
            got = run_entry(entry, manifest)
        except LugretoolError as err:
            outcome.errors[entry.name] = f"entry {entry.name!r}: {err}"
            continue
        outcome.results[entry.name] = got
        for quantity, expectation in entry.expect.items():
            if quantity not in got:
                outcome.verdicts.append(
                    Verdict(
                        entry.name,
                        quantity,
                        expectation.value,
                        None,
                        expectation.describe(),
                        False,
                        f"{entry.operation} gives no quantity {quantity!r}; it gives: " + ", ".join(sorted(got)),
                    )
                )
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
