"""A rosbag2 recording: a directory with ``metadata.yaml`` and one or more (split) MCAP files,
read as one log."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from lugretool._io import named_path, read_text_checked, resolved_path
from lugretool.errors import LogError
from lugretool.logs.mcap import ChannelData, McapScan, channel_data, scan_mcap
from lugretool.logs.mcap.source import mcap_source
from lugretool.logs.source import Source

_LIST_ITEM = re.compile(r"^\s*-\s*(?:path:\s*)?(.+?)\s*$")


def is_bag(directory: Path) -> bool:
    """A directory holding ``metadata.yaml`` or MCAP files."""
    return directory.is_dir() and ((directory / "metadata.yaml").is_file() or any(directory.glob("*.mcap")))


def _split_number(p: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)\.mcap$", p.name)
    return (int(m.group(1)) if m else -1, p.name)


def bag_files(directory: Path) -> list[Path]:
    """The bag's MCAP files in recording order: ``relative_file_paths`` of ``metadata.yaml``
    when it lists them, else every ``*.mcap`` by its split number (``name_0.mcap``,
    ``name_1.mcap``, ...)."""
    meta = directory / "metadata.yaml"
    listed: list[str] = []
    if meta.is_file():
        text = read_text_checked(meta, error=LogError, what="rosbag2 metadata")
        inside = False
        for line in text.splitlines():
            if re.match(r"^\s*relative_file_paths:\s*$", line):
                inside = True
                continue
            if inside:
                m = _LIST_ITEM.match(line)
                if not m:
                    break
                listed.append(m.group(1).strip("'\""))
    if listed:
        files = []
        for name in listed:
            f = named_path(name, f"{meta}: relative_file_paths", LogError, directory)
            f = resolved_path(f, str(meta), LogError)
            if f.parent != resolved_path(directory, str(meta), LogError):
                raise LogError(f"{meta}: file {name!r} lies outside the bag directory")
            if not f.is_file():
                raise LogError(f"{meta}: lists {name!r}, which the bag directory does not hold")
            if f.suffix.lower() != ".mcap":
                raise LogError(f"{meta}: {name!r} is not an MCAP file (only the mcap storage is supported)")
            files.append(f)
        return files
    files = sorted(directory.glob("*.mcap"), key=_split_number)
    if not files:
        raise LogError(f"{directory}: a rosbag2 directory without MCAP files")
    return files


def bag_source(directory: str | Path, *, ignore_crc: bool = False) -> Source:
    """Every split file of the bag read and merged: per topic, the messages of all files
    sorted by log time (stable). A topic must keep its encoding and schema across files."""
    directory = Path(directory)
    files = bag_files(directory)
    scans = [scan_mcap(f, ignore_crc=ignore_crc) for f in files]
    merged = McapScan(path=str(directory), size=sum(s.size for s in scans))
    last = scans[-1]
    for s in scans:
        merged.schemas.update(s.schemas)
        merged.channels.update(s.channels)
        merged.metadata.extend(s.metadata)
        merged.attachments += s.attachments
        merged.blocks.extend(s.blocks)
        merged.chunks.extend(s.chunks)
        merged.dropped += s.dropped
        merged.warnings.extend(s.warnings)
        merged.corrupt |= s.corrupt
        merged.damaged |= s.damaged
        if s.truncated and s is not last:
            merged.warnings.append(
                f"{s.path}: cut off (no footer) before the last file of the bag: read up to byte "
                f"{s.end_offset} of {s.size}"
            )
    merged.profile, merged.library = last.profile, last.library
    merged.finished = all(s.finished for s in scans)
    merged.truncated = last.truncated
    merged.end_offset, merged.size = last.end_offset, last.size
    parts: dict[str, list[ChannelData]] = {}
    for s in scans:
        for key, cd in channel_data(s).items():
            parts.setdefault(key, []).append(cd)
    channels = {}
    for key, cds in parts.items():
        first = cds[0]
        for cd in cds[1:]:
            if (cd.channel.message_encoding, cd.schema) != (first.channel.message_encoding, first.schema):
                raise LogError(
                    f"{directory}: topic {key!r} changes its encoding or schema between {first.scan.path} and "
                    f"{cd.scan.path}"
                )
        t = np.concatenate([cd.log_time for cd in cds])
        payloads = [p for cd in cds for p in cd.payloads]
        order = np.argsort(t, kind="stable")
        if len(cds) > 1:
            payloads = [payloads[i] for i in order.tolist()]
            t = t[order]
        channels[key] = ChannelData(merged, first.channel, first.schema, t, payloads)
    source = mcap_source(str(directory), scan=merged, channels=channels)
    source.info["splits"] = f"{len(files)} file{'s' if len(files) != 1 else ''} ({', '.join(f.name for f in files)})"
    return source
