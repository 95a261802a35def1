"""ROS 2 CDR samples: the binary message encoding of lugretool's own MCAP logs.

Why CDR with a ros2msg schema rather than protobuf with a FileDescriptorSet
--------------------------------------------------------------------------
Both Foxglove and PlotJuggler open MCAP files of either kind with every field named, so the
choice rests on the layout:

- A message of float64 fields in CDR is a plain little-endian struct after a 4-byte
  encapsulation header: every message has the same size, and the fields sit at fixed offsets.
  Writing is one strided copy per column into a preallocated record array, reading is one
  ``numpy.frombuffer`` over the concatenated records of a chunk.
- Protobuf prefixes every field with a tag and, in proto3, leaves out fields equal to zero,
  so its messages differ in size and need a per-message parse.
- The ros2msg schema is a few lines of text (with units in its comments) that a user can read
  in either viewer; a FileDescriptorSet is a serialized protobuf blob.
- PlotJuggler reads ros2msg/cdr MCAP files with its built-in ROS message parser, without a ROS
  installation (older 3.x builds without it said "No parser available for encoding [cdr]";
  PlotJuggler 4 maps the cdr encoding to the ros2msg schema itself). Foxglove's ROS 2 support
  needs nothing installed either, and the stock ``mcap-ros2-support`` decoder reads them.

A message has one float64 (or float32) field per canonical signal, log time = publish time =
the sample's time. A sample has no header stamp; viewers plot against the log time. Its name is
one per definition (:func:`schema_name`): ``lugretool_msgs/msg/Sample`` and eight hex digits of
the definition, so that logs of different fields (a simulated run, a pre-sliding test, a
converted rig log, replay results) never share a schema name, which Foxglove and PlotJuggler
would merge; logs of the same fields share one. Files written before carry
``lugretool_msgs/msg/Sample`` for all of them, and read the same.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from lugretool.errors import LogError
from lugretool.signals import SIGNALS, UNITS

#: the 4-byte CDR encapsulation header: representation CDR_LE, options 0
CDR_LE_HEADER = bytes([0, 1, 0, 0])
#: MCAP message record head: opcode (1), record length (8), channel id (2), sequence (4),
#: log time (8), publish time (8)
MESSAGE_HEAD = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("lt", "<u8"), ("pt", "<u8")])
MESSAGE_HEAD_SIZE = MESSAGE_HEAD.itemsize  # 31
OP_MESSAGE = 0x05

# ROS 2 field names: lower case letter first, then lower case, digits and single underscores
_FIELD_NAME = re.compile(r"^(?!.*__)(?!.*_$)[a-z][a-z0-9_]*$")

#: fixed-size ROS 2 primitives -> numpy codes (little endian); size = alignment in CDR
ROS_PRIMITIVES = {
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


#: the float field types a sample may have, by ros2msg name
FLOAT_TYPES = {"float64": "<f8", "float32": "<f4"}


def sample_msgdef(names: Sequence[str], float_type: str = "float64") -> str:
    """The ros2msg definition of a sample with one ``float_type`` field per name (float64 or
    float32), units in comments.

    Raises
    ------
    LogError
        A name is not a valid ROS 2 field name.
    """
    lines = ["# lugretool bench sample: one control period, SI units; time is the MCAP log time"]
    for n in names:
        if not _FIELD_NAME.match(n):
            raise LogError(
                f"column {n!r} cannot be a ROS 2 message field (expected lower case letters, digits and "
                f"single underscores, starting with a letter); write it with message encoding json"
            )
        comment = f"  # {SIGNALS[n].description} [{UNITS[n]}]" if n in SIGNALS else ""
        lines.append(f"{float_type} {n}{comment}")
    return "\n".join(lines) + "\n"


def schema_name(msgdef: str, stem: str = "Sample", package: str = "lugretool_msgs/msg/") -> str:
    """The name of the message ``msgdef``: ``package``, ``stem`` and the first eight hex digits
    (upper case, as ROS 2 type names are CamelCase letters and digits) of the definition's
    SHA-1, e.g. ``lugretool_msgs/msg/Sample3F2A9C1D``: the same definition, the same name."""
    import hashlib

    return f"{package}{stem}{hashlib.sha1(msgdef.encode()).hexdigest()[:8].upper()}"


def nested_msgdef(groups: Mapping[str, Sequence[str]], comment: str, stem: str) -> tuple[str, dict[str, str]]:
    """A ros2msg definition of one float64 field per channel of each group, the groups as
    nested messages (``closed_loop.position``): ``groups`` maps a field name to its channels.

    Returns the definition and the name of each group's message. The CDR payload of float64
    fields is the same flat run of values whether they are nested or not (each aligned to 8
    bytes from the header), so :func:`fill_samples` writes it as for a flat sample.
    """
    subs, names = [], {}
    for group, channels in groups.items():
        body = sample_msgdef(list(channels)).split("\n", 1)[1]
        names[group] = schema_name(body, stem + "".join(part.title() for part in group.split("_")), "lugretool_msgs/")
        subs.append((names[group], body))
    lines = [f"# {comment}"]
    for group in groups:
        if not _FIELD_NAME.match(group):
            raise LogError(f"group {group!r} cannot be a ROS 2 message field")
        lines.append(f"{names[group]} {group}")
    text = "\n".join(lines) + "\n"
    for name, body in subs:
        text += "=" * 80 + f"\nMSG: {name}\n" + body
    return text, names


def payload_size(fields: int, float_type: str = "float64") -> int:
    """Bytes of one CDR sample of ``fields`` float values (header included). [B]"""
    return len(CDR_LE_HEADER) + np.dtype(FLOAT_TYPES[float_type]).itemsize * fields


def sample_rows(n: int, fields: int, lead: int = 0, float_type: str = "float64") -> np.ndarray:
    """Room for ``n`` samples of ``fields`` values, not yet filled (:func:`fill_samples` fills it):
    (n, lead + 4 + w k) uint8, C-contiguous, w = 8 (float64) or 4 (float32); row i holds sample
    i's CDR payload from byte ``lead``: the header ``00 01 00 00`` and the k values. Fields of one
    size need no padding: each one starts at a multiple of its size from the end of the header."""
    return np.empty((n, lead + payload_size(fields, float_type)), np.uint8)


def fill_samples(
    rows: np.ndarray, columns: Sequence[np.ndarray], start: int, stop: int, lead: int = 0, float_type: str = "float64"
) -> None:
    """Encode samples ``start:stop`` of ``columns`` into the same rows of ``rows`` (from
    :func:`sample_rows`); the MCAP writer calls it chunk by chunk, on its coding threads."""
    part = rows[start:stop]
    part[:, lead : lead + 4] = np.frombuffer(CDR_LE_HEADER, np.uint8)
    if not len(columns):
        return
    values = part[:, lead + 4 :].view(FLOAT_TYPES[float_type])  # rows strided by the record size
    # fill block by block so that each block of records is written while it is in cache
    count = stop - start
    for a in range(0, count, _BLOCK):
        b = min(a + _BLOCK, count)
        for j, col in enumerate(columns):
            values[a:b, j] = col[start + a : start + b]


_BLOCK = 2048  # records per cache block (~0.4 MB for 22 fields)


def fixed_layout(msgdef: str) -> np.dtype | None:
    """The numpy layout of a CDR payload of fixed-size primitive fields (header included), or
    None when the definition has anything else (strings, arrays, nested types).

    Fields are aligned to their own size, counted from the end of the 4-byte header.
    """
    names, formats, offsets = [], [], []
    offset = 0
    for raw in msgdef.split("\n"):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("==="):
            break
        parts = line.split()
        if "=" in line:  # a constant takes no space
            if parts[0] in ROS_PRIMITIVES:
                continue
            return None
        if len(parts) != 2 or parts[0] not in ROS_PRIMITIVES or parts[1] in names:
            return None
        code = ROS_PRIMITIVES[parts[0]]
        size = int(code[1])
        offset = (offset + size - 1) // size * size
        names.append(parts[1])
        formats.append("<" + code)
        offsets.append(4 + offset)
        offset += size
    if not names:
        return None
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 4 + offset})


def record_dtype(payload: np.dtype, length: int) -> np.dtype:
    """Layout of a whole MCAP message record (31-byte head + payload of ``length`` bytes)."""
    head, body = MESSAGE_HEAD.fields, payload.fields
    assert head is not None and body is not None
    names = [*head, "cdr0", "cdr1", *body]
    formats = [head[n][0] for n in head] + ["u1", "u1"] + [body[n][0] for n in body]
    offsets = [head[n][1] for n in head] + [MESSAGE_HEAD_SIZE, MESSAGE_HEAD_SIZE + 1]
    offsets += [MESSAGE_HEAD_SIZE + body[n][1] for n in body]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": MESSAGE_HEAD_SIZE + length})


def fixed_stride_offsets(raw: bytes, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Content offsets and lengths of a chunk made only of equal-size message records.

    ``offsets`` (sorted record starts, from the message indexes) must be 0, s, 2 s, ... with
    ``n s == len(raw)``; then one strided view checks every record's opcode and length field.
    Returns None when the chunk is anything else (the caller walks it record by record).
    """
    n = len(offsets)
    if n == 0 or len(raw) % n:
        return None
    stride = len(raw) // n
    if stride < MESSAGE_HEAD_SIZE or offsets[-1] != (n - 1) * stride:
        return None
    if not np.array_equal(offsets, np.arange(0, len(raw), stride, dtype=np.int64)):
        return None
    heads = np.frombuffer(raw, np.dtype({"names": ["op", "len"], "formats": ["u1", "<u8"], "itemsize": stride}))
    if not (np.all(heads["op"] == OP_MESSAGE) and np.all(heads["len"] == stride - 9)):
        return None
    return offsets + 9, np.full(n, stride - 9, np.int64)


class RecordPayloads(Sequence[bytes]):
    """Message payloads as a list-like view over blocks of fixed-size records: no bytes
    object per message, and no copy, until one is asked for."""

    def __init__(self, blocks: list[np.ndarray], order: np.ndarray | None = None) -> None:
        self._blocks = blocks  # (n_i, length) uint8 views
        self._order = order
        self._rows: np.ndarray | None = None

    def rows(self) -> np.ndarray:
        if self._rows is None:
            rows = np.concatenate(self._blocks) if len(self._blocks) > 1 else self._blocks[0]
            self._rows = rows if self._order is None else rows[self._order]
        return self._rows

    def __len__(self) -> int:
        return int(sum(b.shape[0] for b in self._blocks))

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [r.tobytes() for r in self.rows()[i]]
        return self.rows()[i].tobytes()

    def __iter__(self) -> Iterator[bytes]:
        for r in self.rows():
            yield r.tobytes()


def fixed_samples(
    scan: Any, channel: Any, schema: Any
) -> tuple[np.ndarray, dict[str, np.ndarray], RecordPayloads] | None:
    """Decode every message of a file holding one CDR channel of fixed-size records, vectorized.

    Every message block must be a run of equal-size records back to back (as the writer lays
    out a chunk); each block is viewed with ``numpy.frombuffer`` and every record's opcode,
    length, channel id and CDR header (little endian) is checked before a column is taken.

    Returns
    -------
    (log_time, columns, payloads) or None
        log_time : int64 [ns], sorted; columns : float64 per field; payloads : the raw
        payloads, lazily. None when the file is anything else (general path).
    """
    if channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
        return None
    try:
        layout = fixed_layout(schema.data.decode("utf-8"))
    except UnicodeDecodeError:
        return None
    if layout is None or not scan.blocks:
        return None
    length = int(scan.blocks[0].lengths[0])  # record content: 22-byte message head + payload
    if length - 22 < layout.itemsize:
        return None
    dt = record_dtype(layout, length - 22)
    stride = length + 9
    views = []
    for b in scan.blocks:
        o, lens = b.offsets, b.lengths
        n = len(o)
        if not np.all(lens == length) or (n > 1 and not np.all(np.diff(o) == stride)):
            return None
        start = int(o[0]) - 9
        if start < 0 or start + n * stride > len(b.buf):
            return None
        v = np.frombuffer(b.buf, dt, count=n, offset=start)
        ok = (
            np.all(v["op"] == OP_MESSAGE)
            and np.all(v["len"] == length)
            and np.all(v["cid"] == channel.id)
            and np.all(v["cdr0"] == 0)
            and np.all(v["cdr1"] == 1)
        )
        if not ok:
            return None
        views.append(v)
    total = int(sum(len(v) for v in views))
    t = np.empty(total, np.uint64)
    names = list(layout.names or ())
    fields = layout.fields
    assert fields is not None  # a structured layout
    # all float64 (or all float32), back to back after the header (lugretool's samples): one
    # transposing copy per chunk into a (fields, samples) block; otherwise one strided copy per field
    first = fields[names[0]][0]
    width = first.itemsize
    packed = first in (np.dtype("<f8"), np.dtype("<f4")) and all(
        fields[m][0] == first and fields[m][1] == 4 + width * i for i, m in enumerate(names)
    )
    block = np.empty((len(names), total), np.float64)
    columns = {name: block[i] for i, name in enumerate(names)}
    at = 0
    for v in views:  # one chunk at a time, every field while the chunk is in cache
        stop = at + len(v)
        t[at:stop] = v["lt"]
        if packed:
            rows8 = v.view(np.uint8).reshape(len(v), dt.itemsize)
            values = rows8[:, MESSAGE_HEAD_SIZE + 4 : MESSAGE_HEAD_SIZE + 4 + width * len(names)]
            block[:, at:stop] = values.view(first).T
        else:
            for name, col in columns.items():
                col[at:stop] = v[name]
        at = stop
    if total and int(t.max()) > np.iinfo(np.int64).max:
        return None
    t = t.view(np.int64)
    order = None
    if total > 1 and not np.all(t[1:] >= t[:-1]):
        order = np.argsort(t, kind="stable")
        t = t[order]
        columns = {name: col[order] for name, col in columns.items()}
    rows = [v.view(np.uint8).reshape(len(v), dt.itemsize)[:, MESSAGE_HEAD_SIZE:] for v in views]
    return t, columns, RecordPayloads(rows, order)
