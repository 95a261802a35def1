"""Regression gates on reference datasets: ``lugretool check MANIFEST.toml``.

A manifest lists entries; each names an operation, its input (a log, or a scenario for
``simulate``), options, and expected values with tolerances::

    [[entry]]
    name = "friction sweep"
    operation = "identify-friction"          # identify-friction | identify-valve | replay | simulate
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
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lugretool.errors import LugretoolError, UsageError

OPERATIONS = ("identify-friction", "identify-valve", "replay", "simulate")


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


#: options of an entry that name a file, relative to the manifest
PATH_OPTIONS = ("mapping", "plant", "controller")


def _inside(path: Path, folder: Path) -> bool:
    resolved, root = path.resolve(), folder.resolve()
    return resolved == root or root in resolved.parents


def load_manifest(path: Path, allow_outside: bool = False) -> list[Entry]:
    """Parse and validate a manifest; every error names the file and the entry.

    Every file an entry names (its logs, and the ``mapping``, ``plant`` and ``controller``
    options) must resolve, through symlinks, inside the manifest's folder, unless
    ``allow_outside``: a manifest cannot make lugretool read files elsewhere.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ManifestError(f"cannot read manifest {path}: {err.strerror or err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ManifestError(f"manifest {path} is not valid TOML: {err}") from None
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
        files = [("log", x) for x in logs]
        files += [(f"option {key}", options[key]) for key in PATH_OPTIONS if isinstance(options.get(key), str)]
        for what, name_ in files:
            target = path.parent / name_
            if not allow_outside and not _inside(target, path.parent):
                raise ManifestError(
                    f"{where}: {what} {_excerpt(name_)} lies outside the manifest's folder {path.parent} "
                    "(allow it explicitly to read files elsewhere)"
                )
        entries.append(Entry(name, operation, tuple((path.parent / x) for x in logs), options, expect))
    return entries


def _expectation(spec, where: str) -> Expectation:
    if isinstance(spec, bool | int | float):
        if not isinstance(spec, bool) and not math.isfinite(spec):
            raise ManifestError(f"{where}: expected value {spec!r} must be finite")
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
    if not isinstance(value, bool) and not math.isfinite(value):
        raise ManifestError(f"{where}: value {value!r} must be finite")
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
        raise ManifestError(f"{where}: option {key} = {_excerpt(value)} has the wrong type")
    return value


def _checked_types(options: dict, types: dict[str, str], where: str) -> None:
    """Each option given must have its type: ``number`` (finite, not a boolean), ``integer``,
    ``bool``, ``string``, ``numbers3`` (three numbers; inf allowed) or ``gain_set`` (an integer
    or a string such as "1,3")."""
    for key, kind in types.items():
        if key not in options:
            continue
        value = options[key]
        number = isinstance(value, int | float) and not isinstance(value, bool)
        ok = {
            "number": number and math.isfinite(value),
            "integer": isinstance(value, int) and not isinstance(value, bool),
            "bool": isinstance(value, bool),
            "string": isinstance(value, str),
            "numbers3": isinstance(value, list)
            and len(value) == 3
            and all(isinstance(v, int | float) and not isinstance(v, bool) and not math.isnan(v) for v in value),
            "gain_set": isinstance(value, str) or (isinstance(value, int) and not isinstance(value, bool)),
        }[kind]
        if not ok:
            expected = {
                "number": "a finite number",
                "integer": "an integer",
                "bool": "true or false",
                "string": "a string",
                "numbers3": "a list of three numbers",
                "gain_set": 'a gain-set number or a string such as "1,3"',
            }[kind]
            raise ManifestError(f"{where}: option {key} = {_excerpt(value)} must be {expected}")


def _excerpt(value: Any, limit: int = 40) -> str:
    """``value`` as a short, escaped excerpt for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _check_options(options: dict, allowed: set[str], where: str) -> None:
    extra = [k for k in options if k not in allowed]
    if extra:
        raise ManifestError(f"{where}: unknown option {extra[0]!r}; expected any of {', '.join(sorted(allowed))}")


def _identify_friction(entry: Entry, scratch: Path, where: str, base: Path) -> dict:
    from lugretool.identify.friction import identify_friction

    allowed = {"method", "asymmetric", "offset", "loss", "map", "mapping", "mass", "area", "drive"}
    _check_options(entry.options, allowed, where)
    kinds = {"method": "string", "asymmetric": "bool", "offset": "bool", "loss": "string", "mass": "number"}
    _checked_types(entry.options, {**kinds, "area": "number", "drive": "string"}, where)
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
    kinds = {"law": "string", "leakage_rate": "number", "deadzone_width": "number", "window": "number"}
    _checked_types(entry.options, {**kinds, "upper_bounds": "numbers3"}, where)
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
    kinds = {"scenario": "string", "gain_set": "gain_set", "duration": "number", "seed": "integer", "noise": "bool"}
    _checked_types(entry.options, {**kinds, "controller": "string", "plant": "string", "trajectory": "string"}, where)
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


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_BASIC_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_LITERAL_STRING = re.compile(r"'[^']*'")


def _key_at(text: str, pos: int) -> tuple[list[str], int] | None:
    """A (dotted) TOML key starting at ``pos``: its parts and the position after it."""
    parts: list[str] = []
    while True:
        while pos < len(text) and text[pos] in " \t":
            pos += 1
        for pattern in (_BARE_KEY, _BASIC_STRING, _LITERAL_STRING):
            m = pattern.match(text, pos)
            if m:
                break
        else:
            return None
        token = m.group(0)
        if token.startswith('"'):
            parts.append(tomllib.loads(f"k = {token}")["k"])
        elif token.startswith("'"):
            parts.append(token[1:-1])
        else:
            parts.append(token)
        pos = m.end()
        while pos < len(text) and text[pos] in " \t":
            pos += 1
        if pos < len(text) and text[pos] == ".":
            pos += 1
            continue
        return parts, pos


def _skip_string(text: str, pos: int) -> int:
    m = (_BASIC_STRING if text[pos] == '"' else _LITERAL_STRING).match(text, pos)
    return m.end() if m else len(text)


def _value_scalars(text: str, pos: int, path: list[str], found: list) -> int:
    """Record (key path, start, end) of every scalar of the TOML value at ``pos``, looking
    inside inline tables; return the position after the value."""
    while pos < len(text) and text[pos] in " \t":
        pos += 1
    if pos >= len(text):
        return pos
    if text[pos] == "{":
        pos += 1
        while pos < len(text):
            while pos < len(text) and text[pos] in " \t,":
                pos += 1
            if pos >= len(text) or text[pos] == "}":
                return pos + 1
            key = _key_at(text, pos)
            if key is None or key[1] >= len(text) or text[key[1]] != "=":
                return len(text)
            pos = _value_scalars(text, key[1] + 1, path + key[0], found)
        return pos
    if text[pos] == "[":  # arrays are never expected values: skip them whole
        depth = 0
        while pos < len(text):
            if text[pos] in "\"'":
                pos = _skip_string(text, pos)
                continue
            depth += {"[": 1, "]": -1}.get(text[pos], 0)
            pos += 1
            if depth == 0:
                return pos
        return pos
    if text[pos] in "\"'":
        return _skip_string(text, pos)
    m = re.compile(r"[^\s,}#]+").match(text, pos)
    end = m.end() if m else pos
    found.append((path, pos, end))
    return end


def _expected_quantity(path: list[str]) -> str | None:
    """The quantity whose expected value sits at ``path`` (entry.expect.Q or entry.expect.Q.value)."""
    if len(path) == 3 and path[:2] == ["entry", "expect"]:
        return path[2]
    if len(path) == 4 and path[:2] == ["entry", "expect"] and path[3] == "value":
        return path[2]
    return None


def _writable_result(value: Any) -> bool:
    """A result that can become an expected value: a boolean or a finite number."""
    return isinstance(value, bool) or (isinstance(value, int | float) and math.isfinite(value))


def _toml_scalar(value: Any) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else repr(float(value))


def updated_manifest_text(manifest: Path, outcome: CheckOutcome) -> tuple[str, list[str]]:
    """The manifest with each expected value replaced by the current result, and a diff.

    Only expected values change, wherever the manifest writes them: ``Q = 1.0`` or
    ``Q = { value = 1.0, ... }`` in an ``[entry.expect]`` table, ``[entry.expect.Q]`` tables,
    inline ``expect = { ... }`` tables and dotted keys such as ``expect.Q.value = 1.0``, with bare,
    "quoted" or 'literal' keys and entry names. Comments, order and tolerances are kept, and so
    are expectations with a ``source`` (a truth or a published value is not a result to follow).

    Raises
    ------
    ManifestError
        If an expected value that differs from its result could not be rewritten (the text
        written is checked by parsing it again).
    """
    entries = load_manifest(manifest, True)
    by_name = {e.name: e for e in entries}
    text = Path(manifest).read_text(encoding="utf-8")
    names = [item.get("name") for item in tomllib.loads(text).get("entry", [])]
    lines = text.splitlines(keepends=True)
    changes: list[str] = []
    table: list[str] = []
    index = -1
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        if stripped.startswith("["):
            array = stripped.startswith("[[")
            key = _key_at(stripped, 2 if array else 1)
            table = key[0] if key else []
            if array and table == ["entry"]:
                index += 1
            continue
        if not 0 <= index < len(names) or names[index] not in outcome.results:
            continue
        name = names[index]
        key = _key_at(line, 0)
        if key is None or key[1] >= len(line) or line[key[1]] != "=":
            continue
        found: list = []
        _value_scalars(line, key[1] + 1, table + key[0], found)
        new_line = line
        for path, start, end in reversed(found):
            quantity = _expected_quantity(path)
            if quantity is None or quantity not in outcome.results[name]:
                continue
            expectation = by_name[name].expect.get(quantity)
            if expectation is None or expectation.source or not _writable_result(outcome.results[name][quantity]):
                continue
            new_line = new_line[:start] + _toml_scalar(outcome.results[name][quantity]) + new_line[end:]
        if new_line != line:
            changes.append(f"-{line.rstrip()}\n+{new_line.rstrip()}")
            lines[i] = new_line
    new_text = "".join(lines)
    _verify_update(manifest, new_text, entries, outcome)
    return new_text, changes


def _verify_update(manifest: Path, new_text: str, entries: list[Entry], outcome: CheckOutcome) -> None:
    try:
        rewritten = tomllib.loads(new_text)["entry"]
    except (tomllib.TOMLDecodeError, KeyError) as err:
        raise ManifestError(f"{manifest}: the updated manifest would not parse ({err}); nothing written") from None
    missed = []
    for entry, item in zip(entries, rewritten, strict=True):
        got = outcome.results.get(entry.name, {})
        for quantity, expectation in entry.expect.items():
            if expectation.source or quantity not in got or not _writable_result(got[quantity]):
                continue
            spec = item["expect"][quantity]
            value = spec["value"] if isinstance(spec, dict) else spec
            wanted = got[quantity]
            if isinstance(wanted, bool) or isinstance(value, bool):
                same = isinstance(value, bool) and value == bool(wanted)
            else:
                same = float(value) == float(wanted)
            if not same:
                missed.append(f"{entry.name!r} {quantity}")
    if missed:
        raise ManifestError(
            f"{manifest}: cannot rewrite the expected value of {', '.join(missed)} (write it as "
            "Q = { value = ... } in [entry.expect]); nothing written"
        )
