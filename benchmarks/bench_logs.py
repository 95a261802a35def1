"""Bench-log reading speed: lugretool's reader against the stock MCAP loop and pandas.

Writes a 300,000-message JSON MCAP and the same samples as ROS 2 CDR, then times, on the same
files in the same run, ``read_log`` against ``make_reader(...).iter_decoded_messages()`` with
the json / ROS 2 decoder factories (collecting the same fields into numpy arrays), and
``read_log`` on a CSV against plain ``pandas.read_csv``. Prints the median of several repeats
and the ratios. Targets: >= 5x faster than the stock loop on JSON; CSV within 2x of pandas.

Then many channels: a 14 MB MCAP with 65,535 JSON channels of 3 messages each, against a file
with the same 196,605 messages on 4,096 channels; ``logs info`` (``log_info``) and ``read_log``
of one channel. Targets: within 2 s for 65,535 channels, and a ratio well under 16 between the
two files (16 is what a cost of channels x messages would give; the remaining ratio is the
per-channel work of 16 times as many channel records).

    python benchmarks/bench_logs.py [--messages 300000] [--repeats 3] [--only-channels]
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
    from lugretool.logs.mcap_write import McapChannelSpec, write_mcap_messages

    specs = [McapChannelSpec(f"/c{i:05d}", "json") for i in range(channels)]
    cid = np.arange(messages) % channels
    lt = (np.arange(messages) * 1000 + 1).astype(np.uint64)
    payloads = [b'{"v":%d.5}' % (i % 1000) for i in range(messages)]
    with open(path, "wb") as f:
        write_mcap_messages(f, specs, channel_ids=cid, log_times=lt, payloads=payloads)


def many_channels(rep: int) -> None:
    import warnings

    from lugretool.logs import LogWarning, log_info

    warnings.simplefilter("ignore", LogWarning)  # the test values are not positions in metres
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--messages", type=int, default=300_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only-channels", action="store_true", help="run the many-channel part only")
    args = ap.parse_args()
    n, rep = args.messages, args.repeats
    if args.only_channels:
        many_channels(rep)
        return
    t, cols = make_data(n)
    from mcap_ros2.decoder import DecoderFactory as Ros2Factory

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        js, cdr, csv = d / "a.mcap", d / "b.mcap", d / "c.csv"
        t0 = time.perf_counter()
        write_log({"time_ns": t, **cols}, js)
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
    many_channels(rep)


if __name__ == "__main__":
    main()
