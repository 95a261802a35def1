"""Plant files of an identification: the base setup, the header and the sources of its values.

Shared by ``identify friction``, ``valve``, ``dynamic`` and ``greybox``: each starts from one base setup and
changes only what it identified. The base is, by precedence, a plant file, the parameters a
log carries, or a preset. The file's header says which base was used and what was
identified, and the comment of each value its source; a value marked identified in a base
plant file stays marked so, which lets the steps chain (friction, then valve, into one file).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lugretool.params import PLANT_GROUPS, Setup, flatten, save_setup

KEPT = "kept from the base"


@dataclass(frozen=True)
class Base:
    """The setup an identification starts from, and where it came from.

    ``sources`` are the per-value sources a base plant file recorded (so that a value an
    earlier step identified stays marked identified, and any other source stays said),
    ``identified`` the header lines of that file that say what was identified.
    """

    setup: Setup
    description: str
    kind: str  #: "plant file", "log" or "preset"
    sources: dict[str, str] = field(default_factory=dict)
    identified: tuple[str, ...] = ()


def base_setup(
    logs: Any, plant_file: str | Path | None = None, preset_name: str = "sobczyk2016"
) -> tuple[Base, list[str]]:
    """The setup whose values an identification keeps, by precedence: ``plant_file``, then the
    parameters the first log carries, then the preset. Returns the base and notes."""
    from lugretool.params import checked_log_parameters, load_setup, preset, setup_from_dict

    notes: list[str] = []
    default = preset(preset_name)
    carried = None
    for log in logs:
        params = {k: v for k, v in checked_log_parameters(log, default).items() if k != "run"}  # every log's
        if params and carried is None:
            carried = (log, params)
    if plant_file is not None:
        path = Path(plant_file)
        setup = load_setup(path, base=default)  # first: it refuses what is not a readable TOML file
        if carried is not None:
            differ = _differences(setup, setup_from_dict(carried[1], default, f"{carried[0].source} parameters"))
            if differ:
                shown = ", ".join(differ[:4]) + (f" and {len(differ) - 4} more" if len(differ) > 4 else "")
                notes.append(
                    Note(
                        f"the base is the plant file {path.name}; where it differs from the parameters stored in "
                        f"{Path(carried[0].source).name} ({shown}), its values are used"
                    )
                )
        sources, identified = plant_file_record(path)
        return Base(setup, f"plant file {path.name}", "plant file", sources, identified), notes
    if carried is not None:
        log, params = carried
        setup = setup_from_dict(params, default, f"{log.source} parameters")
        return Base(setup, f"the parameters stored in {Path(log.source).name}", "log"), notes
    return Base(default, f"preset {preset_name}", "preset"), notes


class Note(str):
    """A message about a choice the user made (the plant file over a log's parameters): said as
    a note, not a warning."""


def _differences(first: Setup, second: Setup) -> list[str]:
    """The dotted keys (``friction.coulomb_friction``) whose values differ between two setups."""
    from lugretool.params.files import setup_to_dict

    a, b = setup_to_dict(first), setup_to_dict(second)
    return [f"{group}.{key}" for group in a for key in a[group] if a[group][key] != b[group].get(key)]


def preset_note(base: Base) -> list[str]:
    """The note that the base is a preset because neither a plant file nor the logs give the
    plant (empty for another base)."""
    if base.kind != "preset":
        return []
    return [f"neither --plant nor the logs give the plant: {base.description} used"]


_SOURCE = re.compile(r"^(?P<key>[A-Za-z_][A-Za-z0-9_]*) = .*#.*\((?P<source>[^()]*)\)\s*$")
_TABLE = re.compile(r"^\[(?P<table>[A-Za-z0-9_.]+)\]\s*$")


def plant_file_record(path: Path) -> tuple[dict[str, str], tuple[str, ...]]:
    """The sources a plant file that lugretool wrote gives its values (``(...)`` at the end of
    each value's comment, other than "kept from the base"), by dotted key, and its header lines
    that say what was identified. Empty for a file without them."""
    from lugretool._io import read_text_checked
    from lugretool.errors import LugretoolError

    try:
        text = read_text_checked(path, what="parameter file")
    except LugretoolError:
        return {}, ()  # load_setup reports an unreadable file
    sources: dict[str, str] = {}
    identified: list[str] = []
    table = ""
    in_header = True
    for line in text.splitlines():
        if in_header and line.startswith("#"):
            body = line.lstrip("# ").rstrip().removeprefix("From the base: ")
            if body.startswith(("Identified:", "Geometry:", "Plant identified by")):
                identified.append(body)
            continue
        in_header = False
        m = _TABLE.match(line)
        if m:
            table = m.group("table")
            continue
        m = _SOURCE.match(line)
        if m and table and m.group("source") != KEPT:
            sources[f"{table}.{m.group('key')}"] = m.group("source")
    return sources, tuple(identified)


def source_names(paths: Sequence[str]) -> str:
    """The file names of ``paths``, comma separated."""
    return ", ".join(Path(s).name for s in paths)


def plant_sources(setup: Setup, changed: dict[str, str], base: Base | None = None) -> dict[str, str]:
    """Source of every plant value: ``changed`` where given, else what the base plant file
    recorded, else kept from the base."""
    out = {key: KEPT for key, _, _ in flatten(setup, PLANT_GROUPS)}
    if base is not None:
        out.update({k: v for k, v in base.sources.items() if k in out})
    out.update(changed)
    return out


def base_lines(base: Base) -> list[str]:
    """Header lines that carry over what an earlier identification in the base file did."""
    return [f"From the base: {line}" for line in base.identified]


def write_plant(setup: Setup, out: str | Path, header: str, sources: dict[str, str]) -> Path:
    """Write the plant groups of ``setup`` to ``out`` (atomically) with header and sources."""
    return save_setup(setup, Path(out), groups=PLANT_GROUPS, sources=sources, header=header)


def write_fitted_plant(
    setup: Setup, out: str | Path, step: str, logs: Sequence[str], parameters: Any, keys: Sequence[str], base: Base
) -> Path:
    """Write the plant of a fit by ``identify {step}``: each of ``parameters``
    (:class:`~lugretool.identify.results.Estimate`, plant-file key in ``keys``) marked
    identified with its 95 % interval and the logs, or not determined and kept from the base;
    every other value keeps the source ``base`` gave it."""
    names = source_names(logs)
    changed = {
        key: (
            f"identified, {step}, 95 % CI {p.ci95[0]:.4g}..{p.ci95[1]:.4g}, from {names}"
            if p.identified
            else f"not determined by {names}: kept from the base"
        )
        for key, p in zip(keys, parameters, strict=True)
    }
    ided = [k for k, p in zip(keys, parameters, strict=True) if p.identified]
    kept = [k for k, p in zip(keys, parameters, strict=True) if not p.identified]
    lines = [
        f"Plant identified by lugretool identify {step} from {names}.",
        f"Identified: {', '.join(ided) or 'none'}.",
    ]
    if kept:
        lines.append(f"Not determined by the data (prior kept): {', '.join(kept)}.")
    lines += base_lines(base)
    lines.append(f"Base (every other value): {base.description}.")
    return write_plant(setup, out, "\n".join(lines), plant_sources(setup, changed, base))
