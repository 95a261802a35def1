"""Batches on each scheduler: serial, the local scheduler (a LocalCluster started for the call, as
a command does) and a cluster already running (reached by its tcp:// address).

Timed side by side in one run, median of repeats (wall clock; after a warm-up that fills
numba's cache):

- ``simulate``: the paper's protocol, Table 1's five gain sets of 300 s (the simulating part,
  no logs or report written);
- ``identify friction`` of ``--logs`` copies of the friction-sweep dataset;
- ``validate`` and ``replay`` of ``--logs`` copies of the tracking dataset;
- ``check`` of the shipped regression manifest (``datasets/manifest.toml``).

The local scheduler is what each command starts for the call: for all but ``check``, a cluster
whose workers are threads of this process (``executor(..., threads=True)``); for ``check``, one
of worker processes; the running cluster,
reached by its tcp:// address, is one of worker processes. The ratio is serial wall time over
the scheduler's: above 1 the scheduler is faster. On a
machine shared with other jobs every number grows; the ratios, measured side by side, less.

Run: python benchmarks/bench_scheduler.py [--repeats N] [--workers N] [--logs N]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


def _median(function: Callable[[], object], repeats: int) -> float:
    """Median wall-clock seconds of ``function()``. [s]"""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--logs", type=int, default=8)
    args = parser.parse_args()

    from lugretool.check import check
    from lugretool.executor import executor
    from lugretool.identify.friction import identify_friction
    from lugretool.params import preset
    from lugretool.replay import replay_logs
    from lugretool.sim.protocol import run_protocol
    from lugretool.validate.runs import validate_logs

    setup = preset("sobczyk2016")
    with tempfile.TemporaryDirectory() as scratch, executor("local", args.workers) as running:
        root = Path(scratch)
        sweeps, tracks = [], []
        for i in range(args.logs):
            sweeps.append(shutil.copyfile(DATASETS / "friction-sweep" / "log.mcap", root / f"sweep_{i}.mcap"))
            tracks.append(shutil.copyfile(DATASETS / "tracking" / "log.mcap", root / f"track_{i}.mcap"))
        jobs: dict[str, Callable[[str, int | None], object]] = {
            "simulate (5 gain sets x 300 s)": lambda s, w: run_protocol(setup, root / "sim", scheduler=s, workers=w),
            f"identify friction ({args.logs} logs)": lambda s, w: identify_friction(sweeps, scheduler=s, workers=w),
            f"validate ({args.logs} logs)": lambda s, w: validate_logs(tracks, setup, scheduler=s, workers=w),
            f"replay ({args.logs} logs)": lambda s, w: replay_logs(tracks, setup, scheduler=s, workers=w),
            "check (datasets/manifest.toml)": lambda s, w: check(DATASETS / "manifest.toml", scheduler=s, workers=w),
        }
        for job in jobs.values():  # warm-up: compile (or load) every kernel here and on the workers
            job("serial", None)
            job(str(running.address), None)
        print(f"{args.workers} local workers, median of {args.repeats}; ratio = serial wall / wall")
        print(f"{'':34}{'serial [s]':>11}{'local [s]':>11}{'ratio':>7}{'running [s]':>13}{'ratio':>7}")
        for label, job in jobs.items():
            serial = _median(lambda job=job: job("serial", None), args.repeats)
            local = _median(lambda job=job: job("local", args.workers), args.repeats)
            warm = _median(lambda job=job: job(str(running.address), None), args.repeats)
            print(f"{label:34}{serial:11.2f}{local:11.2f}{serial / local:7.2f}{warm:13.2f}{serial / warm:7.2f}")
        start = time.perf_counter()
        with executor("local", args.workers):
            started = time.perf_counter() - start
        print(f"a local cluster of {args.workers} worker processes starts and stops in {started:.2f} s")


if __name__ == "__main__":
    main()
