"""The operations a manifest entry can run (identify, replay, simulate, validate): the quantities
each gives, with the entry's options checked by name and type, and which controller and schedule
it ran (the lines of :mod:`lugretool.params.describe`; none for identification)."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from lugretool.check.manifest import Entry, ManifestError, _excerpt
from lugretool.errors import UsageError


def _option(options: dict, key: str, kinds: Any, default: Any = None, where: str = "") -> Any:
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


def _check_options(options: dict, allowed: set[str], where: str) -> None:
    extra = [k for k in options if k not in allowed]
    if extra:
        raise ManifestError(f"{where}: unknown option {extra[0]!r}; expected any of {', '.join(sorted(allowed))}")


#: what an operation gives: its quantities, and one line per controller and schedule it ran
Run = tuple[dict[str, Any], list[str]]


def _identify_friction(entry: Entry, scratch: Path, where: str, base: Path) -> Run:
    from lugretool.identify.friction import identify_friction
    from lugretool.identify.options import friction_options

    allowed = {"method", "asymmetric", "offset", "loss", "map", "mapping", "mass", "area", "drive"}
    _check_options(entry.options, allowed, where)
    kinds = {"method": "string", "asymmetric": "bool", "offset": "bool", "loss": "string", "mass": "number"}
    _checked_types(entry.options, {**kinds, "area": "number", "drive": "string"}, where)
    o = entry.options
    kwargs = {k: o[k] for k in ("method", "mass", "area", "drive") if k in o}
    own = {k: o[k] for k in ("asymmetric", "offset", "loss") if k in o}
    kwargs["options"] = friction_options(str(o.get("method", "plateau")), **own)
    mapping = _mapping(entry, where, base)
    result = identify_friction([str(p) for p in entry.logs], mapping, out=scratch / "plant.toml", **kwargs)
    quantities: dict[str, Any] = {}
    if result.fit is not None:
        for e in result.fit.estimates:
            key = f"{e.name}_{e.branch}" if e.branch else e.name
            quantities[key] = float(e.value)
        quantities["r_squared"] = float(result.fit.r_squared)
        if hasattr(result.fit, "relative_error"):  # idim: the benchmark's figure
            quantities["relative_error"] = float(result.fit.relative_error)
    if result.axis is not None:
        quantities["moving_mass"] = float(result.axis.mechanics.moving_mass)
    for level in result.levels:
        stem = Path(level.source).stem
        quantities[f"{stem}.positive"] = float(level.positive)
        quantities[f"{stem}.negative"] = float(level.negative)
    if len(result.levels) > 1:
        ordered = sorted(result.levels, key=lambda lv: lv.pressure)
        quantities["friction_rises_with_pressure"] = bool(
            all(b.coulomb > a.coulomb for a, b in zip(ordered[:-1], ordered[1:], strict=True))
        )
    return quantities, []


def _identify_valve(entry: Entry, scratch: Path, where: str, base: Path) -> Run:
    from lugretool.identify.valve import identify_valve

    _check_options(entry.options, {"map", "mapping"}, where)
    result = identify_valve([str(p) for p in entry.logs], _mapping(entry, where, base), out=scratch / "plant.toml")
    quantities: dict[str, Any] = {}
    for name, p in result.fit.processes.items():
        quantities[f"{name}.max_flow"] = float(p.process.max_flow)
        quantities[f"{name}.rms_relative"] = float(p.rms_relative)
        quantities[f"{name}.one_root"] = bool(p.one_root)
    return quantities, []


def _replay(entry: Entry, scratch: Path, where: str, base: Path) -> Run:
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
        preset("sobczyk2016"),
        laws=[law] if law else None,
        mapping=_mapping(entry, where, base),
        window=float(o.get("window", 15.0)),
        **extras,
    )
    quantities: dict[str, Any] = {}
    lines: list[str] = []
    single = len(outcome.results) == 1
    for label, per_law in outcome.results.items():
        for result in per_law.values():
            prefix = "" if single else f"{Path(label).stem}."
            lines += _per_log(label, single, (n for n in result.inputs.notes if n.startswith("controller: ")))
            for name, d in result.drift.items():
                quantities[f"{prefix}{name}_final"] = d["final"]
                quantities[f"{prefix}{name}_monotonic"] = d["monotonic_drift"]
            # rms(friction_hat - measured) over the adaptive phase only: before it, friction_hat
            # is the transient of the uncompensated start and says nothing about the adaptation
            if result.friction_rms_gap_adaptive is not None:
                quantities[f"{prefix}friction_rms_gap_adaptive"] = result.friction_rms_gap_adaptive
    return quantities, list(dict.fromkeys(lines))


def _simulate(entry: Entry, scratch: Path, where: str, base: Path) -> Run:
    from lugretool.params.describe import describe_gain_sets
    from lugretool.params.presets import parse_gain_sets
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
    setup = load_run_setup("sobczyk2016", files["plant"], files["controller"])
    line = describe_gain_sets(setup, "sobczyk2016", files["plant"], files["controller"], gain_sets)
    summary = simulate_bench(
        setup,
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
        if finding["holds"] is not None:  # None: the run is too short to judge the finding
            quantities[key] = finding["holds"]
    return quantities, [line]


def _validate(entry: Entry, scratch: Path, where: str, base: Path) -> Run:
    """Scores ``<level>.<channel>.<score>`` (``<log stem>.`` first with several logs)."""
    from lugretool.params import load_setup, preset
    from lugretool.params.axis import (
        is_force_plant_file,
        is_position_controller_file,
        load_force_plant,
        load_position_controller,
    )
    from lugretool.validate import DEFAULT_CUTOFF, DEFAULT_INIT_WINDOW
    from lugretool.validate.runs import validate_logs

    allowed = {"plant", "controller", "init_window", "levels", "friction", "cutoff", "noise", "map", "mapping"}
    _check_options(entry.options, allowed, where)
    strings = {key: "string" for key in ("plant", "controller", "levels", "friction", "noise")}
    _checked_types(entry.options, {**strings, "init_window": "number", "cutoff": "number"}, where)
    o = entry.options
    files = {key: base / o[key] for key in ("plant", "controller") if key in o}
    levels = o.get("levels")
    chosen = tuple(part.strip() for part in levels.split(",") if part.strip()) if levels is not None else None
    default = preset("sobczyk2016")
    plant: Any = default
    if "plant" in files:
        plant = (
            load_force_plant(files["plant"])
            if is_force_plant_file(files["plant"])
            else load_setup(files["plant"], base=default)
        )
    controller: Any = None
    if "controller" in files and is_position_controller_file(files["controller"]):
        controller = load_position_controller(files["controller"])
    elif "controller" in files:
        controller = load_setup(files["controller"], base=default).controller
    outcome = validate_logs(
        list(entry.logs),
        plant,
        plant_label=str(files.get("plant", "preset sobczyk2016")),
        controller=controller,
        controller_label=str(files.get("controller", "")),
        mapping=_mapping(entry, where, base),
        levels=chosen,
        init_window=float(o.get("init_window", DEFAULT_INIT_WINDOW)),
        cutoff=float(o.get("cutoff", DEFAULT_CUTOFF)),
        friction=str(o.get("friction", "lugre")),
        noise=str(o.get("noise", "log")),
    )
    quantities: dict[str, Any] = {}
    lines: list[str] = []
    single = len(outcome.results) == 1
    for label, result in outcome.results.items():
        prefix = "" if single else f"{Path(label).stem}."
        lines += _per_log(label, single, (s for s in outcome.log_sources[label] if s.startswith("controller: ")))
        for row in result.rows():
            for key in ("rmse", "nrmse", "fit_percent", "relative_error"):
                if math.isfinite(row[key]):  # the tracking error has an RMSE only
                    quantities[f"{prefix}{row['level']}.{row['channel']}.{key}"] = float(row[key])
    return quantities, list(dict.fromkeys(lines))


def _per_log(label: str, single: bool, lines: Any) -> list[str]:
    """``lines`` of one log, named by the log when the entry has several."""
    return [line if single else f"{Path(label).name}: {line}" for line in lines]


def _mapping(entry: Entry, where: str, base: Path) -> Any:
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
