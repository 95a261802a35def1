"""Walking an MCAP file record by record.

The file is walked from its start; the summary section is never needed, so a recording that
ended in a crash still yields every complete chunk before the cut. Messages are kept as blocks
(one buffer plus arrays of record offsets and lengths) and decoded per channel in bulk later
(:mod:`lugretool.logs.mcap.decode`).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lugretool._io import read_bytes_checked
from lugretool._jit import jit
from lugretool.errors import LogError
from lugretool.logs.cdr import fixed_stride_offsets
from lugretool.logs.mcap.chunk import COMPRESSIONS, decompress_chunk
from lugretool.logs.mcap.format import (
    CHUNK_HEAD,
    MAGIC,
    MSG_HEAD,
    MSG_HEAD_SIZE,
    MSG_RECORD_OVERHEAD,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    RECORD_PREFIX_SIZE,
    Malformed,
    Q,
    gather,
    read_bytes,
    read_str,
    read_strmap,
    read_u16,
    read_u64,
)
from lugretool.logs.source import without_gc


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class RawMessage:
    """One message as stored: what a conformance check compares."""

    channel_id: int
    topic: str
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class MessageBlock:
    """Messages sharing one buffer: ``offsets`` point at each record's content."""

    buf: bytes
    offsets: np.ndarray  # int64, start of the message record's content (channel_id)
    lengths: np.ndarray  # int64, content length


@dataclass
class ChunkInfo:
    start: int  # offset of the chunk record (its opcode)
    length: int  # whole record, opcode and length prefix included
    compression: str
    messages: int


@dataclass
class McapScan:
    """Everything the walk found, in file order where it matters."""

    path: str
    size: int
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    attachments: int = 0
    blocks: list[MessageBlock] = field(default_factory=list)
    chunks: list[ChunkInfo] = field(default_factory=list)
    #: byte offset just after the last complete record
    end_offset: int = 0
    #: a footer was found: the file was finished
    finished: bool = False
    #: the walk stopped at a record that runs past the end of the file
    truncated: bool = False
    #: the file ends with a footer but a record inside runs past the end (damaged, not cut off)
    corrupt: bool = False
    #: messages known to be lost (counted from the message indexes) while reading with
    #: ``ignore_crc``; every loss is also described in ``warnings``
    dropped: int = 0
    #: something was wrong and read past with ``ignore_crc``: a CRC mismatch, damaged records,
    #: a chunk that would not decompress
    damaged: bool = False
    warnings: list[str] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        return int(sum(len(b.offsets) for b in self.blocks))

    def channel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Channel id, log time, block index and position within the block of every message."""
        if not self.blocks:
            e = np.zeros(0, np.int64)
            return e.astype(np.uint16), e.astype(np.uint64), e, e
        cids, times, bidx, pos = [], [], [], []
        for i, b in enumerate(self.blocks):
            cids.append(gather(b.buf, b.offsets, 0, "<u2"))
            times.append(gather(b.buf, b.offsets, 6, "<u8"))
            bidx.append(np.full(len(b.offsets), i, np.int64))
            pos.append(np.arange(len(b.offsets), dtype=np.int64))
        return (np.concatenate(cids), np.concatenate(times), np.concatenate(bidx), np.concatenate(pos))

    def payloads(self, block_index: np.ndarray, position: np.ndarray) -> list[bytes]:
        """Payloads of the messages at ``position`` within blocks ``block_index``."""
        if len(block_index) == 0:
            return []
        base = np.cumsum([0] + [len(b.offsets) for b in self.blocks])[:-1]
        return self.payloads_at(base[block_index] + position, block_index)

    def payloads_at(self, flat: np.ndarray, block_index: np.ndarray) -> list[bytes]:
        """Payloads of messages by their index in file order (``flat``), with their blocks."""
        if len(flat) == 0:
            return []
        if self._starts is None:
            self._starts = np.concatenate([b.offsets for b in self.blocks])
            self._ends = self._starts + np.concatenate([b.lengths for b in self.blocks])
        bufs = [b.buf for b in self.blocks]
        s = (self._starts[flat] + MSG_HEAD_SIZE).tolist()
        e = self._ends[flat].tolist()  # type: ignore[index]
        return [bufs[b][i:j] for b, i, j in zip(block_index.tolist(), s, e, strict=True)]

    _starts: np.ndarray | None = field(default=None, repr=False)
    _ends: np.ndarray | None = field(default=None, repr=False)


class _ChunkDamage(Exception):
    """A record inside a chunk runs past the chunk's end, or is of a kind a chunk cannot hold."""


#: the record kinds a chunk may hold (the specification allows nothing else inside)
_IN_CHUNK = (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE)
#: records the walk has no use for: message/chunk/attachment/metadata indexes, statistics,
#: summary offsets (unknown opcodes are skipped too, in ``_record``)
_SKIPPED = frozenset((0x07, 0x08, 0x0A, 0x0B, 0x0D, 0x0E))
#: records the summary repeats from the data section
_REPEATED = (OP_SCHEMA, OP_CHANNEL)


class _Walker:
    def __init__(self, scan: McapScan, ignore_crc: bool, where: str):
        self.scan = scan
        self.ignore_crc = ignore_crc
        self.where = where
        self.top_buf: bytes = b""
        self.in_summary = False
        #: where the message indexes after the last chunk end
        self.skip_to = 0

    def records(self, buf: bytes, start: int, end: int, top: bool) -> int:
        """Parse records in ``buf[start:end]``; return the offset after the last complete one.

        At the top level a record that runs past ``end`` ends the walk (a cut-off file); inside
        a chunk (``top`` false) it raises :class:`_ChunkDamage` after keeping the messages
        before it.
        """
        scan = self.scan
        p = start
        offs: list[int] = []
        lens: list[int] = []
        unpack_q = Q.unpack_from
        while p < end:
            if p + RECORD_PREFIX_SIZE > end:
                if not top:
                    self._flush(buf, offs, lens)
                    raise _ChunkDamage(f"{end - p} stray bytes at offset {p}")
                break
            op = buf[p]
            (ln,) = unpack_q(buf, p + 1)
            c = p + RECORD_PREFIX_SIZE
            ce = c + ln
            if ce > end or ln > end:
                if not top:
                    self._flush(buf, offs, lens)
                    raise _ChunkDamage(f"the record at offset {p} declares {ln} bytes, past the chunk's end at {end}")
                break
            if op == OP_MESSAGE:
                if ln < MSG_HEAD_SIZE:
                    self._flush(buf, offs, lens)
                    raise LogError(
                        f"{self.where}: message record at byte {p} is shorter than its {MSG_HEAD_SIZE}-byte header"
                    )
                offs.append(c)
                lens.append(ln)
                p = ce
                continue
            self._flush(buf, offs, lens)
            if top and (op in _SKIPPED or (self.in_summary and op in _REPEATED and self._known(op, buf, c, ce))):
                p = ce  # indexes, statistics, unknown records; summary copies of known records
                scan.end_offset = p
                continue
            if not top and op not in _IN_CHUNK:
                raise _ChunkDamage(f"a record with opcode 0x{op:02x} at offset {p}, which a chunk cannot hold")
            try:
                stop = self._record(op, buf, c, ce, p, top)
            except Malformed:
                raise LogError(
                    f"{self.where}: record with opcode 0x{op:02x} at byte {p} is "
                    f"malformed (a field runs past the record's end)"
                ) from None
            p = ce
            if top:
                if self.skip_to > p:  # the message indexes after a chunk, already read
                    p = self.skip_to
                scan.end_offset = p
            if stop:
                break
        self._flush(buf, offs, lens)
        return p

    def _known(self, op, b, c, ce) -> bool:
        """Is this summary Schema/Channel record's id already known from the data section?"""
        if c + 2 > ce:
            return False
        rid = b[c] | (b[c + 1] << 8)
        return rid in (self.scan.schemas if op == OP_SCHEMA else self.scan.channels)

    def _flush(self, buf, offs, lens):
        if offs:
            self.scan.blocks.append(MessageBlock(buf, np.array(offs, np.int64), np.array(lens, np.int64)))
            if buf is self.top_buf:
                self.scan.end_offset = offs[-1] + lens[-1]
            offs.clear()
            lens.clear()

    def _record(self, op, b, c, ce, start, top) -> bool:
        scan = self.scan
        if op == OP_HEADER:
            scan.profile, q = read_str(b, c, ce)
            scan.library, q = read_str(b, q, ce)
        elif op == OP_SCHEMA:
            sid, q = read_u16(b, c, ce)
            name, q = read_str(b, q, ce)
            enc, q = read_str(b, q, ce)
            data, q = read_bytes(b, q, ce)
            if sid != 0:
                scan.schemas[sid] = Schema(sid, name, enc, data)
        elif op == OP_CHANNEL:
            if c + 8 > ce:
                raise Malformed
            cid, sid, _ = _CHANNEL_HEAD.unpack_from(b, c)
            topic, q = read_str(b, c + 4, ce)
            enc, q = read_str(b, q, ce)
            if q + 4 <= ce and b[q : q + 4] == b"\0\0\0\0":  # no metadata, the common case
                meta: dict[str, str] = {}
            else:
                meta, q = read_strmap(b, q, ce)
            scan.channels[cid] = Channel(cid, sid, topic, enc, meta)
        elif op == OP_CHUNK:
            self._chunk(b, c, ce, start)
        elif op == OP_METADATA:
            name, q = read_str(b, c, ce)
            meta, q = read_strmap(b, q, ce)
            if not self.in_summary:
                scan.metadata.append((name, meta))
        elif op == OP_ATTACHMENT:
            if not self.in_summary:
                scan.attachments += 1
        elif op == OP_DATA_END:
            self.in_summary = True
            (crc,) = _unpack_u32(b, c, ce)
            if crc:
                self._check_crc(zlib.crc32(memoryview(b)[:start]), crc, f"data section (up to byte {start})")
        elif op == OP_FOOTER:
            scan.finished = True
            if ce - c >= 20:
                summary_start, _offsets, crc = struct.unpack_from("<QQI", b, c)
                if crc:
                    first = summary_start if 0 < summary_start <= start else start
                    actual = zlib.crc32(memoryview(b)[first : c + 16])
                    self._check_crc(actual, crc, f"summary (bytes {first} to {c + 16})")
            return True
        # every other record (indexes, statistics, unknown opcodes) is skipped
        return False

    def _check_crc(self, actual: int, stored: int, what: str) -> None:
        if actual == stored:
            return
        msg = f"{self.where}: CRC mismatch in the {what} (stored {stored:#010x}, computed {actual:#010x})"
        if not self.ignore_crc:
            raise LogError(f"{msg}; pass ignore_crc to read it anyway")
        self.scan.damaged = True
        self.scan.warnings.append(f"{msg}, ignored")

    def _chunk(self, b, c, ce, start):
        scan = self.scan
        if c + CHUNK_HEAD.size > ce:
            raise Malformed
        _t0, _t1, usize, crc = CHUNK_HEAD.unpack_from(b, c)
        comp, q = read_str(b, c + CHUNK_HEAD.size, ce)
        n, q = read_u64(b, q, ce)
        if q + n > ce:
            raise Malformed
        data = memoryview(b)[q : q + n]  # no copy: a compressed chunk is only read
        where = f"{self.where}: chunk at byte {start}"
        indexed, self.skip_to = _index_offsets(b, ce)
        expected = None if indexed is None else len(indexed)
        try:
            raw = decompress_chunk(comp, data, usize, where)
        except LogError as err:
            if not self.ignore_crc or comp not in COMPRESSIONS:
                raise
            self._lost(f"{err}; chunk skipped", expected)
            return
        if crc != 0:
            actual = zlib.crc32(raw)
            if actual != crc:
                if not self.ignore_crc:
                    raise LogError(
                        f"{where}: CRC mismatch (stored {crc:#010x}, computed "
                        f"{actual:#010x}); pass ignore_crc to read it anyway"
                    )
                scan.damaged = True
                scan.warnings.append(f"{where}: CRC mismatch ignored")
        before = len(scan.blocks)
        block = _indexed_block(raw, indexed)
        if block is not None:
            scan.blocks.append(block)
            scan.chunks.append(ChunkInfo(start, ce - start, comp, len(block.offsets)))
            return
        damage = None
        try:
            self.records(raw, 0, len(raw), top=False)
        except _ChunkDamage as err:
            damage = str(err)
        except LogError as err:
            if not self.ignore_crc:
                raise
            damage = str(err).removeprefix(f"{self.where}: ")
        n = int(sum(len(bl.offsets) for bl in scan.blocks[before:]))
        scan.chunks.append(ChunkInfo(start, ce - start, comp, n))
        if damage is None and expected is not None and n != expected:
            damage = f"it holds {n} messages, its message indexes list {expected}"
        if damage is not None:
            lost = None if expected is None else max(expected - n, 0)
            if not self.ignore_crc:
                count = "" if lost is None else f"; {lost} of its {expected} messages would be lost"
                raise LogError(f"{where}: damaged records: {damage}{count}; pass ignore_crc to keep the rest")
            self._lost(f"{where}: damaged records: {damage}; kept the {n} messages before", lost)

    def _lost(self, what: str, count: int | None) -> None:
        """Note a loss in the warnings, with its message count when the indexes tell it."""
        self.scan.damaged = True
        if count is None:
            self.scan.warnings.append(f"{what} (how many messages were lost is unknown: no message index)")
        else:
            self.scan.warnings.append(f"{what}: {count} messages lost")
            self.scan.dropped += count


def _unpack_u32(b, c, ce) -> tuple[int]:
    if c + 4 > ce:
        raise Malformed
    return struct.unpack_from("<I", b, c)


@jit
def _walk_indexes(raw, p, starts, counts):
    """Walk the MessageIndex records (opcode 0x07) from ``p``: fill the byte offset of each
    one's entries and its entry count; return (records, end, well formed)."""
    end = raw.shape[0]
    n = 0
    while p + 15 <= end and raw[p] == 0x07:
        ln = np.uint64(0)
        for j in range(8):
            ln |= np.uint64(raw[p + 1 + j]) << np.uint64(8 * j)
        alen = 0
        for j in range(4):
            alen |= int(raw[p + 11 + j]) << (8 * j)
        if ln < 6 or ln > np.uint64(end - p - 9) or alen % 16 != 0 or 15 + alen > 9 + int(ln):
            return n, p, False
        if n == starts.shape[0]:
            return n, p, True  # caller grows the arrays and continues
        starts[n] = p + 15
        counts[n] = alen // 16
        n += 1
        p += 9 + int(ln)
    return n, p, True


def _index_offsets(b: bytes, p: int) -> tuple[np.ndarray | None, int]:
    """Sorted offsets (uint64) of the messages that the MessageIndex records right after a
    chunk (starting at ``p``) list, or None when there are none or they are malformed; and the
    offset just after the last well-formed one."""
    raw = np.frombuffer(b, np.uint8)
    parts_s, parts_c = [], []
    size = 1024
    while True:
        starts = np.empty(size, np.int64)
        counts = np.empty(size, np.int64)
        n, q, ok = _walk_indexes(raw, p, starts, counts)
        parts_s.append(starts[:n])
        parts_c.append(counts[:n])
        if not ok:
            return None, q
        if n < size or q == p:
            break
        p, size = q, size * 4
    p = q
    starts = np.concatenate(parts_s)
    n = np.concatenate(parts_c)
    if not len(starts):
        return None, p
    total = int(n.sum())
    first = np.cumsum(n) - n
    # byte position of each entry's offset field (the second u64 of a 16-byte entry)
    at = np.repeat(starts - 16 * first, n) + 16 * np.arange(total, dtype=np.int64) + 8
    return np.sort(gather(b, at, 0, "<u8")), p


_U32 = struct.Struct("<I")
_CHANNEL_HEAD = struct.Struct("<HHI")  # id, schema id, topic length


def _indexed_block(raw: bytes, index: np.ndarray | None) -> MessageBlock | None:
    """The chunk's messages from its index offsets, if they account for every byte of the
    chunk's records (then no per-record walk is needed)."""
    if index is None or index.size == 0:
        return None
    n = len(raw)
    if int(index[0]) != 0 or int(index[-1]) + MSG_RECORD_OVERHEAD > n:  # compared as Python ints: no cast
        return None
    o = index.astype(np.int64)
    # equal-size records back to back (lugretool's CDR logs): one strided check for all
    fixed = fixed_stride_offsets(raw, o)
    if fixed is not None:
        return MessageBlock(raw, *fixed)
    rawa = np.frombuffer(raw, np.uint8)
    if not np.all(rawa[o] == OP_MESSAGE):
        return None
    lens = gather(raw, o, 1, "<u8")
    if np.any(lens < MSG_HEAD_SIZE) or np.any(lens > n):
        return None
    lens = lens.astype(np.int64)
    nxt = o + RECORD_PREFIX_SIZE + lens
    if nxt[-1] != n or not np.array_equal(nxt[:-1], o[1:]):
        return None
    return MessageBlock(raw, o + RECORD_PREFIX_SIZE, lens)


def _has_footer(data: bytes) -> bool:
    """Does ``data`` end with a footer record and the closing magic (a finished file)?"""
    n = len(data)
    at = n - len(MAGIC) - 29
    return (
        at >= len(MAGIC)
        and data[n - len(MAGIC) :] == MAGIC
        and data[at] == OP_FOOTER
        and Q.unpack_from(data, at + 1)[0] == 20
    )


#: largest MCAP file read [bytes]: the whole file is held in memory
MAX_FILE_SIZE = 1 << 40


@without_gc
def scan_mcap(path: str | Path, *, ignore_crc: bool = False, data: bytes | None = None) -> McapScan:
    """Walk an MCAP file from its start and return what it holds.

    Never needs the summary, so a file cut anywhere yields everything before the cut; a cut is
    reported through ``truncated`` / ``end_offset``. Chunk, data-section and summary CRCs are
    checked unless ``ignore_crc``; so is every record inside a chunk. With ``ignore_crc`` the
    readable messages are kept and every loss is a warning (with its message count when the
    message indexes give it, summed in ``dropped``). Only regular files are read.
    """
    path = str(path)
    if data is None:
        data = read_bytes_checked(path, MAX_FILE_SIZE, LogError, "MCAP file")
    scan = McapScan(path=path, size=len(data))
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        if len(data) == 0:
            raise LogError(f"{path}: empty file, no messages")
        raise LogError(f"{path}: not an MCAP file (it does not start with the MCAP magic)")
    walker = _Walker(scan, ignore_crc, path)
    walker.top_buf = data
    scan.end_offset = len(MAGIC)
    stop = walker.records(data, len(MAGIC), len(data), top=True)
    if not scan.finished:
        scan.truncated = True
        if _has_footer(data):
            scan.corrupt = True
            what = (
                f"{path}: the file ends with a footer, but the record at byte {stop} runs past the end of "
                f"the file (a damaged length, not a cut-off recording)"
            )
            if not ignore_crc:
                raise LogError(f"{what}; pass ignore_crc to read the part before it")
            scan.damaged = True
            scan.warnings.append(f"{what}; read the {stop} bytes before it")
    return scan


def iter_raw_messages(path: str | Path, *, ignore_crc: bool = False) -> Iterator[RawMessage]:
    """Every message in file order (chunks expanded), exactly as stored."""
    scan = scan_mcap(path, ignore_crc=ignore_crc)
    for b in scan.blocks:
        for off, ln in zip(b.offsets.tolist(), b.lengths.tolist(), strict=True):
            cid, seq, lt, pt = MSG_HEAD.unpack_from(b.buf, off)
            ch = scan.channels.get(cid)
            yield RawMessage(cid, ch.topic if ch else "", seq, lt, pt, bytes(b.buf[off + MSG_HEAD_SIZE : off + ln]))
