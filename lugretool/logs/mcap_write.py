"""Writing finished, indexed MCAP files.

A small writer of its own (the stock one spends most of its time per message in Python): JSON
messages are formatted column-wise, records are packed with ``struct`` and joined per chunk.
Output is always complete: header, chunks with message indexes, data end, a summary with
schemas, channels, statistics, chunk and metadata indexes, summary offsets and the footer.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from lugretool.errors import LogError
from lugretool.logs.atomic import atomic_write_with
from lugretool.logs.mcap_read import (
    MAGIC,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    OP_SUMMARY_OFFSET,
)
from lugretool.signals import SIGNALS, UNITS

SAMPLES_TOPIC = "/lugretool/samples"
SCHEMA_NAME = "lugretool.Sample"
META_PARAMETERS = "lugretool.parameters"
META_LOG = "lugretool.log"
DEFAULT_CHUNK_SIZE = 1 << 20
LIBRARY = "lugretool"


def _s(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def _map(d: dict[str, str]) -> bytes:
    body = b"".join(_s(k) + _s(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


_HEAD = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("lt", "<u8"), ("pt", "<u8")])


class _FixedPayloads:
    """Payloads that are the tails of preallocated fixed-size message records."""

    def __init__(self, records: np.ndarray):
        if records.dtype != np.uint8 or records.ndim != 2 or records.shape[1] < 31 or not records.flags.c_contiguous:
            raise LogError("fixed_records must be a C-contiguous (n, 31 + payload size) uint8 array")
        self.records = records

    def __len__(self) -> int:
        return int(self.records.shape[0])


def _rec(op: int, content: bytes) -> bytes:
    return struct.pack("<BQ", op, len(content)) + content


@dataclass
class McapChannelSpec:
    topic: str
    message_encoding: str
    schema_name: str = ""
    schema_encoding: str = ""
    schema_data: bytes = b""
    metadata: dict[str, str] = field(default_factory=dict)


def write_mcap_messages(
    f: BinaryIO,
    channels: Sequence[McapChannelSpec],
    messages: Sequence[tuple[int, int, int, bytes]] | None = None,
    *,
    channel_ids: np.ndarray | None = None,
    log_times: np.ndarray | None = None,
    publish_times: np.ndarray | None = None,
    payloads: Sequence[bytes] | None = None,
    fixed_records: np.ndarray | None = None,
    sequences: np.ndarray | None = None,
    metadata: Sequence[tuple[str, dict[str, str]]] = (),
    attachments: Sequence[tuple[int, int, str, str, bytes]] = (),
    compression: str = "zstd",
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    profile: str = "",
) -> None:
    """Write a complete MCAP to ``f``.

    Messages are given either as ``(channel_index, log_time, publish_time, payload)`` tuples or
    as parallel arrays; ``channel_index`` indexes ``channels`` (ids are assigned from 1).
    Sequence numbers count per channel from 0 unless ``sequences`` is given. Attachments are
    ``(log_time, create_time, name,
    media_type, data)``.

    ``fixed_records`` replaces ``payloads`` when every message has the same size: an
    (n, 31 + payload size) uint8 array with the payloads in ``[:, 31:]`` (see
    :func:`lugretool.logs.cdr.encode_samples`); the writer fills the record heads in place
    and compresses each chunk straight from the array.
    """
    if messages is not None:
        channel_ids = np.array([m[0] for m in messages], np.int64)
        log_times = np.array([m[1] for m in messages], np.uint64)
        publish_times = np.array([m[2] for m in messages], np.uint64)
        payloads = [m[3] for m in messages]
    if fixed_records is not None:
        payloads = _FixedPayloads(fixed_records)
    assert channel_ids is not None and log_times is not None and payloads is not None
    if publish_times is None:
        publish_times = log_times
    n = len(payloads)
    if compression not in ("zstd", "lz4", ""):
        raise LogError(f"unsupported MCAP compression {compression!r} (zstd, lz4 or none)")
    if compression == "zstd":
        import zstandard

        compress = zstandard.ZstdCompressor(level=1).compress
    elif compression == "lz4":
        import lz4.frame

        compress = lz4.frame.compress
    else:
        compress = bytes

    out: list[bytes] = []
    pos = 0

    def emit(b: bytes) -> None:
        nonlocal pos
        out.append(b)
        pos += len(b)

    emit(MAGIC)
    emit(_rec(OP_HEADER, _s(profile) + _s(LIBRARY)))
    schema_recs, channel_recs = [], []
    schema_ids: dict[tuple, int] = {}
    for i, ch in enumerate(channels):
        sid = 0
        if ch.schema_encoding or ch.schema_name:
            key = (ch.schema_name, ch.schema_encoding, ch.schema_data)
            if key not in schema_ids:
                schema_ids[key] = len(schema_ids) + 1
                schema_recs.append(
                    _rec(
                        OP_SCHEMA,
                        struct.pack("<H", schema_ids[key])
                        + _s(ch.schema_name)
                        + _s(ch.schema_encoding)
                        + struct.pack("<I", len(ch.schema_data))
                        + ch.schema_data,
                    )
                )
            sid = schema_ids[key]
        channel_recs.append(
            _rec(
                OP_CHANNEL, struct.pack("<HH", i + 1, sid) + _s(ch.topic) + _s(ch.message_encoding) + _map(ch.metadata)
            )
        )
    for r in schema_recs + channel_recs:
        emit(r)

    meta_index = []
    for name, values in metadata:
        rec = _rec(OP_METADATA, _s(name) + _map(values))
        meta_index.append(_rec(OP_METADATA_INDEX, struct.pack("<QQ", pos, len(rec)) + _s(name)))
        emit(rec)
    for lt, ct, name, media, data in attachments:
        body = struct.pack("<QQ", lt, ct) + _s(name) + _s(media) + struct.pack("<Q", len(data)) + data
        emit(_rec(OP_ATTACHMENT, body + struct.pack("<I", zlib.crc32(body))))

    cids = np.asarray(channel_ids, np.int64) + 1
    lt_all = np.asarray(log_times, np.uint64)
    pt_all = np.asarray(publish_times, np.uint64)
    counts = np.bincount(cids - 1, minlength=len(channels)) if n else np.zeros(len(channels), np.int64)
    if sequences is None:  # per-channel running count
        seq_all = np.zeros(n, np.int64)
        for c in range(1, len(channels) + 1):
            sel = cids == c
            seq_all[sel] = np.arange(int(sel.sum()))
    else:
        seq_all = np.asarray(sequences, np.int64)
    if isinstance(payloads, _FixedPayloads):  # heads written in place: no bytes object per message
        records = payloads.records
        heads = records[:, :31].view(_HEAD)[:, 0]
        plen = np.full(n, records.shape[1] - 31, np.int64)
    else:
        plen = np.fromiter(map(len, payloads), np.int64, n)
        heads = np.empty(n, _HEAD)
    seq32 = seq_all & 0xFFFFFFFF
    for a in range(0, n, 2048):  # block by block: each block of records is filled while in cache
        b = a + 2048
        h = heads[a:b]
        h["op"] = OP_MESSAGE
        h["len"] = plen[a:b] + 22
        h["cid"] = cids[a:b]
        h["seq"] = seq32[a:b]
        h["lt"] = lt_all[a:b]
        h["pt"] = pt_all[a:b]
    rec_size = plen + 31
    ends = np.cumsum(rec_size)
    # chunk boundaries: close a chunk once it reaches chunk_size
    bounds = [0]
    while bounds[-1] < n:
        base = int(ends[bounds[-1] - 1]) if bounds[-1] else 0
        k = int(np.searchsorted(ends, base + chunk_size, side="left")) + 1
        bounds.append(min(max(k, bounds[-1] + 1), n))
    hb = b"" if isinstance(payloads, _FixedPayloads) else heads.tobytes()
    chunk_index = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        raw: bytes | memoryview
        if isinstance(payloads, _FixedPayloads):
            raw = memoryview(payloads.records[a:b]).cast("B")
        else:
            parts: list = [None] * (2 * (b - a))
            parts[0::2] = [hb[31 * i : 31 * i + 31] for i in range(a, b)]
            parts[1::2] = payloads[a:b]
            raw = b"".join(parts)
        base = int(ends[a - 1]) if a else 0
        rel = np.concatenate(([0], ends[a : b - 1] - base)).astype(np.uint64)
        lt = lt_all[a:b]
        t_min, t_max = int(lt.min()), int(lt.max())
        data = compress(raw)
        chunk_start = pos
        head = struct.pack("<QQQI", t_min, t_max, len(raw), zlib.crc32(raw)) + _s(compression)
        emit(struct.pack("<BQ", OP_CHUNK, len(head) + 8 + len(data)) + head + struct.pack("<Q", len(data)))
        emit(data)  # the compressed data is not copied into a record first
        chunk_length = pos - chunk_start
        mi_offsets = {}
        mi_start = pos
        cc = cids[a:b]
        for c in np.unique(cc).tolist():
            sel = cc == c
            entries = np.empty((int(sel.sum()), 2), "<u8")
            entries[:, 0] = lt[sel]
            entries[:, 1] = rel[sel]
            eb = entries.tobytes()
            mi_offsets[c] = pos
            emit(_rec(OP_MESSAGE_INDEX, struct.pack("<HI", c, len(eb)) + eb))
        mi_body = b"".join(struct.pack("<HQ", c, o) for c, o in mi_offsets.items())
        chunk_index.append(
            _rec(
                OP_CHUNK_INDEX,
                struct.pack("<QQQQ", t_min, t_max, chunk_start, chunk_length)
                + struct.pack("<I", len(mi_body))
                + mi_body
                + struct.pack("<Q", pos - mi_start)
                + _s(compression)
                + struct.pack("<QQ", len(data), len(raw)),
            )
        )

    data_crc = 0  # optional (0 = not computed); fixed-size records: the chunk CRCs cover every message
    if not isinstance(payloads, _FixedPayloads):
        for b in out:
            data_crc = zlib.crc32(b, data_crc)
    emit(_rec(OP_DATA_END, struct.pack("<I", data_crc)))

    summary_start = pos
    summary_piece = len(out)
    groups = []

    def group(op: int, recs: list[bytes]) -> None:
        if recs:
            start = pos
            for r in recs:
                emit(r)
            groups.append((op, start, pos - start))

    cmc = b"".join(struct.pack("<HQ", c + 1, int(counts[c])) for c in range(len(channels)))
    lt_arr = lt_all
    stats = _rec(
        OP_STATISTICS,
        struct.pack(
            "<QHIIIIQQ",
            n,
            len(schema_recs),
            len(channel_recs),
            len(attachments),
            len(metadata),
            len(chunk_index),
            int(lt_arr.min()) if n else 0,
            int(lt_arr.max()) if n else 0,
        )
        + struct.pack("<I", len(cmc))
        + cmc,
    )
    group(OP_SCHEMA, schema_recs)
    group(OP_CHANNEL, channel_recs)
    group(OP_STATISTICS, [stats])
    group(OP_CHUNK_INDEX, chunk_index)
    group(OP_METADATA_INDEX, meta_index)
    summary_offset_start = pos
    for op, start, length in groups:
        emit(_rec(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, start, length)))
    crc = 0
    for piece in out[summary_piece:]:
        crc = zlib.crc32(piece, crc)
    footer_head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start)
    crc = zlib.crc32(footer_head, crc)
    emit(footer_head + struct.pack("<I", crc))
    emit(MAGIC)
    for b in out:
        f.write(b)


def _json_strings(col: np.ndarray, name: str, path) -> list[str]:
    col = np.asarray(col, np.float64)
    if np.isinf(col).any():
        i = int(np.flatnonzero(np.isinf(col))[0])
        raise LogError(
            f"{path}: column {name!r}, sample {i}: {col[i]} cannot be written (expected a finite number or NaN)"
        )
    if col.size == 0:
        return []
    # json.dumps formats floats with repr (shortest round-trip) in C
    s = json.dumps(col.tolist())[1:-1].split(", ")
    if np.isnan(col).any():
        for i in np.flatnonzero(np.isnan(col)).tolist():
            s[i] = "null"
    return s


def samples_schema(names: Sequence[str]) -> bytes:
    props = {}
    for n in names:
        p: dict = {"type": ["number", "null"]}
        if n in SIGNALS:
            p["description"] = SIGNALS[n].description
            p["unit"] = UNITS[n]
        props[n] = p
    return json.dumps({"title": SCHEMA_NAME, "type": "object", "properties": props}, separators=(",", ":")).encode()


def json_payloads(columns: dict[str, np.ndarray], path="") -> list[bytes]:
    """One compact JSON object per sample, floats in repr precision, NaN as null."""
    names = list(columns)
    if not names:
        n = 0
        return []
    strs = [_json_strings(columns[k], k, path) for k in names]
    template = "{" + ",".join(json.dumps(k) + ":%s" for k in names) + "}"
    n = len(strs[0])
    return [(template % row).encode() for row in zip(*strs, strict=True)] if n else []


def write_mcap(
    time_ns: np.ndarray,
    columns: dict[str, np.ndarray],
    path: str | Path,
    parameters: dict | None = None,
    *,
    compression: str = "zstd",
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    topic: str = SAMPLES_TOPIC,
    message_encoding: str = "cdr",
) -> None:
    """One message per sample on ``topic`` (all columns as fields, log time = publish time =
    ``time_ns``), zstd chunks, parameters as the metadata record ``lugretool.parameters``
    (key ``json``: a JSON string). Written atomically.

    ``message_encoding`` ``"cdr"`` (default) writes ROS 2 CDR messages with a ros2msg schema
    under the ``ros2`` profile (:mod:`lugretool.logs.cdr` says why); ``"json"`` writes JSON
    messages with a jsonschema schema."""
    t = np.asarray(time_ns, np.int64)
    if t.size and t.min() < 0:
        raise LogError(f"{path}: MCAP log times are unsigned; time {int(t.min())} ns is negative")
    if message_encoding not in ("cdr", "json"):
        raise LogError(f"{path}: unknown MCAP message encoding {message_encoding!r} (expected cdr or json)")
    units = {k: UNITS.get(k, "1") for k in columns}
    fixed_records = None
    payloads: list[bytes] | None = None
    profile = ""
    if message_encoding == "cdr" and columns:
        from lugretool.logs import cdr

        try:
            msgdef = cdr.sample_msgdef(list(columns))
        except LogError as err:
            raise LogError(f"{path}: {err}") from None
        cols = []
        for k, v in columns.items():
            col = np.asarray(v, np.float64)
            if col.shape != t.shape:
                raise LogError(f"{path}: column {k!r} has {col.size} samples, time has {t.size}")
            if np.isinf(col).any():  # the same rule as the JSON writer: finite or NaN
                i = int(np.flatnonzero(np.isinf(col))[0])
                raise LogError(
                    f"{path}: column {k!r}, sample {i}: {col[i]} cannot be written (expected a finite number or NaN)"
                )
            cols.append(col)
        fixed_records = cdr.encode_samples(cols, lead=cdr.MESSAGE_HEAD_SIZE)
        ch = McapChannelSpec(
            topic=topic,
            message_encoding="cdr",
            schema_name=cdr.SCHEMA_NAME,
            schema_encoding="ros2msg",
            schema_data=msgdef.encode(),
            metadata={"lugretool.units": json.dumps(units)},
        )
        profile = "ros2"
    else:
        payloads = json_payloads(columns, path)
        if not columns:
            payloads = [b"{}"] * len(t)
        ch = McapChannelSpec(
            topic=topic,
            message_encoding="json",
            schema_name=SCHEMA_NAME,
            schema_encoding="jsonschema",
            schema_data=samples_schema(list(columns)),
            metadata={"lugretool.units": json.dumps(units)},
        )
    from lugretool import __version__

    meta = [(META_LOG, {"version": str(__version__), "channel": topic, "time": "log_time"})]
    if parameters:
        try:
            meta.append((META_PARAMETERS, {"json": json.dumps(parameters, allow_nan=False)}))
        except (TypeError, ValueError) as err:
            raise LogError(f"{path}: parameters are not JSON-able: {err}") from None
    atomic_write_with(
        path,
        lambda f: write_mcap_messages(
            f,
            [ch],
            channel_ids=np.zeros(len(t), np.int64),
            log_times=t.astype(np.uint64),
            payloads=payloads,
            fixed_records=fixed_records,
            metadata=meta,
            compression=compression,
            chunk_size=chunk_size,
            profile=profile,
        ),
    )
