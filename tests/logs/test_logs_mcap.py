"""MCAP reading, writing, truncation recovery and CRCs.

Expected values come from: the MCAP conformance suite's expected JSON (tests/data/
mcap-conformance, MIT, Foxglove), the rosbag2 bags' metadata.yaml (tests/data/rosbag2,
Apache-2.0), the stock ``mcap`` reader run on the same file, or the intact file's own chunk
index.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from lugretool.errors import LogError
from lugretool.logs import (
    iter_raw_messages,
    log_info,
    read_log,
    recover_mcap,
    scan_mcap,
    write_log,
)
from lugretool.logs.mcap.samples import McapChannelSpec, write_mcap_messages

DATA = Path(__file__).parents[1] / "data"
CONFORMANCE = sorted((DATA / "mcap-conformance").glob("*/*.mcap"))
ROSBAG = DATA / "rosbag2"


def _expected_messages(json_path: Path) -> list[tuple[str, int, bytes]]:
    records = json.loads(json_path.read_text())["records"]
    topics = {}
    out = []
    for r in records:
        f = dict(r["fields"])
        if r["type"] == "Channel":
            topics[f["channel_id"] if "channel_id" in f else f["id"]] = f["topic"]
        elif r["type"] == "Message":
            out.append((topics[f["channel_id"]], int(f["log_time"]), bytes(int(x) for x in f["data"])))
    return out


def test_conformance_subset_is_there():
    assert len(CONFORMANCE) >= 50


@pytest.mark.parametrize("path", CONFORMANCE, ids=lambda p: p.stem)
def test_conformance_messages(path):
    # expected: the suite's <Base>/<Variant>.json next to the file
    expected = _expected_messages(path.with_suffix(".json"))
    got = [(m.topic, m.log_time, m.data) for m in iter_raw_messages(path)]
    assert got == expected
    scan = scan_mcap(path)
    assert scan.finished and not scan.truncated


@pytest.mark.parametrize("path", CONFORMANCE, ids=lambda p: p.stem)
def test_conformance_read_log(path):
    expected = _expected_messages(path.with_suffix(".json"))
    if not expected:
        with pytest.raises(LogError, match="no messages"):
            read_log(path, ["position=example.x"])
    else:
        # the suite's channels use made-up encodings ("a"), which read_log must name
        with pytest.raises(LogError, match=r"unsupported message encoding 'a'.*|channel"):
            read_log(path, ["position=example.x"])


def _metadata(bag: Path) -> dict:
    text = (bag / "metadata.yaml").read_text()
    count = int(re.search(r"^  message_count: (\d+)", text, re.M).group(1))
    start = int(re.search(r"starting_time:\n\s+nanoseconds_since_epoch: (\d+)", text).group(1))
    per_topic = dict(re.findall(r"name: (\S+)\n(?:.*\n)*?\s+message_count: (\d+)", text))
    return {"count": count, "start": start, "topics": {k: int(v) for k, v in per_topic.items()}}


@pytest.mark.parametrize("bag", sorted(p for p in ROSBAG.iterdir() if p.is_dir()), ids=lambda p: p.name)
def test_rosbag2_counts_and_start(bag):
    meta = _metadata(bag)
    (mcap,) = bag.glob("*.mcap")
    msgs = list(iter_raw_messages(mcap))
    assert len(msgs) == meta["count"]  # metadata.yaml message_count
    assert min(m.log_time for m in msgs) == meta["start"]  # starting_time
    info = log_info(mcap)
    by_topic = {c["name"]: c["messages"] for c in info["channels"]}
    for topic, n in meta["topics"].items():
        assert by_topic.get(topic, 0) == n


def test_rosbag2_basic_types_mapped():
    path = ROSBAG / "cdr_test" / "cdr_test_0.mcap"
    log = read_log(path, ["position=/test_topic.float64_value", "position=mm", "force=/test_topic.int32_value"])
    # reference: the stock reader with the ROS 2 decoder on the same file
    from mcap_ros2.decoder import DecoderFactory

    ref = []
    with open(path, "rb") as f:
        for _s, _ch, m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/test_topic"]
        ):
            ref.append((m.log_time, d.float64_value, d.int32_value))
    ref.sort()
    assert len(log) == 3  # metadata.yaml: /test_topic message_count 3
    assert log.time_ns.tolist() == [r[0] for r in ref]
    assert log["position"].tolist() == [r[1] * 1e-3 for r in ref]
    assert log["force"].tolist() == [float(r[2]) for r in ref]
    assert log.channel_map["force"] == "/test_topic.int32_value"


def test_rosbag2_arrays_generic_decoder():
    path = ROSBAG / "cdr_test" / "cdr_test_0.mcap"
    from mcap_ros2.decoder import DecoderFactory

    ref = []
    with open(path, "rb") as f:
        for _s, _c, m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/array_topic"]
        ):
            ref.append((m.log_time, d.float64_values[1]))
    ref.sort()
    log = read_log(path, ["force=/array_topic.float64_values[1]"])
    assert log["force"].tolist() == [r[1] for r in ref]


def test_zstd_bag_with_string_messages_cannot_be_mapped_to_numbers():
    path = ROSBAG / "talker" / "talker.mcap"
    with pytest.raises(LogError, match="/topic"):
        read_log(path, ["position=/topic.data"])


def test_unknown_suffix():
    with pytest.raises(LogError, match=r"\.mcap"):
        read_log("x.bag")


# ----------------------------------------------------------------------- writing, round trip


def _log_columns(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    t = (1_700_000_000_000_000_000 + np.cumsum(rng.integers(900_000, 1_100_000, n))).astype(np.int64)
    cols = {
        "position": rng.uniform(0, 0.1, n),
        "pressure_1": rng.uniform(1e5, 6e5, n),
        "pressure_2": rng.uniform(1e5, 6e5, n),
        "valve_command": rng.uniform(-1, 1, n),
        "force": rng.standard_normal(n) * 1e-3,
    }
    cols["valve_command"][7] = np.nan
    return t, cols


def test_mcap_round_trip_exact_and_stock_reader(tmp_path):
    t, cols = _log_columns()
    p = tmp_path / "run.mcap"
    params = {"plant": {"mass": 1.25, "bore": 0.032}, "controller": {"kp": 3.0}}
    write_log({"time_ns": t, **cols}, p, parameters=params, chunk_size=8192, message_encoding="json")
    log = read_log(p)
    assert log.time_ns.tolist() == t.tolist()
    for k, v in cols.items():
        assert np.array_equal(log[k], v, equal_nan=True)
        assert log[k].view(np.int64)[~np.isnan(v)].tolist() == v.view(np.int64)[~np.isnan(v)].tolist()  # bit-exact
    assert log.parameters == params
    assert log.recovered is None and log.warnings == []
    # the stock reader, with CRC validation, reads the same messages and metadata
    with open(p, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        summary = r.get_summary()
        assert summary.statistics.message_count == len(t)
        assert len(summary.chunk_indexes) > 1
        got = [(m.log_time, m.publish_time, json.loads(m.data)) for _s, _c, m in r.iter_messages(log_time_order=False)]
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    assert [g[0] for g in got] == t.tolist()
    assert all(g[0] == g[1] for g in got)
    assert got[7][2]["valve_command"] is None
    assert [g[2]["position"] for g in got] == cols["position"].tolist()
    assert json.loads(meta["lugretool.parameters"]["json"]) == params


def test_mcap_writer_is_atomic(tmp_path, monkeypatch):
    t, cols = _log_columns(50)
    p = tmp_path / "a.mcap"
    write_log({"time_ns": t, **cols}, p)
    before = p.read_bytes()
    import lugretool.logs.mcap.samples as mw

    def boom(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(mw, "write_mcap_messages", boom)
    with pytest.raises(RuntimeError):
        write_log({"time_ns": t, **cols}, p)
    assert p.read_bytes() == before
    assert [x.name for x in tmp_path.iterdir()] == ["a.mcap"]


def test_lz4_and_uncompressed_chunks(tmp_path):
    t, cols = _log_columns(300)
    for comp in ("lz4", ""):
        p = tmp_path / f"c{comp}.mcap"
        write_log({"time_ns": t, **cols}, p, compression=comp, chunk_size=4096)
        assert {c.compression for c in scan_mcap(p).chunks} == {comp}
        assert np.array_equal(read_log(p)["force"], cols["force"])


def test_unknown_encoding_names_channel(tmp_path):
    p = tmp_path / "u.mcap"
    with open(p, "wb") as f:
        write_mcap_messages(f, [McapChannelSpec("/weird", "msgpack")], [(0, 1, 1, b"\x01")])
    with pytest.raises(LogError, match=r"/weird.*msgpack"):
        read_log(p, ["position=/weird.x"])


def test_schemaless_json_and_alignment(tmp_path):
    p = tmp_path / "two.mcap"
    fast = [(0, 1_000_000 * i, 1_000_000 * i, json.dumps({"q": [i * 1e-3, 0]}).encode()) for i in range(101)]  # 1 kHz
    slow = [
        (1, 10_000_000 * i + 5_000_000, 0, json.dumps({"p": {"bar": 1.0 + i}}).encode()) for i in range(10)
    ]  # 100 Hz, 5 ms offset
    with open(p, "wb") as f:
        write_mcap_messages(
            f,
            [McapChannelSpec("/joint_states", "json"), McapChannelSpec("/pressure", "json", "P", "jsonschema", b"{}")],
            fast + slow,
            chunk_size=512,
        )
    log = read_log(p, ["position=/joint_states.q[0]", "pressure_1=/pressure.p.bar", "pressure_1=bar"])
    # base: the 1 kHz stream, trimmed to the span the 100 Hz one covers (5 ms .. 95 ms)
    assert log.time_ns[0] == 5_000_000 and log.time_ns[-1] == 95_000_000
    assert len(log) == 91
    np.testing.assert_allclose(log["position"], log.time_ns * 1e-9 * 1.0)
    # linear interpolation: 1 bar at 5 ms, 2 bar at 15 ms -> 1.5 bar at 10 ms
    i = int(np.flatnonzero(log.time_ns == 10_000_000)[0])
    assert log["pressure_1"][i] == pytest.approx(1.5e5)
    # fixed rate instead
    log2 = read_log(p, ["position=/joint_states.q[0]", "pressure_1=/pressure.p.bar", "pressure_1=bar"], rate=50.0)
    assert log2.time_ns.tolist() == [5_000_000 + 20_000_000 * k for k in range(5)]
    log3 = read_log(
        p, ["position=/joint_states.q[0]", "pressure_1=/pressure.p.bar", "pressure_1=bar"], base="pressure_1"
    )
    assert len(log3) == 10


def test_protobuf_messages(tmp_path):
    from google.protobuf.wrappers_pb2 import DoubleValue
    from mcap_protobuf.writer import Writer

    p = tmp_path / "pb.mcap"
    with open(p, "wb") as f, Writer(f) as w:
        for i in range(20):
            w.write_message("/force", DoubleValue(value=0.5 * i), log_time=i * 10_000_000, publish_time=i * 10_000_000)
    log = read_log(p, ["force=/force.value", "force=kN"])
    assert log["force"].tolist() == [500.0 * i for i in range(20)]


def test_ros2_fast_path_matches_generic(tmp_path):
    from mcap_ros2.writer import Writer

    p = tmp_path / "r.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        s = w.register_msgdef("lugretool_msgs/msg/S", "float64 a\nint32 b\nfloat32 c\nuint8 d")
        for i in range(30):
            w.write_message("/s", s, {"a": i * 0.1, "b": -i, "c": 0.25 * i, "d": i}, log_time=1000 + i)
        w.finish()
    log = read_log(p, ["position=/s.a", "force=/s.b", "velocity=/s.c", "mode=/s.d"])
    assert log["position"].tolist() == [i * 0.1 for i in range(30)]
    assert log["force"].tolist() == [-float(i) for i in range(30)]
    assert log["velocity"].tolist() == [0.25 * i for i in range(30)]
    assert log["mode"].tolist() == [float(i) for i in range(30)]


# ---------------------------------------------------------------------------- truncation


def _intact(tmp_path, n=3000):
    t, cols = _log_columns(n, seed=3)
    p = tmp_path / "intact.mcap"
    write_log({"time_ns": t, **cols}, p, chunk_size=16384)
    return p, t, cols


@pytest.mark.parametrize("fraction", [0.05, 0.12, 0.25, 0.38, 0.5, 0.63, 0.77, 0.89, 0.96])
def test_truncated_recovers_complete_chunks(tmp_path, fraction):
    p, t, cols = _intact(tmp_path)
    data = p.read_bytes()
    cut = int(len(data) * fraction)
    # expected, independently: the intact file's chunk index (stock reader) says which chunks
    # end before the cut and how many messages each holds (its message indexes)
    with open(p, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        expected = 0
        for ci in summary.chunk_indexes:
            if ci.chunk_start_offset + ci.chunk_length <= cut:
                f.seek(ci.chunk_start_offset + ci.chunk_length)
                for _cid, off in ci.message_index_offsets.items():
                    f.seek(off)
                    head = f.read(15)
                    (length,) = struct.unpack_from("<I", head, 11)
                    expected += length // 16
    q = tmp_path / "cut.mcap"
    q.write_bytes(data[:cut])
    # the stock reader gives nothing useful here
    if expected == 0:
        with pytest.raises(LogError, match="no messages.*the file is cut off"):
            read_log(q)
        return
    log = read_log(q)
    assert any("cut off" in w for w in log.warnings)
    assert len(log) == expected
    assert log.recovered["messages"] == expected
    assert log.recovered["end_offset"] <= cut
    assert log.time_ns.tolist() == t[:expected].tolist()
    assert np.array_equal(log["position"], cols["position"][:expected])
    out = tmp_path / "fixed.mcap"
    info = recover_mcap(q, out)
    assert info["messages"] == expected and info["truncated"]
    assert q.read_bytes() == data[:cut]  # input untouched
    with open(out, "rb") as f:
        rr = make_reader(f, validate_crcs=True)
        assert rr.get_summary().statistics.message_count == expected
        assert sum(1 for _ in rr.iter_messages()) == expected
    assert read_log(out).parameters == log.parameters


# ----------------------------------------------------------------------------------- CRC


def test_chunk_crc_mismatch(tmp_path):
    p, t, cols = _intact(tmp_path, 1000)
    data = bytearray(p.read_bytes())
    chunk = scan_mcap(p).chunks[1]
    # a byte inside the compressed records of the second chunk
    data[chunk.start + chunk.length // 2] ^= 0x5A
    q = tmp_path / "bad.mcap"
    q.write_bytes(bytes(data))
    with pytest.raises(LogError, match=f"chunk at byte {chunk.start}"):
        read_log(q)
    try:
        log = read_log(q, ignore_crc=True)
        assert 0 < len(log) <= 1000
        assert any(f"chunk at byte {chunk.start}: CRC mismatch ignored" in w for w in log.warnings)
    except LogError:
        pass


def test_uncompressed_chunk_crc_flip_detected(tmp_path):
    t, cols = _log_columns(400)
    p = tmp_path / "raw.mcap"
    write_log({"time_ns": t, **cols}, p, compression="", chunk_size=4096, message_encoding="json")
    data = bytearray(p.read_bytes())
    chunk = scan_mcap(p).chunks[0]
    # a digit inside the JSON payloads: still parses, only the CRC can tell
    pos = data.index(b'"position":0.', chunk.start) + len(b'"position":0.') + 3
    data[pos] = ord("1") if data[pos] != ord("1") else ord("2")
    q = tmp_path / "flip.mcap"
    q.write_bytes(bytes(data))
    with pytest.raises(LogError, match="CRC mismatch"):
        read_log(q)
    log = read_log(q, ignore_crc=True)
    assert len(log) == 400
    said = log.warnings
    # the chunk's CRC and the data section's CRC (which covers the chunk) both disagree
    assert any(f"chunk at byte {chunk.start}: CRC mismatch ignored" in m for m in said)
    assert any("CRC mismatch in the data section" in m for m in said)


def test_no_messages_and_not_mcap(tmp_path):
    p = tmp_path / "e.mcap"
    p.write_bytes(b"")
    with pytest.raises(LogError, match="no messages"):
        read_log(p)
    p.write_bytes(b"hello world, not an mcap")
    with pytest.raises(LogError, match="not an MCAP"):
        read_log(p)


def test_duplicate_log_times(tmp_path):
    p = tmp_path / "d.mcap"
    msgs = [(0, t, t, b'{"position": 0.0}') for t in (1, 2, 2, 3)]
    with open(p, "wb") as f:
        write_mcap_messages(f, [McapChannelSpec("/x", "json")], msgs)
    with pytest.raises(LogError, match=r"/x.*duplicate timestamp 2 ns"):
        read_log(p, ["position=/x.position"])


# ------------------------------------------------------------------ JSON bulk-decoding paths


@pytest.mark.parametrize(
    "payloads, expected",
    [
        # compact, same keys: the bulk path
        ([b'{"x":1.5,"y":null}', b'{"x":-2e-3,"y":4}'], [1.5, -2e-3]),
        # keys in another order in one message: must not be read positionally
        ([b'{"x":1.5,"y":2}', b'{"y":3,"x":7.25}'], [1.5, 7.25]),
        # whitespace, nested values, strings: the generic path
        ([b'{"x": 1.0, "y": 2}', b'{"x": 3.0, "y": 2}'], [1.0, 3.0]),
        ([b'{"x":1,"s":"a,b"}', b'{"x":2,"s":"c"}'], [1.0, 2.0]),
        ([b'{"x":1,"y":[1,2]}', b'{"x":2,"y":[3]}'], [1.0, 2.0]),
        # a key that only looks like another, a colon inside a key, a bool among numbers
        ([b'{"x":1,"y":2}', b'{"x":2,"yy":3}'], [1.0, 2.0]),
        ([b'{"x":1,"a:b":2}', b'{"x":4,"a:b":5}'], [1.0, 4.0]),
        ([b'{"x":1,"y":2}', b'{"x":6,"y":true}'], [1.0, 6.0]),
    ],
)
def test_json_paths_agree_with_json_loads(tmp_path, payloads, expected):
    p = tmp_path / "j.mcap"
    with open(p, "wb") as f:
        write_mcap_messages(f, [McapChannelSpec("/j", "json")], [(0, 10 + i, 0, d) for i, d in enumerate(payloads)])
    log = read_log(p, ["position=/j.x"])
    assert log["position"].tolist() == expected


def test_json_bulk_path_is_bit_exact_on_awkward_floats(tmp_path):
    rng = np.random.default_rng(11)
    x = rng.standard_normal(3000) * 10.0 ** rng.integers(-300, 300, 3000)
    x[:4] = [5e-324, -0.0, 1.7976931348623157e308, 0.1 + 0.2]
    p = tmp_path / "f.mcap"
    # an estimate (sigma0_hat) has no physical limit; force would refuse 1.8e308 N
    write_log({"time_ns": np.arange(x.size, dtype=np.int64) + 1, "sigma0_hat": x}, p)
    got = read_log(p)["sigma0_hat"]
    assert got.view(np.int64).tolist() == x.view(np.int64).tolist()


@pytest.mark.parametrize("pandas_values", [10**12, 0], ids=["numpy", "pandas"])
def test_json_value_parsers_are_bit_exact_and_refuse_what_is_not_a_number(monkeypatch, pandas_values):
    """The rows of the bulk JSON path parse by numpy (small logs) or pandas (large ones, or
    pandas loaded): both give every bit of repr floats and NaN for null, and None (the generic
    path) for a field that is not a number."""
    from lugretool.logs.mcap import fastjson

    monkeypatch.setattr(fastjson, "_PANDAS_VALUES", pandas_values)
    rng = np.random.default_rng(12)
    x = (rng.standard_normal(600) * 10.0 ** rng.integers(-300, 300, 600)).tolist()
    x[:5] = [5e-324, -0.0, 1.7976931348623157e308, 0.1 + 0.2, 3.0]
    body = "".join(f"{x[i]!r},{x[i + 1]!r},null\n" for i in range(0, len(x), 2)).encode().replace(b"3.0,", b"3,")
    values = fastjson._parse_rows(body, len(x) // 2, 3)
    assert values[:, :2].ravel().view(np.int64).tolist() == np.array(x).view(np.int64).tolist()
    assert np.isnan(values[:, 2]).all()
    for bad in (b"1,-null\n", b"1,nullnull\n", b"1,1e\n", b"1,1.2.3\n", b"1,2\n3\n"):
        assert fastjson._parse_rows(bad, bad.count(b"\n"), 2) is None, bad


SEP = "=" * 80
FLUID_PRESSURE = (
    "std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n"
    f"{SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    f"{SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
)
JOINT_STATE = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
    "float64[] effort\n"
    f"{SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    f"{SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
)


def test_ros2_sensor_msgs_fluid_pressure_and_joint_state(tmp_path):
    from mcap_ros2.writer import Writer

    p = tmp_path / "bench.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        fp = w.register_msgdef("sensor_msgs/msg/FluidPressure", FLUID_PRESSURE)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        for i in range(50):  # 500 Hz joint states, 100 Hz pressure
            t = 2_000_000 * i
            w.write_message(
                "/joint_states",
                js,
                {
                    "header": {"stamp": {"sec": 0, "nanosec": t}, "frame_id": "rod"},
                    "name": ["rod"],
                    "position": [1e-4 * i],
                    "velocity": [0.05],
                    "effort": [],
                },
                log_time=t,
                publish_time=t,
            )
            if i % 5 == 0:
                w.write_message(
                    "/chamber1",
                    fp,
                    {
                        "header": {"stamp": {"sec": 0, "nanosec": t}, "frame_id": ""},
                        "fluid_pressure": 2e5 + 1e3 * i,
                        "variance": 0.0,
                    },
                    log_time=t,
                    publish_time=t,
                )
        w.finish()
    log = read_log(p, ["position=/joint_states.position[0]", "pressure_1=/chamber1.fluid_pressure"])
    # base: the 500 Hz joint states inside the pressure's span (0 .. 90 ms)
    assert log.time_ns[0] == 0 and log.time_ns[-1] == 90_000_000
    assert log["position"][10] == pytest.approx(1e-3)
    # pressure 2.00e5 Pa at 0 ms, 2.05e5 Pa at 10 ms -> 2.01e5 Pa at 2 ms
    assert log["pressure_1"][1] == pytest.approx(2.01e5)
    assert log.channel_map["position"] == "/joint_states.position[0]"
    info = log_info(p)
    fields = {c["name"]: c["fields"] for c in info["channels"]}
    assert "position[0]" in fields["/joint_states"]
    assert "header.stamp.sec" in fields["/chamber1"]
