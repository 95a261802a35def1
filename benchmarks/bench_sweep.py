"""Sweep throughput: 2 local Dask workers against the serial scheduler, side by side.

The sweep is gain set x seed x one parameter (the differentiator cutoff), 60 s of the paper's
protocol per run: 5 x 4 x 5 = 100 runs. Each scheduler runs the whole sweep ``--repeat`` times
(alternating): serial, the local cluster of threads that ``lugretool sweep`` runs on (its
workers are threads of this process; the simulator releases the GIL), and a local cluster of
processes (what the commands over logs run on), for comparison. The script prints the median
wall time of each, the runs per second and the throughput ratio local / serial (target >= 1.7
on 2 workers), both in steady state (the map on a cluster whose workers are up and have run
one task each) and end to end (cluster start and close included). Run it on an otherwise idle
machine: with Linux's autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``) the
CPU is shared per session, so while other sessions keep the cores busy, this script and its
workers share one session's part of the machine and the ratio measures the load, not the
executor. It also prints the CPU time per run in this process and in a worker (equal when the
workers add no cost per run) and the load average.

The machine's own ceiling is measured beside it, without Dask: the same runs split over as many
plain Python processes, started together (each after its own warm-up), against one such process
running them all. Two processes on two cores reach 2x only when the cores do not slow each
other down; the ratio local / ceiling says how much of what the machine gives the executor gets.

Full benchmark (about 3-4 minutes on 2 free cores):

    python benchmarks/bench_sweep.py

Quicker: ``python benchmarks/bench_sweep.py --runs 20 --repeat 1``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from lugretool.executor import executor
from lugretool.sweep.run import run_one, sweep_tasks, warm_up
from lugretool.sweep.spec import load_spec

CUTOFFS = (20.0, 30.0, 40.0, 50.0, 60.0)


def spec_text(runs: int, duration: float) -> str:
    """A grid of gain sets x seeds x cutoffs with about ``runs`` points."""
    gain_sets = [1, 2, 3, 4, 5]
    seeds = max(1, round(runs / (len(gain_sets) * len(CUTOFFS))))
    cutoffs = list(CUTOFFS)
    if runs < len(gain_sets) * len(CUTOFFS):
        per = max(1, round(runs / len(gain_sets)))
        cutoffs = cutoffs[:per]
    return (
        f"[run]\nduration = {duration!r}\n[grid]\ngain_set = {gain_sets}\nseed = {list(range(seeds))}\n"
        f"sensors.cutoff_frequency = {cutoffs}\n"
    )


def cpu_timed(task) -> float:
    """CPU seconds of one run in the thread that runs it (the row itself is dropped)."""
    start = time.thread_time()
    run_one(task)
    return time.thread_time() - start


def serial_time(tasks, cpu: list[float]) -> float:
    with executor("serial") as ex:
        start = time.perf_counter()
        ex.map(run_one, tasks)
        wall = time.perf_counter() - start
        cpu.extend(ex.map(cpu_timed, tasks[:10]))
    return wall


def local_times(tasks, workers: int, cpu: list[float], threads: bool) -> tuple[float, float]:
    """(steady, end-to-end) wall time [s] of the sweep on a local cluster of threads or processes.

    End to end: what ``lugretool sweep`` does, cluster start, the map, close. Steady, on a
    second cluster: the map alone, on workers that have run one task each already (a process's
    first run loads the compiled simulator).
    """
    start = time.perf_counter()
    with executor("local", workers, threads=threads) as ex:
        ex.map(run_one, tasks)
    whole = time.perf_counter() - start
    with executor("local", workers, threads=threads) as ex:
        ex.map(run_one, tasks[:workers])
        begin = time.perf_counter()
        ex.map(run_one, tasks)
        steady = time.perf_counter() - begin
        cpu.extend(ex.map(cpu_timed, tasks[:10]))
    return steady, whole


def plain_child(spec_path: str, part: int, parts: int, sync: str) -> None:
    """One plain process of the ceiling: warm up, say ready, wait for go, run every
    ``parts``-th task from ``part``, print the wall time of the loop."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")  # as every executor task runs (lugretool.executor)
    spec = load_spec(Path(spec_path))
    tasks, _ = sweep_tasks(spec)
    warm_up(spec)
    run_one(tasks[0])
    Path(sync, f"ready-{part}").touch()
    while not Path(sync, "go").exists():
        time.sleep(0.001)
    start = time.perf_counter()
    for task in tasks[part::parts]:
        run_one(task)
    print(time.perf_counter() - start)


def plain_processes(spec_path: Path, parts: int) -> float:
    """Wall time [s] of the sweep on ``parts`` plain processes started together (the slowest)."""
    import subprocess
    import sys

    with tempfile.TemporaryDirectory() as sync:
        children = [
            subprocess.Popen(
                [sys.executable, __file__, "--child", f"{spec_path},{k},{parts},{sync}"],
                stdout=subprocess.PIPE,
                text=True,
            )
            for k in range(parts)
        ]
        while not all(Path(sync, f"ready-{k}").exists() for k in range(parts)):
            time.sleep(0.005)
        Path(sync, "go").touch()
        walls = [float(child.communicate()[0].split()[-1]) for child in children]
    return max(walls)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100, help="runs in the sweep (default 100)")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run (default 60)")
    parser.add_argument("--workers", type=int, default=2, help="local workers (default 2)")
    parser.add_argument("--repeat", type=int, default=3, help="times each scheduler runs the sweep (default 3)")
    parser.add_argument("--child", help=argparse.SUPPRESS)  # a plain process of the ceiling
    args = parser.parse_args()
    if args.child:
        spec_path, part, parts, sync = args.child.split(",")
        plain_child(spec_path, int(part), int(parts), sync)
        return
    tmp = tempfile.TemporaryDirectory()
    path = Path(tmp.name) / "bench.toml"
    path.write_text(spec_text(args.runs, args.duration), encoding="utf-8")
    spec = load_spec(path)
    tasks, _ = sweep_tasks(spec)
    warm_up(spec)  # compile (or load) the simulator once, before anything is timed
    begin = time.perf_counter()
    import distributed  # noqa: F401  (imported once per process, as by lugretool sweep: not timed below)

    imported = time.perf_counter() - begin
    serial: list[float] = []
    alone: list[float] = []
    together: list[float] = []
    kinds = {"threads": True, "processes": False}
    steady: dict[str, list[float]] = {kind: [] for kind in kinds}
    whole: dict[str, list[float]] = {kind: [] for kind in kinds}
    serial_cpu: list[float] = []
    worker_cpu: list[float] = []
    for _ in range(args.repeat):
        serial.append(serial_time(tasks, serial_cpu))
        for kind, threads in kinds.items():
            a, b = local_times(tasks, args.workers, worker_cpu if threads else [], threads)
            steady[kind].append(a)
            whole[kind].append(b)
        alone.append(plain_processes(path, 1))
        together.append(plain_processes(path, args.workers))
    tmp.cleanup()
    count = len(tasks)
    s = statistics.median(serial)
    rounded = lambda xs: [round(x, 2) for x in xs]  # noqa: E731
    print(f"sweep: {count} runs of {args.duration:g} s simulated, {args.repeat} repeats per scheduler")
    print(f"serial:                                median {s:7.2f} s  {count / s:6.2f} runs/s  all {rounded(serial)}")
    for kind in kinds:
        for label, times in (("steady", steady[kind]), ("end to end", whole[kind])):
            t = statistics.median(times)
            print(
                f"local {args.workers} {kind:9s} {label + ':':11s}      median {t:7.2f} s  {count / t:6.2f} runs/s"
                f"  all {rounded(times)}"
            )
    for kind in kinds:
        st, wh = statistics.median(steady[kind]), statistics.median(whole[kind])
        target = " (target >= 1.7x with 2 workers; what lugretool sweep runs on)" if kinds[kind] else ""
        print(
            f"throughput ratio local {kind}/serial: steady {s / st:.2f}x, "
            f"end to end {s / wh:.2f}x (cluster start and close included){target}"
        )
    print(f"importing dask.distributed took {imported:.2f} s in this process (once, before the times above)")
    st = statistics.median(steady["threads"])
    al, tg = statistics.median(alone), statistics.median(together)
    print(
        f"ceiling without Dask: {args.workers} plain processes {count / tg:6.2f} runs/s, one {count / al:6.2f} runs/s: "
        f"{al / tg:.2f}x; the cluster of threads: steady ratio {(s / st) / (al / tg):.0%} of it"
    )
    sc, wc = statistics.median(serial_cpu), statistics.median(worker_cpu)
    print(
        f"CPU time per run: median {1e3 * sc:.0f} ms in this process, {1e3 * wc:.0f} ms in a worker thread "
        f"(ratio {sc / wc:.2f}); load average over the last minute now {os.getloadavg()[0]:.1f} "
        f"on {os.cpu_count()} cores"
    )


if __name__ == "__main__":
    main()
