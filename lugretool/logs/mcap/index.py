"""The MessageIndex records after a chunk: the chunk's message offsets without a per-record walk."""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit
from lugretool.logs.cdr import fixed_stride_offsets
from lugretool.logs.mcap.format import MSG_HEAD_SIZE, MSG_RECORD_OVERHEAD, OP_MESSAGE, RECORD_PREFIX_SIZE, gather
from lugretool.logs.mcap.scanned import MessageBlock


@jit
def walk_indexes(raw, p, starts, counts):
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


def index_offsets(b: bytes, p: int) -> tuple[np.ndarray | None, int]:
    """Sorted offsets (uint64) of the messages that the MessageIndex records right after a
    chunk (starting at ``p``) list, or None when there are none or they are malformed; and the
    offset just after the last well-formed one."""
    raw = np.frombuffer(b, np.uint8)
    parts_s, parts_c = [], []
    size = 1024
    while True:
        starts = np.empty(size, np.int64)
        counts = np.empty(size, np.int64)
        n, q, ok = walk_indexes(raw, p, starts, counts)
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
    if len(starts) == 1:  # one channel (lugretool's logs): its entries are one run of 16-byte pairs
        entries = np.frombuffer(b, "<u8", count=2 * int(n[0]), offset=int(starts[0]))
        offsets = entries[1::2].astype(np.uint64)
        if offsets.size > 1 and not np.all(offsets[1:] >= offsets[:-1]):
            offsets.sort()
        return offsets, p
    total = int(n.sum())
    first = np.cumsum(n) - n
    # byte position of each entry's offset field (the second u64 of a 16-byte entry)
    at = np.repeat(starts - 16 * first, n) + 16 * np.arange(total, dtype=np.int64) + 8
    return np.sort(gather(b, at, 0, "<u8")), p


def indexed_block(raw: bytes, index: np.ndarray | None) -> MessageBlock | None:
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
