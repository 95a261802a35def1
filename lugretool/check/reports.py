"""What ``check`` prints and writes: the table, JUnit XML and the JSON report."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

from lugretool.check.manifest import CheckOutcome


def format_table(outcome: CheckOutcome) -> str:
    """The table ``lugretool check`` prints (:meth:`CheckOutcome.summary`)."""
    return outcome.summary()


def junit_xml(outcome: CheckOutcome, manifest: Path) -> str:
    """JUnit XML: one testsuite, one testcase per quantity (and per broken entry); the suite's
    properties name each entry's controller and schedule (:attr:`CheckOutcome.provenance`)."""
    failures = sum(not v.passed for v in outcome.verdicts)
    suite = ET.Element(
        "testsuite",
        name=f"lugretool check {Path(manifest).name}",
        tests=str(len(outcome.verdicts) + len(outcome.errors)),
        failures=str(failures),
        errors=str(len(outcome.errors)),
        skipped="0",
    )
    if outcome.provenance:  # which controller and schedule each entry ran
        properties = ET.SubElement(suite, "properties")
        for name, lines in outcome.provenance.items():
            for line in lines:
                ET.SubElement(properties, "property", name=name, value=line)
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
    """The JSON report: exit code, verdicts, errors, every entry's quantities and, per entry
    that ran a controller, which one and which schedule (``provenance``)."""
    return {
        "exit_code": outcome.exit_code,
        "verdicts": [dataclasses.asdict(v) for v in outcome.verdicts],
        "errors": outcome.errors,
        "results": outcome.results,
        "provenance": outcome.provenance,
    }
