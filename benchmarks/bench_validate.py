"""Speed of ``validate``: a 300 s, 1 kHz tracking log scored on all three levels, after warm-up.

The log is simulated and written once (not timed). Timed, median of repeats, side by side:

- ``validate``: the three levels and their scores on the log in memory (target: <= 2 s);
- ``read + validate``: the same with reading the MCAP;
- ``validate --out``: the whole command, with the report, JSON and predictions MCAP.

Wall-clock and CPU seconds are both printed: on a machine shared with other jobs the wall
clock grows, the CPU time much less.

Run: python benchmarks/bench_validate.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

TARGET_SECONDS = 2.0


def _median(function, repeats: int) -> tuple[float, float]:
    """Median wall-clock and CPU seconds of ``function()`` (CPU time is what a loaded machine
    does not inflate). [s]"""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    from lugretool.commands.validate import validate_command
    from lugretool.logs import read_log
    from lugretool.params import preset
    from lugretool.params.presets import with_gain_set
    from lugretool.sim import scenarios
    from lugretool.sim.protocol import write_run_log
    from lugretool.sim.run import simulate
    from lugretool.validate import validate
    from lugretool.validate.runs import validation_setup

    setup = with_gain_set(preset("sobczyk2016"), 5)
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "log.mcap"
        write_run_log(simulate(setup, scenarios.tracking(duration=300.0), seed=0), path, gain_set=5)
        log = read_log(path)
        full, _, _ = validation_setup(log, preset("sobczyk2016"), "preset", None)
        result = validate(log, full)  # warm-up: compile
        in_memory = _median(lambda: validate(log, full), args.repeats)
        with_read = _median(lambda: validate(log=read_log(path), setup=full), args.repeats)
        outputs = _median(lambda: validate_command([path], out=Path(scratch) / "out"), max(1, args.repeats // 2))
    n = log.time_ns.size
    print(f"log: {n} samples ({n / 1000:g} s at 1 kHz), {len(result.rows())} channels scored")
    print("                          wall [s]  cpu [s]  wall / in-memory wall")
    for label, (wall, cpu) in (
        ("validate (in memory)", in_memory),
        ("read + validate", with_read),
        ("validate --out (reports)", outputs),
    ):
        print(f"{label:<26}{wall:8.3f}  {cpu:7.3f}  {wall / in_memory[0]:6.2f} x")
    print(f"validate (in memory): {n / in_memory[0] / 1e6:.2f} M samples/s")
    verdict = "within" if in_memory[0] <= TARGET_SECONDS else "OVER"
    print(f"target: validate of a 300 s log within {TARGET_SECONDS:g} s: {verdict} (median {in_memory[0]:.3f} s)")


if __name__ == "__main__":
    main()
