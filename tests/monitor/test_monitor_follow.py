"""Following a growing MCAP file: only complete records are parsed, whatever the byte at which
the writer's last write stopped; the messages are those of the finished file (a round trip
through the readers' own walk, :func:`lugretool.logs.iter_raw_messages`); a file replaced or
shrunk under its name is an error naming it."""

from __future__ import annotations

import io
import os

import numpy as np
import pytest

from lugretool.errors import LogError
from lugretool.logs import iter_raw_messages
from lugretool.logs.mcap.format import MSG_HEAD, MSG_HEAD_SIZE, RECORD_PREFIX_SIZE, Q
from lugretool.logs.mcap.write import McapChannelSpec, write_mcap_messages
from lugretool.monitor.follow import McapFollower, complete_records
from lugretool.monitor.record import recorder_pieces


def _three_channels(compression: str = "zstd", messages: int = 300) -> bytes:
    """Three JSON channels interleaved, small chunks: each chunk has three message indexes."""
    specs = [McapChannelSpec(f"/c{i}", "json") for i in range(3)]
    msgs = [(i % 3, 1000 + 10 * i, 1000 + 10 * i, f'{{"v":{i}}}'.encode()) for i in range(messages)]
    f = io.BytesIO()
    write_mcap_messages(f, specs, msgs, compression=compression, chunk_size=700)
    return f.getvalue()


def _stock_writer(chunked: bool, compression: str) -> bytes:
    """A file of the ``mcap`` package's own writer (unchunked messages, or lz4/uncompressed chunks)."""
    from mcap.writer import CompressionType, Writer

    f = io.BytesIO()
    kind = {"lz4": CompressionType.LZ4, "": CompressionType.NONE}[compression]
    w = Writer(f, chunk_size=512, compression=kind, use_chunking=chunked, enable_data_crcs=True)
    w.start(profile="", library="test")
    schema = w.register_schema("s", "jsonschema", b"{}")
    channels = [w.register_channel(f"/t{i}", "json", schema) for i in range(2)]
    for i in range(200):
        w.add_message(channels[i % 2], 5000 + 7 * i, f'{{"x":{i}}}'.encode(), 5000 + 7 * i)
    w.finish()
    return f.getvalue()


def _messages(blocks, scan) -> list[tuple]:
    out = []
    for b in blocks:
        for off, ln in zip(b.offsets.tolist(), b.lengths.tolist(), strict=True):
            cid, seq, lt, _ = MSG_HEAD.unpack_from(b.buf, off)
            out.append((scan.channels[cid].topic, seq, lt, bytes(b.buf[off + MSG_HEAD_SIZE : off + ln])))
    return out


def _record_starts(data: bytes) -> list[int]:
    starts, p = [], 8
    while p + RECORD_PREFIX_SIZE <= len(data) - 8:
        starts.append(p)
        p += RECORD_PREFIX_SIZE + Q.unpack_from(data, p + 1)[0]
    return starts


def _follow_in_pieces(tmp_path, data: bytes, cuts) -> tuple[McapFollower, list[tuple]]:
    path = tmp_path / "growing.mcap"
    path.write_bytes(b"")
    follower = McapFollower(path)
    got: list[tuple] = []
    with open(path, "ab") as f:
        last = 0
        for cut in [*sorted(set(cuts)), len(data)]:
            f.write(data[last:cut])
            f.flush()
            last = cut
            got += _messages(follower.poll(), follower.scan)
    return follower, got


@pytest.mark.parametrize(
    "make",
    [
        lambda: _three_channels("zstd"),
        lambda: _three_channels(""),
        lambda: _stock_writer(True, "lz4"),
        lambda: _stock_writer(False, ""),
    ],
    ids=["zstd chunks, 3 indexes each", "uncompressed chunks", "mcap writer lz4", "mcap writer unchunked"],
)
def test_a_file_grown_at_any_byte_yields_the_finished_files_messages(tmp_path, make):
    data = make()
    expected = [(m.topic, m.sequence, m.log_time, m.data) for m in iter_raw_messages(io_path(tmp_path, data))]
    assert len(expected) >= 200
    # every record boundary, one byte either side of it, and random bytes
    starts = _record_starts(data)
    cuts = [c + d for c in starts for d in (-1, 0, 1, 5, 9, 10)] + np.random.default_rng(1).integers(
        1, len(data), 200
    ).tolist()
    follower, got = _follow_in_pieces(tmp_path, data, [c for c in cuts if 0 < c < len(data)])
    assert got == expected
    assert follower.finished
    assert follower.messages == len(expected)


def io_path(tmp_path, data: bytes):
    path = tmp_path / "finished.mcap"
    path.write_bytes(data)
    return path


def test_a_chunk_waits_for_its_indexes_or_goes_alone():
    """A chunk followed by two of its three message indexes is handed over alone (its indexes
    may still be landing); once a record that is not an index follows, with its indexes."""
    data = _three_channels("zstd")
    pieces = recorder_pieces(data)
    head, first_chunk, second_chunk = pieces[0][1], pieces[1][1], pieces[2][1]
    chunk_length = RECORD_PREFIX_SIZE + Q.unpack_from(first_chunk, 1)[0]
    indexes = _record_starts(b"\0" * 8 + first_chunk + b"\0" * 8)
    assert len(indexes) == 4  # the chunk and three message indexes
    partial = first_chunk[: indexes[3] - 8]  # the chunk and two of its indexes
    assert complete_records(partial) == (chunk_length, None)
    assert complete_records(first_chunk) == (chunk_length, None)  # nothing after the indexes yet
    assert complete_records(first_chunk + second_chunk[:1]) == (len(first_chunk), None)
    assert complete_records(first_chunk, final=True) == (len(first_chunk), None)
    assert head.startswith(b"\x89MCAP0\r\n")


def test_a_replaced_or_shrunk_file_is_an_error_naming_it(tmp_path):
    data = _three_channels("zstd")
    path = tmp_path / "rec.mcap"
    path.write_bytes(data[: len(data) // 2])
    follower = McapFollower(path)
    assert follower.poll()
    other = tmp_path / "other.mcap"
    other.write_bytes(data)
    os.replace(other, path)
    with pytest.raises(LogError, match=r"rec\.mcap: the file was replaced by another one"):
        follower.poll()
    follower.close()

    path.write_bytes(data[: len(data) // 2])
    follower = McapFollower(path)
    follower.poll()
    with open(path, "r+b") as f:
        f.truncate(len(data) // 4)
    with pytest.raises(LogError, match=rf"rec\.mcap: the file shrank from {len(data) // 2} to {len(data) // 4} bytes"):
        follower.poll()
    follower.close()

    path.unlink()
    follower = McapFollower(path)
    assert follower.poll() == [] and not follower.started  # not there yet: wait for it
    path.write_bytes(b"not an mcap file at all")
    with pytest.raises(LogError, match="not an MCAP file"):
        follower.poll()


def test_a_damaged_chunk_in_a_growing_file_is_refused_as_the_reader_refuses_it(tmp_path):
    data = bytearray(_three_channels(""))
    chunk = next(p for p in _record_starts(bytes(data)) if data[p] == 0x06)  # the first chunk
    data[chunk + RECORD_PREFIX_SIZE + 40] ^= 0xFF  # a byte of its records: its CRC no longer matches
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    with pytest.raises(LogError) as offline:
        list(iter_raw_messages(tmp_path / "bad.mcap"))
    path = tmp_path / "growing.mcap"
    path.write_bytes(bytes(data))
    follower = McapFollower(path)
    with pytest.raises(LogError) as live:
        follower.poll()
    assert "CRC mismatch" in str(offline.value) and "CRC mismatch" in str(live.value)
