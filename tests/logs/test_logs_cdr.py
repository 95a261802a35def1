"""lugretool's binary MCAP logs: ROS 2 CDR messages with a ros2msg schema.

Expected values come from: the CDR layout derived by hand (OMG CDR little endian: the 4-byte
encapsulation header 00 01 00 00, then float64 values aligned to 8 bytes after the header), a
write-then-read round trip compared bit for bit, and the stock ``mcap`` reader with the stock
``mcap-ros2-support`` decoder run on the same file.
"""

from __future__ import annotations

import json
import re
import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from lugretool.errors import LogError
from lugretool.logs import cdr, iter_raw_messages, read_log, scan_mcap, write_log
from lugretool.logs.mcap import channel_data
from lugretool.logs.mcap.samples import McapChannelSpec, write_mcap, write_mcap_messages

NAMES = ["position", "velocity", "pressure_1", "pressure_2", "valve_command", "sigma0_hat", "mode"]


def _columns(n=3000, seed=1):
    rng = np.random.default_rng(seed)
    t = (1_700_000_000_000_000_000 + np.cumsum(rng.integers(900_000, 1_100_000, n))).astype(np.int64)
    cols = {k: rng.standard_normal(n) * 10.0 ** rng.integers(-6, 0) for k in NAMES}
    cols["pressure_1"] = rng.uniform(1e5, 7e5, n)
    cols["pressure_2"] = rng.uniform(1e5, 7e5, n)
    cols["valve_command"] = rng.uniform(-1, 1, n)
    # awkward values: NaN, signed zero, subnormal, extremes, a value with all mantissa bits set;
    # in an estimate, which has no physical limit (a 1.8e308 m/s velocity is refused on reading)
    cols["sigma0_hat"][:6] = [np.nan, -0.0, 5e-324, np.finfo(float).max, -np.finfo(float).tiny, np.nextafter(1.0, 2.0)]
    cols["mode"] = np.repeat([0.0, 1.0, 2.0], n // 3 + 1)[:n]
    return t, cols


def test_payload_bytes_derived_by_hand():
    rows = cdr.sample_rows(1, 2, lead=3)
    cdr.fill_samples(rows, [np.array([1.0]), np.array([-2.5])], 0, 1, 3, "float64")
    assert rows.shape == (1, 3 + 4 + 16)
    # 00 01 00 00 (CDR_LE, options 0), then IEEE 754 little endian 1.0 and -2.5
    assert rows[0, 3:].tobytes() == b"\x00\x01\x00\x00" + struct.pack("<d", 1.0) + struct.pack("<d", -2.5)
    assert cdr.payload_size(22) == 180


def test_schema_text_and_layout():
    text = cdr.sample_msgdef(["position", "pressure_1"])
    assert "float64 position  # measured piston position [m]" in text
    assert "float64 pressure_1  # absolute pressure in chamber 1 [Pa]" in text
    dt = cdr.fixed_layout(text)
    assert dt.names == ("position", "pressure_1")
    assert [dt.fields[n][1] for n in dt.names] == [4, 12] and dt.itemsize == 20
    # CDR alignment of mixed types, derived by hand: uint8 at 0, int32 at 4, float64 at 8, int16 at 16
    mixed = cdr.fixed_layout("uint8 a\nint32 b\nfloat64 c\nint16 d\nint32 K=3\n")
    assert [mixed.fields[n][1] - 4 for n in mixed.names] == [0, 4, 8, 16]
    assert cdr.fixed_layout("string s\n") is None and cdr.fixed_layout("float64[] v\n") is None
    with pytest.raises(LogError, match="ROS 2 message field"):
        cdr.sample_msgdef(["Position"])


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_round_trip_bit_exact(tmp_path, compression):
    t, cols = _columns()
    params = {"plant": {"mass": 1.25, "bore": 0.032}, "controller": {"kp": 3.0}, "run": {"gain_set": 5}}
    p = tmp_path / "run.mcap"
    write_log({"time_ns": t, **cols}, p, parameters=params, chunk_size=16384, compression=compression)
    scan = scan_mcap(p)
    assert scan.profile == "ros2" and len(scan.chunks) > 10
    assert {c.compression for c in scan.chunks} == {compression}
    (ch,) = scan.channels.values()
    assert ch.message_encoding == "cdr" and scan.schemas[ch.schema_id].encoding == "ros2msg"
    assert isinstance(channel_data(scan)[ch.topic].payloads, cdr.RecordPayloads)  # the vectorized path
    log = read_log(p)
    assert log.time_ns.tolist() == t.tolist()
    for k, v in cols.items():
        assert log[k].view(np.int64).tolist() == v.view(np.int64).tolist()  # bit for bit, NaN and -0.0 too
    assert log.parameters == params
    assert log.warnings == []


def test_stock_ros2_decoder_reads_the_same_values(tmp_path):
    t, cols = _columns(800)
    p = tmp_path / "run.mcap"
    write_log({"time_ns": t, **cols}, p, parameters={"plant": {"mass": 2.0}}, chunk_size=8192)
    got = []
    with open(p, "rb") as f:
        r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = r.get_summary()
        assert summary.statistics.message_count == len(t)
        assert len(summary.chunk_indexes) > 1
        (schema,) = summary.schemas.values()
        assert schema.name == cdr.schema_name(schema.data.decode()) and schema.encoding == "ros2msg"
        assert re.fullmatch(r"lugretool_msgs/msg/Sample[0-9A-F]{8}", schema.name)
        for _s, _c, m, d in r.iter_decoded_messages(log_time_order=False):
            got.append((m.log_time, m.publish_time, [getattr(d, k) for k in NAMES]))
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        assert r.get_header().profile == "ros2"
    assert [g[0] for g in got] == t.tolist() and all(g[0] == g[1] for g in got)
    ref = np.array([g[2] for g in got])
    for j, k in enumerate(NAMES):
        assert ref[:, j].view(np.int64).tolist() == cols[k].view(np.int64).tolist()
    assert json.loads(meta["lugretool.parameters"]["json"]) == {"plant": {"mass": 2.0}}


def test_raw_messages_agree_with_stock_reader(tmp_path):
    # conformance of the written structure: the tolerant walk and the stock indexed reader
    # (chunk indexes, message indexes, CRCs) see the same messages
    t, cols = _columns(500)
    p = tmp_path / "run.mcap"
    write_log({"time_ns": t, **cols}, p, chunk_size=4096)
    ours = [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data) for m in iter_raw_messages(p)]
    with open(p, "rb") as f:
        stock = [
            (m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)
            for _s, _c, m in make_reader(f, validate_crcs=True).iter_messages()
        ]
    assert ours == stock
    assert [s[1] for s in ours] == list(range(500))
    assert all(len(s[4]) == cdr.payload_size(len(NAMES)) for s in ours)


def test_json_still_written_on_request_and_read(tmp_path):
    t, cols = _columns(300)
    p = tmp_path / "j.mcap"
    write_log({"time_ns": t, **cols}, p, message_encoding="json")
    (ch,) = scan_mcap(p).channels.values()
    assert ch.message_encoding == "json"
    log = read_log(p)
    ok = ~np.isnan(cols["position"])
    assert log["position"][ok].tolist() == cols["position"][ok].tolist()


def test_general_path_when_records_differ(tmp_path):
    # a CDR file whose messages are not all the same size: the per-message decoder reads it
    msgdef = b"float64 position\n"
    good = b"\x00\x01\x00\x00" + struct.pack("<d", 0.25)
    padded = good + b"\x00\x00\x00\x00"  # trailing padding, as some DDS writers add
    p = tmp_path / "mixed.mcap"
    with open(p, "wb") as f:
        spec = McapChannelSpec("/s", "cdr", "m/msg/S", "ros2msg", msgdef)
        write_mcap_messages(f, [spec], [(0, 10, 10, good), (0, 20, 20, padded), (0, 30, 30, good)])
    scan = scan_mcap(p)
    assert cdr.fixed_samples(scan, *_channel_and_schema(scan)) is None
    assert read_log(p, ["position=/s.position"])["position"].tolist() == [0.25, 0.25, 0.25]


def test_fast_path_declines_a_big_endian_record(tmp_path):
    t, cols = _columns(50)
    p = tmp_path / "run.mcap"
    write_log({"time_ns": t, **cols}, p, compression="")
    data = bytearray(p.read_bytes())
    scan = scan_mcap(p)
    block = scan.blocks[0]
    at = data.find(bytes(block.buf[block.offsets[3] : block.offsets[3] + block.lengths[3]]))
    data[at + 22 + 1] = 0  # representation CDR_BE in message 3
    q = tmp_path / "be.mcap"
    q.write_bytes(bytes(data))
    scan = scan_mcap(q, ignore_crc=True)
    assert cdr.fixed_samples(scan, *_channel_and_schema(scan)) is None


def _channel_and_schema(scan):
    (ch,) = scan.channels.values()
    return ch, scan.schemas[ch.schema_id]


def test_writer_rejects_what_cdr_cannot_carry(tmp_path):
    t = np.arange(3, dtype=np.int64)
    with pytest.raises(LogError, match=r"'position', sample 1: inf"):
        write_mcap(t, {"position": np.array([0.0, np.inf, 1.0])}, tmp_path / "a.mcap")
    with pytest.raises(LogError, match="has 2 samples, time has 3"):
        write_mcap(t, {"position": np.zeros(2)}, tmp_path / "a.mcap")
    with pytest.raises(LogError, match="ROS 2 message field"):
        write_mcap(t, {"Bad Name": np.zeros(3)}, tmp_path / "a.mcap")
    assert list(tmp_path.iterdir()) == []


def test_fast_path_on_mixed_fixed_fields(tmp_path):
    # int32 at 0, then float64 aligned to 8 (4 bytes of padding), derived by hand
    msgdef = b"int32 count\nfloat64 position\n"
    payloads = [b"\x00\x01\x00\x00" + struct.pack("<i4xd", i - 2, 0.125 * i) for i in range(40)]
    p = tmp_path / "mixed.mcap"
    with open(p, "wb") as f:
        spec = McapChannelSpec("/s", "cdr", "m/msg/S", "ros2msg", msgdef)
        write_mcap_messages(
            f, [spec], [(0, 10 * (i + 1), 10 * (i + 1), d) for i, d in enumerate(payloads)], chunk_size=256
        )
    scan = scan_mcap(p)
    t, columns, raw = cdr.fixed_samples(scan, *_channel_and_schema(scan))
    assert t.tolist() == [10 * (i + 1) for i in range(40)]
    assert columns["count"].tolist() == [i - 2.0 for i in range(40)]
    assert columns["position"].tolist() == [0.125 * i for i in range(40)]
    assert list(raw) == payloads


def test_message_indexes_point_at_their_messages(tmp_path):
    # conformance of the indexes the writer emits, read with the stock record reader: every
    # MessageIndex entry after a chunk names the offset of a message record with that log time
    import zstandard
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader

    t, cols = _columns(700)
    p = tmp_path / "run.mcap"
    write_log({"time_ns": t, **cols}, p, chunk_size=8192)
    raw = b""
    seen = 0
    with open(p, "rb") as f:
        for record in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
            if isinstance(record, Chunk):
                raw = zstandard.ZstdDecompressor().decompress(record.data, max_output_size=record.uncompressed_size)
            elif isinstance(record, MessageIndex):
                for log_time, offset in record.records:
                    op, _length, cid, _seq, lt = struct.unpack_from("<BQHIQ", raw, offset)
                    assert (op, cid, lt) == (0x05, record.channel_id, log_time)
                    seen += 1
    assert seen == 700


def _float32_columns(n=3000):
    t, cols = _columns(n)
    cols["sigma0_hat"][3] = 3.0e38  # the float64 maximum is beyond float32; 3e38 is within it
    return t, cols


def test_float32_fields_round_trip_as_their_float32_rounding(tmp_path):
    t, cols = _float32_columns()
    p = tmp_path / "run32.mcap"
    write_log({"time_ns": t, **cols}, p, chunk_size=16384, float_type="float32")
    scan = scan_mcap(p)
    (ch,) = scan.channels.values()
    text = scan.schemas[ch.schema_id].data.decode()
    assert "float32 position  # measured piston position [m]" in text and "float64" not in text
    # 4-byte header + 4 bytes per field, derived by hand; each chunk's records are 31-byte heads
    # plus that payload
    assert cdr.fixed_layout(text).itemsize == 4 + 4 * len(NAMES) == cdr.payload_size(len(NAMES), "float32")
    assert isinstance(channel_data(scan)[ch.topic].payloads, cdr.RecordPayloads)  # the vectorized path
    log = read_log(p)
    assert log.time_ns.tolist() == t.tolist()
    for k, v in cols.items():
        expected = v.astype(np.float32).astype(np.float64)  # IEEE round to nearest, NaN and -0.0 kept
        assert log[k].view(np.int64).tolist() == expected.view(np.int64).tolist()


def test_stock_ros2_decoder_reads_float32_fields(tmp_path):
    t, cols = _float32_columns(400)
    p = tmp_path / "run32.mcap"
    write_log({"time_ns": t, **cols}, p, chunk_size=4096, float_type="float32")
    with open(p, "rb") as f:
        got = [
            [getattr(d, k) for k in NAMES]
            for _s, _c, _m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        ]
    ref = np.array(got)
    for j, k in enumerate(NAMES):
        expected = cols[k].astype(np.float32).astype(np.float64)
        assert ref[:, j].view(np.int64).tolist() == expected.view(np.int64).tolist()


def test_float32_refuses_what_it_cannot_hold(tmp_path):
    t, cols = _columns(50)  # sigma0_hat holds the float64 maximum
    with pytest.raises(LogError, match=r"'sigma0_hat', sample 3: .* beyond the float32 range"):
        write_log({"time_ns": t, **cols}, tmp_path / "a.mcap", float_type="float32")
    t, cols = _float32_columns(50)
    for name, encoding in (("a.csv", "cdr"), ("b.parquet", "cdr"), ("c.mcap", "json")):
        with pytest.raises(LogError, match="only MCAP logs with cdr messages can store float32"):
            write_log({"time_ns": t, **cols}, tmp_path / name, float_type="float32", message_encoding=encoding)
        assert not (tmp_path / name).exists()


def test_chunks_coded_on_threads_are_the_chunks_coded_inline(tmp_path, monkeypatch):
    """Compressing (and decompressing) chunks on several threads changes nothing in the file or
    in what is read: the same bytes as one thread, the same columns."""
    from lugretool.logs.mcap import threads

    t, cols = _columns()
    files = {}
    for count in (1, 4):
        monkeypatch.setattr(threads, "MAX_THREADS", count)
        monkeypatch.setattr("lugretool.executor.available_cores", lambda: 4)
        p = tmp_path / f"t{count}.mcap"
        write_log({"time_ns": t, **cols}, p, chunk_size=16384)
        files[count] = (p.read_bytes(), read_log(p))
    assert files[1][0] == files[4][0]
    for k in cols:
        assert files[1][1][k].view(np.int64).tolist() == files[4][1][k].view(np.int64).tolist()


def test_a_damaged_chunk_reads_the_same_on_threads_as_inline(tmp_path, monkeypatch):
    """A chunk in the middle whose compressed bytes are garbage: the strict read names the same
    chunk, and ``ignore_crc`` keeps the same messages of the other chunks, whether chunks are
    decompressed ahead on threads or one by one in the walk."""
    from lugretool.logs.mcap import threads

    t, cols = _columns()
    p = tmp_path / "run.mcap"
    write_log({"time_ns": t, **cols}, p, chunk_size=16384)
    chunks = scan_mcap(p).chunks
    assert len(chunks) > 5
    data = bytearray(p.read_bytes())
    middle = chunks[len(chunks) // 2]
    start = middle.start + middle.length // 2
    data[start : start + 64] = bytes(64)  # inside its compressed data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    outcomes = {}
    for count in (1, 4):
        monkeypatch.setattr(threads, "MAX_THREADS", count)
        monkeypatch.setattr("lugretool.executor.available_cores", lambda: 4)
        with pytest.raises(LogError) as err:
            scan_mcap(bad)
        kept = scan_mcap(bad, ignore_crc=True)
        times = [m.log_time for m in iter_raw_messages(bad, ignore_crc=True)]
        outcomes[count] = (str(err.value), times, kept.warnings)
    assert f"chunk at byte {middle.start}" in outcomes[1][0]
    assert outcomes[1] == outcomes[4]
    assert 0 < len(outcomes[1][1]) < len(t)  # the other chunks' messages are kept
