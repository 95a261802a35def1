"""A tolerant, fast MCAP reader.

The file is walked record by record from its start; the summary section is never needed, so a
recording that ended in a crash still yields every complete chunk before the cut. Messages are
kept as blocks (one buffer plus arrays of record offsets and lengths) and decoded per channel in
bulk into numpy columns.
"""

from __future__ import annotations

import json
import re
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lugretool._jit import jit
from lugretool.errors import LogError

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
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

_Q = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_MSG_HEAD_SIZE = _MSG_HEAD.size  # 22


class _Truncated(Exception):
    """A field runs past the end of its record (internal)."""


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
            cids.append(_gather(b.buf, b.offsets, 0, "<u2"))
            times.append(_gather(b.buf, b.offsets, 6, "<u8"))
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
        s = (starts[flat] + _MSG_HEAD_SIZE).tolist()
        e = ends[flat].tolist()
        return [bufs[b][i:j] for b, i, j in zip(block_index.tolist(), s, e, strict=True)]


def _gather(buf: bytes, offsets: np.ndarray, at: int, dtype: str) -> np.ndarray:
    """Read one fixed-size little-endian field at ``offsets + at`` for every offset."""
    dt = np.dtype(dtype)
    if len(offsets) == 0:
        return np.zeros(0, dt.newbyteorder("="))
    raw = np.frombuffer(buf, np.uint8)
    idx = (offsets + at)[:, None] + np.arange(dt.itemsize)
    return raw[idx].copy().view(dt).reshape(-1).astype(dt.newbyteorder("="))


# --------------------------------------------------------------------------------- parsing


def _u16(b, p, end):
    if p + 2 > end:
        raise _Truncated
    return b[p] | (b[p + 1] << 8), p + 2


def _u32(b, p, end):
    if p + 4 > end:
        raise _Truncated
    return int.from_bytes(b[p : p + 4], "little"), p + 4


def _u64(b, p, end):
    if p + 8 > end:
        raise _Truncated
    return int.from_bytes(b[p : p + 8], "little"), p + 8


def _str(b, p, end):
    n, p = _u32(b, p, end)
    if p + n > end:
        raise _Truncated
    try:
        return bytes(b[p : p + n]).decode("utf-8"), p + n
    except UnicodeDecodeError as err:
        raise _Truncated from err


def _bytes(b, p, end, width=4):
    n, p = (_u32 if width == 4 else _u64)(b, p, end)
    if p + n > end:
        raise _Truncated
    return bytes(b[p : p + n]), p + n


def _strmap(b, p, end):
    n, p = _u32(b, p, end)
    stop = p + n
    if stop > end:
        raise _Truncated
    out = {}
    while p < stop:
        k, p = _str(b, p, stop)
        v, p = _str(b, p, stop)
        out[k] = v
    return out, stop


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
        unpack_q = _Q.unpack_from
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
                if ln < _MSG_HEAD_SIZE:
                    self._flush(buf, offs, lens)
                    raise LogError(
                        f"{self.where}: message record at byte {p} is shorter than its {_MSG_HEAD_SIZE}-byte header"
                    )
                offs.append(c)
                lens.append(ln)
                p = ce
                continue
            self._flush(buf, offs, lens)
            offs, lens = [], []
            try:
                stop = self._record(op, buf, c, ce, p, top)
            except _Truncated:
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
            scan.profile, q = _str(b, c, ce)
            scan.library, q = _str(b, q, ce)
        elif op == OP_SCHEMA:
            sid, q = _u16(b, c, ce)
            name, q = _str(b, q, ce)
            enc, q = _str(b, q, ce)
            data, q = _bytes(b, q, ce)
            if sid != 0:
                scan.schemas[sid] = Schema(sid, name, enc, data)
        elif op == OP_CHANNEL:
            cid, q = _u16(b, c, ce)
            sid, q = _u16(b, q, ce)
            topic, q = _str(b, q, ce)
            enc, q = _str(b, q, ce)
            meta, q = _strmap(b, q, ce)
            scan.channels[cid] = Channel(cid, sid, topic, enc, meta)
        elif op == OP_CHUNK:
            if not top:
                raise _Truncated
            self._chunk(b, c, ce, start)
        elif op == OP_METADATA:
            name, q = _str(b, c, ce)
            meta, q = _strmap(b, q, ce)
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
        if c + _CHUNK_HEAD.size > ce:
            raise _Truncated
        _t0, _t1, usize, crc = _CHUNK_HEAD.unpack_from(b, c)
        comp, q = _str(b, c + _CHUNK_HEAD.size, ce)
        data, q = _bytes(b, q, ce, width=8)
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
            (ln,) = _Q.unpack_from(b, p + 1)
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
        # equal-size records back to back (lugretool's CDR logs): one strided check for all
        from lugretool.logs.cdr import fixed_stride_offsets

        fixed = fixed_stride_offsets(raw, o) if o.size else None
        if fixed is not None:
            return MessageBlock(raw, *fixed)
        if o.size == 0 or o[0] != 0 or o[-1] + 9 + _MSG_HEAD_SIZE > n:
            return None
        rawa = np.frombuffer(raw, np.uint8)
        if not np.all(rawa[o] == OP_MESSAGE):
            return None
        lens = _gather(raw, o, 1, "<u8").astype(np.int64)
        if np.any(lens < _MSG_HEAD_SIZE) or np.any(lens > n):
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
            cid, seq, lt, pt = _MSG_HEAD.unpack_from(b.buf, off)
            ch = scan.channels.get(cid)
            yield RawMessage(cid, ch.topic if ch else "", seq, lt, pt, bytes(b.buf[off + _MSG_HEAD_SIZE : off + ln]))


# ------------------------------------------------------------------------------ field paths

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


def _get(obj, tokens):
    for t in tokens:
        if isinstance(t, int):
            obj = obj[t]
        elif isinstance(obj, dict):
            obj = obj[t]
        else:
            obj = getattr(obj, t)
    return obj


def numeric_paths(obj, prefix: str = "", limit: int = 64) -> list[str]:
    """Numeric leaf paths of a decoded message (first elements of long arrays only)."""
    out: list[str] = []

    def walk(o, p):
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


def _to_float(v) -> float:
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

    def first(self):
        if self._fixed_layout() is not None:
            return {name: 0.0 for name in self._fixed}
        return self.decoded()[0] if self.payloads else None

    def paths(self) -> list[str]:
        first = self.first()
        return numeric_paths(first) if first is not None else []

    def _fixed_layout(self):
        if self._fixed is None:
            self._fixed = _ros2_fixed_columns(self) or _json_flat_columns(self) or {}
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
                    raise LogError(
                        f"{self.where}: message {i} (log time "
                        f"{int(self.log_time[i])} ns) has no numeric field {path!r} "
                        f"({type(err).__name__}: {err})"
                    ) from None
                out[i] = np.nan
        return out


def channel_data(scan: McapScan) -> dict[str, ChannelData]:
    """Group messages by channel topic, each sorted by log time (stable)."""
    fast = _fixed_channel(scan)
    if fast is not None:
        return fast
    cids, times, bidx, pos = scan.channel_arrays()
    out: dict[str, ChannelData] = {}
    for cid in np.unique(cids).tolist():
        ch = scan.channels.get(cid)
        if ch is None:
            raise LogError(f"{scan.path}: messages on channel id {cid}, which no Channel record defines")
        sel = np.flatnonzero(cids == cid)
        order = np.argsort(times[sel], kind="stable")
        sel = sel[order]
        schema = scan.schemas.get(ch.schema_id) if ch.schema_id else None
        if ch.schema_id and schema is None:
            raise LogError(
                f"{scan.path}: channel {ch.topic!r} refers to schema id {ch.schema_id}, which no Schema record defines"
            )
        t = times[sel]
        if len(t) and int(t.max()) > np.iinfo(np.int64).max:
            raise LogError(f"{scan.path}: channel {ch.topic!r}: log time beyond int64 ns")
        key = ch.topic
        if key in out:
            key = f"{ch.topic}#{cid}"
        out[key] = ChannelData(scan, ch, schema, t.astype(np.int64), scan.payloads(bidx[sel], pos[sel]))
    return out


def _fixed_channel(scan: McapScan) -> dict[str, ChannelData] | None:
    """One CDR channel of fixed-size records: decoded by numpy views over whole chunks."""
    if len(scan.channels) != 1 or not scan.blocks:
        return None
    from lugretool.logs.cdr import fixed_samples

    (ch,) = scan.channels.values()
    schema = scan.schemas.get(ch.schema_id) if ch.schema_id else None
    got = fixed_samples(scan, ch, schema)
    if got is None:
        return None
    t, columns, payloads = got
    cd = ChannelData(scan, ch, schema, t, payloads)  # type: ignore[arg-type]
    cd._fixed = columns
    return {ch.topic: cd}


def decode_payloads(cd: ChannelData) -> list:
    enc = cd.channel.message_encoding
    where = cd.where
    if enc == "json":
        return _decode_json(cd.payloads, where)
    if enc == "cdr":
        if cd.schema is None or cd.schema.encoding != "ros2msg":
            got = cd.schema.encoding if cd.schema else "none"
            raise LogError(f"{where}: cdr messages need a ros2msg schema, the schema encoding is {got!r}")
        return _decode_with(cd, "mcap_ros2.decoder")
    if enc == "protobuf":
        if cd.schema is None or cd.schema.encoding != "protobuf":
            raise LogError(f"{where}: protobuf messages need a protobuf schema")
        return _decode_with(cd, "mcap_protobuf.decoder")
    raise LogError(
        f"{where}: unsupported message encoding {enc!r} (supported: json, cdr with ros2msg schemas, protobuf)"
    )


def _decode_json(payloads: list[bytes], where: str) -> list:
    if not payloads:
        return []
    try:
        joined = b"[" + b",".join(payloads) + b"]"
        out = json.loads(joined)
        if len(out) == len(payloads):
            return out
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
    import contextlib
    import importlib
    import io
    import warnings

    from mcap.records import Schema as McapSchema

    where = cd.where
    s = cd.schema
    try:
        factory = importlib.import_module(module).DecoderFactory()
        # the ROS 2 schema parser prints its complaints to stderr; the LogError carries them
        with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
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


# ROS 2 fixed-size messages: one numpy gather per field instead of one call per message
_ROS_PRIM = {
    "bool": "u1",
    "byte": "u1",
    "char": "u1",
    "uint8": "u1",
    "int8": "i1",
    "int16": "i2",
    "uint16": "u2",
    "int32": "i4",
    "uint32": "u4",
    "float32": "f4",
    "int64": "i8",
    "uint64": "u8",
    "float64": "f8",
}


def _ros2_fixed_columns(cd: ChannelData) -> dict[str, np.ndarray] | None:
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
            if "=" in line and len(parts) >= 2 and parts[0] in _ROS_PRIM:
                continue  # constant
            return None
        typ, name = parts[0], parts[1]
        if typ not in _ROS_PRIM:
            return None
        size = int(_ROS_PRIM[typ][1])
        offset = (offset + size - 1) // size * size
        fields.append((name, _ROS_PRIM[typ], offset))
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


_JSON_VALUE_CHARS = b"0123456789+-.eEnul"


def _json_flat_columns(cd: ChannelData) -> dict[str, np.ndarray] | None:
    """Compact flat JSON objects with the same keys in the same order and only numbers or
    null as values (what lugretool writes), parsed without building a dict per message.

    The key bytes are checked against the first message's keys, in order, for every message
    (:func:`_flat_json_rows`). Anything else falls back to json.loads.
    """
    if cd.channel.message_encoding != "json" or not cd.payloads:
        return None
    try:
        first = json.loads(cd.payloads[0])
    except (ValueError, UnicodeDecodeError, RecursionError):
        return None
    if (
        not isinstance(first, dict)
        or not 0 < len(first) < 30
        or not all(v is None or type(v) in (int, float) for v in first.values())
    ):
        return None
    keys = [json.dumps(k).encode() for k in first]
    n = len(cd.payloads)
    m = len(keys)
    template = b"{" + b",".join(k + b":" for k in keys) + b"}"
    bodies = []
    for start in range(0, n, _JSON_BATCH):
        batch = cd.payloads[start : start + _JSON_BATCH]
        body = _flat_json_rows(b"".join(batch), template, len(batch))
        if body is None:
            return None
        bodies.append(body)
    body = b"".join(bodies)
    vals = _parse_rows(body, n, m)
    if vals is None:
        return None
    return {json.loads(k): np.ascontiguousarray(vals[:, i]) for i, k in enumerate(keys)}


_JSON_BATCH = 50_000
_VALUE_BYTE = np.zeros(256, dtype=np.bool_)
_VALUE_BYTE[np.frombuffer(_JSON_VALUE_CHARS, dtype=np.uint8)] = True


@jit
def _flat_json_kernel(raw, template, is_value_byte, out):
    """Walk concatenated flat JSON objects once: every byte outside the values must follow
    ``template`` (``{"k1":,"k2":}``) cyclically; value bytes (after ``:``, up to ``,`` or
    ``}``) must be number characters and are copied to ``out``, with ``,`` between values and
    a newline per object. Returns (bytes written, objects seen), or (-1, -1) on any deviation.
    """
    size = template.shape[0]
    t = 0
    written = 0
    objects = 0
    in_value = False
    value_length = 0
    for i in range(raw.shape[0]):
        c = raw[i]
        if in_value:
            if c == 44 or c == 125:  # "," or "}" ends the value
                if value_length == 0 or template[t] != c:
                    return -1, -1
                in_value = False
                out[written] = 10 if c == 125 else 44
                written += 1
                t += 1
                if t == size:
                    t = 0
                    objects += 1
            elif is_value_byte[c]:
                out[written] = c
                written += 1
                value_length += 1
            else:
                return -1, -1
        else:
            if template[t] != c:
                return -1, -1
            t += 1
            if c == 58:  # ":" starts a value
                in_value = True
                value_length = 0
    if in_value or t != 0:
        return -1, -1
    return written, objects


def _flat_json_rows(joined: bytes, template: bytes, count: int) -> bytes | None:
    """``count`` concatenated flat JSON objects -> CSV rows of their values, or None when
    any object differs from ``template`` (same keys, same order, numbers or null only)."""
    raw = np.frombuffer(joined, dtype=np.uint8)
    out = np.empty(raw.size, dtype=np.uint8)
    written, objects = _flat_json_kernel(raw, np.frombuffer(template, dtype=np.uint8), _VALUE_BYTE, out)
    if written < 0 or objects != count:
        return None
    return out[:written].tobytes()


def _parse_rows(body: bytes, n: int, m: int) -> np.ndarray | None:
    """``n`` lines of ``m`` comma-separated numbers (``null`` = NaN) -> (n, m) float64, or
    None if any field is not a number. pandas' C parser round-trips repr floats exactly."""
    import io

    import pandas as pd

    try:
        df = pd.read_csv(
            io.BytesIO(body),
            header=None,
            names=list(range(m)),
            sep=",",
            keep_default_na=False,
            na_values=["null"],
            skip_blank_lines=False,
            dtype=None,
            engine="c",
        )
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None
    if df.shape != (n, m) or not all(dt.kind in "fi" for dt in df.dtypes):
        return None
    return df.to_numpy(np.float64)
