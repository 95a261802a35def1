"""Library side of ``lugretool params``: describe a parameter set, write a preset file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lugretool.errors import UsageError
from lugretool.params.files import load_setup, preset, preset_sources, save_setup
from lugretool.params.records import flatten


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, tuple):
        return "[" + ", ".join(_text(v) for v in value) + "]"
    return str(value)


def describe_parameters(file: Path | None = None, preset_name: str = "sobczyk2016") -> str:
    """A table of every parameter: key, value, unit, source.

    For a preset the source is ``paper``, ``assumed`` or ``rig-like: <why>``. For a file it is the preset's source
    where the file keeps the preset's value, and ``file`` where the value was changed.
    """
    base = preset(preset_name)
    sources = preset_sources(preset_name)
    if file is None:
        setup, title = base, f"preset {preset_name}"
        changed = set()
    else:
        setup, title = load_setup(file, base=base), str(file)
        before = {key: value for key, value, _ in flatten(base)}
        changed = {key for key, value, _ in flatten(setup) if before.get(key) != value}
    rows = [("parameter", "value", "unit", "source")]
    for key, value, unit in flatten(setup):
        source = "file" if key in changed else sources.get(key, "")
        rows.append((key, _text(value), unit if unit != "1" else "-", source))
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    lines = [f"# {title}"]
    for row in rows:
        lines.append("  ".join(cell.ljust(widths[i]) for i, cell in enumerate(row[:3])) + "  " + row[3])
    return "\n".join(lines)


def write_preset(out: Path, preset_name: str = "sobczyk2016", overwrite: bool = False) -> Path:
    """Write preset ``preset_name`` to ``out`` as an editable, commented TOML file."""
    out = Path(out)
    if out.exists() and not overwrite:
        raise UsageError(f"{out} exists; not overwriting it")
    setup = preset(preset_name)
    header = (
        f"lugretool parameters, preset {preset_name}.\n"
        "SI units, absolute pressures. Each comment gives [unit], meaning and source\n"
        "(paper = Sobczyk et al. 2016; assumed = lugretool's documented default).\n"
        "Delete a whole group to take it from the preset; a group kept must stay complete."
    )
    return save_setup(setup, out, sources=preset_sources(preset_name), header=header)
