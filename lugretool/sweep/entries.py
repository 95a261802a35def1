"""The entries of a sweep file, each read and checked: grid axes (values and ranges, counted
before their values are made), distributions, targets, integers, the parameter file's name.

Every error is a :class:`SpecError` naming the file and the key (:mod:`lugretool.sweep.spec`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from lugretool.errors import LugretoolError

if TYPE_CHECKING:
    from lugretool.params import Setup
    from lugretool.sweep.spec import SweepSpec

#: sweep names that are not parameters of a parameter file
SPECIAL = ("gain_set", "seed")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma")}
_RANGE_KEYS = {"start", "stop", "num", "scale"}
#: largest seed: the table stores seeds as 64-bit integers
MAX_SEED = 2**63 - 1
#: columns of the table that hold text (or a list as text), on which no target can be judged
TEXT_COLUMNS = ("status", "message")


class SpecError(LugretoolError):
    """A sweep file is invalid (bad input, exit 1); the message names the file and the key."""


class RunLimitError(SpecError):
    """A sweep file asks for more runs than the limit; ``runs`` and ``limit`` say how many."""

    def __init__(self, message: str, runs: int = 0, limit: int = 0) -> None:
        super().__init__(message)
        self.runs = runs
        self.limit = limit


@dataclass(frozen=True)
class Distribution:
    """A Monte Carlo parameter: ``kind`` (uniform, normal, lognormal) and its two arguments."""

    name: str
    kind: str
    arguments: tuple[float, float]

    def draw(self, rng: np.random.Generator, size: int) -> np.ndarray:
        a, b = self.arguments
        if self.kind == "uniform":
            return rng.uniform(a, b, size)
        if self.kind == "normal":
            return rng.normal(a, b, size)
        return rng.lognormal(math.log(a), b, size)

    def describe(self) -> str:
        names = DISTRIBUTIONS[self.kind]
        return f"{self.kind}({names[0]} {self.arguments[0]:g}, {names[1]} {self.arguments[1]:g})"


@dataclass(frozen=True)
class Target:
    """A criterion on one column of the table: ``min <= value <= max`` (either may be absent)."""

    name: str
    metric: str
    min: float | None
    max: float | None

    def describe(self) -> str:
        if self.min is not None and self.max is not None:
            return f"{self.min:g} <= {self.metric} <= {self.max:g}"
        if self.min is not None:
            return f"{self.metric} >= {self.min:g}"
        return f"{self.metric} <= {self.max:g}"


class _Range(NamedTuple):
    """A grid axis given as ``{ start, stop, num, scale }``, checked; its points made later."""

    start: float
    stop: float
    num: int
    scale: str


def _normalize(name: str) -> str:
    return name[len("plant.") :] if name.startswith("plant.") else name


def _is_leaf(value: Any) -> bool:
    if not isinstance(value, dict):
        return True
    return "distribution" in value or bool(_RANGE_KEYS & set(value))


#: deepest a parameter's name goes (``plant.valve.fill_1.max_flow``), with room to spare
_DEPTH = 8


def leaves(table: dict, where: str, prefix: str = "", depth: int = 0) -> list[tuple[str, Any]]:
    """(dotted name, value) of a table whose keys may be dotted (nested tables) or quoted."""
    if depth > _DEPTH:
        raise SpecError(f"{where}: {prefix[:60]}... is nested deeper than any parameter (sensors.cutoff_frequency)")
    out = []
    for key, value in table.items():
        if not key.isprintable():
            raise SpecError(
                f"{where}: key {key!r} holds a control character; a parameter is named like sensors.cutoff_frequency"
            )
        name = f"{prefix}{key}"
        if _is_leaf(value):
            out.append((_normalize(name), value))
        else:
            out.extend(leaves(value, where, f"{name}.", depth + 1))
    return out


def number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SpecError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _in_toml_range(value: Any, where: str) -> None:
    """TOML's integers are 64-bit; a larger one (Python's reader accepts it) would overflow
    every table the runs are written to."""
    if isinstance(value, int) and not isinstance(value, bool) and not -(2**63) <= value < 2**63:
        raise SpecError(f"{where}: {value} is outside the 64-bit integers of TOML")


def grid_entry(value: Any, where: str) -> tuple[int, Any]:
    """``(count, entry)`` of a grid axis: its number of values, counted without making them, and
    what :func:`grid_values` makes them from (checked here)."""
    if isinstance(value, list):
        if not value:
            raise SpecError(f"{where} needs at least one value")
        for v in value:
            _in_toml_range(v, where)
        return len(value), tuple(value)
    if not isinstance(value, dict):
        _in_toml_range(value, where)
        return 1, (value,)
    if "distribution" in value:
        raise SpecError(f"{where} is a distribution; distributions belong in [monte_carlo]")
    unknown = set(value) - _RANGE_KEYS
    if unknown:
        raise SpecError(f"{where}: unknown key {sorted(unknown)[0]!r}; a range has start, stop, num, scale")
    missing = [k for k in ("start", "stop", "num") if k not in value]
    if missing:
        raise SpecError(f"{where}: a range needs {missing[0]!r} (start, stop, num)")
    start, stop = number(value["start"], f"{where} start"), number(value["stop"], f"{where} stop")
    num = value["num"]
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise SpecError(f"{where} num {num!r} must be an integer >= 1")
    scale = value.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise SpecError(f"{where} scale {scale!r} must be linear or log")
    if scale == "log" and (start <= 0 or stop <= 0):
        raise SpecError(f"{where}: a log range needs start and stop > 0")
    if scale == "linear" and num > 1 and not math.isfinite(stop - start):
        raise SpecError(f"{where}: the range from {start:g} to {stop:g} is wider than a float can hold")
    return num, _Range(start, stop, num, scale)


def grid_values(entry: Any) -> tuple:
    """The values of a grid axis from its :func:`grid_entry` (a range's points as floats)."""
    if isinstance(entry, _Range):
        start, stop, num, scale = entry
        points = np.linspace(start, stop, num) if scale == "linear" else np.geomspace(start, stop, num)
        return tuple(points.tolist())
    return entry


def distribution(name: str, value: Any, where: str) -> Distribution:
    if not isinstance(value, dict) or "distribution" not in value:
        raise SpecError(f'{where} must be a distribution, e.g. {{ distribution = "uniform", low = 1.0, high = 2.0 }}')
    kind = value["distribution"]
    if kind not in DISTRIBUTIONS:
        raise SpecError(f"{where} distribution {kind!r} must be one of {', '.join(DISTRIBUTIONS)}")
    names = DISTRIBUTIONS[kind]
    unknown = set(value) - {"distribution", *names}
    if unknown:
        raise SpecError(f"{where}: unknown key {sorted(unknown)[0]!r}; {kind} takes {', '.join(names)}")
    for key in names:
        if key not in value:
            raise SpecError(f"{where}: {kind} needs {key!r}")
    a, b = (number(value[key], f"{where} {key}") for key in names)
    if kind == "uniform" and not a < b:
        raise SpecError(f"{where}: uniform needs low < high, got {a:g} and {b:g}")
    if kind == "uniform" and not math.isfinite(b - a):
        raise SpecError(f"{where}: uniform from {a:g} to {b:g} is wider than a float can hold")
    if kind in ("normal", "lognormal") and not b > 0:
        raise SpecError(f"{where}: {kind} needs {names[1]} > 0, got {b:g}")
    if kind == "lognormal" and not a > 0:
        raise SpecError(f"{where}: lognormal needs median > 0, got {a:g}")
    if name in SPECIAL:
        raise SpecError(f"{where}: {name} takes values in [grid], not a distribution")
    return Distribution(name, kind, (a, b))


def target(entry: Any, where: str) -> Target:
    if not isinstance(entry, dict):
        raise SpecError(f"{where} must be a table with name, metric, min and/or max")
    unknown = set(entry) - {"name", "metric", "min", "max"}
    if unknown:
        raise SpecError(f"{where}: unknown key {sorted(unknown)[0]!r}; expected name, metric, min, max")
    for key in ("name", "metric"):
        if not isinstance(entry.get(key), str) or not entry[key]:
            raise SpecError(f"{where} needs a {key} (a string)")
    if entry["metric"] in TEXT_COLUMNS:
        raise SpecError(f"{where}: metric {entry['metric']!r} is a text column; a target needs a number or true/false")
    low = number(entry["min"], f"{where} min") if "min" in entry else None
    high = number(entry["max"], f"{where} max") if "max" in entry else None
    if low is None and high is None:
        raise SpecError(f"{where} needs min, max or both")
    if low is not None and high is not None and low > high:
        raise SpecError(f"{where}: min {low:g} is above max {high:g}")
    return Target(entry["name"], entry["metric"], low, high)


def integer(value: Any, where: str, low: int = 0, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        expected = f"an integer >= {low}" if high is None else f"an integer in {low}..{high}"
        raise SpecError(f"{where} must be {expected}, got {value!r}")
    return value


#: longest path and file name a parameter file may have [bytes] (Linux's PATH_MAX, NAME_MAX)
_PATH_LIMIT, _NAME_LIMIT = 4096, 255


def parameter_file(path: Path, name: Any) -> Path:
    """The parameter file of ``[run] parameters``, relative to the sweep file at ``path``;
    a NUL byte or a name too long for a path is the sweep file's error (not the system's)."""
    where = f"{path} [run] parameters"
    if not isinstance(name, str):
        raise SpecError(f"{where} must be a file name (string)")
    if "\0" in name:
        raise SpecError(f"{where} holds a NUL byte; expected a file name")
    encoded = os.fsencode(name) if name.isprintable() else b""
    if not encoded:
        raise SpecError(f"{where} {name[:40]!r} must be a file name of printable characters")
    longest = max(len(part) for part in encoded.split(b"/"))
    if len(encoded) >= _PATH_LIMIT or longest > _NAME_LIMIT:
        raise SpecError(
            f"{where} {name[:40]!r}... is {len(encoded)} bytes long; a path has at most {_PATH_LIMIT - 1} "
            f"bytes and a file name {_NAME_LIMIT}"
        )
    try:
        return (path.parent / name).resolve()
    except (OSError, RuntimeError, ValueError) as err:
        raise SpecError(f"{where} {name[:40]!r}: {err}") from None


def base_setup(spec: SweepSpec) -> Setup:
    """The preset, with the parameter file of ``[run] parameters`` over it."""
    from lugretool.params import load_setup, preset

    try:
        setup = preset(spec.preset)
        if spec.parameters is not None:
            setup = load_setup(spec.parameters, base=setup)
    except LugretoolError as err:
        raise SpecError(f"{spec.path} [run]: {err}") from None
    return setup


def controller_provenance(spec: SweepSpec) -> dict[str, Any]:
    """Which controller and schedule the sweep's runs start from and where they came from, and
    which controller values the sweep varies run by run (the terminal, the report and
    ``answer.json`` say it): ``line``, the sentence; ``origin``; ``gain_set``, Table 1's gain set
    of every run (``"swept"`` when the sweep varies it) with its ``sliding_gain`` [1/s] and
    ``damping_gain`` [N s/m] (None when swept); ``compensation_start`` and ``adaptation_start``
    [s] of the base; ``swept``, the swept names that change the controller (``gain_set``,
    ``controller.*``)."""
    from lugretool.params.presets import GAIN_SETS

    c = base_setup(spec).controller
    origin = f"preset {spec.preset}" + (f" with {spec.parameters}" if spec.parameters is not None else "")
    swept_sets = "gain_set" in spec.swept
    if swept_sets:
        gains = "Table 1's lambda and KD of each run's gain set (swept)"
    else:
        gains = f"the lambda and KD of Table 1's gain set {spec.gain_set}"
    line = (
        f"controller: {origin}, with {gains}; "
        f"schedule {c.compensation_start:g}/{c.adaptation_start:g} s (compensation/adaptation start)"
    )
    controller_values = [name for name in spec.swept if name.startswith("controller.")]
    if controller_values:
        line += f"; swept per run: {', '.join(controller_values)}"
    lam, kd = (None, None) if swept_sets else GAIN_SETS[spec.gain_set - 1]
    return {
        "line": line,
        "origin": origin,
        "gain_set": "swept" if swept_sets else spec.gain_set,
        "sliding_gain": lam,
        "damping_gain": kd,
        "compensation_start": c.compensation_start,
        "adaptation_start": c.adaptation_start,
        "swept": (["gain_set"] if swept_sets else []) + controller_values,
    }


def draws(spec: SweepSpec) -> dict[str, np.ndarray]:
    """The Monte Carlo samples of each distribution: drawn from
    ``numpy.random.default_rng(monte_carlo.seed)``, one parameter after another in file order."""
    rng = np.random.default_rng(spec.sample_seed)
    return {d.name: d.draw(rng, spec.samples) for d in spec.distributions}


def locate(tree: dict, name: str, where: str) -> tuple[dict, str]:
    """``(table, key)`` of parameter ``name`` in the dict layout of a setup (``setup_to_dict``)."""
    keys = name.split(".")
    node: Any = tree
    for depth, key in enumerate(keys):
        if not isinstance(node, dict) or key not in node:
            known = sorted(node) if isinstance(node, dict) else []
            prefix = ".".join(keys[:depth])
            choices = ", ".join(f"{prefix}.{k}" if prefix else k for k in known)
            raise SpecError(f"{where}: {name} is not a parameter; expected one of {choices} (or gain_set, seed)")
        if depth == len(keys) - 1:
            if isinstance(node[key], dict):
                raise SpecError(f"{where}: {name} is a group; name one of its keys")
            return node, key
        node = node[key]
    raise AssertionError("unreachable")  # pragma: no cover - a name has at least one key
