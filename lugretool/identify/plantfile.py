"""Plant files of an identification: the logs read, the base setup, the header and sources.

Shared by ``identify friction`` and ``identify valve``: each starts from one base setup and
changes only what it identified; the file's header says which base was used and what was
identified, and the comment of each value its source.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

from lugretool.params import PLANT_GROUPS, Setup, flatten, save_setup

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


def base_setup(logs, plant_file=None, preset_name: str = "sobczyk2016") -> tuple[Setup, str, list[str]]:
    """The setup whose values an identification keeps: the first log's own parameters, else
    ``plant_file``, else the preset. Returns (setup, description, warnings)."""
    from lugretool.params import load_setup, preset, setup_from_dict

    notes = []
    base = preset(preset_name)
    for log in logs:
        params = {k: v for k, v in (log.parameters or {}).items() if k != "run"}
        if params:
            setup = setup_from_dict(params, base, f"{log.source} parameters")
            if plant_file is not None:
                notes.append(
                    f"the log {log.source} carries its own parameters: they are the base; "
                    f"the plant file {plant_file} is not used"
                )
            return setup, f"the parameters stored in {Path(log.source).name}", notes
    if plant_file is not None:
        return load_setup(plant_file, base=base), f"plant file {Path(plant_file).name}", notes
    return base, f"preset {preset_name}", notes


def source_names(paths: Sequence[str]) -> str:
    """The file names of ``paths``, comma separated."""
    return ", ".join(Path(s).name for s in paths)


def plant_sources(setup: Setup, changed: dict[str, str]) -> dict[str, str]:
    """Source of every plant value: ``changed`` where given, else kept from the base."""
    out = {key: KEPT for key, _, _ in flatten(setup, PLANT_GROUPS)}
    out.update(changed)
    return out


def write_plant(setup: Setup, out: str | Path, header: str, sources: dict[str, str]) -> Path:
    """Write the plant groups of ``setup`` to ``out`` (atomically) with header and sources."""
    return save_setup(setup, Path(out), groups=PLANT_GROUPS, sources=sources, header=header)
