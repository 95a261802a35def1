"""Every run's parameter set of a sweep, built and checked per parameter group.

A run's setup is the base setup with the run's gain set and swept values over it
(:func:`lugretool.sweep.spec.setup_for`). A setup is valid when each of its records is: each
record checks only its own fields (:mod:`lugretool.records`; ``Plant`` and ``Setup`` check
nothing of their own). So instead of building each run's whole setup through the parameter
file's dict (several ms a run), :class:`Runs` builds each group's record (``sensors``,
``controller``, ...) once per combination of the values swept in that group, with
``dataclasses.replace`` (tens of microseconds), and puts a run's setup together from its groups'
records. A grid of 1000 cutoff frequencies times 1000 seeds is 1000 ``sensors`` records, not a
million setups; only values swept together in one group multiply. The values' types are checked
once per value, as a parameter file's are (:func:`lugretool.params.record_from_dict`).

Runs are numbered as :func:`~lugretool.sweep.spec.run_points` lists them: the grid's points with
the last axis fastest, times the Monte Carlo samples (innermost). An error names the first run
with the offending combination.
"""

from __future__ import annotations

import dataclasses
import itertools
import typing
from collections.abc import Iterator
from typing import Any

import numpy as np

from lugretool.errors import ParameterError
from lugretool.params import PLANT_GROUPS, Plant, Setup, setup_to_dict
from lugretool.presets import GAIN_SETS
from lugretool.sweep.entries import MAX_SEED, SPECIAL, SpecError, integer
from lugretool.sweep.spec import SweepSpec, base_setup, draws, locate

SETS = len(GAIN_SETS)


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    """The field types of record class ``cls`` (``typing.get_type_hints`` takes about 0.1 ms)."""
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _group(name: str) -> str:
    """The record a swept name belongs to: its first key (the gain set sets controller gains)."""
    return "controller" if name == "gain_set" else name.split(".")[0]


def _record(setup: Setup, group: str):
    return getattr(setup.plant, group) if group in PLANT_GROUPS else getattr(setup, group)


def _kind(setup: Setup, name: str) -> Any:
    """The type of parameter ``name``'s field (its name checked by :func:`locate` already)."""
    group, *keys = name.split(".")
    record = _record(setup, group)
    for key in keys[:-1]:
        record = getattr(record, key)
    return _hints(type(record))[keys[-1]]


def convert(kind: Any, value: Any, where: str) -> Any:
    """``value`` as a field of type ``kind`` takes it, checked as a parameter file's value is."""
    if kind is float:
        if value in ("inf", "-inf"):
            return float(value)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SpecError(f"{where} must be a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(f"{where} must be an integer, got {value!r}")
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise SpecError(f"{where} must be true or false, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise SpecError(f"{where} must be a string, got {value!r}")
        return value
    if not isinstance(value, list):  # a tuple of numbers
        raise SpecError(f"{where} must be a list of numbers, got {value!r}")
    return tuple(value)


def setup_of(parts: tuple) -> Setup:
    """The setup of a run's records (cylinder, air, valve, friction, sensors, controller, simulation)."""
    return Setup(Plant(*parts[:5]), parts[5], parts[6])


def _fields(record) -> dict[str, Any]:
    """The fields of ``record`` by name (every field of a record is an init argument)."""
    return {f.name: getattr(record, f.name) for f in dataclasses.fields(record)}


def _built(cls: type, fields: dict[str, Any]):
    """``cls(**fields)`` of a frozen record, checked: what its generated ``__init__`` does (set
    each field, then call ``__post_init__``), without ``object.__setattr__`` per field, which
    took most of the time (a sensors record: 14 us through ``__init__``, 4 us so)."""
    record: Any = object.__new__(cls)
    record.__dict__.update(fields)
    check = getattr(record, "__post_init__", None)
    if check is not None:
        check()
    return record


def _replaced(record, changes: list[tuple[list[str], Any]], known: dict[int, dict[str, Any]]):
    """``record`` with each ``(keys, value)`` of ``changes`` set (nested records by their keys);
    later changes of a key win. Each record changed is built anew, so its checks run.
    ``known`` keeps each record's init arguments by ``id`` (``dataclasses.replace`` finds them
    anew at every call, a third of its time)."""
    direct: dict[str, Any] = {}
    nested: dict[str, list[tuple[list[str], Any]]] = {}
    for keys, value in changes:
        if len(keys) == 1:
            direct[keys[0]] = value
        else:
            nested.setdefault(keys[0], []).append((keys[1:], value))
    for key, inner in nested.items():
        direct[key] = _replaced(getattr(record, key), inner, known)
    fields = known.get(id(record))
    if fields is None:
        fields = known[id(record)] = _fields(record)
    return _built(type(record), {**fields, **direct})


class Runs:
    """Every run of ``spec``, checked: its setup, gain set, seed and swept values (module docstring).

    Raises
    ------
    SpecError
        Naming the file and the first run whose parameters are invalid, or the swept name that
        is not a parameter or whose value has the wrong type.
    """

    def __init__(self, spec: SweepSpec, base: Setup | None = None):
        self.spec = spec
        base = base_setup(spec) if base is None else base
        self.count = spec.runs
        self.samples = max(spec.samples, 1)
        self.lengths = [len(axis.values) for axis in spec.grid]
        self.strides = [self.samples * int(np.prod(self.lengths[k + 1 :], dtype=object)) for k in range(len(spec.grid))]
        self.draws = {name: column.tolist() for name, column in draws(spec).items()}
        tree = setup_to_dict(base)
        values: dict[int, list] = {}  # grid axis -> its values as the field takes them
        axes: dict[str, list[int]] = {}
        for k, axis in enumerate(spec.grid):
            where = f"{spec.path} [grid] {axis.name}"
            if axis.name == "seed":
                for i, seed in enumerate(axis.values):
                    integer(seed, f"{spec.path} run {i * self.strides[k]}: seed", 0, MAX_SEED)
                continue
            if axis.name == "gain_set":
                for gain_set in axis.values:
                    if isinstance(gain_set, bool) or not isinstance(gain_set, int) or not 1 <= gain_set <= SETS:
                        raise SpecError(f"{spec.path} [grid]: gain_set {gain_set!r} must be one of 1..{SETS} (Table 1)")
                values[k] = list(axis.values)
            else:
                locate(tree, axis.name, f"{spec.path} [grid]")
                kind = _kind(base, axis.name)
                values[k] = [convert(kind, v, where) for v in axis.values]
            axes.setdefault(_group(axis.name), []).append(k)
        sampled: dict[str, list[str]] = {}
        for d in spec.distributions:
            where = f"{spec.path} [monte_carlo] {d.name}"
            locate(tree, d.name, f"{spec.path} [monte_carlo]")
            convert(_kind(base, d.name), self.draws[d.name][0], where)
            sampled.setdefault(_group(d.name), []).append(d.name)
        gained = GAIN_SETS[spec.gain_set - 1]
        self.base = dataclasses.replace(
            base,
            controller=dataclasses.replace(base.controller, sliding_gain=gained[0], damping_gain=gained[1]),
        )
        self.groups = {
            group: (axes.get(group, []), sampled.get(group, [])) for group in dict.fromkeys([*axes, *sampled])
        }
        self.records = {group: list(self._build(group, values)) for group in self.groups}
        from lugretool.sweep.run import check_scenarios

        #: simulated time of a run [s]
        self.simulated = check_scenarios(spec, self.periods())

    @staticmethod
    def of(spec: SweepSpec) -> Runs:
        """The runs of ``spec``: those :func:`check_runs` kept (``load_spec`` checked them), or
        built now."""
        runs = getattr(spec, "_runs", None)
        return runs if isinstance(runs, Runs) and runs.spec is spec else Runs(spec)

    def _combinations(self, group: str) -> Iterator[tuple[tuple[int, ...], int]]:
        ks, names = self.groups[group]
        for combo in itertools.product(*(range(self.lengths[k]) for k in ks)):
            for sample in range(self.samples if names else 1):
                yield combo, sample

    def _build(self, group: str, values: dict[int, list]) -> Iterator[Any]:
        ks, names = self.groups[group]
        base = _record(self.base, group)
        known: dict[int, dict[str, Any]] = {}  # the base's records: they live as long as this loop
        keys = [self.spec.grid[k].name.split(".")[1:] for k in ks]  # within the group; [] for gain_set
        sampled = [(name.split(".")[1:], self.draws[name]) for name in names]
        for combo, sample in self._combinations(group):
            changes: list[tuple[list[str], Any]] = []
            for k, i, within in zip(ks, combo, keys, strict=True):
                if within:
                    changes.append((within, values[k][i]))
                else:  # the gain set: Table 1's lambda and KD, under any swept controller value
                    sliding, damping = GAIN_SETS[values[k][i] - 1]
                    changes[:0] = [(["sliding_gain"], sliding), (["damping_gain"], damping)]
            changes.extend((within, column[sample]) for within, column in sampled)
            try:
                yield _replaced(base, changes, known)
            except ParameterError as err:
                run = sum(i * self.strides[k] for k, i in zip(ks, combo, strict=True)) + sample
                raise SpecError(f"{self.spec.path} run {run} [{group}]: {err}") from None

    def _indices(self, k: int, runs: np.ndarray) -> np.ndarray:
        """The index into grid axis ``k``'s values of each run."""
        return (runs // self.strides[k]) % self.lengths[k]

    def _ids(self, group: str, runs: np.ndarray) -> list[int]:
        """The index into ``records[group]`` of each run."""
        ks, names = self.groups[group]
        ids = np.zeros(runs.size, dtype=np.int64)
        for k in ks:
            ids = ids * self.lengths[k] + self._indices(k, runs)
        if names:
            ids = ids * self.samples + runs % self.samples
        return ids.tolist()

    def periods(self) -> set[float]:
        """The control periods of the runs [s]."""
        return {c.control_period for c in self.records.get("controller", [self.base.controller])}

    def parts(self) -> list[tuple]:
        """Every run's records (cylinder, air, valve, friction, sensors, controller, simulation),
        in run order; :func:`setup_of` makes a setup of them."""
        runs = np.arange(self.count, dtype=np.int64)
        columns = []
        for group in (*PLANT_GROUPS, "controller", "simulation"):
            if group in self.records:
                records = self.records[group]
                columns.append([records[i] for i in self._ids(group, runs)])
            else:
                columns.append([_record(self.base, group)] * self.count)
        return list(zip(*columns, strict=True))

    def setups(self) -> list[Setup]:
        """Every run's setup, in run order (equal to :func:`~lugretool.sweep.spec.setup_for`'s)."""
        return [setup_of(parts) for parts in self.parts()]

    def column(self, name: str) -> list:
        """The value of swept name ``name`` in each run, as the file gives it (draws as floats)."""
        if name in self.draws:
            column = self.draws[name]
            return column * (self.count // self.samples)
        k = next(k for k, axis in enumerate(self.spec.grid) if axis.name == name)
        axis_values = self.spec.grid[k].values
        return [axis_values[i] for i in self._indices(k, np.arange(self.count, dtype=np.int64)).tolist()]

    def settings(self) -> list[dict[str, Any]]:
        """The settings columns of each run's row: run, gain set, seed and the swept parameters."""
        spec = self.spec
        names = ["gain_set", "seed", *(n for n in spec.swept if n not in SPECIAL)]
        columns = []
        for name in names:
            values: Any
            if name in spec.swept:
                values = self.column(name)
                if name not in SPECIAL:
                    values = [str(list(v)) if isinstance(v, list | tuple) else v for v in values]
            else:
                values = itertools.repeat(spec.gain_set if name == "gain_set" else spec.seed, self.count)
            columns.append(values)
        return [dict(zip(["run", *names], row, strict=True)) for row in zip(range(self.count), *columns, strict=False)]

    def gain_sets_and_seeds(self) -> tuple[list[int], list[int]]:
        """Each run's gain set and seed."""
        spec = self.spec
        gain_sets = self.column("gain_set") if "gain_set" in spec.swept else [spec.gain_set] * self.count
        seeds = self.column("seed") if "seed" in spec.swept else [spec.seed] * self.count
        return gain_sets, seeds


def check_runs(spec: SweepSpec) -> Runs:
    """Check every run's parameters of ``spec`` and keep them with it, for :meth:`Runs.of`;
    raises :class:`SpecError`."""
    runs = Runs(spec)
    object.__setattr__(spec, "_runs", runs)  # a cache beside the frozen fields, not one of them
    return runs
