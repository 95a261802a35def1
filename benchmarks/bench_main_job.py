"""The README's main job, end to end: ``lugretool simulate --out DIR`` on the built-in default
(Table 1's five gain sets, 300 s each at 1 kHz, logs, metrics and the report).

Runs the command in fresh processes with a warm numba cache, the default (binary MCAP logs),
``--log-format mcap-float32`` (float32 fields) and ``--log-format mcap-json`` (the JSON logs of
earlier releases) side by side, alternating,
and prints the median wall time of each and the size of what each writes. Targets: the default
within 10 s warm; its output at most half of the 350 MB the JSON logs took (same channels and
rate). The CPU time is printed too: on a shared machine it is what an idle one would take. The
cold first run is measured by ``bench_sim.py``.

First it prints the main job against the bare simulation of the same protocol, side by side in
one warm process, alternating: the five runs simulated in memory (no logs, no report), the
command's library call (simulation and logs), the protocol report alone, and the whole command
in a fresh process. Targets: the report within 0.5 s warm, the whole main job within 3 times the
bare simulation.

    python benchmarks/bench_main_job.py [--repeats 3] [--ratio-only]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMAND = [sys.executable, "-c", "from lugretool.cli import main; main()", "simulate"]


def run(out: Path, extra: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system of the child) of one run. [s]"""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([*COMMAND, "--out", str(out), *extra], check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


#: times, in one warm process: the bare simulation of the protocol, the command's library call
#: (simulation and the five logs) and the protocol report, alternating; prints medians as JSON
PHASES = r"""
import json, statistics, sys, tempfile, time
from pathlib import Path
from lugretool.params import preset
from lugretool.params.presets import with_gain_set
from lugretool.sim import scenarios
from lugretool.sim.protocol import simulate_bench
from lugretool.sim.run import simulate
from lugretool.report.simreport import write_simulation_report
setup = preset("sobczyk2016")
repeats = int(sys.argv[1])
program = scenarios.tracking(duration=300.0, period=setup.controller.control_period)
def bare():
    for n in range(1, 6):
        simulate(with_gain_set(setup, n), program, seed=0, noise=True)
times = {"bare": [], "job": [], "report": []}
with tempfile.TemporaryDirectory() as d:
    simulate_bench(setup, Path(d) / "warm", gain_sets=[1], duration=1.0)
    for i in range(repeats):
        t = time.perf_counter(); bare(); times["bare"].append(time.perf_counter() - t)
        t = time.perf_counter(); outcome = simulate_bench(setup, Path(d) / f"run{i}")
        times["job"].append(time.perf_counter() - t)
        t = time.perf_counter(); write_simulation_report(outcome); times["report"].append(time.perf_counter() - t)
print(json.dumps({k: statistics.median(v) for k, v in times.items()}))
"""


def main_job_ratio(repeats: int) -> None:
    """The main job against the bare simulation of its protocol, and the report time."""
    import json

    done = subprocess.run([sys.executable, "-c", PHASES, str(repeats)], check=True, capture_output=True, text=True)
    phases = json.loads(done.stdout.strip().splitlines()[-1])
    with tempfile.TemporaryDirectory() as d:
        run(Path(d) / "warm-up", ["--gain-set", "1", "--duration", "1"])
        walls = [run(Path(d) / f"cli{i}", [])[0] for i in range(repeats)]
    bare, job, report = phases["bare"], phases["job"], phases["report"]
    command = statistics.median(walls)
    print(f"main job against the bare simulation of its protocol (5 x 300 s), warm, median of {repeats}")
    print(f"  bare simulation, in memory          {bare:6.2f} s")
    print(f"  simulation and five logs            {job:6.2f} s   ({job / bare:4.2f}x the bare simulation)")
    print(f"  protocol report                     {report:6.2f} s   (target <= 0.5 s)")
    print(f"  in-process main job (logs, report)  {job + report:6.2f} s   ({(job + report) / bare:4.2f}x)")
    print(f"  lugretool simulate, fresh process   {command:6.2f} s   ({command / bare:4.2f}x; target <= 3x)")


def size(directory: Path) -> int:
    return sum(p.stat().st_size for p in directory.rglob("*") if p.is_file())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ratio-only", action="store_true", help="Only the ratio to the bare simulation.")
    args = parser.parse_args()
    main_job_ratio(args.repeats)
    if args.ratio_only:
        return
    variants = {
        "default (binary MCAP)": [],
        "--log-format mcap-float32": ["--log-format", "mcap-float32"],
        "--log-format mcap-json": ["--log-format", "mcap-json"],
    }
    times: dict[str, list[float]] = {k: [] for k in variants}
    cpu: dict[str, list[float]] = {k: [] for k in variants}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as d:
        run(Path(d) / "warm-up", ["--gain-set", "1", "--duration", "1"])  # compile once, not timed
        for i in range(args.repeats):
            for k, extra in variants.items():
                out = Path(d) / f"{i}-{len(times[k])}-{extra[-1] if extra else 'default'}"
                wall, used = run(out, extra)
                times[k].append(wall)
                cpu[k].append(used)
                sizes[k] = size(out)
    print(f"lugretool simulate --out DIR, warm cache, median of {args.repeats} (CPU time of the process in brackets)")
    base = statistics.median(times["--log-format mcap-json"])
    for k in variants:
        m = statistics.median(times[k])
        print(
            f"  {k:24s} {m:6.1f} s [{statistics.median(cpu[k]):5.1f} s]  ({base / m:4.1f}x faster than JSON)   "
            f"output {sizes[k] / 1e6:6.1f} MB"
        )
    json_size = sizes["--log-format mcap-json"]
    ratio = sizes["default (binary MCAP)"] / json_size
    ratio32 = sizes["--log-format mcap-float32"] / json_size
    print(
        f"  output / JSON: default {ratio:.2f}, mcap-float32 {ratio32:.2f}   targets: default <= 10 s; "
        "output <= 0.5 of 350 MB"
    )


if __name__ == "__main__":
    main()
