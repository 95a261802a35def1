"""Bench-log speed: lugretool's writer and reader against the stock MCAP loop and pandas.

Part 1 writes a 300,000-message JSON MCAP and the same samples as ROS 2 CDR (stock writer), then
times, on the same files in the same run, ``read_log`` against
``make_reader(...).iter_decoded_messages()`` with the json / ROS 2 decoder factories (collecting
the same fields into numpy arrays), and ``read_log`` on a CSV against plain ``pandas.read_csv``.
Targets: >= 5x faster than the stock loop on JSON; CSV within 2x of pandas.

Part 2 is lugretool's own log: a 300 s, 1 kHz simulated run (22 channels; a sample is one time
step with its 22 channels). It times ``write_log`` as binary MCAP (ROS 2 CDR; zstd and lz4
chunks) and as JSON MCAP, and reading the binary file with lugretool's reader (the columns, and
the whole ``read_log`` with its checks) against the stock reader with the stock
``mcap-ros2-support`` decoder. Targets: writing >= 2 M samples/s; reading >= 20 M samples/s and
>= 20x the stock reader.

Part 3 is many channels: a 14 MB MCAP with 65,535 JSON channels of 3 messages each, against a file
with the same 196,605 messages on 4,096 channels; ``logs info`` (``log_info``) and ``read_log``
of one channel. Targets: within 2 s for 65,535 channels, and a ratio well under 16 between the
two files (16 is what a cost of channels x messages would give; the remaining ratio is the
per-channel work of 16 times as many channel records).

Medians of several repeats, side by side in one run.

    python benchmarks/bench_logs.py [--messages 300000] [--repeats 3] [--part 1|2|3|all] [--only-channels]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from lugretool.logs import read_log, write_log

FIELDS = ["position", "velocity", "pressure_1", "pressure_2", "valve_command", "force"]
MSGDEF = "\n".join(f"float64 {f}" for f in FIELDS)


def make_data(n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    t = np.arange(n, dtype=np.int64) * 1_000_000 + 1_700_000_000_000_000_000
    cols = {
        "position": rng.uniform(0, 0.2, n),
        "velocity": rng.normal(0, 0.1, n),
        "pressure_1": rng.uniform(1e5, 7e5, n),
        "pressure_2": rng.uniform(1e5, 7e5, n),
        "valve_command": rng.uniform(-1, 1, n),
        "force": rng.normal(0, 50, n),
    }
    return t, cols


def write_cdr(path: Path, t: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("lugretool_msgs/msg/Sample", MSGDEF)
        rows = np.column_stack([cols[k] for k in FIELDS]).tolist()
        for ti, row in zip(t.tolist(), rows, strict=True):
            w.write_message("/sample", schema, dict(zip(FIELDS, row, strict=True)), log_time=ti, publish_time=ti)
        w.finish()


def stock(path: Path, factory) -> dict[str, np.ndarray]:
    from mcap.reader import make_reader

    out: dict[str, list] = {k: [] for k in FIELDS}
    times = []
    with open(path, "rb") as f:
        for _s, _c, m, d in make_reader(f, decoder_factories=[factory]).iter_decoded_messages():
            times.append(m.log_time)
            for k in FIELDS:
                out[k].append(d[k] if isinstance(d, dict) else getattr(d, k))
    return {"time": np.array(times), **{k: np.array(v) for k, v in out.items()}}


class JsonFactory:
    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def median_time(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def write_many_channels(path: Path, channels: int, messages: int) -> None:
    """``messages`` JSON messages ``{"v":x}`` spread round-robin over ``channels`` channels."""
    from lugretool.logs.mcap.samples import McapChannelSpec, write_mcap_messages

    specs = [McapChannelSpec(f"/c{i:05d}", "json") for i in range(channels)]
    cid = np.arange(messages) % channels
    lt = (np.arange(messages) * 1000 + 1).astype(np.uint64)
    payloads = [b'{"v":%d.5}' % (i % 1000) for i in range(messages)]
    with open(path, "wb") as f:
        write_mcap_messages(f, specs, channel_ids=cid, log_times=lt, payloads=payloads)


def many_channels(rep: int) -> None:
    from lugretool.logs import log_info

    messages = 65_535 * 3
    with tempfile.TemporaryDirectory() as d:
        rows = []
        for channels in (4_096, 65_535):
            p = Path(d) / f"c{channels}.mcap"
            write_many_channels(p, channels, messages)
            info = log_info(p)
            assert len(info["channels"]) == channels
            log = read_log(p, ["position=/c00042.v"])
            assert len(log) == len(range(42, messages, channels))
            a = median_time(lambda p=p: log_info(p), rep)
            b = median_time(lambda p=p: read_log(p, ["position=/c00042.v"]), rep)
            rows.append((channels, p.stat().st_size, a, b))
    print(f"median of {rep} repeats, {messages} JSON messages")
    for channels, size, a, b in rows:
        print(
            f"  {channels:6d} channels ({size / 1e6:.1f} MB): logs info {a:6.3f} s   "
            f"read_log {b:6.3f} s   target <= 2 s"
        )
    (_, _, a0, b0), (_, _, a1, b1) = rows
    print(f"  ratio 65535 / 4096 channels: logs info {a1 / a0:.2f}x   read_log {b1 / b0:.2f}x   target << 16x")


def median_cpu(fn, repeats: int) -> float:
    """Median process CPU time of ``fn`` [s] (next to the wall time on a shared machine)."""
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return statistics.median(ts)


def own_log(rep: int) -> None:
    """Part 2: lugretool's own binary logs."""
    import os

    from lugretool.logs.mcap import channel_data, scan_mcap
    from lugretool.params import preset
    from lugretool.sim import scenarios
    from lugretool.sim.run import simulate

    result = simulate(preset("sobczyk2016"), scenarios.tracking(duration=300.0))
    columns = {"time": result.time, **result.data}
    n = result.time.size
    names = list(result.data)
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory as Ros2Factory

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        paths = {
            "cdr zstd": d / "z.mcap",
            "cdr lz4": d / "l.mcap",
            "cdr none": d / "n.mcap",
            "cdr32 zstd": d / "z32.mcap",
            "json zstd": d / "j.mcap",
        }
        options = {
            "cdr zstd": {"compression": "zstd"},
            "cdr lz4": {"compression": "lz4"},
            "cdr none": {"compression": ""},
            "cdr32 zstd": {"compression": "zstd", "float_type": "float32"},
            "json zstd": {"message_encoding": "json"},
        }
        writes = {k: median_time(lambda k=k: write_log(columns, paths[k], **options[k]), rep) for k in paths}
        cpu = {k: median_cpu(lambda k=k: write_log(columns, paths[k], **options[k]), rep) for k in paths}
        print(f"lugretool's own log: {n} samples of {len(names)} channels (median of {rep}; CPU time in brackets)")
        for k, s in writes.items():
            print(
                f"  write {k:9s} {s:7.3f} s [{cpu[k]:6.3f} s]  {n / s / 1e6:6.2f} M samples/s "
                f"[{n / cpu[k] / 1e6:6.2f}]  {os.path.getsize(paths[k]) / 1e6:6.1f} MB   target >= 2 M samples/s"
            )
        threaded(columns, paths["cdr zstd"], names, rep)
        for k in ("cdr zstd", "cdr lz4", "cdr none", "cdr32 zstd"):
            p = paths[k]
            log = read_log(p)  # results agree before anything is timed
            if k == "cdr32 zstd":
                exact = {c: result.data[c].astype(np.float32).astype(np.float64) for c in names}
            else:
                exact = result.data
            assert all(np.array_equal(log[c].view(np.int64), exact[c].view(np.int64)) for c in names)

            def columns_only(p=p):
                cd = next(iter(channel_data(scan_mcap(p)).values()))
                return [cd.column(c) for c in names]

            def stock_read(p=p):
                out: dict[str, list] = {c: [] for c in names}
                with open(p, "rb") as f:
                    for _s, _c, _m, msg in make_reader(f, decoder_factories=[Ros2Factory()]).iter_decoded_messages():
                        for c in names:
                            out[c].append(getattr(msg, c))
                return {c: np.array(v) for c, v in out.items()}

            ref = stock_read()
            assert all(np.array_equal(ref[c].view(np.int64), exact[c].view(np.int64)) for c in names)
            a = median_time(columns_only, rep)
            a_cpu = median_cpu(columns_only, rep)
            b = median_time(lambda p=p: read_log(p), rep)
            c = median_time(stock_read, rep)
            print(
                f"  read {k:9s} columns {a:6.3f} s [{a_cpu:6.3f} s] ({n / a / 1e6:5.1f} [{n / a_cpu / 1e6:5.1f}] "
                f"M samples/s), read_log {b:6.3f} s ({n / b / 1e6:5.1f} M samples/s), stock mcap + mcap-ros2 "
                f"{c:6.2f} s; columns {c / a:5.0f}x, read_log {c / b:5.0f}x the stock reader   "
                "target >= 20 M samples/s, >= 20x"
            )


def read_columns(path: Path, names: list[str]) -> list[np.ndarray]:
    """Every column of a one-channel log, through the scan (no checks of the values)."""
    from lugretool.logs.mcap import channel_data, scan_mcap

    data = next(iter(channel_data(scan_mcap(path)).values()))
    return [data.column(c) for c in names]


def threaded(columns: dict, path: Path, names: list[str], rep: int) -> None:
    """zstd chunks coded on one thread and on the default threads, side by side."""
    from lugretool.logs.mcap import threads

    default = threads.MAX_THREADS
    rows = {}
    for label, count in (("1 thread", 1), (f"up to {default} threads", default)):
        threads.MAX_THREADS = count
        try:
            w = median_time(lambda: write_log(columns, path, compression="zstd"), rep)
            r = median_time(lambda: read_columns(path, names), rep)
        finally:
            threads.MAX_THREADS = default
        rows[label] = (w, r)
    n = columns["time"].size
    (w1, r1), (wn, rn) = rows.values()
    for label, (w, r) in rows.items():
        print(
            f"  cdr zstd, chunks on {label:15s} write {n / w / 1e6:5.2f} M samples/s, "
            f"read {n / r / 1e6:5.2f} M samples/s"
        )
    print(f"  threads / 1 thread: write {w1 / wn:4.2f}x, read {r1 / rn:4.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--messages", type=int, default=300_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--part", choices=["1", "2", "3", "all"], default="all")
    ap.add_argument("--only-channels", action="store_true", help="run the many-channel part (3) only")
    args = ap.parse_args()
    n, rep = args.messages, args.repeats
    part = "3" if args.only_channels else args.part
    if part in ("2", "all"):
        own_log(rep)
    if part == "3":
        many_channels(rep)
        return
    if part == "2":
        return
    t, cols = make_data(n)
    from mcap_ros2.decoder import DecoderFactory as Ros2Factory

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        js, cdr, csv = d / "a.mcap", d / "b.mcap", d / "c.csv"
        t0 = time.perf_counter()
        write_log({"time_ns": t, **cols}, js, message_encoding="json")
        print(f"write_log MCAP/JSON, {n} messages: {time.perf_counter() - t0:.2f} s")
        write_cdr(cdr, t, cols)
        write_log({"time_ns": t, **cols}, csv)
        cdr_map = [f"{k}=/sample.{k}" for k in FIELDS]

        ours = read_log(js)  # results agree before anything is timed
        ref = stock(js, JsonFactory())
        assert np.array_equal(ours.time_ns, ref["time"].astype(np.int64))
        assert all(np.array_equal(ours[k], ref[k]) for k in FIELDS)
        ours_c = read_log(cdr, cdr_map)
        assert all(np.array_equal(ours_c[k], cols[k]) for k in FIELDS)

        rows = []
        a = median_time(lambda: read_log(js), rep)
        b = median_time(lambda: stock(js, JsonFactory()), rep)
        rows.append(("MCAP JSON", a, "stock make_reader loop", b, b / a, ">= 5x"))
        a = median_time(lambda: read_log(cdr, cdr_map), rep)
        b = median_time(lambda: stock(cdr, Ros2Factory()), rep)
        rows.append(("MCAP ROS 2 CDR", a, "stock make_reader loop", b, b / a, "-"))
        import pandas as pd

        a = median_time(lambda: read_log(csv), rep)
        b = median_time(lambda: pd.read_csv(csv), rep)
        rows.append(("CSV", a, "pandas.read_csv", b, a / b, "<= 2x (ours / pandas)"))
    print(f"median of {rep} repeats, {n} samples")
    for what, ours_s, other, other_s, ratio, target in rows:
        label = "speed-up" if what != "CSV" else "slowdown"
        print(
            f"  {what:15s} read_log {ours_s:7.3f} s   {other} {other_s:7.3f} s   "
            f"{label} {ratio:5.2f}x   target {target}"
        )
    if part == "all":
        many_channels(rep)


if __name__ == "__main__":
    main()
