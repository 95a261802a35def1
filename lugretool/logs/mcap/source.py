"""An MCAP file (or the merged scans of a rosbag2 directory) as a :class:`~lugretool.logs.source.Source`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from lugretool.errors import LogError
from lugretool.logs.mapping import Mapping
from lugretool.logs.mcap.decode import channel_data
from lugretool.logs.mcap.samples import META_LOG, META_PARAMETERS, SAMPLES_TOPIC
from lugretool.logs.mcap.scan import scan_mcap
from lugretool.logs.mcap.scanned import McapScan
from lugretool.logs.source import Source, Stream
from lugretool.signals import SIGNALS


def mcap_source(
    path: str | Path, *, ignore_crc: bool = False, scan: McapScan | None = None, channels: dict | None = None
) -> Source:
    """A Source over an MCAP file (or ``scan``; ``channels``: its messages already grouped,
    as for a rosbag2 directory of several files)."""
    scan = scan or scan_mcap(path, ignore_crc=ignore_crc)
    chans = channels if channels is not None else channel_data(scan)
    streams: dict[str, Stream] = {}
    for key, cd in chans.items():
        t = cd.log_time

        def locate(i: int, t: Any = t) -> str:
            return f"message {i} (log time {int(t[i])} ns)"

        streams[key] = Stream(
            name=key,
            time_ns=t,
            column=cd.column,
            paths=cd.paths,
            locate=locate,
            length=len(t),
            info={
                "encoding": cd.channel.message_encoding,
                "schema": cd.schema.name if cd.schema else "",
                "schema_encoding": cd.schema.encoding if cd.schema else "",
            },
        )
        streams[key].data = cd  # type: ignore[attr-defined]
    parameters: dict = {}
    own_topic = None
    for name, values in scan.metadata:
        if name == META_PARAMETERS:
            try:
                if "json" in values:
                    parameters = json.loads(values["json"])
                elif "toml" in values:
                    import tomllib

                    parameters = tomllib.loads(values["toml"])
            except ValueError as err:
                raise LogError(f"{path}: metadata {META_PARAMETERS!r} is not valid: {err}") from None
            except RecursionError:
                raise LogError(f"{path}: metadata {META_PARAMETERS!r} is not valid: nested too deeply") from None
            if not isinstance(parameters, dict):
                raise LogError(f"{path}: metadata {META_PARAMETERS!r} must hold a table")
        elif name == META_LOG:
            own_topic = values.get("channel")
    self_map = None
    topic = own_topic or (SAMPLES_TOPIC if SAMPLES_TOPIC in streams else None)
    if topic in streams:
        self_map = Mapping(where=str(path))
        ch = chans[topic].channel
        fields = None
        sch = chans[topic].schema
        if sch is not None and sch.encoding == "jsonschema":
            try:
                fields = list(json.loads(sch.data).get("properties", {}))
            except (ValueError, AttributeError, UnicodeDecodeError):
                fields = None
        if fields is None:
            fields = streams[topic].paths()
        for f in fields:
            if f in SIGNALS and f != "time":
                self_map.sources[f] = f"{topic}.{f}"
        try:
            units = json.loads(ch.metadata.get("lugretool.units", "{}"))
        except ValueError:
            units = {}
        for k, u in units.items() if isinstance(units, dict) else ():
            if k in self_map.sources:
                self_map.units[k] = str(u)
        if not self_map.sources:
            self_map = None
    recovered = None
    if scan.truncated or scan.damaged:
        recovered = {
            "messages": scan.message_count,
            "chunks": len(scan.chunks),
            "end_offset": scan.end_offset,
            "file_size": scan.size,
            "dropped": scan.dropped,
            "state": scan_state(scan),
        }
    src = Source(
        path=str(path),
        kind="mcap",
        streams=streams,
        parameters=parameters,
        self_mapping=self_map,
        recovered=recovered,
        warnings=list(scan.warnings),
        info={
            "profile": scan.profile,
            "library": scan.library,
            "chunks": len(scan.chunks),
            "metadata": [n for n, _ in scan.metadata],
            "attachments": scan.attachments,
            "messages": scan.message_count,
            "finished": scan.finished,
        },
    )
    if scan.truncated and not scan.corrupt:
        src.warnings.append(
            f"{path}: the recording is cut off (no footer): recovered "
            f"{scan.message_count} messages from {len(scan.chunks)} complete chunks; the "
            f"readable part ends at byte {scan.end_offset} of {scan.size}"
        )
    return src


def scan_state(scan: McapScan) -> str:
    """``"intact"``, ``"cut off"`` (no footer) or ``"damaged"`` (a CRC mismatch, records or
    messages lost inside the file; only with ignore_crc, otherwise reading stops with an error)."""
    if scan.damaged or scan.corrupt or scan.dropped:
        return "damaged"
    return "cut off" if scan.truncated else "intact"
