"""What a walk over an MCAP file finds: schemas, channels, message blocks and chunks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lugretool.logs.mcap.format import MSG_HEAD_SIZE, gather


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
