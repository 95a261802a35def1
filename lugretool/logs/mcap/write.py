"""Writing finished, indexed MCAP files.

A small writer of its own (the stock one spends most of its time per message in Python): records
are packed with ``struct`` and joined per chunk; fixed-size messages (lugretool's ROS 2 CDR
samples) are written into one preallocated array of records whose heads are filled in place, and
each chunk is compressed straight from it. Output is always complete: header, chunks with
message indexes, data end, a summary with schemas, channels, statistics, chunk and metadata
indexes, summary offsets and the footer.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import BinaryIO

import numpy as np

from lugretool.errors import LogError
from lugretool.logs.mcap.format import (
    MAGIC,
    MSG_HEAD_SIZE,
    MSG_RECORD_OVERHEAD,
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
from lugretool.logs.mcap.format import pack_map as _map
from lugretool.logs.mcap.format import pack_record as _rec
from lugretool.logs.mcap.format import pack_str as _s
from lugretool.logs.mcap.threads import compress_chunks

DEFAULT_CHUNK_SIZE = 1 << 20
LIBRARY = "lugretool"


_HEAD = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("lt", "<u8"), ("pt", "<u8")])


class _FixedPayloads:
    """Payloads that are the tails of preallocated fixed-size message records."""

    def __init__(self, records: np.ndarray):
        if (
            records.dtype != np.uint8
            or records.ndim != 2
            or records.shape[1] < MSG_RECORD_OVERHEAD
            or not records.flags.c_contiguous
        ):
            raise LogError("fixed_records must be a C-contiguous (n, 31 + payload size) uint8 array")
        self.records = records

    def __len__(self) -> int:
        return int(self.records.shape[0])


@dataclass
class McapChannelSpec:
    topic: str
    message_encoding: str
    schema_name: str = ""
    schema_encoding: str = ""
    schema_data: bytes = b""
    metadata: dict[str, str] = field(default_factory=dict)


class _Out:
    """The records written so far and the offset of the next one."""

    def __init__(self) -> None:
        self.parts: list[bytes | memoryview] = []
        self.pos = 0

    def emit(self, b: bytes | memoryview) -> None:
        self.parts.append(b)
        self.pos += len(b)

    def group(self, op: int, recs: list[bytes], groups: list[tuple[int, int, int]]) -> None:
        """Emit ``recs`` as one summary group, noted in ``groups`` as (opcode, start, length)."""
        if recs:
            start = self.pos
            for r in recs:
                self.emit(r)
            groups.append((op, start, self.pos - start))


def _check_compression(compression: str) -> None:
    if compression not in ("zstd", "lz4", ""):
        raise LogError(f"unsupported MCAP compression {compression!r} (zstd, lz4 or none)")


def _schema_and_channel_records(channels: Sequence[McapChannelSpec]) -> tuple[list[bytes], list[bytes]]:
    """Schema records (one per distinct schema, ids from 1) and channel records (ids from 1)."""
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
    return schema_recs, channel_recs


def _per_channel_sequences(cids: np.ndarray, n_channels: int) -> np.ndarray:
    """Sequence numbers counting from 0 per channel, in message order."""
    seq = np.zeros(len(cids), np.int64)
    if len(cids):
        order = np.argsort(cids, kind="stable")
        counts = np.bincount(cids - 1, minlength=n_channels)
        starts = np.repeat(np.cumsum(counts) - counts, counts)
        seq[order] = np.arange(len(cids)) - starts
    return seq


def _message_heads(cids, seq, lt, pt, plen) -> bytes:
    """The 31-byte opcode + length + head of every message record, packed back to back."""
    heads = np.empty(len(cids), _HEAD)
    _fill_heads(heads, cids, seq, lt, pt, plen)
    return heads.tobytes()


def _fill_heads(heads: np.ndarray, cids, seq, lt, pt, plen) -> None:
    """Fill the record heads ``heads`` (:data:`_HEAD` items; a view into preallocated records
    or an array of its own) block by block, so that each block is filled while in cache."""
    seq32 = seq & 0xFFFFFFFF
    for a in range(0, len(heads), 2048):
        b = a + 2048
        h = heads[a:b]
        h["op"] = OP_MESSAGE
        h["len"] = plen[a:b] + MSG_HEAD_SIZE
        h["cid"] = cids[a:b]
        h["seq"] = seq32[a:b]
        h["lt"] = lt[a:b]
        h["pt"] = pt[a:b]


def _given(raw: bytes) -> Callable[[], bytes]:
    """A chunk whose records are already joined."""
    return lambda: raw


def _chunk_bounds(ends: np.ndarray, chunk_size: int) -> list[int]:
    """Message indices where chunks start (and the end): a chunk closes once it reaches
    ``chunk_size`` bytes of records; ``ends`` is the cumulative record size."""
    n = len(ends)
    bounds = [0]
    while bounds[-1] < n:
        base = int(ends[bounds[-1] - 1]) if bounds[-1] else 0
        k = int(np.searchsorted(ends, base + chunk_size, side="left")) + 1
        bounds.append(min(max(k, bounds[-1] + 1), n))
    return bounds


def _write_chunk(out: _Out, size: int, data: bytes | memoryview, crc: int, rel, cids, lt, compression: str) -> bytes:
    """Emit one chunk (``data``: its ``size`` bytes of records compressed, ``crc`` their CRC-32)
    and its message indexes; return its chunk index record. ``rel``: each message record's
    offset inside the uncompressed records."""
    t_min, t_max = int(lt.min()), int(lt.max())
    chunk_start = out.pos
    head = struct.pack("<QQQI", t_min, t_max, size, crc) + _s(compression)
    out.emit(struct.pack("<BQ", OP_CHUNK, len(head) + 8 + len(data)) + head + struct.pack("<Q", len(data)))
    out.emit(data)  # the compressed data is not copied into a record first
    chunk_length = out.pos - chunk_start
    mi_offsets = {}
    mi_start = out.pos
    order = np.argsort(cids, kind="stable")  # one sort, not one pass per channel
    entries = np.empty((len(cids), 2), "<u8")
    entries[:, 0] = lt[order]
    entries[:, 1] = rel[order]
    channels, first = np.unique(cids[order], return_index=True)
    bounds = np.append(first, len(cids)).tolist()
    for k, c in enumerate(channels.tolist()):
        eb = entries[bounds[k] : bounds[k + 1]].tobytes()
        mi_offsets[c] = out.pos
        out.emit(_rec(OP_MESSAGE_INDEX, struct.pack("<HI", c, len(eb)) + eb))
    mi_body = b"".join(struct.pack("<HQ", c, o) for c, o in mi_offsets.items())
    return _rec(
        OP_CHUNK_INDEX,
        struct.pack("<QQQQ", t_min, t_max, chunk_start, chunk_length)
        + struct.pack("<I", len(mi_body))
        + mi_body
        + struct.pack("<Q", out.pos - mi_start)
        + _s(compression)
        + struct.pack("<QQ", len(data), size),
    )


def _statistics(n, counts, lt_all, n_schemas, n_channels, n_attachments, n_metadata, n_chunks) -> bytes:
    cmc = b"".join(struct.pack("<HQ", c + 1, int(counts[c])) for c in range(n_channels))
    return _rec(
        OP_STATISTICS,
        struct.pack(
            "<QHIIIIQQ",
            n,
            n_schemas,
            n_channels,
            n_attachments,
            n_metadata,
            n_chunks,
            int(lt_all.min()) if n else 0,
            int(lt_all.max()) if n else 0,
        )
        + struct.pack("<I", len(cmc))
        + cmc,
    )


def _finish(out: _Out, groups_in: list[tuple[int, list[bytes]]]) -> None:
    """Data end (with the CRC of the whole data section: the header, schemas, channels,
    metadata and attachments outside the chunks as well as the chunks as stored), summary
    groups, summary offsets, footer (with the summary CRC) and magic."""
    crc_of_data = 0
    for b in out.parts:
        crc_of_data = zlib.crc32(b, crc_of_data)
    out.emit(_rec(OP_DATA_END, struct.pack("<I", crc_of_data)))
    summary_start = out.pos
    first_part = len(out.parts)
    groups: list[tuple[int, int, int]] = []
    for op, recs in groups_in:
        out.group(op, recs, groups)
    summary_offset_start = out.pos
    for op, start, length in groups:
        out.emit(_rec(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, start, length)))
    crc = 0
    for b in out.parts[first_part:]:
        crc = zlib.crc32(b, crc)
    footer_head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start)
    out.emit(footer_head + struct.pack("<I", zlib.crc32(footer_head, crc)))
    out.emit(MAGIC)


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
    fill_records: Callable[[int, int], None] | None = None,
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
    ``(log_time, create_time, name, media_type, data)``.

    ``fixed_records`` replaces ``payloads`` when every message has the same size: an
    (n, 31 + payload size) uint8 array with the payloads in ``[:, 31:]`` (see
    :func:`lugretool.logs.cdr.encode_samples`); the writer fills the record heads in place
    and compresses each chunk straight from the array. ``fill_records(start, stop)``, if given,
    fills the payloads of records start:stop first; both run chunk by chunk on the coding threads
    (:mod:`lugretool.logs.mcap.threads`).

    Every CRC the format has is written: each chunk's (of its uncompressed records), the data
    section's (in the data end: it covers the records outside the chunks, such as the stored
    parameters) and the summary's (in the footer).
    """
    if messages is not None:
        channel_ids = np.array([m[0] for m in messages], np.int64)
        log_times = np.array([m[1] for m in messages], np.uint64)
        publish_times = np.array([m[2] for m in messages], np.uint64)
        payloads = [m[3] for m in messages]
    fixed = None if fixed_records is None else _FixedPayloads(fixed_records)
    if fixed is not None:
        payloads = fixed  # type: ignore[assignment]  # only its length is used
    assert channel_ids is not None and log_times is not None and payloads is not None
    if publish_times is None:
        publish_times = log_times
    n = len(payloads)
    _check_compression(compression)
    out = _Out()
    out.emit(MAGIC)
    out.emit(_rec(OP_HEADER, _s(profile) + _s(LIBRARY)))
    schema_recs, channel_recs = _schema_and_channel_records(channels)
    for r in schema_recs + channel_recs:
        out.emit(r)
    meta_index = []
    for name, values in metadata:
        rec = _rec(OP_METADATA, _s(name) + _map(values))
        meta_index.append(_rec(OP_METADATA_INDEX, struct.pack("<QQ", out.pos, len(rec)) + _s(name)))
        out.emit(rec)
    for lt, ct, name, media, data in attachments:
        body = struct.pack("<QQ", lt, ct) + _s(name) + _s(media) + struct.pack("<Q", len(data)) + data
        out.emit(_rec(OP_ATTACHMENT, body + struct.pack("<I", zlib.crc32(body))))

    cids = np.asarray(channel_ids, np.int64) + 1
    lt_all = np.asarray(log_times, np.uint64)
    pt_all = np.asarray(publish_times, np.uint64)
    counts = np.bincount(cids - 1, minlength=len(channels)) if n else np.zeros(len(channels), np.int64)
    seq_all = _per_channel_sequences(cids, len(channels)) if sequences is None else np.asarray(sequences, np.int64)
    w = MSG_RECORD_OVERHEAD
    hb = b""
    heads = np.empty(0, _HEAD)
    if fixed is not None:  # heads written in place: no bytes object per message
        plen = np.full(n, fixed.records.shape[1] - w, np.int64)
        heads = fixed.records[:, :w].view(_HEAD)[:, 0]
    else:
        plen = np.fromiter(map(len, payloads), np.int64, n)
        hb = _message_heads(cids, seq_all, lt_all, pt_all, plen)
    ends = np.cumsum(plen + w)
    bounds = _chunk_bounds(ends, chunk_size)
    spans = list(zip(bounds[:-1], bounds[1:], strict=True))
    chunks: list[Callable[[], bytes | memoryview]] = []
    for a, b in spans:
        if fixed is not None:

            def records(a=a, b=b) -> memoryview:  # built on the coding thread that compresses it
                if fill_records is not None:
                    fill_records(a, b)
                _fill_heads(heads[a:b], cids[a:b], seq_all[a:b], lt_all[a:b], pt_all[a:b], plen[a:b])
                return fixed.records[a:b].data.cast("B")  # the records, not copied

            chunks.append(records)
        else:
            parts: list = [None] * (2 * (b - a))
            parts[0::2] = [hb[w * i : w * i + w] for i in range(a, b)]
            parts[1::2] = payloads[a:b]
            chunks.append(_given(b"".join(parts)))
    coded = compress_chunks(chunks, compression)  # on several cores; the file is still written in order
    chunk_index = []
    for (a, b), (size, coded_data, crc) in zip(spans, coded, strict=True):
        base = int(ends[a - 1]) if a else 0
        rel = np.concatenate(([0], ends[a : b - 1] - base)).astype(np.uint64)
        chunk_index.append(_write_chunk(out, size, coded_data, crc, rel, cids[a:b], lt_all[a:b], compression))

    stats = _statistics(
        n, counts, lt_all, len(schema_recs), len(channel_recs), len(attachments), len(metadata), len(chunk_index)
    )
    _finish(
        out,
        [
            (OP_SCHEMA, schema_recs),
            (OP_CHANNEL, channel_recs),
            (OP_STATISTICS, [stats]),
            (OP_CHUNK_INDEX, chunk_index),
            (OP_METADATA_INDEX, meta_index),
        ],
    )
    for part in out.parts:
        f.write(part)
