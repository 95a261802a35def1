"""Parameter files: dict and TOML conversion of the records, and the built-in presets by name.

Everything is SI inside (pressures absolute). A parameter file holds any of the top-level
groups ``cylinder``, ``air``, ``valve``, ``friction``, ``sensors`` (the plant, i.e. the bench),
``controller`` and ``simulation``; a group that is present must be complete (except the keys
with a default, the bench realism terms, which are off when absent), and an unknown key is an
error naming the key and the file. Files are written with the unit and the source of each
value as a comment, and read back exactly (floats are written with ``repr``).

The records themselves live in :mod:`lugretool.params.records`; :mod:`lugretool.params`
exports both.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any

from lugretool.errors import ParameterError
from lugretool.params import presets
from lugretool.params.records import (
    ALL_GROUPS,
    PLANT_GROUPS,
    Air,
    Controller,
    Cylinder,
    Friction,
    Sensors,
    Setup,
    Simulation,
    Valve,
)

__all__ = [
    "load_setup",
    "preset",
    "preset_names",
    "preset_sources",
    "record_from_dict",
    "record_to_dict",
    "save_setup",
    "setup_from_dict",
    "setup_to_dict",
    "setup_to_toml",
]

# ---------------------------------------------------------------------------------------------
# dict conversion (generic over the records above)


def record_to_dict(record: Any) -> dict[str, Any]:
    """Nested plain dict of a record (tuples become lists), the TOML layout."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = record_to_dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def record_from_dict(cls: Any, data: Any, where: str) -> Any:
    """Build record ``cls`` from a plain dict; ``where`` (e.g. ``file.toml [friction]``) names
    the place in error messages. Every field is required and unknown keys are errors."""
    if not isinstance(data, dict):
        raise ParameterError(f"{where} must be a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [key for key in data if key not in names]
    if unknown:
        raise ParameterError(f"unknown key {unknown[0]!r} in {where}; expected one of: {', '.join(names)}")
    optional = {f.name for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}
    missing = [name for name in names if name not in data and name not in optional]
    if missing:
        raise ParameterError(f"missing key {missing[0]!r} in {where}")
    kwargs = {}
    for name in names:
        if name not in data:  # an optional key (bench realism terms): its default, i.e. off
            continue
        value, kind = data[name], hints[name]
        place = f"{where} {name}"
        if dataclasses.is_dataclass(kind):
            kwargs[name] = record_from_dict(kind, value, f"{where}.{name}")
        elif kind is float:
            if value in ("inf", "-inf"):  # JSON (MCAP metadata) has no infinity
                value = float(value)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(f"{place} must be a number, got {value!r}")
            kwargs[name] = float(value)
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f"{place} must be an integer, got {value!r}")
            kwargs[name] = value
        elif kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(f"{place} must be true or false, got {value!r}")
            kwargs[name] = value
        elif kind is str:
            if not isinstance(value, str):
                raise ParameterError(f"{place} must be a string, got {value!r}")
            kwargs[name] = value
        elif kind is tuple or typing.get_origin(kind) is tuple:
            if not isinstance(value, list):
                raise ParameterError(f"{place} must be a list of numbers, got {value!r}")
            kwargs[name] = tuple(value)
        else:  # pragma: no cover - a record field of a type this function does not know
            raise TypeError(f"unsupported field type {kind!r}")
    try:
        return cls(**kwargs)
    except ParameterError as err:
        raise ParameterError(f"{where}: {err}") from None


_GROUP_CLASSES = {
    "cylinder": Cylinder,
    "air": Air,
    "valve": Valve,
    "friction": Friction,
    "sensors": Sensors,
    "controller": Controller,
    "simulation": Simulation,
}


def setup_to_dict(setup: Setup, groups: tuple[str, ...] = ALL_GROUPS) -> dict[str, Any]:
    """The TOML layout of ``setup``, restricted to ``groups``."""
    out = {}
    for group in groups:
        record = getattr(setup.plant, group) if group in PLANT_GROUPS else getattr(setup, group)
        out[group] = record_to_dict(record)
    return out


def setup_from_dict(data: dict[str, Any], base: Setup, where: str) -> Setup:
    """Replace the groups of ``base`` that ``data`` holds; each group must be complete."""
    unknown = [key for key in data if key not in ALL_GROUPS]
    if unknown:
        raise ParameterError(f"unknown group [{unknown[0]}] in {where}; expected any of: {', '.join(ALL_GROUPS)}")
    plant_changes = {}
    changes = {}
    for group, value in data.items():
        record = record_from_dict(_GROUP_CLASSES[group], value, f"{where} [{group}]")
        if group in PLANT_GROUPS:
            plant_changes[group] = record
        else:
            changes[group] = record
    plant = dataclasses.replace(base.plant, **plant_changes)
    return dataclasses.replace(base, plant=plant, **changes)


#: the ``run`` table a simulated log carries (:func:`lugretool.sim.protocol.log_parameters`):
#: the type of each value it may hold
RUN_TYPES: dict[str, tuple[type, ...]] = {
    "scenario": (str,),
    "description": (str,),
    "seed": (int,),
    "noise": (bool,),
    "kind": (int,),
    "pi_gains": (list, tuple),
    "gain_set": (int,),
}


def checked_log_parameters(log: Any, base: Setup | None = None) -> dict[str, Any]:
    """The parameters ``log`` carries, checked like a parameter file before any of them is used:
    every group it holds must be complete and in range (over ``base``, default the preset),
    whether or not the caller takes that group, and its ``run`` table must hold values of
    :data:`RUN_TYPES`.

    Raises
    ------
    LogError
        Naming the log, the group and the key (a stored ``moving_mass`` of -3 or NaN).
    """
    from lugretool.errors import LogError

    data = dict(log.parameters or {})
    where = f"the parameters stored in {log.source}"
    groups = {k: v for k, v in data.items() if k != "run"}
    if groups:
        try:
            setup_from_dict(groups, base if base is not None else preset("sobczyk2016"), where)
        except ParameterError as err:
            raise LogError(str(err)) from None
    run = data.get("run", {})
    if not isinstance(run, dict):
        raise LogError(f"{where}: [run] must be a table, got {type(run).__name__}")
    for key, kinds in RUN_TYPES.items():
        value = run.get(key)
        if value is None:
            continue
        wrong = not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds)
        if key == "pi_gains" and not wrong:
            wrong = len(value) != 2 or not all(
                isinstance(g, int | float) and not isinstance(g, bool) and math.isfinite(g) for g in value
            )
        expected = "two finite numbers" if key == "pi_gains" else " or ".join(k.__name__ for k in kinds)
        if key in ("seed", "kind", "gain_set") and not wrong and not 0 <= value < 2**63:
            wrong, expected = True, "an integer >= 0 (below 2^63)"
        if wrong:
            raise LogError(f"{where}: run.{key} {value!r:.60} must be {expected}")
    return data


# ---------------------------------------------------------------------------------------------
# TOML


def load_setup(path: str | Path, base: Setup | None = None) -> Setup:
    """Read the parameter file ``path`` (TOML); groups it does not hold are taken from ``base``
    (default: the preset ``sobczyk2016``).

    Raises
    ------
    ParameterError
        If the file cannot be read, is not TOML, has an unknown group or key, misses a key of a
        group it holds, or holds an invalid value. The message names the file and the key.
    """
    from lugretool._io import read_toml

    path = Path(path)
    data = read_toml(path, error=ParameterError, what="parameter file")
    if not data:
        raise ParameterError(f"{path} holds no parameters; expected any of: {', '.join(ALL_GROUPS)}")
    return setup_from_dict(data, base if base is not None else preset("sobczyk2016"), str(path))


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            raise ParameterError("cannot write NaN to a parameter file")
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def _emit(lines: list[str], table: str, record: Any, sources: dict[str, str]) -> None:
    lines.append(f"[{table}]")
    nested = []
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        if dataclasses.is_dataclass(value):
            nested.append((f.name, value))
            continue
        unit = f.metadata.get("unit", "")
        source = sources.get(f"{table}.{f.name}", "")
        comment = f"[{unit}] " if unit else ""
        comment += f.metadata.get("doc", "")
        if source:
            comment += f" ({source})"
        lines.append(f"{f.name} = {_toml_value(value)}  # {comment}")
    lines.append("")
    for name, value in nested:
        _emit(lines, f"{table}.{name}", value, sources)


def setup_to_toml(
    setup: Setup, groups: tuple[str, ...] = ALL_GROUPS, sources: dict[str, str] | None = None, header: str = ""
) -> str:
    """TOML text of ``setup`` with unit, meaning and source of each value as comments."""
    lines: list[str] = []
    if header:
        lines.extend(f"# {line}" if line else "#" for line in header.splitlines())
        lines.append("")
    for group in groups:
        record = getattr(setup.plant, group) if group in PLANT_GROUPS else getattr(setup, group)
        _emit(lines, group, record, sources or {})
    return "\n".join(lines)


def save_setup(
    setup: Setup,
    path: str | Path,
    groups: tuple[str, ...] = ALL_GROUPS,
    sources: dict[str, str] | None = None,
    header: str = "",
) -> Path:
    """Write ``setup`` to the parameter file ``path`` atomically (temporary file, then rename).

    ``groups`` are the groups written (default all), ``sources`` the comment of each value by
    its dotted key (default: the preset's paper/assumed sources) and ``header`` the comment at
    the top of the file. Returns ``path``.
    """
    from lugretool._io import atomic_write_text

    return atomic_write_text(Path(path), setup_to_toml(setup, groups, sources, header))


# ---------------------------------------------------------------------------------------------
# presets


def preset_names() -> tuple[str, ...]:
    return presets.NAMES


def preset(name: str) -> Setup:
    """The parameter set ``name`` (see :func:`preset_names`)."""
    return presets.get(name)


def preset_sources(name: str) -> dict[str, str]:
    """Source of each value of preset ``name``: ``paper``, ``assumed`` or a citation."""
    return presets.sources(name)
