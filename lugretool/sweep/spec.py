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
alone or both. A sweep varies at least one name (one simulation is what ``simulate`` is for), and
its runs are counted before anything is allocated: more than ``max_runs`` of :func:`load_spec`
(:data:`MAX_RUNS` unless raised) is an error. Seeds are integers in 0..2**63 - 1 (a column of
the table). The whole file is checked before the first run: every run's parameter set
(:mod:`lugretool.sweep.runs`, per parameter group), the distributions' ranges and the targets'
columns, so that no error of the file comes after the work is done.
"""

from __future__ import annotations

import collections
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import LugretoolError, ParameterError
from lugretool.params import Setup, setup_from_dict, setup_to_dict
from lugretool.presets import GAIN_SETS, with_gain_set
from lugretool.sim.scenarios import SCENARIOS
from lugretool.sweep.entries import (
    DISTRIBUTIONS,
    MAX_SEED,
    SPECIAL,
    TEXT_COLUMNS,
    Distribution,
    RunLimitError,
    SpecError,
    Target,
    distribution,
    grid_entry,
    grid_values,
    integer,
    leaves,
    number,
    parameter_file,
    target,
)

__all__ = [
    "DISTRIBUTIONS",
    "MAX_RUNS",
    "MAX_SEED",
    "SPECIAL",
    "TEXT_COLUMNS",
    "Axis",
    "Distribution",
    "RunLimitError",
    "RunPoint",
    "SpecError",
    "SweepSpec",
    "Target",
    "base_setup",
    "draws",
    "load_spec",
    "locate",
    "run_points",
    "setup_for",
]

_RUN_KEYS = ("scenario", "duration", "preset", "parameters", "noise", "gain_set", "seed")
_TOP_KEYS = ("question", "run", "grid", "monte_carlo", "target")
#: most runs a sweep file may ask for unless ``load_spec(max_runs=...)`` raises the limit
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Axis:
    """A grid axis: a parameter and its values."""

    name: str
    values: tuple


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

    @property
    def runs(self) -> int:
        """The number of runs: the grid's points times the Monte Carlo samples (counted, not listed)."""
        return math.prod(len(a.values) for a in self.grid) * max(self.samples, 1)


@dataclass(frozen=True)
class RunPoint:
    """One run of a sweep: its number and the value of every swept name."""

    index: int
    values: dict[str, Any]


def load_spec(path: str | Path, max_runs: int = MAX_RUNS) -> SweepSpec:
    """Read and check a sweep file, every run's parameter set included (module docstring).

    ``max_runs`` is the most runs the file may ask for; the count is the grid's points times the
    samples, computed before any value is made or drawn.

    Raises
    ------
    SpecError
        If the file cannot be read or is invalid; the message names the file and the key.
    RunLimitError
        If the file asks for more than ``max_runs`` runs.
    """
    from lugretool._io import read_toml

    path = Path(path)
    data = read_toml(path, error=SpecError, what="sweep file")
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
    if not isinstance(scenario, str) or scenario not in SCENARIOS:
        raise SpecError(f"{path} [run] scenario {scenario!r} must be one of {', '.join(SCENARIOS)}")
    duration = run.get("duration")
    if duration is not None:
        duration = number(duration, f"{path} [run] duration")
        if duration <= 0:
            raise SpecError(f"{path} [run] duration {duration:g} s must be > 0")
    preset_name = run.get("preset", "sobczyk2016")
    if not isinstance(preset_name, str):
        raise SpecError(f"{path} [run] preset must be a string")
    parameters = run.get("parameters")
    if parameters is not None:
        parameters = parameter_file(path, parameters)
    noise = run.get("noise", True)
    if not isinstance(noise, bool):
        raise SpecError(f"{path} [run] noise must be true or false")
    gain_set = integer(run.get("gain_set", 1), f"{path} [run] gain_set", 1, len(GAIN_SETS))
    seed = integer(run.get("seed", 0), f"{path} [run] seed", 0, MAX_SEED)

    grid_table = data.get("grid", {})
    if not isinstance(grid_table, dict):
        raise SpecError(f"{path} [grid] must be a table")
    entries = [(n, *grid_entry(v, f"{path} [grid] {n}")) for n, v in leaves(grid_table, f"{path} [grid]")]
    mc = data.get("monte_carlo", {})
    if not isinstance(mc, dict):
        raise SpecError(f"{path} [monte_carlo] must be a table")
    mc = dict(mc)
    samples = integer(mc.pop("samples", 0), f"{path} [monte_carlo] samples")
    sample_seed = integer(mc.pop("seed", 0), f"{path} [monte_carlo] seed", 0, MAX_SEED)
    sampled = leaves(mc, f"{path} [monte_carlo]")
    distributions = tuple(distribution(n, v, f"{path} [monte_carlo] {n}") for n, v in sampled)
    if distributions and samples < 1:
        raise SpecError(f"{path} [monte_carlo] needs samples >= 1 for its distributions")
    if samples and not distributions:
        raise SpecError(f"{path} [monte_carlo] has samples but no distribution")
    targets_data = data.get("target", [])
    if not isinstance(targets_data, list):
        raise SpecError(f"{path} target must be an array of tables, [[target]]")
    targets = tuple(target(t, f"{path} [[target]] {i + 1}") for i, t in enumerate(targets_data))
    if not entries and not distributions:
        raise SpecError(
            f"{path} sweeps nothing: a sweep needs a [grid] of values (a parameter, gain_set or seed) "
            "and/or a [monte_carlo] of distributions"
        )
    points = math.prod(count for _, count, _ in entries)
    runs = points * max(samples, 1)
    if runs > max_runs:
        counted = f"{points} grid point{'s' if points != 1 else ''} x {max(samples, 1)} sample"
        counted += "s" if samples > 1 else ""
        raise RunLimitError(
            f"{path} asks for {runs} runs ({counted}), more than the limit of {max_runs}",
            runs,
            max_runs,
        )
    grid = tuple(Axis(n, grid_values(entry)) for n, _, entry in entries)
    names = [a.name for a in grid] + [d.name for d in distributions]
    if len(set(names)) < len(names):
        counts = collections.Counter(names)
        twice = next(n for n in names if counts[n] > 1)
        raise SpecError(f"{path}: {twice} is swept twice (in [grid] and [monte_carlo], or also as plant.{twice})")
    axes = {a.name: a for a in grid}
    for i, t in enumerate(targets):
        if t.metric in axes and not all(isinstance(v, int | float) for v in axes[t.metric].values):
            raise SpecError(
                f"{path} [[target]] {i + 1}: metric {t.metric!r} is swept over text or lists; a target needs numbers"
            )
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
    from lugretool.sweep.runs import check_runs

    check_runs(spec)  # every run's parameters, per group, before any run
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


def draws(spec: SweepSpec) -> dict[str, np.ndarray]:
    """The Monte Carlo samples of each distribution: drawn from
    ``numpy.random.default_rng(monte_carlo.seed)``, one parameter after another in file order."""
    rng = np.random.default_rng(spec.sample_seed)
    return {d.name: d.draw(rng, spec.samples) for d in spec.distributions}


def run_points(spec: SweepSpec) -> list[RunPoint]:
    """Every run: the grid's points (last axis fastest) times the Monte Carlo samples.

    The samples (:func:`draws`) are drawn once and repeated at every grid point.
    """
    columns = {name: column.tolist() for name, column in draws(spec).items()}
    points: list[RunPoint] = []
    for combo in itertools.product(*(a.values for a in spec.grid)):
        grid_values = {a.name: v for a, v in zip(spec.grid, combo, strict=True)}
        for sample in range(max(spec.samples, 1)):
            values = dict(grid_values)
            for name, column in columns.items():
                values[name] = column[sample]
            points.append(RunPoint(len(points), values))
    return points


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


def setup_for(spec: SweepSpec, base: Setup, point: RunPoint) -> Setup:
    """``base`` with the run's gain set, then each swept parameter, applied and validated.

    Exact and slow (a few ms: through the parameter file's dict); :mod:`lugretool.sweep.runs`
    builds every run's setup of a sweep, equal to this one, per group instead."""
    gain_set = point.values.get("gain_set", spec.gain_set)
    where = f"{spec.path} run {point.index}"
    if isinstance(gain_set, bool) or not isinstance(gain_set, int) or not 1 <= gain_set <= len(GAIN_SETS):
        raise SpecError(f"{where}: gain_set {gain_set!r} must be one of 1..{len(GAIN_SETS)} (Table 1)")
    seed = point.values.get("seed", spec.seed)
    integer(seed, f"{where}: seed", 0, MAX_SEED)
    setup = with_gain_set(base, gain_set)
    parameters = {n: v for n, v in point.values.items() if n not in SPECIAL}
    if not parameters:
        return setup
    tree = setup_to_dict(setup)
    for name, value in parameters.items():
        node, key = locate(tree, name, where)
        node[key] = list(value) if isinstance(value, tuple) else value
    try:
        return setup_from_dict(tree, setup, where)
    except ParameterError as err:
        raise SpecError(str(err)) from None
