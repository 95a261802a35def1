"""Speed of ``validate``: a 300 s, 1 kHz tracking log scored on all three levels, after warm-up.

The log is simulated and written once (not timed). Timed, median of repeats, side by side:

- ``validate``: the three levels and their scores on the log in memory (target: <= 2 s);
- ``read + validate``: the same with reading the MCAP;
- ``validate --out``: the whole command, with the report, JSON and predictions MCAP.

Run: python benchmarks/bench_validate.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

TARGET_SECONDS = 2.0


def _median(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    from lugretool.commands.validate import validate_command
    from lugretool.logs import read_log
    from lugretool.params import preset
    from lugretool.presets import with_gain_set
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
    print(f"validate (in memory)      median {in_memory:.3f} s  ({n / in_memory / 1e6:.2f} M samples/s)")
    print(f"read + validate           median {with_read:.3f} s  ({with_read / in_memory:.2f} x in memory)")
    print(f"validate --out (reports)  median {outputs:.3f} s  ({outputs / in_memory:.2f} x in memory)")
    verdict = "within" if in_memory <= TARGET_SECONDS else "OVER"
    print(f"target: validate of a 300 s log within {TARGET_SECONDS:g} s: {verdict} ({in_memory:.3f} s)")


if __name__ == "__main__":
    main()
