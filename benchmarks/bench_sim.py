"""Speed of the simulated bench, measured side by side in one run (medians of repeats).

Prints:
- the real-time factor of the full protocol (Table 1's five gain sets, 300 s each, simulation
  only: no files) after warm-up; target >= 1000 (1500 simulated s in <= 1.5 s); measured with
  the instant valve and, in the same run, with the servovalve spool dynamics on (50 Hz,
  damping 0.7, rate limit 20 /s, a 1-period loop delay and 50 Pa pressure quantization);
- the ratio against the scipy solve_ivp reference on the same 10 s scenario; target >= 100;
- the time a fresh process takes to its first simulated step, with a cold and a warm numba
  cache; targets <= 2 s warm, <= 6 s cold.

Run: python benchmarks/bench_sim.py [--repeats N]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

FIRST_STEP = (
    "import time; t0 = time.perf_counter();"
    "from lugretool.params import preset; from lugretool.sim import scenarios;"
    "from lugretool.sim.run import simulate;"
    "simulate(preset('sobczyk2016'), scenarios.tracking(duration=0.002));"
    "print(time.perf_counter() - t0)"
)


def median_time(function, repeats: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        start = clock()
        function()
        times.append(clock() - start)
    return statistics.median(times)


def first_step(cache_dir: str) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of a fresh process to its first step. [s]"""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", FIRST_STEP], check=True, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    from lugretool.params import preset
    from lugretool.params.presets import GAIN_SETS, with_gain_set
    from lugretool.sim import scenarios
    from lugretool.sim.inputs import initial_plant_state
    from lugretool.sim.reference import reference_trajectory
    from lugretool.sim.run import simulate

    setup = preset("sobczyk2016")
    simulate(setup, scenarios.tracking(duration=1.0))  # warm-up: compile

    tracking = scenarios.tracking(duration=300.0)

    valve = dataclasses.replace(setup.plant.valve, spool_frequency=50.0, spool_damping=0.7, spool_rate_limit=20.0)
    sensors = dataclasses.replace(setup.plant.sensors, loop_delay=1, pressure_resolution=50.0)
    realistic = dataclasses.replace(setup, plant=dataclasses.replace(setup.plant, valve=valve, sensors=sensors))
    simulate(realistic, scenarios.tracking(duration=1.0))  # warm-up: the same compiled kernel

    def protocol(bench):
        for number in range(1, len(GAIN_SETS) + 1):
            simulate(with_gain_set(bench, number), tracking)

    simulated = 300.0 * len(GAIN_SETS)
    factors = {}
    for label, bench in (("instant valve", setup), ("spool dynamics on", realistic)):
        protocol_seconds = median_time(lambda bench=bench: protocol(bench), args.repeats)
        protocol_cpu = median_time(lambda bench=bench: protocol(bench), args.repeats, clock=time.process_time)
        factors[label] = simulated / protocol_seconds
        print(
            f"full protocol, {label}: {simulated:g} simulated s in {protocol_seconds:.3f} s [CPU {protocol_cpu:.3f} s]"
            f" (median of {args.repeats}), real-time factor {factors[label]:.0f} [CPU {simulated / protocol_cpu:.0f}]"
            " (target >= 1000)"
        )
    print(f"spool dynamics on / instant valve speed: {factors['spool dynamics on'] / factors['instant valve']:.2f}")

    short = scenarios.tracking(duration=10.0)
    result = simulate(setup, short)
    kernel_seconds = median_time(lambda: simulate(setup, short), max(args.repeats, 5))
    initial = initial_plant_state(setup, short.initial_position)
    commands = result["valve_command"]
    reference_seconds = median_time(lambda: reference_trajectory(setup, commands, initial), 1)
    print(
        f"10 s scenario: kernel {kernel_seconds * 1e3:.1f} ms, scipy solve_ivp reference "
        f"{reference_seconds:.2f} s, ratio {reference_seconds / kernel_seconds:.0f} "
        "(target >= 100)"
    )

    with tempfile.TemporaryDirectory() as cache:
        cold, cold_cpu = first_step(cache)
        warm_runs = [first_step(cache) for _ in range(args.repeats)]
    warm = statistics.median(w for w, _ in warm_runs)
    warm_cpu = statistics.median(c for _, c in warm_runs)
    print(
        f"fresh process to first simulated step: cold cache {cold:.2f} s [CPU {cold_cpu:.2f} s], warm cache "
        f"{warm:.2f} s [CPU {warm_cpu:.2f} s] (median of {args.repeats}; targets <= 2 s warm, <= 6 s cold); "
        f"compile share {cold - warm:.2f} s"
    )


if __name__ == "__main__":
    main()
