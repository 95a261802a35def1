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

import dataclasses
import math
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lugretool._io import read_toml
from lugretool.errors import LugretoolError, UsageError

OPERATIONS = ("identify-friction", "identify-valve", "replay", "simulate", "validate")


class ManifestError(UsageError):
    """A manifest, or an input it names, is broken (exit code 2)."""


@dataclass(frozen=True)
class Expectation:
    value: float | bool
    rel: float = 0.0
    abs: float = 0.0
    #: where a fixed value comes from (a truth, a paper); such values are never updated
    source: str = ""

    def passes(self, got) -> bool:
        if isinstance(self.value, bool) or isinstance(got, bool):
            return bool(got) == bool(self.value)
        if got is None or not math.isfinite(got):
            return False
        return abs(got - self.value) <= self.abs + self.rel * abs(self.value)

    def describe(self) -> str:
        if isinstance(self.value, bool):
            return "equal"
        parts = []
        if self.rel:
            parts.append(f"{100 * self.rel:g} %")
        if self.abs:
            parts.append(f"{self.abs:g}")
        return " + ".join(parts) or "exact"


@dataclass(frozen=True)
class Entry:
    name: str
    operation: str
    logs: tuple[Path, ...]
    options: dict
    expect: dict[str, Expectation]


@dataclass
class Verdict:
    entry: str
    quantity: str
    expected: Any
    got: Any
    tolerance: str
    passed: bool
    message: str = ""


@dataclass
class CheckOutcome:
    verdicts: list[Verdict] = field(default_factory=list)
    results: dict[str, dict[str, Any]] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        if self.errors:
            return 2
        return 0 if all(v.passed for v in self.verdicts) else 1


# --------------------------------------------------------------------------------- manifest


def load_manifest(path: Path) -> list[Entry]:
    """Parse and validate a manifest; every error names the file and the entry."""
    path = Path(path)
    data = read_toml(path, error=ManifestError, what="manifest")
    unknown = [k for k in data if k != "entry"]
    if unknown:
        raise ManifestError(f"{path}: unknown top-level key {unknown[0]!r}; expected [[entry]] tables")
    raw = data.get("entry")
    if not isinstance(raw, list) or not raw:
        raise ManifestError(f"{path}: no [[entry]] tables")
    entries, names = [], set()
    for index, item in enumerate(raw):
        where = f"{path} entry {index + 1}"
        if not isinstance(item, dict):
            raise ManifestError(f"{where}: must be a table")
        name = item.get("name")
        if not isinstance(name, str) or not name:
            raise ManifestError(f"{where}: needs a name")
        where = f"{path} entry {name!r}"
        if name in names:
            raise ManifestError(f"{where}: the name is used twice")
        names.add(name)
        allowed = {"name", "operation", "logs", "options", "expect"}
        extra = [k for k in item if k not in allowed]
        if extra:
            raise ManifestError(f"{where}: unknown key {extra[0]!r}; expected {', '.join(sorted(allowed))}")
        operation = item.get("operation")
        if operation not in OPERATIONS:
            raise ManifestError(f"{where}: operation {operation!r} must be one of {', '.join(OPERATIONS)}")
        logs = item.get("logs", [])
        if not isinstance(logs, list) or not all(isinstance(x, str) for x in logs):
            raise ManifestError(f"{where}: logs must be a list of paths")
        if operation != "simulate" and not logs:
            raise ManifestError(f"{where}: {operation} needs at least one log")
        options = item.get("options", {})
        if not isinstance(options, dict):
            raise ManifestError(f"{where}: options must be a table")
        expect_raw = item.get("expect", {})
        if not isinstance(expect_raw, dict) or not expect_raw:
            raise ManifestError(f"{where}: needs an [entry.expect] table with at least one quantity")
        expect = {}
        for quantity, spec in expect_raw.items():
            expect[quantity] = _expectation(spec, f"{where} quantity {quantity!r}")
        entries.append(Entry(name, operation, tuple((path.parent / x) for x in logs), options, expect))
    return entries


def _expectation(spec, where: str) -> Expectation:
    if isinstance(spec, bool | int | float):
        return Expectation(spec)
    if not isinstance(spec, dict) or "value" not in spec:
        raise ManifestError(f"{where}: expected a number or {{ value = ..., rel = ..., abs = ... }}")
    extra = [k for k in spec if k not in ("value", "rel", "abs", "source")]
    if extra:
        raise ManifestError(f"{where}: unknown key {extra[0]!r}; expected value, rel, abs, source")
    source = spec.get("source", "")
    if not isinstance(source, str):
        raise ManifestError(f"{where}: source must be a string")
    value = spec["value"]
    if not isinstance(value, bool | int | float):
        raise ManifestError(f"{where}: value must be a number or a boolean")
    tolerances = {}
    for key in ("rel", "abs"):
        t = spec.get(key, 0.0)
        if isinstance(t, bool) or not isinstance(t, int | float) or not (t >= 0 and math.isfinite(t)):
            raise ManifestError(f"{where}: {key} must be a number >= 0")
        tolerances[key] = float(t)
    return Expectation(value if isinstance(value, bool) else float(value), source=source, **tolerances)


# -------------------------------------------------------------------------------- operations


def _option(options: dict, key: str, kinds, default=None, where: str = ""):
    value = options.get(key, default)
    if value is not None and not isinstance(value, kinds):
        raise ManifestError(f"{where}: option {key} = {value!r} has the wrong type")
    return value


def _check_options(options: dict, allowed: set[str], where: str) -> None:
    extra = [k for k in options if k not in allowed]
    if extra:
        raise ManifestError(f"{where}: unknown option {extra[0]!r}; expected any of {', '.join(sorted(allowed))}")


def _identify_friction(entry: Entry, scratch: Path, where: str, base: Path) -> dict:
    from lugretool.identify.friction import identify_friction

    allowed = {"method", "asymmetric", "offset", "loss", "map", "mapping", "mass", "area", "drive"}
    _check_options(entry.options, allowed, where)
    o = entry.options
    kwargs = {k: o[k] for k in ("method", "asymmetric", "offset", "loss", "mass", "area", "drive") if k in o}
    mapping = _mapping(entry, where, base)
    result = identify_friction([str(p) for p in entry.logs], mapping, out=scratch / "plant.toml", **kwargs)
    quantities: dict[str, Any] = {}
    if result.fit is not None:
        for e in result.fit.estimates:
            key = f"{e.name}_{e.branch}" if e.branch else e.name
            quantities[key] = float(e.value)
        quantities["r_squared"] = float(result.fit.r_squared)
    for level in result.levels:
        stem = Path(level.source).stem
        quantities[f"{stem}.positive"] = float(level.positive)
        quantities[f"{stem}.negative"] = float(level.negative)
    if len(result.levels) > 1:
        ordered = sorted(result.levels, key=lambda lv: lv.pressure)
        quantities["friction_rises_with_pressure"] = bool(
            all(b.coulomb > a.coulomb for a, b in zip(ordered[:-1], ordered[1:], strict=True))
        )
    return quantities


def _identify_valve(entry: Entry, scratch: Path, where: str, base: Path) -> dict:
    from lugretool.identify.valve import identify_valve

    _check_options(entry.options, {"map", "mapping"}, where)
    result = identify_valve([str(p) for p in entry.logs], _mapping(entry, where, base), out=scratch / "plant.toml")
    quantities: dict[str, Any] = {}
    for name, p in result.fit.processes.items():
        quantities[f"{name}.max_flow"] = float(p.process.max_flow)
        quantities[f"{name}.rms_relative"] = float(p.rms_relative)
        quantities[f"{name}.one_root"] = bool(p.one_root)
    return quantities


def _replay(entry: Entry, scratch: Path, where: str, base: Path) -> dict:
    from lugretool.params import preset
    from lugretool.replay import replay_logs

    _check_options(
        entry.options, {"law", "leakage_rate", "deadzone_width", "upper_bounds", "window", "map", "mapping"}, where
    )
    o = entry.options
    law = _option(o, "law", str, None, where)
    extras = {k: o[k] for k in ("leakage_rate", "deadzone_width") if k in o}
    if "upper_bounds" in o:
        extras["upper_bounds"] = tuple(o["upper_bounds"])
    outcome = replay_logs(
        list(entry.logs),
        scratch,
        preset("sobczyk2016"),
        [law] if law else None,
        mapping=_mapping(entry, where, base),
        window=float(o.get("window", 15.0)),
        **extras,
    )
    quantities: dict[str, Any] = {}
    single = len(outcome.results) == 1
    for label, per_law in outcome.results.items():
        for result in per_law.values():
            prefix = "" if single else f"{Path(label).stem}."
            for name, d in result.drift.items():
                quantities[f"{prefix}{name}_final"] = d["final"]
                quantities[f"{prefix}{name}_monotonic"] = d["monotonic_drift"]
            if result.windows and "friction_rms_gap" in result.windows[-1]:
                quantities[f"{prefix}friction_rms_gap_last_window"] = result.windows[-1]["friction_rms_gap"]
    return quantities


def _simulate(entry: Entry, scratch: Path, where: str, base: Path) -> dict:
    from lugretool.presets import parse_gain_sets
    from lugretool.sim.protocol import load_run_setup, simulate_bench

    allowed = {"scenario", "gain_set", "duration", "seed", "noise", "controller", "plant", "trajectory"}
    _check_options(entry.options, allowed, where)
    o = entry.options
    files = {}
    for key in ("controller", "plant"):  # parameter files, relative to the manifest
        name = _option(o, key, str, None, where)
        files[key] = base / name if name is not None else None
    gain_sets = parse_gain_sets(str(o.get("gain_set", "all")), f"{where}: option gain_set")
    summary = simulate_bench(
        load_run_setup("sobczyk2016", files["plant"], files["controller"]),
        scratch,
        scenario=o.get("scenario", "tracking"),
        gain_sets=gain_sets,
        duration=o.get("duration"),
        seed=int(o.get("seed", 0)),
        noise=bool(o.get("noise", True)),
        trajectory=o.get("trajectory", "sine"),
        log_format="parquet",
    )
    quantities: dict[str, Any] = {}
    for number, metrics in summary.metrics.items():
        prefix = f"gain_set_{number}."
        quantities[prefix + "peak_error"] = metrics["peak_error"]
        quantities[prefix + "rms_error"] = metrics["rms_error"]
        last = metrics["windows"][-1]
        quantities[prefix + "last_window_peak_error"] = last["peak_error"]
        quantities[prefix + "last_window_rms_error"] = last["rms_error"]
        for name, est in metrics["estimates"].items():
            quantities[prefix + f"{name}_final"] = est["final"]
    for finding in summary.findings:
        key = "finding." + re.sub(r"[^a-z0-9]+", "_", finding["finding"].lower()).strip("_")[:60]
        quantities[key] = finding["holds"]
    return quantities


def _validate(entry: Entry, scratch: Path, where: str, base: Path) -> dict:
    """Scores ``<level>.<channel>.<score>`` (``<log stem>.`` first with several logs)."""
    from lugretool.params import load_setup, preset
    from lugretool.validate.runs import validate_logs

    allowed = {"plant", "controller", "init_window", "levels", "friction", "cutoff", "noise", "map", "mapping"}
    _check_options(entry.options, allowed, where)
    o = entry.options
    files = {key: base / _option(o, key, str, None, where) for key in ("plant", "controller") if key in o}
    numbers = {key: float(_option(o, key, (int, float), None, where)) for key in ("init_window", "cutoff") if key in o}
    words = {key: _option(o, key, str, None, where) for key in ("friction", "noise") if key in o}
    levels = _option(o, "levels", str, None, where)
    chosen = tuple(part.strip() for part in levels.split(",") if part.strip()) if levels is not None else None
    default = preset("sobczyk2016")
    plant = load_setup(files["plant"], base=default) if "plant" in files else default
    controller = load_setup(files["controller"], base=default).controller if "controller" in files else None
    outcome = validate_logs(
        list(entry.logs),
        plant,
        str(files.get("plant", "preset sobczyk2016")),
        controller,
        str(files.get("controller", "")),
        mapping=_mapping(entry, where, base),
        levels=chosen,
        **numbers,
        **words,
    )
    quantities: dict[str, Any] = {}
    single = len(outcome.results) == 1
    for label, result in outcome.results.items():
        prefix = "" if single else f"{Path(label).stem}."
        for row in result.rows():
            for key in ("rmse", "nrmse", "fit_percent", "relative_error"):
                quantities[f"{prefix}{row['level']}.{row['channel']}.{key}"] = float(row[key])
    return quantities


def _mapping(entry: Entry, where: str, base: Path):
    from lugretool.logs import mapping_from_options

    o = entry.options
    if "mapping" in o and not isinstance(o["mapping"], str):
        raise ManifestError(f"{where}: option mapping must be a path")
    if "map" in o and not (isinstance(o["map"], list) and all(isinstance(x, str) for x in o["map"])):
        raise ManifestError(f"{where}: option map must be a list of name=channel strings")
    mapping_file = base / o["mapping"] if "mapping" in o else None
    try:
        return mapping_from_options(o.get("map", []), (), mapping_file)
    except UsageError as err:
        raise ManifestError(f"{where}: {err}") from None


_RUNNERS = {
    "identify-friction": _identify_friction,
    "identify-valve": _identify_valve,
    "replay": _replay,
    "simulate": _simulate,
    "validate": _validate,
}


# ------------------------------------------------------------------------------------ check


def run_entry(entry: Entry, manifest: Path) -> dict[str, Any]:
    """The quantities an entry's operation produced (outputs go to a scratch directory)."""
    where = f"{manifest} entry {entry.name!r}"
    for log in entry.logs:
        if not log.exists():
            raise ManifestError(f"{where}: log {log} does not exist")
    with tempfile.TemporaryDirectory(prefix="lugretool-check-") as scratch:
        return _RUNNERS[entry.operation](entry, Path(scratch), where, manifest.parent)


def check(manifest: Path, progress=None) -> CheckOutcome:
    """Run every entry of ``manifest`` and compare its quantities with the expectations."""
    manifest = Path(manifest)
    entries = load_manifest(manifest)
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


# ----------------------------------------------------------------------------------- output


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


# ----------------------------------------------------------------------------------- update


def updated_manifest_text(manifest: Path, outcome: CheckOutcome) -> tuple[str, list[str]]:
    """The manifest with each expected ``value`` replaced by the current result, and a diff.

    Only ``value = ...`` numbers inside the entries' expect tables change; comments, order and
    tolerances are kept, and so are expectations with a ``source`` (a truth or a published
    value is not a result to follow).
    """
    fixed = {(e.name, q) for e in load_manifest(manifest) for q, x in e.expect.items() if x.source}
    text = Path(manifest).read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    current_entry, in_expect = None, False
    changes: list[str] = []
    header = re.compile(r"^\s*\[(\[)?\s*([A-Za-z0-9_.\"-]+)\s*\]?\]")
    for i, line in enumerate(lines):
        m = header.match(line)
        if m:
            table = m.group(2)
            in_expect = table == "entry.expect"
            if m.group(1) and table == "entry":
                current_entry = None
            continue
        name = re.match(r'^\s*name\s*=\s*"([^"]*)"', line)
        if name and not in_expect:
            current_entry = name.group(1)
            continue
        if not in_expect or current_entry not in outcome.results:
            continue
        q = re.match(r'^(\s*)("?)([^"=\s]+)\2\s*=\s*(.*)$', line)
        if not q:
            continue
        quantity = q.group(3)
        got = outcome.results[current_entry].get(quantity)
        if got is None or (current_entry, quantity) in fixed:
            continue
        new_value = ("true" if got else "false") if isinstance(got, bool) else repr(float(got))
        rest = q.group(4)
        if rest.lstrip().startswith("{"):
            replaced = re.sub(r"(value\s*=\s*)([^,}\s]+)", lambda mm, new=new_value: mm.group(1) + new, rest, count=1)
        else:
            replaced = re.sub(r"^([^#\s]+)", new_value, rest, count=1)
        new_line = line[: q.start(4)] + replaced + ("\n" if line.endswith("\n") else "")
        if new_line != line:
            changes.append(f"-{line.rstrip()}\n+{new_line.rstrip()}")
            lines[i] = new_line
    return "".join(lines), changes
