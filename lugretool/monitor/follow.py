"""Following a recording in progress: an MCAP file that a recorder is still writing, or a
rosbag2 directory whose split files appear one after another.

A record is handed to the MCAP walk (:func:`lugretool.logs.mcap.scan.walk_records`, the walk of
every reader) only once all its bytes have landed: its 9-byte prefix gives its length, and the
follower waits until the file holds the whole record. A chunk's message indexes, which a writer
appends after the chunk, are handed over with it only once a record that is not an index follows
them (until then the chunk goes alone and its indexes later, as records the walk skips), so that
a half-written set of indexes is never taken for a damaged chunk. The data section ends at the
Data End record; the file is finished when the footer and the closing magic follow it. A file
that shrinks, or is replaced by another under its name, is an error naming it. A CRC mismatch
or damaged records stop the follower as they stop ``replay`` (a
:class:`~lugretool.errors.DamagedLogError`); with ``ignore_crc`` it reads past them as
``replay --ignore-crc`` does, and the scan's warnings say what was lost.
"""

from __future__ import annotations

import os
import re
import struct
import zlib
from collections.abc import Callable
from pathlib import Path

from lugretool._io import open_regular, read_text_checked
from lugretool.errors import DamagedLogError, LogError
from lugretool.logs.mcap.format import (
    MAGIC,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE_INDEX,
    RECORD_PREFIX_SIZE,
    Q,
)
from lugretool.logs.mcap.scan import walk_records
from lugretool.logs.mcap.scanned import McapScan, MessageBlock

#: bytes read from a file per poll at most (more when one record needs it), so that a monitor
#: started on a long recording catches up in bounded steps
READ_LIMIT = 64 << 20
#: footer record (prefix and 20 bytes) and the closing magic
_TAIL_SIZE = RECORD_PREFIX_SIZE + 20 + len(MAGIC)
#: how long [s] a split file of a rosbag2 directory may stand still, with a later split
#: already there, before it is taken as cut off (rosbag2 creates the next file before it
#: closes the previous one)
SPLIT_GRACE = 1.0


def complete_records(buf: bytes | bytearray, final: bool = False) -> tuple[int, int | None]:
    """How much of ``buf`` (records from its start) may be parsed now.

    Returns the offset after the last record that may be handed to the walk, and the offset of
    a Data End (or Footer) record at that point, if one starts there (the data section is over).
    Without ``final`` a chunk's trailing message indexes wait until a record that is not an
    index follows them; with it (the writer has stopped) every complete record goes.
    """
    p, n = 0, len(buf)
    while p + RECORD_PREFIX_SIZE <= n:
        op = buf[p]
        if op in (OP_DATA_END, OP_FOOTER):
            return p, p
        (length,) = Q.unpack_from(buf, p + 1)
        end = p + RECORD_PREFIX_SIZE + length
        if end > n:
            break
        if op == OP_CHUNK and not final:
            q = end
            while q + RECORD_PREFIX_SIZE <= n and buf[q] == OP_MESSAGE_INDEX:
                (size,) = Q.unpack_from(buf, q + 1)
                if q + RECORD_PREFIX_SIZE + size > n:
                    break
                q += RECORD_PREFIX_SIZE + size
            if q >= n or buf[q] == OP_MESSAGE_INDEX:
                return end, None  # its indexes may still be landing: the chunk alone for now
            p = q
            continue
        p = end
    return p, None


class McapFollower:
    """One MCAP file followed as it grows; :meth:`poll` returns the message blocks that landed.

    ``scan`` keeps what the walk found so far (schemas, channels, metadata); message blocks are
    handed out once and not kept.
    """

    def __init__(self, path: str | Path, ignore_crc: bool = False) -> None:
        self.path = Path(path)
        self.ignore_crc = ignore_crc
        self.scan = McapScan(path=str(self.path), size=0)
        self.fd: int | None = None
        self.identity: tuple[int, int] | None = None
        #: bytes read from the file so far
        self.read_to = 0
        #: bytes parsed (the readable part: every complete record before it)
        self.consumed = 0
        self.pending = bytearray()
        self.crc = 0
        self.messages = 0
        self.chunks = 0
        #: offset of the Data End record, once it landed
        self.data_end: int | None = None
        self.finished = False
        #: the last poll found new bytes
        self.grew = False

    @property
    def started(self) -> bool:
        return self.fd is not None

    def close(self) -> None:
        """Close the file (once it was opened)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def _check_identity(self) -> int:
        """The file's size; raise when it was removed, replaced or shrank."""
        assert self.fd is not None
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            raise LogError(f"{self.path}: the file was removed while it was being followed") from None
        except OSError as err:
            raise LogError(f"{self.path}: cannot read the file: {err.strerror or err}") from None
        if (st.st_dev, st.st_ino) != self.identity:
            raise LogError(
                f"{self.path}: the file was replaced by another one under the same name while it was being followed"
            )
        size = os.fstat(self.fd).st_size
        if size < self.read_to:
            raise LogError(
                f"{self.path}: the file shrank from {self.read_to} to {size} bytes while it was being followed"
            )
        return size

    def _read(self, size: int) -> bool:
        """Read what landed since the last poll (at most :data:`READ_LIMIT` beyond what the
        first incomplete record needs)."""
        assert self.fd is not None
        want = size - self.read_to
        if want <= 0:
            return False
        need = 0
        if len(self.pending) >= RECORD_PREFIX_SIZE:
            need = RECORD_PREFIX_SIZE + Q.unpack_from(self.pending, 1)[0] - len(self.pending)
        want = min(want, max(READ_LIMIT, need))
        data = os.pread(self.fd, want, self.read_to)
        self.read_to += len(data)
        self.pending += data
        return bool(data)

    def poll(self, final: bool = False) -> list[MessageBlock]:
        """The message blocks of the records that landed completely since the last poll; with
        ``final`` (the writer has stopped) every complete record left, message indexes too."""
        self.grew = False
        if self.finished:
            return []
        if self.fd is None:
            if not self.path.exists():
                return []
            self.fd = open_regular(self.path, LogError, "MCAP file")
            st = os.fstat(self.fd)
            self.identity = (st.st_dev, st.st_ino)
        size = self._check_identity()
        self.grew = self._read(size)
        if self.consumed == 0:
            if len(self.pending) < len(MAGIC):
                return []
            if bytes(self.pending[: len(MAGIC)]) != MAGIC:
                raise LogError(f"{self.path}: not an MCAP file (it does not start with the MCAP magic)")
            self._consume(len(MAGIC))
        if self.data_end is not None:
            self._check_finished()
            return []
        blocks: list[MessageBlock] = []
        while True:
            cut, end = complete_records(self.pending, final)
            if cut:
                piece = bytes(self.pending[:cut])
                walk_records(self.scan, piece, str(self.path), ignore_crc=self.ignore_crc, base=self.consumed)
                blocks.extend(self.scan.blocks)
                self.scan.blocks = []
                self.chunks = len(self.scan.chunks)
                self._consume(cut)
            if end is not None:
                self.data_end = self.consumed
                self._check_finished()
                break
            # one read's worth per poll; more only while no record is complete yet
            if cut or self.read_to >= size or not self._read(size):
                break
        self.messages += sum(len(b.offsets) for b in blocks)
        return blocks

    def _consume(self, count: int) -> None:
        self.crc = zlib.crc32(memoryview(self.pending)[:count], self.crc)
        del self.pending[:count]
        self.consumed += count

    def _check_finished(self) -> None:
        """Finished once the footer and the closing magic follow the data end; their CRCs
        are checked as a reader of the finished file checks them."""
        assert self.data_end is not None
        self._read(self._check_identity())
        tail = bytes(self.pending)
        n = len(tail)
        if n < _TAIL_SIZE or tail[n - len(MAGIC) :] != MAGIC:
            return
        at = n - _TAIL_SIZE
        if tail[at] != OP_FOOTER or Q.unpack_from(tail, at + 1)[0] != 20:
            return
        if tail[0] == OP_DATA_END and n >= RECORD_PREFIX_SIZE + 4:
            (stored,) = struct.unpack_from("<I", tail, RECORD_PREFIX_SIZE)
            self._check_crc(self.crc, stored, f"data section (up to byte {self.data_end})")
        summary_start, _, stored = struct.unpack_from("<QQI", tail, at + RECORD_PREFIX_SIZE)
        if stored:
            footer = self.data_end + at
            first = summary_start if self.data_end <= summary_start <= footer else footer
            crc = zlib.crc32(tail[first - self.data_end : at + RECORD_PREFIX_SIZE + 16])
            self._check_crc(crc, stored, f"summary (bytes {first} to {footer + RECORD_PREFIX_SIZE + 16})")
        self.finished = True

    def _check_crc(self, actual: int, stored: int, what: str) -> None:
        """As the reader of the finished file checks a CRC: an error, or with ``ignore_crc``
        a warning of the scan."""
        if not stored or actual == stored:
            return
        msg = f"{self.path}: CRC mismatch in the {what} (stored {stored:#010x}, computed {actual:#010x})"
        if not self.ignore_crc:
            raise DamagedLogError(msg)
        self.scan.damaged = True
        self.scan.warnings.append(f"{msg}, ignored")

    def describe(self) -> str:
        """Where the readable part ends, as ``lugretool logs recover`` says it."""
        state = "finished" if self.finished else "cut off (no footer)"
        return (
            f"{self.path}: {state}; {self.messages} messages from {self.chunks} complete chunks "
            f"(readable up to byte {self.consumed} of {self.read_to})"
        )


_LIST_ITEM = re.compile(r"^\s*-\s*(?:path:\s*)?(.+?)\s*$")


def _split_number(p: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)\.mcap$", p.name)
    return (int(m.group(1)) if m else -1, p.name)


def listed_files(directory: Path) -> list[str] | None:
    """The ``relative_file_paths`` of a complete ``metadata.yaml`` (the list and a line after
    it, the text ending in a newline), or None while it is missing or still being written."""
    meta = directory / "metadata.yaml"
    if not meta.is_file():
        return None
    text = read_text_checked(meta, error=LogError, what="rosbag2 metadata")
    if not text.endswith("\n"):
        return None
    listed: list[str] = []
    inside = False
    for line in text.splitlines():
        if re.match(r"^\s*relative_file_paths:\s*$", line):
            inside = True
            continue
        if inside:
            m = _LIST_ITEM.match(line)
            if not m:
                return listed or None
            listed.append(m.group(1).strip("'\""))
    return None


class BagFollower:
    """A rosbag2 directory followed as its split files appear: each split in order, the next
    once the previous is finished; the bag is finished when ``metadata.yaml`` is complete and
    lists exactly the files followed, every one of them finished."""

    def __init__(self, directory: str | Path, clock: Callable[[], float], ignore_crc: bool = False) -> None:
        self.directory = Path(directory)
        self.ignore_crc = ignore_crc
        self.files: list[McapFollower] = []
        self.current = 0
        self.finished = False
        self.clock = clock
        self._still_since: float | None = None

    def _discover(self) -> None:
        if not self.directory.is_dir():
            if self.files:
                raise LogError(f"{self.directory}: the bag directory was removed while it was being followed")
            return
        known = {f.path.name for f in self.files}
        for path in sorted(self.directory.glob("*.mcap"), key=_split_number):
            if path.name not in known:
                self.files.append(McapFollower(path, self.ignore_crc))

    @property
    def grew(self) -> bool:
        return any(f.grew for f in self.files)

    def poll(self, final: bool = False) -> list[tuple[McapFollower, list[MessageBlock]]]:
        self._discover()
        pieces = []
        while self.current < len(self.files):
            follower = self.files[self.current]
            blocks = follower.poll(final)
            if blocks:
                pieces.append((follower, blocks))
            if follower.finished:
                self.current += 1
                self._still_since = None
                continue
            later = self.current + 1 < len(self.files)
            if later and follower.started and not follower.grew:
                now = self.clock()
                if self._still_since is None:
                    self._still_since = now
                if final or now - self._still_since >= SPLIT_GRACE:
                    rest = follower.poll(final=True)  # a later split is there: this one was cut off
                    if rest:
                        pieces.append((follower, rest))
                    self.current += 1
                    self._still_since = None
                    continue
            elif follower.grew:
                self._still_since = None
            break
        listed = listed_files(self.directory)
        if listed is not None and self.current == len(self.files) and self.files:
            names = [f.path.name for f in self.files]
            if sorted(listed) == sorted(names):
                self.finished = True
        return pieces

    def close(self) -> None:
        """Close every split file."""
        for f in self.files:
            f.close()

    def describe(self) -> str:
        state = "finished" if self.finished else "not finished (metadata.yaml incomplete)"
        lines = [f"{self.directory}: {state}; {len(self.files)} files"]
        lines += [f.describe() for f in self.files if not f.finished]
        return "; ".join(lines)
