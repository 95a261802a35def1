"""Lag of ``lugretool monitor`` behind a recorder: a writer process appends a simulated 1 kHz log
(23 channels: time and the 22 fields of lugretool's samples), one chunk per 100 ms of data,
flushing each, in real time and at 10x, while the monitor follows it in this process.

The monitor's CPU time over the wall time of each run says how much of a core following takes.
The memory it holds is measured once, with tracemalloc, on the finished 10x recording: the peak
of the Python and numpy allocations while it follows the file and returns the replay results,
per sample and per hour of a 1 kHz recording.
The lag of a chunk is the wall time from the writer's flush of the chunk to the first moment the
monitor's observer has processed its last sample (both clocks are the system's monotonic
clock). Printed per speed: median and max over the chunks of each run, the spread over the
runs, and the ratio to the limits of issue 28 (1 s in real time, 2 s at 10x).

Run: python benchmarks/bench_monitor.py [--repeats N] [--seconds S]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

LIMITS = {1.0: 1.0, 10.0: 2.0}
RECORD = 31 + 4 + 8 * 22  # one lugretool CDR sample message: record head, CDR header, 22 float64


def _simulated_log(directory: Path, duration: float) -> Path:
    from lugretool.logs import read_log, write_log
    from lugretool.params import preset
    from lugretool.sim.protocol import run_protocol

    run_protocol(preset("sobczyk2016"), directory / "sim", gain_sets=[5], duration=duration, seed=0)
    log = read_log(directory / "sim" / "gain_set_5" / "log.mcap")
    assert len(log.columns) == 22
    return write_log(log, directory / f"log-{duration:g}.mcap", chunk_size=RECORD * 100)


def _first_time(path: Path) -> int:
    """Log time of the first sample [ns]."""
    from lugretool.logs import read_log

    return int(read_log(path).time_ns[0])


def _one_run(src: Path, directory: Path, speed: float, idle: float) -> tuple[list[float], float]:
    from lugretool.monitor import MonitorView, monitor_log
    from lugretool.params import preset

    class Watch(MonitorView):
        def __init__(self):
            self.seen: list[tuple[float, float]] = []

        def status(self, status):
            if status.processed is not None:
                self.seen.append((time.monotonic(), status.processed))

    dst, times = directory / "recording.mcap", directory / "flushes.jsonl"
    for p in (dst, times):
        p.unlink(missing_ok=True)
    command = ["-m", "lugretool.monitor.record", str(src), str(dst), "--speed", str(speed), "--times", str(times)]
    writer = subprocess.Popen([sys.executable, *command])
    watch = Watch()
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        monitor_log(dst, preset("sobczyk2016"), view=watch, idle=idle)
    finally:
        writer.wait()
    share = (time.process_time() - cpu) / (time.perf_counter() - wall)
    flushes = [json.loads(line) for line in times.read_text().splitlines()]
    chunks = [f for f in flushes if f["log_time_ns"] is not None]
    t0 = _first_time(src)
    lags = []
    k = 0
    for f in chunks:
        last = (f["log_time_ns"] - t0) * 1e-9
        while k < len(watch.seen) and watch.seen[k][1] < last - 1e-9:
            k += 1
        if k == len(watch.seen):
            break
        lags.append(max(watch.seen[k][0] - f["wall"], 0.0))
    return lags, share


def _peak(function: Any) -> tuple[float, Any]:
    """Peak bytes allocated (tracemalloc) while ``function()`` runs, and what it returned."""
    import tracemalloc

    tracemalloc.start()
    try:
        value = function()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return float(peak), value


def _memory(path: Path) -> tuple[float, float, int]:
    """Peak bytes allocated while monitoring the finished recording ``path`` and while
    replaying it offline, and its samples."""
    from lugretool.monitor import monitor_log
    from lugretool.params import preset
    from lugretool.replay import replay_logs

    setup = preset("sobczyk2016")
    live, outcome = _peak(lambda: monitor_log(path, setup, idle=1.0))
    offline, _ = _peak(lambda: replay_logs([path], setup))
    return live, offline, int(outcome.result.time.size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=20.0, help="wall seconds of each recording")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        print(f"simulating {args.seconds:g} s and {10 * args.seconds:g} s of the bench at 1 kHz (not timed) ...")
        logs = {speed: _simulated_log(directory, args.seconds * speed) for speed in LIMITS}
        _one_run(logs[10.0], directory, 1000.0, 5.0)  # warm-up: compile, load the caches
        header = f"{'speed':>6} {'run':>4} {'chunks':>7} {'median lag [s]':>15} {'max lag [s]':>12} {'max / limit':>12}"
        print(header + f" {'CPU / wall':>11}")
        summary = {}
        for speed, limit in LIMITS.items():
            medians, maxima = [], []
            for run in range(args.repeats):
                lags, share = _one_run(logs[speed], directory, speed, 5.0)
                medians.append(statistics.median(lags))
                maxima.append(max(lags))
                print(
                    f"{speed:>5g}x {run + 1:>4} {len(lags):>7} {medians[-1]:>15.3f} {maxima[-1]:>12.3f} "
                    f"{maxima[-1] / limit:>12.2f} {share:>11.2f}"
                )
            summary[speed] = (medians, maxima, limit)
        peak, offline, samples = _memory(logs[10.0])
        print()
        for what, value in (("monitor", peak), ("replay of the finished file", offline)):
            print(
                f"memory of {what}: peak {value / 1e6:.0f} MB over {samples} samples = "
                f"{value / samples:.0f} bytes per sample, {value / samples * 3.6e6 / 1e9:.2f} GB per hour at 1 kHz"
            )
        for speed, (medians, maxima, limit) in summary.items():
            print(
                f"{speed:g}x real time: median lag {statistics.median(medians):.3f} s (runs {min(medians):.3f}-"
                f"{max(medians):.3f}), max {max(maxima):.3f} s (runs {min(maxima):.3f}-{max(maxima):.3f}); "
                f"limit {limit:g} s: worst max / limit = {max(maxima) / limit:.2f}"
            )


if __name__ == "__main__":
    main()
