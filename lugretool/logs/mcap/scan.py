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

from lugretool.errors import LogError
from lugretool.logs.mcap.format import (
    CHUNK_HEAD,
    MAGIC,
    MSG_HEAD,
    MSG_HEAD_SIZE,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_SCHEMA,
    Malformed,
    Q,
    gather,
    read_bytes,
    read_str,
    read_strmap,
    read_u16,
)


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
        if len(block_index) == 0:
            return []
        bufs = [b.buf for b in self.blocks]
        starts = np.concatenate([b.offsets for b in self.blocks])
        ends = starts + np.concatenate([b.lengths for b in self.blocks])
        base = np.cumsum([0] + [len(b.offsets) for b in self.blocks])[:-1]
        flat = base[block_index] + position
        s = (starts[flat] + MSG_HEAD_SIZE).tolist()
        e = ends[flat].tolist()
        return [bufs[b][i:j] for b, i, j in zip(block_index.tolist(), s, e, strict=True)]


class _Walker:
    def __init__(self, scan: McapScan, ignore_crc: bool, where: str):
        self.scan = scan
        self.ignore_crc = ignore_crc
        self.where = where

    def records(self, buf: bytes, start: int, end: int, top: bool) -> int:
        """Parse records in ``buf[start:end]``; return the offset after the last complete one."""
        scan = self.scan
        p = start
        offs: list[int] = []
        lens: list[int] = []
        unpack_q = Q.unpack_from
        while p < end:
            if p + 9 > end:
                break
            op = buf[p]
            (ln,) = unpack_q(buf, p + 1)
            c = p + 9
            ce = c + ln
            if ce > end or ln > end:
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
            offs, lens = [], []
            try:
                stop = self._record(op, buf, c, ce, p, top)
            except Malformed:
                raise LogError(
                    f"{self.where}: record with opcode 0x{op:02x} at byte {p} is "
                    f"malformed (a field runs past the record's end)"
                ) from None
            p = ce
            if top:
                scan.end_offset = p
            if stop:
                break
        self._flush(buf, offs, lens)
        return p

    def _flush(self, buf, offs, lens):
        if offs:
            self.scan.blocks.append(MessageBlock(buf, np.array(offs, np.int64), np.array(lens, np.int64)))
            if buf is self.top_buf:
                self.scan.end_offset = offs[-1] + lens[-1]
            offs.clear()
            lens.clear()

    top_buf: bytes = b""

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
            cid, q = read_u16(b, c, ce)
            sid, q = read_u16(b, q, ce)
            topic, q = read_str(b, q, ce)
            enc, q = read_str(b, q, ce)
            meta, q = read_strmap(b, q, ce)
            scan.channels[cid] = Channel(cid, sid, topic, enc, meta)
        elif op == OP_CHUNK:
            if not top:
                raise Malformed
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
        elif op == OP_FOOTER:
            scan.finished = True
            return True
        # every other record (indexes, statistics, unknown opcodes) is skipped
        return False

    in_summary = False

    def _chunk(self, b, c, ce, start):
        scan = self.scan
        if c + CHUNK_HEAD.size > ce:
            raise Malformed
        _t0, _t1, usize, crc = CHUNK_HEAD.unpack_from(b, c)
        comp, q = read_str(b, c + CHUNK_HEAD.size, ce)
        data, q = read_bytes(b, q, ce, width=8)
        where = f"{self.where}: chunk at byte {start}"
        try:
            if comp == "":
                raw = data
            elif comp == "zstd":
                import zstandard

                raw = zstandard.ZstdDecompressor().decompressobj().decompress(data)
            elif comp == "lz4":
                import lz4.frame

                raw = lz4.frame.decompress(data)
            else:
                raise LogError(f"{where}: unsupported compression {comp!r} (supported: none, zstd, lz4)")
        except LogError:
            raise
        except Exception as err:  # zstd/lz4 raise their own error types
            if self.ignore_crc:
                scan.warnings.append(f"{where}: cannot decompress ({err}); chunk skipped")
                return
            raise LogError(f"{where}: cannot decompress {comp} data: {err}") from None
        if len(raw) != usize and not self.ignore_crc:
            raise LogError(f"{where}: decompressed to {len(raw)} bytes, the chunk says {usize}")
        if crc != 0:
            actual = zlib.crc32(raw)
            if actual != crc:
                if not self.ignore_crc:
                    raise LogError(
                        f"{where}: CRC mismatch (stored {crc:#010x}, computed "
                        f"{actual:#010x}); pass ignore_crc to read it anyway"
                    )
                scan.warnings.append(f"{where}: CRC mismatch ignored")
        before = len(scan.blocks)
        block = self._indexed(raw, b, ce)
        if block is not None:
            scan.blocks.append(block)
            scan.chunks.append(ChunkInfo(start, ce - start, comp, len(block.offsets)))
            return
        try:
            self.records(raw, 0, len(raw), top=False)
        except LogError:
            if not self.ignore_crc:
                raise
            scan.warnings.append(f"{where}: malformed records inside; rest of chunk skipped")
        n = int(sum(len(bl.offsets) for bl in scan.blocks[before:]))
        scan.chunks.append(ChunkInfo(start, ce - start, comp, n))

    def _indexed(self, raw: bytes, b: bytes, p: int) -> MessageBlock | None:
        """Message offsets from the MessageIndex records right after a chunk, if they account
        for every byte of the chunk's records (then no per-record walk is needed)."""
        end = len(b)
        offs = []
        while p + 15 <= end and b[p] == OP_MESSAGE_INDEX:
            (ln,) = Q.unpack_from(b, p + 1)
            if p + 9 + ln > end or ln < 6:
                return None
            (alen,) = struct.unpack_from("<I", b, p + 11)
            if alen % 16 or 15 + alen > 9 + ln:
                return None
            offs.append(np.frombuffer(b, "<u8", alen // 16 * 2, p + 15)[1::2])
            p += 9 + ln
        if not offs:
            return None
        o = np.sort(np.concatenate(offs)).astype(np.int64)
        n = len(raw)
        if o.size == 0 or o[0] != 0 or o[-1] + 9 + MSG_HEAD_SIZE > n:
            return None
        rawa = np.frombuffer(raw, np.uint8)
        if not np.all(rawa[o] == OP_MESSAGE):
            return None
        lens = gather(raw, o, 1, "<u8").astype(np.int64)
        if np.any(lens < MSG_HEAD_SIZE) or np.any(lens > n):
            return None
        nxt = o + 9 + lens
        if nxt[-1] != n or not np.array_equal(nxt[:-1], o[1:]):
            return None
        return MessageBlock(raw, o + 9, lens)


def scan_mcap(path: str | Path, *, ignore_crc: bool = False, data: bytes | None = None) -> McapScan:
    """Walk an MCAP file from its start and return what it holds.

    Never reads the summary, so a file cut anywhere yields everything before the cut; a cut is
    reported through ``truncated`` / ``end_offset``. Chunk CRCs are checked unless
    ``ignore_crc``.
    """
    path = str(path)
    if data is None:
        try:
            with open(path, "rb") as f:
                data = f.read()
        except OSError as err:
            raise LogError(f"{path}: cannot read: {err}") from None
    scan = McapScan(path=path, size=len(data))
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        if len(data) == 0:
            raise LogError(f"{path}: empty file, no messages")
        raise LogError(f"{path}: not an MCAP file (it does not start with the MCAP magic)")
    walker = _Walker(scan, ignore_crc, path)
    walker.top_buf = data
    scan.end_offset = len(MAGIC)
    walker.records(data, len(MAGIC), len(data), top=True)
    if not scan.finished:
        scan.truncated = True
    return scan


def iter_raw_messages(path: str | Path, *, ignore_crc: bool = False) -> Iterator[RawMessage]:
    """Every message in file order (chunks expanded), exactly as stored."""
    scan = scan_mcap(path, ignore_crc=ignore_crc)
    for b in scan.blocks:
        for off, ln in zip(b.offsets.tolist(), b.lengths.tolist(), strict=True):
            cid, seq, lt, pt = MSG_HEAD.unpack_from(b.buf, off)
            ch = scan.channels.get(cid)
            yield RawMessage(cid, ch.topic if ch else "", seq, lt, pt, bytes(b.buf[off + MSG_HEAD_SIZE : off + ln]))
