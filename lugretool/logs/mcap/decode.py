"""Decoding one channel's messages into numpy columns.

Which decoder a channel gets is chosen in one place, :func:`decode_payloads` (generic, one
object per message) and :data:`COLUMN_FAST_PATHS` (whole columns at once for layouts that allow
it), and :data:`SCAN_FAST_PATHS` (a whole one-channel file at once, from views over its
chunks). A new message encoding adds an entry to :data:`DECODERS` and, if it has a fixed layout,
a fast path.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lugretool.errors import LogError
from lugretool.logs.cdr import ROS_PRIMITIVES, fixed_samples
from lugretool.logs.mcap.fastjson import json_flat_columns
from lugretool.logs.mcap.scanned import Channel, McapScan, Schema

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_field_path(path: str) -> tuple[str | int, ...]:
    """``position[0]`` -> ``("position", 0)``; ``header.stamp.sec`` -> three names."""
    tokens: list[str | int] = []
    pos = 0
    while pos < len(path):
        if path[pos] == ".":
            pos += 1
            continue
        m = _TOKEN.match(path, pos)
        if not m:
            raise ValueError(f"bad field path {path!r} at character {pos}")
        tokens.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    return tuple(tokens)


def _get(obj: Any, tokens: Any) -> Any:
    for t in tokens:
        if isinstance(t, int):
            obj = obj[t]
        elif isinstance(obj, dict):
            obj = obj[t]
        else:
            obj = getattr(obj, t)
    return obj


def numeric_paths(obj: Any, prefix: str = "", limit: int = 64) -> list[str]:
    """Numeric leaf paths of a decoded message (first elements of long arrays only)."""
    out: list[str] = []

    def walk(o: Any, p: Any) -> None:
        if len(out) >= limit:
            return
        if isinstance(o, bool | int | float) and not isinstance(o, str):
            out.append(p)
        elif isinstance(o, dict):
            for k, v in o.items():
                walk(v, f"{p}.{k}" if p else str(k))
        elif isinstance(o, list | tuple) or (
            hasattr(o, "__len__") and hasattr(o, "__getitem__") and not isinstance(o, str | bytes)
        ):
            try:
                n = len(o)
            except TypeError:
                return
            for i in range(min(n, 8)):
                walk(o[i], f"{p}[{i}]")
        elif hasattr(o, "__slots__"):
            for k in o.__slots__:
                walk(getattr(o, k), f"{p}.{k}" if p else k)
        elif hasattr(o, "DESCRIPTOR"):  # protobuf
            for fd in o.DESCRIPTOR.fields:
                walk(getattr(o, fd.name), f"{p}.{fd.name}" if p else fd.name)

    walk(obj, prefix)
    return out


def _to_float(v: Any) -> float:
    if v is None:
        return np.nan
    if isinstance(v, bool | int | float):
        return float(v)
    raise TypeError(f"{type(v).__name__} is not a number")


# --------------------------------------------------------------------------------- decoding


@dataclass
class ChannelData:
    """One channel's messages, sorted by log time, decoded lazily per field path."""

    scan: McapScan
    channel: Channel
    schema: Schema | None
    log_time: np.ndarray  # uint64 -> int64 ns
    payloads: list[bytes]
    _decoded: list | None = None
    _fixed: dict | None = None

    @property
    def where(self) -> str:
        return f"{self.scan.path}: channel {self.channel.topic!r}"

    def decoded(self) -> list:
        if self._decoded is None:
            self._decoded = decode_payloads(self)
        return self._decoded

    def first(self) -> Any:
        """The first message decoded (or the fixed layout's fields), without decoding the rest
        when the encoding allows it (:data:`FIRST_DECODERS`)."""
        if not self.payloads:
            return None
        if self._fixed is None and self._decoded is None:
            one = FIRST_DECODERS.get(self.channel.message_encoding)
            if one is not None:
                return one(self)
        layout = self._fixed_layout()
        if layout is not None:
            return {name: 0.0 for name in layout}
        return self.decoded()[0]

    def paths(self) -> list[str]:
        first = self.first()
        return numeric_paths(first) if first is not None else []

    def _fixed_layout(self) -> dict | None:
        if self._fixed is None:
            self._fixed = {}
            fast = COLUMN_FAST_PATHS.get(self.channel.message_encoding)
            if fast is not None and self.payloads:
                self._fixed = fast(self) or {}
        return self._fixed or None

    def column(self, path: str) -> np.ndarray:
        try:
            tokens = parse_field_path(path)
        except ValueError as err:
            raise LogError(f"{self.where}: {err}") from None
        fixed = self._fixed_layout()
        if fixed is not None:
            if len(tokens) == 1 and tokens[0] in fixed:
                return fixed[tokens[0]]
            raise LogError(f"{self.where}: no numeric field {path!r} (fields: {', '.join(fixed)})")
        dec = self.decoded()
        if len(tokens) == 1 and isinstance(tokens[0], str) and dec and isinstance(dec[0], dict):
            key = tokens[0]
            try:
                vals = [d[key] for d in dec]
                if all(v is None or type(v) in (int, float) for v in vals[:1]):
                    return np.array(vals, dtype=np.float64)
            except (KeyError, TypeError, ValueError):
                pass
        out = np.empty(len(dec), np.float64)
        for i, d in enumerate(dec):
            try:
                out[i] = _to_float(_get(d, tokens))
            except (KeyError, IndexError, AttributeError, TypeError) as err:
                if i == 0 or not isinstance(err, KeyError | IndexError):
                    fields = numeric_paths(d)
                    listed = f"; its fields: {', '.join(fields)}" if fields else ""
                    raise LogError(
                        f"{self.where}: message {i} (log time "
                        f"{int(self.log_time[i])} ns) has no numeric field {path!r} "
                        f"({type(err).__name__}: {err}){listed}"
                    ) from None
                out[i] = np.nan
        return out


def channel_data(scan: McapScan) -> dict[str, ChannelData]:
    """Group messages by channel topic, each sorted by log time (stable). Linear in the number
    of messages plus channels: one sort, then one slice per channel. A file of one channel whose
    encoding has a whole-file fast path (:data:`SCAN_FAST_PATHS`) is decoded by that."""
    fast = _fixed_channel(scan)
    if fast is not None:
        return fast
    cids, times, bidx, _pos = scan.channel_arrays()
    by_time = np.argsort(times, kind="stable")
    order = by_time[np.argsort(cids[by_time], kind="stable")]  # by channel, then time, then file order
    ids, first = np.unique(cids[order], return_index=True)
    bounds = np.append(first, len(order)).tolist()
    times = times[order]
    payloads = scan.payloads_at(order, bidx[order])
    out: dict[str, ChannelData] = {}
    late = np.flatnonzero(times > np.uint64(np.iinfo(np.int64).max))
    late_channel = int(cids[order][late[0]]) if late.size else -1
    times = times.astype(np.int64)
    for k, cid in enumerate(ids.tolist()):
        ch = scan.channels.get(cid)
        if ch is None:
            raise LogError(f"{scan.path}: messages on channel id {cid}, which no Channel record defines")
        schema = scan.schemas.get(ch.schema_id) if ch.schema_id else None
        if ch.schema_id and schema is None:
            raise LogError(
                f"{scan.path}: channel {ch.topic!r} refers to schema id {ch.schema_id}, which no Schema record defines"
            )
        if cid == late_channel:
            raise LogError(f"{scan.path}: channel {ch.topic!r}: log time beyond int64 ns")
        a, b = bounds[k], bounds[k + 1]
        key = ch.topic
        if key in out:
            key = f"{ch.topic}#{cid}"
        out[key] = ChannelData(scan, ch, schema, times[a:b], payloads[a:b])
    return out


def _fixed_channel(scan: McapScan) -> dict[str, ChannelData] | None:
    """The one channel of ``scan`` decoded by its encoding's :data:`SCAN_FAST_PATHS` entry
    (numpy views over whole chunks), or None when there is no such entry or it does not apply."""
    if len(scan.channels) != 1 or not scan.blocks:
        return None
    (ch,) = scan.channels.values()
    fast = SCAN_FAST_PATHS.get(ch.message_encoding)
    if fast is None:
        return None
    schema = scan.schemas.get(ch.schema_id) if ch.schema_id else None
    got = fast(scan, ch, schema)
    if got is None:
        return None
    t, columns, payloads = got
    cd = ChannelData(scan, ch, schema, t, payloads)  # payloads: a lazy sequence of bytes
    cd._fixed = columns
    return {ch.topic: cd}


def decode_payloads(cd: ChannelData) -> list:
    """One decoded object per message, by the channel's message encoding (:data:`DECODERS`)."""
    enc = cd.channel.message_encoding
    decoder = DECODERS.get(enc)
    if decoder is None:
        raise LogError(
            f"{cd.where}: unsupported message encoding {enc!r} (supported: json, cdr with ros2msg schemas, protobuf)"
        )
    return decoder(cd)


def _decode_cdr(cd: ChannelData) -> list:
    if cd.schema is None or cd.schema.encoding != "ros2msg":
        got = cd.schema.encoding if cd.schema else "none"
        raise LogError(f"{cd.where}: cdr messages need a ros2msg schema, the schema encoding is {got!r}")
    return _decode_with(cd, "mcap_ros2.decoder")


def _decode_protobuf(cd: ChannelData) -> list:
    if cd.schema is None or cd.schema.encoding != "protobuf":
        raise LogError(f"{cd.where}: protobuf messages need a protobuf schema")
    return _decode_with(cd, "mcap_protobuf.decoder")


def _decode_json_channel(cd: ChannelData) -> list:
    return _decode_json(cd.payloads, cd.where)


def _decode_json(payloads: list[bytes], where: str) -> list:
    """Each payload parsed on its own: every message must be one complete JSON document."""
    loads = json.loads
    try:
        return [loads(p) for p in payloads]
    except (ValueError, UnicodeDecodeError, RecursionError):
        pass
    out = []  # find the bad one
    for i, p in enumerate(payloads):
        try:
            out.append(json.loads(p))
        except (ValueError, UnicodeDecodeError, RecursionError) as err:
            raise LogError(f"{where}: message {i} is not valid JSON: {err}") from None
    return out


def _decode_with(cd: ChannelData, module: str) -> list:
    import importlib

    from mcap.records import Schema as McapSchema

    where = cd.where
    s = cd.schema
    assert s is not None  # the callers checked the schema encoding
    if s.encoding == "ros2msg":
        # its parser prints its complaint to stderr before raising: found here, it does not
        from lugretool.logs.mcap.ros2msg import ros2msg_complaint

        try:
            complaint = ros2msg_complaint(s.name, s.data.decode())
        except UnicodeDecodeError as err:
            complaint = f"the schema text is not UTF-8: {err}"
        if complaint is not None:
            raise LogError(f"{where}: cannot parse schema {s.name!r}: {complaint}")
    try:
        factory = importlib.import_module(module).DecoderFactory()
        dec = factory.decoder_for(
            cd.channel.message_encoding, McapSchema(id=s.id, name=s.name, encoding=s.encoding, data=s.data)
        )
    except Exception as err:  # schema parsers raise many kinds of errors
        raise LogError(f"{where}: cannot parse schema {s.name!r}: {err}") from None
    if dec is None:
        raise LogError(f"{where}: no decoder for {cd.channel.message_encoding!r} with schema encoding {s.encoding!r}")
    out = []
    for i, p in enumerate(cd.payloads):
        try:
            out.append(dec(p))
        except Exception as err:  # malformed payloads raise struct/index/unicode errors
            raise LogError(
                f"{where}: message {i} (log time {int(cd.log_time[i])} ns) cannot be decoded as {s.name}: {err}"
            ) from None
    return out


def _ros2_fixed_columns(cd: ChannelData) -> dict[str, np.ndarray] | None:
    # ROS 2 fixed-size messages: one numpy gather per field instead of one call per message
    s = cd.schema
    if cd.channel.message_encoding != "cdr" or s is None or s.encoding != "ros2msg" or not cd.payloads:
        return None
    try:
        text = s.data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    fields = []
    offset = 0
    for line in text.split("\n"):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("==="):
            break
        parts = line.split()
        if len(parts) < 2 or "=" in line:
            if "=" in line and len(parts) >= 2 and parts[0] in ROS_PRIMITIVES:
                continue  # constant
            return None
        typ, name = parts[0], parts[1]
        if typ not in ROS_PRIMITIVES:
            return None
        size = int(ROS_PRIMITIVES[typ][1])
        offset = (offset + size - 1) // size * size
        fields.append((name, ROS_PRIMITIVES[typ], offset))
        offset += size
    if not fields:
        return None
    lengths = {len(p) for p in cd.payloads}
    if len(lengths) != 1:
        return None
    length = lengths.pop()
    if length < 4 + offset:
        return None
    raw = np.frombuffer(b"".join(cd.payloads), np.uint8).reshape(len(cd.payloads), length)
    if not np.all(raw[:, 0:2] == np.array([0, 1], np.uint8)):  # CDR little endian only
        return None
    out = {}
    for name, code, off in fields:
        dt = np.dtype("<" + code)
        col = raw[:, 4 + off : 4 + off + dt.itemsize].copy().view(dt).reshape(-1)
        out[name] = col.astype(np.float64)
    return out


def _json_fast(cd: ChannelData) -> dict[str, np.ndarray] | None:
    return json_flat_columns(cd.payloads)


#: message encoding -> decoder of a channel's payloads (one object per message)
DECODERS: dict[str, Callable[[ChannelData], list]] = {
    "json": _decode_json_channel,
    "cdr": _decode_cdr,
    "protobuf": _decode_protobuf,
}


def _first_json(cd: ChannelData) -> Any:
    return _decode_json(cd.payloads[:1], cd.where)[0]


#: message encoding -> the first message alone (what ``paths`` needs), where that is cheaper
FIRST_DECODERS: dict[str, Callable[[ChannelData], object]] = {"json": _first_json}

#: message encoding -> whole columns at once, or None when the layout does not allow it
COLUMN_FAST_PATHS: dict[str, Callable[[ChannelData], dict[str, np.ndarray] | None]] = {
    "json": _json_fast,
    "cdr": _ros2_fixed_columns,
}

#: message encoding -> every message of a one-channel file at once (log times, columns,
#: payloads), or None when the file's records do not allow it
SCAN_FAST_PATHS: dict[str, Callable[[McapScan, Channel, Schema | None], tuple | None]] = {"cdr": fixed_samples}
