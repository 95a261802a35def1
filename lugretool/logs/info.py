"""``log_info``: what a log holds, for ``lugretool logs info``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import LogError
from lugretool.logs.align import time_stats
from lugretool.logs.read import open_source
from lugretool.logs.source import without_gc


def _stream_times(src: Any, st: Any, path: str) -> np.ndarray | None:
    """The stream's time in ns: its own stamps, or the time column the file maps itself to."""
    if st.time_ns is not None or not (src.self_mapping and "time" in src.self_mapping.sources):
        return st.time_ns
    from lugretool.logs.read import _time_from

    spec = src.self_mapping.sources["time"]
    try:
        return _time_from(np.asarray(st.column(spec)), src.self_mapping, st.header_units.get(spec), path, st.locate)
    except (KeyError, LogError):
        return None


@without_gc
def log_info(path: str | Path, *, ignore_crc: bool = False) -> dict:
    """Channels (encoding, schema, message count, rate, duration, gaps, numeric fields), the
    mapping the file implies, its parameters' top-level keys and any recovery."""
    src = open_source(path, ignore_crc=ignore_crc)
    keys = list(src.streams)
    times = [_stream_times(src, st, str(path)) for st in src.streams.values()]
    stats = time_stats([np.zeros(0, np.int64) if t is None else t for t in times])
    channels = []
    for key, stat in zip(keys, stats, strict=True):
        st = src.streams[key]
        entry: dict = {"name": key or "(table)", "messages": st.length, **st.info, **stat}
        try:
            entry["fields"] = st.paths()
        except LogError as err:
            entry["fields"] = []
            entry["error"] = str(err)
        channels.append(entry)
    sm = src.self_mapping
    return {
        "path": str(path),
        "format": src.kind,
        **src.info,
        "channels": channels,
        "mapping": dict(sm.sources) if sm else {},
        "mapping_units": dict(sm.units) if sm else {},
        "parameters": sorted(src.parameters),
        "recovered": src.recovered,
        "warnings": list(src.warnings),
    }


def format_info(info: dict) -> str:
    lines = [f"{info['path']}: {info['format']}"]
    keys = (
        "splits",
        "delimiter",
        "header",
        "rows",
        "profile",
        "library",
        "chunks",
        "messages",
        "finished",
        "attachments",
    )
    for k in keys:
        if k in info and info[k] not in ("", None):
            lines.append(f"  {k}: {info[k]}")
    if info.get("metadata"):
        lines.append(f"  metadata records: {', '.join(info['metadata'])}")
    lines.append("  channels:")
    for ch in info["channels"]:
        parts = [f"{ch['messages']} messages"]
        if ch.get("encoding"):
            parts.insert(0, f"{ch['encoding']}" + (f" / {ch['schema']}" if ch.get("schema") else ""))
        if ch.get("rate_hz"):
            parts.append(f"{ch['rate_hz']:.6g} Hz")
        if "duration_s" in ch:
            parts.append(f"{ch['duration_s']:.6g} s")
        if ch.get("gaps"):
            parts.append(f"{len(ch['gaps'])} gaps")
        lines.append(f"    {ch['name']}: {', '.join(parts)}")
        if ch.get("fields"):
            lines.append(f"      fields: {', '.join(ch['fields'])}")
        if ch.get("error"):
            lines.append(f"      cannot decode: {ch['error']}")
    if info["mapping"]:
        lines.append("  mapping (from the file):")
        for k, v in info["mapping"].items():
            u = info["mapping_units"].get(k)
            shown = u and not v.endswith(f"[{u}]")  # a header "time [s]" says its unit itself
            lines.append(f"    {k} = {v}" + (f" [{u}]" if shown else ""))
    else:
        lines.append("  mapping: none (the file does not map itself; give one)")
    if info["parameters"]:
        lines.append(f"  parameters: {', '.join(info['parameters'])}")
    if info["recovered"]:
        r = info["recovered"]
        state = r.get("state", "cut off")
        lost = f", {r['dropped']} lost" if r.get("dropped") else ""
        lines.append(
            f"  {state}: {r['messages']} messages readable{lost}, up to byte {r['end_offset']} of {r['file_size']}"
        )
    for w in info["warnings"]:
        lines.append(f"  warning: {w}")
    return "\n".join(lines)
