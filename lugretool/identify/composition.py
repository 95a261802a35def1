"""Plant files an identification writes: one base, only the identified values changed.

The base is ``--plant FILE``, else the parameters a log carries, else the preset. A value the
identification did not touch keeps the source the base file gave it.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from pathlib import Path

from lugretool.params import PLANT_GROUPS, Setup, save_setup

KEPT = "kept from the base"


def read_logs(paths: Sequence[str], mapping) -> tuple[list, list[str]]:
    """Read every log; returns the logs and the reader's warnings as text."""
    from lugretool.logs import LogWarning, read_log

    logs, notes = [], []
    for path in paths:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", LogWarning)
            logs.append(read_log(path, mapping))
        notes += [str(w.message) for w in caught]
    return logs, notes


def choose_base(logs, plant_file=None, preset_name: str = "sobczyk2016") -> tuple[Setup, str, list[str]]:
    """The base plant: ``plant_file``, else the parameters the first log carries, else the
    preset. Returns (setup, description, notes)."""
    from lugretool.params import load_setup, preset, setup_from_dict

    base = preset(preset_name)
    if plant_file is not None:
        return load_setup(plant_file, base=base), f"plant file {Path(plant_file).name}", []
    for log in logs:
        params = {k: v for k, v in (log.parameters or {}).items() if k != "run"}
        if params:
            return (
                setup_from_dict(params, base, f"{log.source} parameters"),
                (f"the parameters stored in {Path(log.source).name}"),
                [],
            )
    return base, f"preset {preset_name}", [f"neither --plant nor the logs give the plant: preset {preset_name} used"]


def file_sources(path, setup: Setup) -> dict[str, str]:
    """The source noted after each value of a plant file written by lugretool (``(...)`` after
    the unit and meaning), so that a new file keeps what the base file said."""
    docs: dict[str, str] = {}

    def walk(prefix: str, record) -> None:
        for f in dataclasses.fields(record):
            value = getattr(record, f.name)
            if dataclasses.is_dataclass(value):
                walk(f"{prefix}.{f.name}", value)
            else:
                unit = f.metadata.get("unit", "")
                docs[f"{prefix}.{f.name}"] = (f"[{unit}] " if unit else "") + f.metadata.get("doc", "")

    for group in PLANT_GROUPS:
        walk(group, getattr(setup.plant, group))
    out: dict[str, str] = {}
    table = ""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError:
        return out
    for line in lines:
        text = line.strip()
        if text.startswith("[") and text.endswith("]"):
            table = text[1:-1]
        elif "=" in text and "  # " in text and table:
            key = f"{table}.{text.split('=', 1)[0].strip()}"
            comment = text.split("  # ", 1)[1]
            doc = docs.get(key)
            if doc and comment.startswith(doc + " (") and comment.endswith(")"):
                out[key] = comment[len(doc) + 2 : -1]
    return out


def write_plant(setup: Setup, out: Path, base_file, changed: dict[str, str], header: str) -> Path:
    """Write the plant groups of ``setup`` atomically; sources: ``changed``, else what the base
    file said, else "kept from the base"."""
    from lugretool.params import flatten

    sources = {key: KEPT for key, _, _ in flatten(setup, PLANT_GROUPS)}
    if base_file is not None:
        sources.update(file_sources(base_file, setup))
    sources.update(changed)
    return save_setup(setup, Path(out), groups=PLANT_GROUPS, sources=sources, header=header)
