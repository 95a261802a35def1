"""What ``check`` prints and writes: the table, JUnit XML and the JSON report."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

from lugretool.check.manifest import CheckOutcome


def format_table(outcome: CheckOutcome) -> str:
    def show(value):
        if isinstance(value, float):
            return f"{value:.6g}"
        return "-" if value is None else str(value)

    rows = [("entry", "quantity", "expected", "got", "tolerance", "verdict")]
    for v in outcome.verdicts:
        rows.append((v.entry, v.quantity, show(v.expected), show(v.got), v.tolerance, "pass" if v.passed else "FAIL"))
    for name in outcome.errors:
        rows.append((name, "-", "-", "-", "-", "ERROR"))
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    lines = ["  ".join(cell.ljust(widths[i]) for i, cell in enumerate(row)).rstrip() for row in rows]
    lines.extend(f"error: {message}" for message in outcome.errors.values())
    failed = sum(not v.passed for v in outcome.verdicts)
    total = len(outcome.verdicts)
    lines.append(
        f"{total - failed} of {total} quantities within tolerance; {failed} regressions; "
        f"{len(outcome.errors)} broken entries"
    )
    return "\n".join(lines)


def junit_xml(outcome: CheckOutcome, manifest: Path) -> str:
    """JUnit XML: one testsuite, one testcase per quantity (and per broken entry)."""
    failures = sum(not v.passed for v in outcome.verdicts)
    suite = ET.Element(
        "testsuite",
        name=f"lugretool check {Path(manifest).name}",
        tests=str(len(outcome.verdicts) + len(outcome.errors)),
        failures=str(failures),
        errors=str(len(outcome.errors)),
        skipped="0",
    )
    for v in outcome.verdicts:
        case = ET.SubElement(suite, "testcase", classname=v.entry, name=v.quantity)
        if not v.passed:
            failure = ET.SubElement(case, "failure", message=v.message, type="regression")
            failure.text = v.message
    for name, message in outcome.errors.items():
        case = ET.SubElement(suite, "testcase", classname=name, name="run")
        error = ET.SubElement(case, "error", message=message, type="input")
        error.text = message
    ET.indent(suite)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suite, encoding="unicode") + "\n"


def json_report(outcome: CheckOutcome) -> dict:
    return {
        "exit_code": outcome.exit_code,
        "verdicts": [dataclasses.asdict(v) for v in outcome.verdicts],
        "errors": outcome.errors,
        "results": outcome.results,
    }
