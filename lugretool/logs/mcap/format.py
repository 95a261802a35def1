"""The MCAP format as both the reader and the writer see it: magic, opcodes, fixed-size record
heads and the primitive field parsers (little-endian integers, length-prefixed strings, bytes
and string maps)."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

#: opcode (1 byte) and content length (u64) in front of every record
RECORD_PREFIX_SIZE = 9
Q = struct.Struct("<Q")
CHUNK_HEAD = struct.Struct("<QQQI")  # message start time, end time, uncompressed size, CRC
MSG_HEAD = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
MSG_HEAD_SIZE = MSG_HEAD.size  # 22
#: a whole message record without payload: prefix plus head
MSG_RECORD_OVERHEAD = RECORD_PREFIX_SIZE + MSG_HEAD_SIZE  # 31


class Malformed(Exception):
    """A field runs past the end of its record (internal to the reader)."""


def gather(buf: bytes, offsets: np.ndarray, at: int, dtype: str) -> np.ndarray:
    """Read one fixed-size little-endian field at ``offsets + at`` for every offset."""
    dt = np.dtype(dtype)
    if len(offsets) == 0:
        return np.zeros(0, dt.newbyteorder("="))
    raw = np.frombuffer(buf, np.uint8)
    idx = (offsets + at)[:, None] + np.arange(dt.itemsize)
    return raw[idx].copy().view(dt).reshape(-1).astype(dt.newbyteorder("="))


def read_u16(b: Any, p: Any, end: Any) -> Any:
    if p + 2 > end:
        raise Malformed
    return b[p] | (b[p + 1] << 8), p + 2


def read_u32(b: Any, p: Any, end: Any) -> Any:
    if p + 4 > end:
        raise Malformed
    return int.from_bytes(b[p : p + 4], "little"), p + 4


def read_u64(b: Any, p: Any, end: Any) -> Any:
    if p + 8 > end:
        raise Malformed
    return int.from_bytes(b[p : p + 8], "little"), p + 8


def read_str(b: Any, p: Any, end: Any) -> Any:
    n, p = read_u32(b, p, end)
    if p + n > end:
        raise Malformed
    try:
        return bytes(b[p : p + n]).decode("utf-8"), p + n
    except UnicodeDecodeError as err:
        raise Malformed from err


def read_bytes(b: Any, p: Any, end: Any, width: int = 4) -> Any:
    n, p = (read_u32 if width == 4 else read_u64)(b, p, end)
    if p + n > end:
        raise Malformed
    return bytes(b[p : p + n]), p + n


def read_strmap(b: Any, p: Any, end: Any) -> Any:
    n, p = read_u32(b, p, end)
    stop = p + n
    if stop > end:
        raise Malformed
    out = {}
    while p < stop:
        k, p = read_str(b, p, stop)
        v, p = read_str(b, p, stop)
        out[k] = v
    return out, stop


# ------------------------------------------------------------------------------- packing


def pack_str(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def pack_map(d: dict[str, str]) -> bytes:
    body = b"".join(pack_str(k) + pack_str(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def pack_record(op: int, content: bytes) -> bytes:
    return struct.pack("<BQ", op, len(content)) + content
