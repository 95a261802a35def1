"""Hostile MCAP input: decompression bombs, silent loss inside chunks, bad CRCs, JSON fragments,
tracebacks, not-regular files, and outputs that must not be written.

Files are built record by record here (lugretool.logs.mcap.format), so each test knows exactly
what the file declares: the expected numbers are those declarations (sizes, message counts).
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import tempfile
import textwrap
import tracemalloc
import zlib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool._io import TEXT_FILE_LIMIT, read_toml
from lugretool.cli import app
from lugretool.errors import LogError, ParameterError, UsageError
from lugretool.logs import iter_raw_messages, load_mapping, log_info, read_log, recover_mcap, scan_mcap, write_log
from lugretool.logs.mcap.chunk import MAX_CHUNK_SIZE
from lugretool.logs.mcap.format import (
    CHUNK_HEAD,
    MAGIC,
    MSG_HEAD,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_SCHEMA,
    pack_map,
    pack_record,
    pack_str,
)
from lugretool.params import load_setup

runner = CliRunner()


# ----------------------------------------------------------------------------- file builder


def _channel(cid: int = 1, topic: str = "/x") -> bytes:
    schema = pack_record(OP_SCHEMA, struct.pack("<H", 1) + pack_str("S") + pack_str("jsonschema") + pack_str("{}"))
    chan = pack_record(OP_CHANNEL, struct.pack("<HH", cid, 1) + pack_str(topic) + pack_str("json") + pack_map({}))
    return schema + chan


def _message(payload: bytes, t: int, cid: int = 1) -> bytes:
    return pack_record(OP_MESSAGE, MSG_HEAD.pack(cid, 0, t, t) + payload)


def _chunk(records: bytes, *, compression: str = "", data: bytes | None = None, size=None, crc=None) -> bytes:
    body = data if data is not None else records
    head = CHUNK_HEAD.pack(0, 0, len(records) if size is None else size, zlib.crc32(records) if crc is None else crc)
    return pack_record(OP_CHUNK, head + pack_str(compression) + struct.pack("<Q", len(body)) + body)


def _index(offsets: list[int], cid: int = 1) -> bytes:
    entries = b"".join(struct.pack("<QQ", i, o) for i, o in enumerate(offsets))
    return pack_record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, len(entries)) + entries)


def _file(*body: bytes, footer: bool = True, data_crc: int = 0) -> bytes:
    out = MAGIC + pack_record(OP_HEADER, pack_str("") + pack_str("test")) + b"".join(body)
    if footer:
        out += pack_record(OP_DATA_END, struct.pack("<I", data_crc))
        out += struct.pack("<BQQQI", OP_FOOTER, 20, 0, 0, 0) + MAGIC
    return out


def _messages(n: int) -> tuple[bytes, list[int]]:
    """n JSON messages ``{"v":i}`` at 1 ms steps, and each record's offset."""
    recs, offs, at = [], [], 0
    for i in range(n):
        r = _message(b'{"v":%d}' % i, 1_000_000 * (i + 1))
        offs.append(at)
        at += len(r)
        recs.append(r)
    return b"".join(recs), offs


def _write(tmp_path: Path, data: bytes, name: str = "x.mcap") -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


# ------------------------------------------------------------------ 2: decompression bombs


def _peak_bytes(fn) -> int:
    """Peak of Python-tracked allocations while ``fn`` runs, after one read of a small valid
    file (so that loading or compiling the reader is not counted)."""
    with tempfile.TemporaryDirectory() as d:
        records, offs = _messages(3)
        warm = _write(Path(d), _file(_channel(), _chunk(records), _index(offs)))
        read_log(warm, ["position=/x.v"])
    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak


def test_zstd_bomb_stops_at_declared_size(tmp_path):
    import zstandard

    records, _ = _messages(10)
    bomb = zstandard.ZstdCompressor(level=19).compress(records + b"\0" * (64 << 20))  # 64 MiB of zeros
    assert len(bomb) < 10_000
    p = _write(tmp_path, _file(_channel(), _chunk(records, compression="zstd", data=bomb)))

    def read():
        with pytest.raises(LogError, match=rf"decompresses to more than the {len(records)} bytes the chunk declares"):
            scan_mcap(p)

    # the file (a few kB) plus about the declared size, not the 64 MiB the data would give
    assert _peak_bytes(read) < 2 << 20


def test_lz4_chunk_declaring_100_bytes(tmp_path):
    import lz4.frame

    big = lz4.frame.compress(np.random.default_rng(0).bytes(4 << 20))  # 4 MiB that does not compress
    p = _write(tmp_path, _file(_channel(), _chunk(b"\0" * 100, compression="lz4", data=big, size=100)))

    def read():
        with pytest.raises(LogError, match="decompresses to more than the 100 bytes"):
            read_log(p, ["position=/x.v"])

    # the file is read once (4 MiB); nothing near its 4 MiB decompressed content is allocated
    assert _peak_bytes(read) < p.stat().st_size + (1 << 20)


def test_declared_size_above_the_limit_is_refused_before_decompressing(tmp_path):
    records, _ = _messages(3)
    p = _write(tmp_path, _file(_channel(), _chunk(records, compression="zstd", data=b"junk", size=MAX_CHUNK_SIZE + 1)))
    with pytest.raises(LogError, match=rf"declares {MAX_CHUNK_SIZE + 1} uncompressed bytes, more than the"):
        scan_mcap(p)


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_decompression_error_reason_is_never_empty(tmp_path, compression):
    records, _ = _messages(3)
    p = _write(tmp_path, _file(_channel(), _chunk(records, compression=compression, data=b"\x00" * 40)))
    with pytest.raises(LogError) as info:
        scan_mcap(p)
    reason = str(info.value).split(f"cannot decompress {compression} data:", 1)[1]
    assert reason.strip()


# ------------------------------------------------------------ 4: silent loss inside chunks


def _damaged_chunk_file(n: int = 20, bad: int = 12) -> bytes:
    """A chunk (CRC 0, as rosbag2 writes) whose message ``bad`` declares 1000 bytes too many,
    followed by the chunk's message index of n entries."""
    records, offs = _messages(n)
    buf = bytearray(records)
    (ln,) = struct.unpack_from("<Q", buf, offs[bad] + 1)
    struct.pack_into("<Q", buf, offs[bad] + 1, ln + 1000)
    return _file(_channel(), _chunk(bytes(buf), crc=0), _index(offs))


def test_bad_message_length_inside_a_chunk_is_reported_with_its_count(tmp_path):
    p = _write(tmp_path, _damaged_chunk_file(20, 12))
    with pytest.raises(LogError, match=r"damaged records: .*; 8 of its 20 messages would be lost"):
        read_log(p, ["position=/x.v"])
    scan = scan_mcap(p, ignore_crc=True)
    assert scan.message_count == 12 and scan.dropped == 8
    assert any("8 messages lost" in w for w in scan.warnings)


def test_recover_does_not_call_a_damaged_file_intact(tmp_path):
    p = _write(tmp_path, _damaged_chunk_file(20, 12))
    out = tmp_path / "out.mcap"
    r = recover_mcap(p, out, ignore_crc=True)
    assert (r["state"], r["messages"], r["dropped"]) == ("damaged", 12, 8)
    res = runner.invoke(app, ["logs", "recover", str(p), str(tmp_path / "cli.mcap"), "--ignore-crc"])
    assert res.exit_code == 0
    assert "damaged; recovered 12 messages" in res.output and "intact" not in res.output
    assert "8 messages lost" in res.output


def test_a_record_a_chunk_cannot_hold_is_damage(tmp_path):
    records, offs = _messages(5)
    # a message length 10 bytes short: the walk would land inside the payload
    buf = bytearray(records)
    (ln,) = struct.unpack_from("<Q", buf, offs[2] + 1)
    struct.pack_into("<Q", buf, offs[2] + 1, ln - 6)
    p = _write(tmp_path, _file(_channel(), _chunk(bytes(buf), crc=0), _index(offs)))
    with pytest.raises(LogError, match="damaged records"):
        scan_mcap(p)


def test_bad_chunk_length_with_a_footer_is_corruption_not_a_cut(tmp_path):
    records, offs = _messages(10)
    chunk = bytearray(_chunk(records))
    (ln,) = struct.unpack_from("<Q", chunk, 1)
    struct.pack_into("<Q", chunk, 1, ln + 10_000)
    data = _file(_channel(), bytes(chunk), _index(offs))
    p = _write(tmp_path, data)
    start = len(MAGIC) + len(pack_record(OP_HEADER, pack_str("") + pack_str("test"))) + len(_channel())
    with pytest.raises(LogError, match=rf"ends with a footer, but the record at byte {start} runs past the end"):
        read_log(p, ["position=/x.v"])
    scan = scan_mcap(p, ignore_crc=True)
    assert scan.corrupt and not scan.finished
    info = log_info(p, ignore_crc=True)
    assert not any("no footer" in w for w in info["warnings"])


def test_data_end_and_summary_crcs_are_checked(tmp_path):
    records, offs = _messages(4)
    body = _file(_channel(), _chunk(records), _index(offs), footer=False)
    good = zlib.crc32(body)
    ok = body + pack_record(OP_DATA_END, struct.pack("<I", good)) + struct.pack("<BQQQI", OP_FOOTER, 20, 0, 0, 0)
    assert scan_mcap(_write(tmp_path, ok + MAGIC, "ok.mcap")).message_count == 4
    bad = body + pack_record(OP_DATA_END, struct.pack("<I", good ^ 1)) + struct.pack("<BQQQI", OP_FOOTER, 20, 0, 0, 0)
    with pytest.raises(LogError, match="CRC mismatch in the data section"):
        scan_mcap(_write(tmp_path, bad + MAGIC, "bad.mcap"))
    # summary CRC: over the footer's own fields when there is no summary section
    head = struct.pack("<BQQQ", OP_FOOTER, 20, 0, 0)
    right = ok[:-29] + head + struct.pack("<I", zlib.crc32(head)) + MAGIC
    assert scan_mcap(_write(tmp_path, right, "sum.mcap")).finished
    wrong = ok[:-29] + head + struct.pack("<I", zlib.crc32(head) ^ 1) + MAGIC
    with pytest.raises(LogError, match="CRC mismatch in the summary"):
        scan_mcap(_write(tmp_path, wrong, "sumbad.mcap"))
    log = read_log(_write(tmp_path, wrong, "sumbad2.mcap"), ["position=/x.v"], ignore_crc=True)
    assert any("CRC mismatch in the summary" in w for w in log.warnings)


def test_writer_output_passes_its_own_crcs(tmp_path):
    p = tmp_path / "w.mcap"
    write_log({"time_ns": np.arange(1, 101) * 1000, "position": np.linspace(0, 0.1, 100)}, p, chunk_size=512)
    scan = scan_mcap(p)
    assert scan.finished and not scan.warnings and scan.message_count == 100


def test_json_messages_must_each_be_one_document(tmp_path):
    # three messages that only together form one array: [1,2,[3,4]] has as many items as messages
    recs = _message(b"1,2", 1000) + _message(b"[3", 2000) + _message(b"4]", 3000)
    p = _write(tmp_path, _file(_channel(), _chunk(recs)))
    with pytest.raises(LogError, match="message 0 is not valid JSON"):
        read_log(p, ["position=/x[0]"])
    # lugretool's flat objects: two objects in one message and an empty one next to it
    recs = _message(b'{"v":1}{"v":2}', 1000) + _message(b"", 2000) + _message(b'{"v":3}', 3000)
    p = _write(tmp_path, _file(_channel(), _chunk(recs)), "flat.mcap")
    with pytest.raises(LogError, match="message 0 is not valid JSON"):
        read_log(p, ["position=/x.v"])


# ------------------------------------------------------------------------- 5: tracebacks


def test_flipped_message_index_offset_is_no_index_error(tmp_path):
    records, offs = _messages(6)
    index = bytearray(_index(offs))
    index[-1] = 0xFF  # the last entry's offset becomes about 1.8e19 (negative as int64)
    p = _write(tmp_path, _file(_channel(), _chunk(records), bytes(index)))
    log = read_log(p, ["position=/x.v"])
    assert log.columns["position"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


def test_deeply_nested_parameters_metadata(tmp_path):
    records, _ = _messages(3)
    meta = pack_record(OP_METADATA, pack_str("lugretool.parameters") + pack_map({"json": "[" * 100_000}))
    p = _write(tmp_path, _file(_channel(), meta, _chunk(records)))
    with pytest.raises(LogError, match="'lugretool.parameters' is not valid"):
        read_log(p, ["position=/x.v"])
    res = runner.invoke(app, ["logs", "info", str(p)])
    assert res.exit_code == 1 and "Traceback" not in res.output


@pytest.mark.parametrize(
    "text, match",
    [
        (b"a = " + b"[" * 50_000 + b"]" * 50_000, "nested too deeply"),
        (b"a = " + b"{b = " * 5_000 + b"1" + b"}" * 5_000, "nested too deeply"),
        (b'name = "caf\xe9"\n', r"not UTF-8 text \(byte 11, line 1"),
    ],
    ids=["arrays", "inline-tables", "latin-1"],
)
def test_hostile_toml_is_one_line(tmp_path, text, match):
    p = tmp_path / "f.toml"
    p.write_bytes(text)
    with pytest.raises(ParameterError, match=match):
        load_setup(p)
    with pytest.raises(LogError, match=match):
        load_mapping(str(p))
    from lugretool.check import ManifestError, load_manifest

    with pytest.raises(ManifestError, match=match):
        load_manifest(p)


def test_toml_size_cap(tmp_path):
    p = tmp_path / "big.toml"
    p.write_bytes(b"# padding\n" * (TEXT_FILE_LIMIT // 10 + 1))
    with pytest.raises(LogError, match=rf"larger than the {TEXT_FILE_LIMIT}-byte limit"):
        read_toml(p, error=LogError, what="mapping")
    res = runner.invoke(
        app, ["logs", "convert", str(_small_log(tmp_path)), str(tmp_path / "o.csv"), "--mapping", str(p)]
    )
    assert res.exit_code == 1 and "byte limit" in res.output


# ------------------------------------------------------------- 7: files that are not files


def _small_log(tmp_path: Path) -> Path:
    p = tmp_path / "small.mcap"
    write_log({"time_ns": np.arange(1, 11) * 1000, "position": np.linspace(0, 0.01, 10)}, p)
    return p


def _not_regular(tmp_path: Path, suffix: str) -> list[Path]:
    fifo = tmp_path / f"fifo{suffix}"
    os.mkfifo(fifo)
    zero = tmp_path / f"zero{suffix}"
    zero.symlink_to("/dev/zero")
    return [fifo, zero]


@pytest.mark.parametrize("suffix", [".mcap", ".csv", ".parquet"])
def test_readers_refuse_fifos_and_devices(tmp_path, suffix):
    for p in _not_regular(tmp_path, suffix):
        with pytest.raises(LogError, match="expected a regular file"):
            read_log(p)
        with pytest.raises(LogError, match="expected a regular file"):
            log_info(p)
        if suffix == ".mcap":
            with pytest.raises(LogError, match="expected a regular file"):
                scan_mcap(p)
            with pytest.raises(LogError, match="expected a regular file"):
                list(iter_raw_messages(p))
            with pytest.raises(LogError, match="expected a regular file"):
                recover_mcap(p, tmp_path / "r.mcap")


def test_toml_readers_refuse_fifos_and_devices(tmp_path):
    from lugretool.check import ManifestError, load_manifest

    for p in _not_regular(tmp_path, ".toml"):
        with pytest.raises(ParameterError, match="expected a regular file"):
            load_setup(p)
        with pytest.raises(LogError, match="expected a regular file"):
            load_mapping(str(p))
        with pytest.raises(ManifestError, match="expected a regular file"):
            load_manifest(p)


def test_cli_on_a_fifo_exits_1_at_once(tmp_path):
    fifo = _not_regular(tmp_path, ".mcap")[0]
    r = subprocess.run(
        [sys.executable, "-c", "from lugretool.cli import main; main()", "logs", "info", str(fifo)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 1 and "FIFO" in r.stderr and "Traceback" not in r.stderr


# ------------------------------------------------------------------------ 11: outputs


def test_recover_refuses_a_non_mcap_output(tmp_path):
    src = _small_log(tmp_path)
    with pytest.raises(UsageError, match=r"give an output ending in \.mcap"):
        recover_mcap(src, tmp_path / "y.csv")
    res = runner.invoke(app, ["logs", "recover", str(src), str(tmp_path / "y.csv")])
    assert res.exit_code == 2 and not (tmp_path / "y.csv").exists()


_SLOW_WRITER = textwrap.dedent(
    """
    import sys, time
    from lugretool._io import atomic_write_with, cleanup_on_signal

    def write(f):
        f.write(b"x" * 1000)
        f.flush()
        print("writing", flush=True)
        time.sleep(60)

    with cleanup_on_signal():  # what the command line enters around every command
        atomic_write_with(sys.argv[1], write)
    """
)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_mid_write_leaves_no_part_file(tmp_path, signum):
    target = tmp_path / "out.bin"
    with subprocess.Popen(
        [sys.executable, "-c", _SLOW_WRITER, str(target)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as proc:
        try:
            assert proc.stdout.readline().strip() == "writing"
            assert len(list(tmp_path.glob(".out.bin.*.part"))) == 1
            proc.send_signal(signum)
            proc.wait(timeout=30)
        finally:
            proc.kill()
            proc.wait()
    assert proc.returncode != 0
    if signum == signal.SIGTERM:
        assert proc.returncode == -signal.SIGTERM  # still dies by the signal
    assert list(tmp_path.iterdir()) == []


def test_writes_install_no_handler_and_the_scope_restores_them(tmp_path):
    """A write from library code leaves the signal handlers alone; the command line's scope
    installs its own for its life and restores the previous ones."""
    from lugretool._io import atomic_write_bytes, cleanup_on_signal

    before = (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT))

    def seen(f):
        f.write(b"1")
        return (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT))

    from lugretool._io import atomic_write_with

    during = []
    atomic_write_with(tmp_path / "a", lambda f: during.append(seen(f)))
    assert during == [before]
    with cleanup_on_signal():
        atomic_write_with(tmp_path / "b", lambda f: during.append(seen(f)))
    assert during[1] != before
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
    atomic_write_bytes(tmp_path / "c", b"1")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "c"]


def test_recover_calls_a_crc_mismatch_damaged(tmp_path):
    records, offs = _messages(5)
    p = _write(tmp_path, _file(_channel(), _chunk(records, crc=zlib.crc32(records) ^ 1), _index(offs)))
    r = recover_mcap(p, tmp_path / "out.mcap", ignore_crc=True)
    assert (r["state"], r["messages"], r["dropped"]) == ("damaged", 5, 0)
    intact = _write(tmp_path, _file(_channel(), _chunk(records), _index(offs)), "ok.mcap")
    assert recover_mcap(intact, tmp_path / "out2.mcap")["state"] == "intact"
