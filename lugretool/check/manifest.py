"""Check manifests: entries, expected values with tolerances, verdicts, and their validation."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lugretool._io import named_path, read_toml, resolved_path
from lugretool.errors import UsageError
from lugretool.results import ResultMethods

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

    def passes(self, got: Any) -> bool:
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
class CheckOutcome(ResultMethods):
    verdicts: list[Verdict] = field(default_factory=list)
    results: dict[str, dict[str, Any]] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    #: per entry that ran a controller (replay, simulate, validate): which controller and
    #: schedule, and where they came from (:mod:`lugretool.params.describe`)
    provenance: dict[str, list[str]] = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        if self.errors:
            return 2
        return 0 if all(v.passed for v in self.verdicts) else 1

    def summary(self) -> str:
        """The table ``lugretool check`` prints: a row per quantity and per broken entry, the
        controller and schedule of each entry that ran one, and a line of totals."""
        outcome = self

        def show(value: Any) -> Any:
            if isinstance(value, float):
                return f"{value:.6g}"
            return "-" if value is None else str(value)

        rows = [("entry", "quantity", "expected", "got", "tolerance", "verdict")]
        for v in outcome.verdicts:
            rows.append(
                (v.entry, v.quantity, show(v.expected), show(v.got), v.tolerance, "pass" if v.passed else "FAIL")
            )
        for name in outcome.errors:
            rows.append((name, "-", "-", "-", "-", "ERROR"))
        widths = [max(len(r[i]) for r in rows) for i in range(6)]
        lines = ["  ".join(cell.ljust(widths[i]) for i, cell in enumerate(row)).rstrip() for row in rows]
        lines.extend(f"{name}: {line}" for name, entry in outcome.provenance.items() for line in entry)
        lines.extend(f"error: {message}" for message in outcome.errors.values())
        failed = sum(not v.passed for v in outcome.verdicts)
        total = len(outcome.verdicts)
        lines.append(
            f"{total - failed} of {total} quantities within tolerance; {failed} regressions; "
            f"{len(outcome.errors)} broken entries"
        )
        return "\n".join(lines)

    def to_pandas(self) -> Any:
        """One row per verdict: entry, quantity, expected and current value, tolerance, passed."""
        import dataclasses

        import pandas as pd

        return pd.DataFrame([dataclasses.asdict(v) for v in self.verdicts])


# --------------------------------------------------------------------------------- manifest


#: options of an entry that name a file, relative to the manifest
PATH_OPTIONS = ("mapping", "plant", "controller")


def _inside(path: Path, folder: Path, where: str) -> bool:
    resolved, root = resolved_path(path, where, ManifestError), resolved_path(folder, where, ManifestError)
    return resolved == root or root in resolved.parents


def load_manifest(path: Path, allow_outside: bool = False) -> list[Entry]:
    """Parse and validate a manifest; every error names the file and the entry.

    Every file an entry names (its logs, and the ``mapping``, ``plant`` and ``controller``
    options) must resolve, through symlinks, inside the manifest's folder, unless
    ``allow_outside``: a manifest cannot make lugretool read files elsewhere.
    """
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
        files = [("log", x) for x in logs]
        files += [(f"option {key}", options[key]) for key in PATH_OPTIONS if isinstance(options.get(key), str)]
        for what, name_ in files:
            target = named_path(name_, f"{where}: {what}", ManifestError, path.parent)
            if not allow_outside and not _inside(target, path.parent, f"{where}: {what}"):
                raise ManifestError(
                    f"{where}: {what} {_excerpt(name_)} lies outside the manifest's folder {path.parent} "
                    "(allow it explicitly to read files elsewhere)"
                )
        entries.append(Entry(name, operation, tuple((path.parent / x) for x in logs), options, expect))
    return entries


def _expectation(spec: Any, where: str) -> Expectation:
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


def _excerpt(value: Any, limit: int = 40) -> str:
    """``value`` as a short, escaped excerpt for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
