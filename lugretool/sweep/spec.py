"""Sweep files (TOML): which runs to make, over which parameters, and what question they answer.

A sweep file::

    question = "Which bench imperfections reproduce the paper's cm-level errors?"

    [run]
    scenario = "tracking"      # the paper's protocol (sine, schedule); or friction-sweep, valve-test
    duration = 120.0           # simulated seconds per run [s]
    preset = "sobczyk2016"     # the base parameter set
    parameters = "bench.toml"  # optional parameter file over the preset (relative to this file)
    noise = true               # sensor noise and quantization
    gain_set = 1               # Table 1 gain set when it is not swept
    seed = 0                   # sensor-noise seed when it is not swept

    [grid]                     # every combination of these values
    gain_set = [1, 5]
    seed = [0, 1]
    sensors.cutoff_frequency = { start = 15.0, stop = 60.0, num = 4 }            # linspace
    sensors.position_noise = { start = 1e-5, stop = 1e-3, num = 3, scale = "log" }
    sensors.pressure_noise = [300.0, 3000.0]                                      # values

    [monte_carlo]              # samples drawn once, repeated at every grid point
    samples = 20
    seed = 2016                # seed of the draws
    friction.sigma1 = { distribution = "uniform", low = 100.0, high = 200.0 }
    friction.coulomb_friction = { distribution = "normal", mean = 64.3, std = 3.0 }
    sensors.pressure_noise = { distribution = "lognormal", median = 1000.0, sigma = 0.5 }

    [[target]]                 # the question's criteria, judged on the table's columns
    name = "cm-level peak error"
    metric = "last_window.peak_error"
    min = 0.01                 # [unit of the column]; min and/or max
    max = 0.1

A parameter is named by its key in a parameter file (``group.key``, e.g. ``sensors.cutoff_frequency``,
``controller.friction.sigma1``, ``valve.fill_1.max_flow``; a leading ``plant.`` is allowed), so a
parameter added to the records needs no change here. ``gain_set`` and ``seed`` are the two names
that are not parameters. Values are in the parameter's SI unit (``lugretool params show``).
The runs are the grid's points times the Monte Carlo samples; the grid alone, the Monte Carlo
alone or both.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import LugretoolError, ParameterError
from lugretool.params import Setup, setup_from_dict, setup_to_dict
from lugretool.presets import GAIN_SETS, with_gain_set
from lugretool.sim.scenarios import SCENARIOS

#: sweep names that are not parameters of a parameter file
SPECIAL = ("gain_set", "seed")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma")}
_RANGE_KEYS = {"start", "stop", "num", "scale"}
_RUN_KEYS = ("scenario", "duration", "preset", "parameters", "noise", "gain_set", "seed")
_TOP_KEYS = ("question", "run", "grid", "monte_carlo", "target")


class SpecError(LugretoolError):
    """A sweep file is invalid (bad input, exit 1); the message names the file and the key."""


@dataclass(frozen=True)
class Axis:
    """A grid axis: a parameter and its values."""

    name: str
    values: tuple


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


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file (see the module docstring)."""

    path: Path
    question: str
    scenario: str
    duration: float | None
    preset: str
    parameters: Path | None
    noise: bool
    gain_set: int
    seed: int
    grid: tuple[Axis, ...]
    samples: int
    sample_seed: int
    distributions: tuple[Distribution, ...]
    targets: tuple[Target, ...]

    @property
    def swept(self) -> tuple[str, ...]:
        """Every swept name, grid axes first, in file order (no repeats)."""
        names = [a.name for a in self.grid] + [d.name for d in self.distributions]
        return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class RunPoint:
    """One run of a sweep: its number and the value of every swept name."""

    index: int
    values: dict[str, Any]


def _normalize(name: str) -> str:
    return name[len("plant.") :] if name.startswith("plant.") else name


def _is_leaf(value: Any) -> bool:
    if not isinstance(value, dict):
        return True
    return "distribution" in value or bool(_RANGE_KEYS & set(value))


def _leaves(table: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """(dotted name, value) of a table whose keys may be dotted (nested tables) or quoted."""
    out = []
    for key, value in table.items():
        name = f"{prefix}{key}"
        if _is_leaf(value):
            out.append((_normalize(name), value))
        else:
            out.extend(_leaves(value, f"{name}."))
    return out


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SpecError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _grid_values(name: str, value: Any, where: str) -> tuple:
    if isinstance(value, list):
        if not value:
            raise SpecError(f"{where} needs at least one value")
        return tuple(value)
    if isinstance(value, dict):
        if "distribution" in value:
            raise SpecError(f"{where} is a distribution; distributions belong in [monte_carlo]")
        unknown = set(value) - _RANGE_KEYS
        if unknown:
            raise SpecError(f"{where}: unknown key {sorted(unknown)[0]!r}; a range has start, stop, num, scale")
        missing = [k for k in ("start", "stop", "num") if k not in value]
        if missing:
            raise SpecError(f"{where}: a range needs {missing[0]!r} (start, stop, num)")
        start, stop = _number(value["start"], f"{where} start"), _number(value["stop"], f"{where} stop")
        num = value["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SpecError(f"{where} num {num!r} must be an integer >= 1")
        scale = value.get("scale", "linear")
        if scale == "linear":
            points = np.linspace(start, stop, num)
        elif scale == "log":
            if start <= 0 or stop <= 0:
                raise SpecError(f"{where}: a log range needs start and stop > 0")
            points = np.geomspace(start, stop, num)
        else:
            raise SpecError(f"{where} scale {scale!r} must be linear or log")
        return tuple(float(p) for p in points)
    return (value,)


def _distribution(name: str, value: Any, where: str) -> Distribution:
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
    a, b = (_number(value[key], f"{where} {key}") for key in names)
    if kind == "uniform" and not a < b:
        raise SpecError(f"{where}: uniform needs low < high, got {a:g} and {b:g}")
    if kind in ("normal", "lognormal") and not b > 0:
        raise SpecError(f"{where}: {kind} needs {names[1]} > 0, got {b:g}")
    if kind == "lognormal" and not a > 0:
        raise SpecError(f"{where}: lognormal needs median > 0, got {a:g}")
    if name in SPECIAL:
        raise SpecError(f"{where}: {name} takes values in [grid], not a distribution")
    return Distribution(name, kind, (a, b))


def _target(entry: Any, where: str) -> Target:
    if not isinstance(entry, dict):
        raise SpecError(f"{where} must be a table with name, metric, min and/or max")
    unknown = set(entry) - {"name", "metric", "min", "max"}
    if unknown:
        raise SpecError(f"{where}: unknown key {sorted(unknown)[0]!r}; expected name, metric, min, max")
    for key in ("name", "metric"):
        if not isinstance(entry.get(key), str) or not entry[key]:
            raise SpecError(f"{where} needs a {key} (a string)")
    low = _number(entry["min"], f"{where} min") if "min" in entry else None
    high = _number(entry["max"], f"{where} max") if "max" in entry else None
    if low is None and high is None:
        raise SpecError(f"{where} needs min, max or both")
    if low is not None and high is not None and low > high:
        raise SpecError(f"{where}: min {low:g} is above max {high:g}")
    return Target(entry["name"], entry["metric"], low, high)


def _int(value: Any, where: str, low: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise SpecError(f"{where} must be an integer >= {low}, got {value!r}")
    return value


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep file; every run's parameter set is built once to validate it.

    Raises
    ------
    SpecError
        If the file cannot be read or is invalid; the message names the file and the key.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise SpecError(f"cannot read sweep file {path}: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise SpecError(f"{path} is not a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path} is not valid TOML: {err}") from None
    for key in data:
        if key not in _TOP_KEYS:
            raise SpecError(f"{path}: unknown key {key!r}; expected any of {', '.join(_TOP_KEYS)}")
    question = data.get("question", "")
    if not isinstance(question, str):
        raise SpecError(f"{path} question must be a string")
    run = data.get("run", {})
    if not isinstance(run, dict):
        raise SpecError(f"{path} [run] must be a table")
    for key in run:
        if key not in _RUN_KEYS:
            raise SpecError(f"{path} [run]: unknown key {key!r}; expected any of {', '.join(_RUN_KEYS)}")
    scenario = run.get("scenario", "tracking")
    if scenario not in SCENARIOS:
        raise SpecError(f"{path} [run] scenario {scenario!r} must be one of {', '.join(SCENARIOS)}")
    duration = run.get("duration")
    if duration is not None:
        duration = _number(duration, f"{path} [run] duration")
        if duration <= 0:
            raise SpecError(f"{path} [run] duration {duration:g} s must be > 0")
    preset_name = run.get("preset", "sobczyk2016")
    if not isinstance(preset_name, str):
        raise SpecError(f"{path} [run] preset must be a string")
    parameters = run.get("parameters")
    if parameters is not None:
        if not isinstance(parameters, str):
            raise SpecError(f"{path} [run] parameters must be a file name (string)")
        parameters = (path.parent / parameters).resolve()
    noise = run.get("noise", True)
    if not isinstance(noise, bool):
        raise SpecError(f"{path} [run] noise must be true or false")
    gain_set = _int(run.get("gain_set", 1), f"{path} [run] gain_set", 1)
    seed = _int(run.get("seed", 0), f"{path} [run] seed")

    grid_table = data.get("grid", {})
    if not isinstance(grid_table, dict):
        raise SpecError(f"{path} [grid] must be a table")
    grid = tuple(Axis(n, _grid_values(n, v, f"{path} [grid] {n}")) for n, v in _leaves(grid_table))
    mc = data.get("monte_carlo", {})
    if not isinstance(mc, dict):
        raise SpecError(f"{path} [monte_carlo] must be a table")
    mc = dict(mc)
    samples = _int(mc.pop("samples", 0), f"{path} [monte_carlo] samples")
    sample_seed = _int(mc.pop("seed", 0), f"{path} [monte_carlo] seed")
    distributions = tuple(_distribution(n, v, f"{path} [monte_carlo] {n}") for n, v in _leaves(mc))
    if distributions and samples < 1:
        raise SpecError(f"{path} [monte_carlo] needs samples >= 1 for its distributions")
    if samples and not distributions:
        raise SpecError(f"{path} [monte_carlo] has samples but no distribution")
    names = [a.name for a in grid] + [d.name for d in distributions]
    repeated = [n for n in names if names.count(n) > 1]
    if repeated:
        raise SpecError(f"{path}: {repeated[0]} is swept twice (in [grid] and [monte_carlo])")
    targets_data = data.get("target", [])
    if not isinstance(targets_data, list):
        raise SpecError(f"{path} target must be an array of tables, [[target]]")
    targets = tuple(_target(t, f"{path} [[target]] {i + 1}") for i, t in enumerate(targets_data))
    spec = SweepSpec(
        path=path,
        question=question,
        scenario=scenario,
        duration=duration,
        preset=preset_name,
        parameters=parameters,
        noise=noise,
        gain_set=gain_set,
        seed=seed,
        grid=grid,
        samples=samples,
        sample_seed=sample_seed,
        distributions=distributions,
        targets=targets,
    )
    base = base_setup(spec)
    for point in run_points(spec):  # every run's parameters are checked before any runs
        setup_for(spec, base, point)
    return spec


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


def run_points(spec: SweepSpec) -> list[RunPoint]:
    """Every run: the grid's points (last axis fastest) times the Monte Carlo samples.

    The samples are drawn once from ``numpy.random.default_rng(monte_carlo.seed)``, one
    parameter after another in file order, and repeated at every grid point.
    """
    rng = np.random.default_rng(spec.sample_seed)
    draws = {d.name: d.draw(rng, spec.samples) for d in spec.distributions}
    combos = list(itertools.product(*(a.values for a in spec.grid)))
    points: list[RunPoint] = []
    for combo in combos:
        grid_values = {a.name: v for a, v in zip(spec.grid, combo, strict=True)}
        for sample in range(max(spec.samples, 1)):
            values = dict(grid_values)
            for name, column in draws.items():
                values[name] = float(column[sample])
            points.append(RunPoint(len(points), values))
    return points


def _assign(tree: dict, name: str, value: Any, where: str) -> None:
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
            node[key] = list(value) if isinstance(value, tuple) else value
        else:
            node = node[key]


def setup_for(spec: SweepSpec, base: Setup, point: RunPoint) -> Setup:
    """``base`` with the run's gain set, then each swept parameter, applied and validated."""
    gain_set = point.values.get("gain_set", spec.gain_set)
    where = f"{spec.path} run {point.index}"
    if isinstance(gain_set, bool) or not isinstance(gain_set, int) or not 1 <= gain_set <= len(GAIN_SETS):
        raise SpecError(f"{where}: gain_set {gain_set!r} must be one of 1..{len(GAIN_SETS)} (Table 1)")
    seed = point.values.get("seed", spec.seed)
    _int(seed, f"{where}: seed")
    setup = with_gain_set(base, gain_set)
    parameters = {n: v for n, v in point.values.items() if n not in SPECIAL}
    if not parameters:
        return setup
    tree = setup_to_dict(setup)
    for name, value in parameters.items():
        _assign(tree, name, value, where)
    try:
        return setup_from_dict(tree, setup, where)
    except ParameterError as err:
        raise SpecError(str(err)) from None
