"""Walking an MCAP file record by record.

The file is walked from its start; the summary section is never needed, so a recording that
ended in a crash still yields every complete chunk before the cut. Messages are kept as blocks
(one buffer plus arrays of record offsets and lengths) and decoded per channel in bulk later
(:mod:`lugretool.logs.mcap.decode`).
"""

from __future__ import annotations

import functools
import struct
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import read_bytes_checked
from lugretool.errors import DamagedLogError, LogError
from lugretool.logs.mcap.chunk import COMPRESSIONS, decompress_chunk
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
    OP_METADATA,
    OP_SCHEMA,
    RECORD_PREFIX_SIZE,
    Malformed,
    Q,
    read_bytes,
    read_str,
    read_strmap,
    read_u16,
    read_u64,
)
from lugretool.logs.mcap.index import index_offsets, indexed_block
from lugretool.logs.mcap.scanned import Channel, ChunkInfo, McapScan, MessageBlock, RawMessage, Schema
from lugretool.logs.mcap.threads import Prefetch
from lugretool.logs.source import without_gc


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
    def __init__(self, scan: McapScan, ignore_crc: bool, where: str) -> None:
        self.scan = scan
        self.ignore_crc = ignore_crc
        self.where = where
        self.top_buf: bytes = b""
        #: offset in the file of the top-level buffer's first byte (a piece of a growing file)
        self.base = 0
        self.in_summary = False
        #: where the message indexes after the last chunk end
        self.skip_to = 0
        #: the file's chunks, decompressed ahead on other threads
        self.prefetch: Prefetch | None = None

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
                        f"{self.where}: message record at byte {p + (self.base if top else 0)} is shorter than its "
                        f"{MSG_HEAD_SIZE}-byte header"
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
                    f"{self.where}: record with opcode 0x{op:02x} at byte {p + (self.base if top else 0)} is "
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

    def _known(self, op: Any, b: Any, c: Any, ce: Any) -> bool:
        """Is this summary Schema/Channel record's id already known from the data section?"""
        if c + 2 > ce:
            return False
        rid = b[c] | (b[c + 1] << 8)
        return rid in (self.scan.schemas if op == OP_SCHEMA else self.scan.channels)

    def _flush(self, buf: Any, offs: Any, lens: Any) -> None:
        if offs:
            self.scan.blocks.append(MessageBlock(buf, np.array(offs, np.int64), np.array(lens, np.int64)))
            if buf is self.top_buf:
                self.scan.end_offset = offs[-1] + lens[-1]
            offs.clear()
            lens.clear()

    def _record(self, op: Any, b: Any, c: Any, ce: Any, start: Any, top: Any) -> bool:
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
            raise DamagedLogError(msg)
        self.scan.damaged = True
        self.scan.warnings.append(f"{msg}, ignored")

    def _chunk(self, b: Any, c: Any, ce: Any, start: Any) -> Any:
        scan = self.scan
        if c + CHUNK_HEAD.size > ce:
            raise Malformed
        _t0, _t1, usize, crc = CHUNK_HEAD.unpack_from(b, c)
        comp, q = read_str(b, c + CHUNK_HEAD.size, ce)
        n, q = read_u64(b, q, ce)
        if q + n > ce:
            raise Malformed
        data = memoryview(b)[q : q + n]  # no copy: a compressed chunk is only read
        where = f"{self.where}: chunk at byte {start + self.base}"
        indexed, self.skip_to = index_offsets(b, ce)
        expected = None if indexed is None else len(indexed)
        # chunks are only top-level records (a chunk inside a chunk is damage, found before here)
        future = self.prefetch.take(start) if self.prefetch is not None else None
        try:
            raw, actual = future.result() if future is not None else _decompress(comp, data, usize, where)
        except LogError as err:
            if not self.ignore_crc or comp not in COMPRESSIONS:
                raise
            self._lost(f"{err}; chunk skipped", expected)
            return
        if crc != 0:
            if actual != crc:
                if not self.ignore_crc:
                    raise DamagedLogError(f"{where}: CRC mismatch (stored {crc:#010x}, computed {actual:#010x})")
                scan.damaged = True
                scan.warnings.append(f"{where}: CRC mismatch ignored")
        before = len(scan.blocks)
        block = indexed_block(raw, indexed)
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
                raise DamagedLogError(f"{where}: damaged records: {damage}{count}", "keep the rest")
            self._lost(f"{where}: damaged records: {damage}; kept the {n} messages before", lost)

    def _lost(self, what: str, count: int | None) -> None:
        """Note a loss in the warnings, with its message count when the indexes tell it."""
        self.scan.damaged = True
        if count is None:
            self.scan.warnings.append(f"{what} (how many messages were lost is unknown: no message index)")
        else:
            self.scan.warnings.append(f"{what}: {count} messages lost")
            self.scan.dropped += count


def _unpack_u32(b: Any, c: Any, ce: Any) -> tuple[int]:
    if c + 4 > ce:
        raise Malformed
    return struct.unpack_from("<I", b, c)


_CHANNEL_HEAD = struct.Struct("<HHI")  # id, schema id, topic length


def _decompress(comp: str, data: Any, usize: int, where: str) -> tuple[bytes, int]:
    """A chunk's records and their CRC-32 (computed here, so that a thread does that work too)."""
    raw = decompress_chunk(comp, data, usize, where)
    return raw, zlib.crc32(raw)


def _chunk_jobs(data: bytes, where: str) -> list[tuple[int, Callable[[], tuple[bytes, int]]]]:
    """``(record start, decompress)`` of the data section's chunk records, found by their
    lengths alone. The walk still checks everything: anything odd here only ends the list,
    and the walk then decompresses the rest itself (and reports what is wrong)."""
    jobs: list[tuple[int, Callable[[], tuple[bytes, int]]]] = []
    p, n = len(MAGIC), len(data)
    view = memoryview(data)
    while p + RECORD_PREFIX_SIZE <= n:
        op = data[p]
        (length,) = Q.unpack_from(data, p + 1)
        c = p + RECORD_PREFIX_SIZE
        ce = c + length
        if ce > n or op in (OP_DATA_END, OP_FOOTER):
            break
        if op == OP_CHUNK:
            try:
                if c + CHUNK_HEAD.size > ce:
                    raise Malformed
                usize = CHUNK_HEAD.unpack_from(data, c)[2]
                comp, q = read_str(data, c + CHUNK_HEAD.size, ce)
                size, q = read_u64(data, q, ce)
                if q + size > ce:
                    raise Malformed
            except (Malformed, LogError, UnicodeDecodeError, struct.error):
                break
            jobs.append(
                (p, functools.partial(_decompress, comp, view[q : q + size], usize, f"{where}: chunk at byte {p}"))
            )
        p = ce
    return jobs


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
    walker.prefetch = Prefetch(_chunk_jobs(data, path))
    try:
        stop = walker.records(data, len(MAGIC), len(data), top=True)
    finally:
        walker.prefetch.close()
    if not scan.finished:
        scan.truncated = True
        if _has_footer(data):
            scan.corrupt = True
            what = (
                f"{path}: the file ends with a footer, but the record at byte {stop} runs past the end of "
                f"the file (a damaged length, not a cut-off recording)"
            )
            if not ignore_crc:
                raise DamagedLogError(what, "read the part before it")
            scan.damaged = True
            scan.warnings.append(f"{what}; read the {stop} bytes before it")
    return scan


def walk_records(scan: McapScan, buf: bytes, where: str, *, ignore_crc: bool = False, base: int = 0) -> int:
    """Parse the top-level records of ``buf`` into ``scan`` as :func:`scan_mcap` walks a file.

    ``buf`` is a piece of an MCAP file that starts at a record (after the magic), such as the
    part of a recording in progress that landed since the last call; ``scan`` keeps the
    schemas, channels and metadata between calls, and gets the message blocks and chunks of
    this piece. Returns the offset in ``buf`` after the last complete record (``scan``'s
    offsets are relative to ``buf``; errors and warnings name the bytes of the file, ``buf``
    starting at byte ``base``). CRCs are checked, and damage handled, as ``scan_mcap``
    with ``ignore_crc`` does it (``scan.warnings`` gets what was read past); errors name
    ``where``.
    """
    walker = _Walker(scan, ignore_crc, where)
    walker.top_buf = buf
    walker.base = base
    return walker.records(buf, 0, len(buf), top=True)


def iter_raw_messages(path: str | Path, *, ignore_crc: bool = False) -> Iterator[RawMessage]:
    """Every message in file order (chunks expanded), exactly as stored."""
    scan = scan_mcap(path, ignore_crc=ignore_crc)
    for b in scan.blocks:
        for off, ln in zip(b.offsets.tolist(), b.lengths.tolist(), strict=True):
            cid, seq, lt, pt = MSG_HEAD.unpack_from(b.buf, off)
            ch = scan.channels.get(cid)
            yield RawMessage(cid, ch.topic if ch else "", seq, lt, pt, bytes(b.buf[off + MSG_HEAD_SIZE : off + ln]))
