"""Speed of the replay: observer and adaptation over a 300 s, 1 kHz log, after warm-up.

The log is simulated once (not timed) and prepared (not timed: reading is not counted); the
kernel run is timed, median of repeats. Target: >= 5 million samples per second. For scale it
also prints the simulator's own samples per second on the same scenario.

Run: python benchmarks/bench_replay.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    import numpy as np

    from lugretool.params import preset
    from lugretool.replay import ReplayInputs, replay_inputs
    from lugretool.sim import scenarios
    from lugretool.sim.run import simulate

    setup = preset("sobczyk2016")
    result = simulate(setup, scenarios.tracking(duration=300.0))
    columns = {
        name: result[name]
        for name in (
            "position",
            "velocity",
            "acceleration",
            "position_ref",
            "velocity_ref",
            "acceleration_ref",
            "pressure_1",
            "pressure_2",
        )
    }
    inputs = ReplayInputs(
        "benchmark",
        np.rint(result.time * 1e9).astype(np.int64),
        result.time,
        columns,
        result["mode"].astype(np.int64),
        setup,
    )
    replay_inputs(inputs)  # warm-up: compile
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        replay_inputs(inputs)
        times.append(time.perf_counter() - start)
    seconds = statistics.median(times)
    n = result.time.size
    print(
        f"replay of {n} samples: {seconds * 1e3:.1f} ms (median of {args.repeats}), "
        f"{n / seconds / 1e6:.1f} million samples/s (target >= 5), including window "
        "statistics and drift diagnostics"
    )
    start = time.perf_counter()
    simulate(setup, scenarios.tracking(duration=300.0))
    sim_seconds = time.perf_counter() - start
    print(
        f"simulator on the same scenario: {n / sim_seconds / 1e6:.2f} million samples/s; "
        f"replay/simulate speed ratio {sim_seconds / seconds:.1f}"
    )


if __name__ == "__main__":
    main()
