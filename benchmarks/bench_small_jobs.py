"""Small jobs that should feel instant: each finishes within 1.5 s warm.

``lugretool simulate --duration 0.01``, ``identify friction`` and ``identify valve`` on the
shipped logs (``datasets/friction-sweep``, ``datasets/valve-test``), ``replay`` of the shipped
tracking log and ``lugretool --help``, each in fresh processes with a warm numba cache (one
unmeasured round first), alternating, beside ``python -c "import numpy"`` as the floor: what any
numpy program pays to start. Prints the median wall and CPU time (user + system of the child)
of each and the ratio of the wall time to the 1.5 s target. On a shared machine the CPU time
is closer to what an idle one would take; the load average is printed before and after.

``--baseline DIR`` runs each job also with the lugretool of another checkout ``DIR`` (put first
on ``PYTHONPATH``), alternating run by run with this one, and prints both and their ratio.

    python benchmarks/bench_small_jobs.py [--repeats 5] [--baseline ../lugretool-before]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATASETS = ROOT / "datasets"
TARGET = 1.5  # [s]
#: ``-P``: the lugretool of PYTHONPATH or the installed one, not one the working directory holds
LUGRETOOL = [sys.executable, "-P", "-c", "from lugretool.cli import main; main()"]


def jobs(out: Path) -> dict[str, list[str]]:
    """The command line of each job; outputs go under ``out``."""
    return {
        'python -c "import numpy" (floor)': [sys.executable, "-c", "import numpy"],
        "lugretool --help": [*LUGRETOOL, "--help"],
        "simulate --duration 0.01": [*LUGRETOOL, "simulate", "--duration", "0.01", "--out", str(out / "simulate")],
        "identify friction (friction-sweep)": [
            *LUGRETOOL,
            "identify",
            "friction",
            str(DATASETS / "friction-sweep" / "log.mcap"),
            "-o",
            str(out / "friction.toml"),
        ],
        "identify valve (valve-test)": [
            *LUGRETOOL,
            "identify",
            "valve",
            str(DATASETS / "valve-test" / "log.mcap"),
            "-o",
            str(out / "valve.toml"),
        ],
        "replay (tracking)": [*LUGRETOOL, "replay", str(DATASETS / "tracking" / "log.mcap"), "-o", str(out / "replay")],
    }


def run(command: list[str], pythonpath: Path | None = None) -> tuple[float, float]:
    """Wall time and CPU time (user + system of the child) of one run, with ``pythonpath``
    first on the child's ``PYTHONPATH`` if given. [s]"""
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(pythonpath), env.get("PYTHONPATH")]))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, cwd=ROOT, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--baseline", type=Path, help="another checkout of lugretool to compare with")
    args = parser.parse_args()
    versions: dict[str, Path | None] = {"this": None}
    if args.baseline is not None:
        versions = {"baseline": args.baseline.resolve(), "this": ROOT}
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory(prefix="lugretool-small-") as directory:
        commands = jobs(Path(directory))
        for command in commands.values():  # warm the cache and the file system
            for path in versions.values():
                run(command, path)
        times = {(name, version): [] for name in commands for version in versions}
        for _ in range(args.repeats):
            for name, command in commands.items():
                for version, path in versions.items():
                    times[name, version].append(run(command, path))
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"medians of {args.repeats} fresh processes each, alternating; target {TARGET} s wall")
    header = "".join(f" {version + ' wall [s]':>17s} {'CPU [s]':>8s}" for version in versions)
    ratio = f" {'wall ratio':>10s}" if len(versions) > 1 else ""
    print(f"{'job':38s}{header} {'wall/target':>12s}{ratio}")
    for name in commands:
        walls = {version: statistics.median(w for w, _ in times[name, version]) for version in versions}
        line = "".join(
            f" {walls[version]:17.2f} {statistics.median(c for _, c in times[name, version]):8.2f}"
            for version in versions
        )
        ratio = f" {walls['this'] / walls['baseline']:10.2f}" if len(versions) > 1 else ""
        print(f"{name:38s}{line} {walls['this'] / TARGET:12.2f}{ratio}")


if __name__ == "__main__":
    sys.exit(main())
