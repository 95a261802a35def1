"""Identification speed: friction from a 300 s, 1 kHz log, valve flows from a 60 s test.

Simulates the two logs once (friction sweep over 31 speeds cut to 300 s; valve test over 25
command magnitudes cut to 60 s), then times, several times each, the identification on the
log in memory (plateau detection and fit; flow samples and fit) and the whole library call
(``identify_friction`` / ``identify_valve``: read the MCAP, identify, write the plant file).
Prints the medians and their ratio to the targets: friction within 1 s, valve within 2 s
(targets apply to the identification; the read time is shown apart). Last, ``identify_valve``
on the default valve test of a bench with a 25 Hz spool and a delay of 2 periods (22.4 s: the
flow steps and the spool block), which adds the spool's fit to the flows', and beside it that of
a 55 Hz spool limited to 30 /s (delay 1), whose rate limit is fitted jointly. IDIM on the EMPS
data runs with every row (the published recipe) and with the row mask (``min_travel``).

    python benchmarks/bench_identify.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.io

from lugretool.commands.simulate import simulate_command
from lugretool.identify.friction import (
    PNEUMATIC_MIN_TRAVEL,
    fit_inverse_dynamics,
    fit_static_friction,
    identify_friction,
    plateaus_of_log,
)
from lugretool.identify.valve import fit_valve_flows, flow_samples, identify_valve
from lugretool.logs import read_log
from lugretool.params import preset, save_setup

EMPS = Path(__file__).resolve().parents[1] / "tests" / "data" / "emps" / "DATA_EMPS.mat"
FRICTION_TARGET = 1.0  # s, 300 s log at 1 kHz
VALVE_TARGET = 2.0  # s, 60 s test
MIN_TRAVEL = PNEUMATIC_MIN_TRAVEL  # [Fs/sigma0] the row mask idim uses on a pneumatic drive


def _median(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    setup = preset("sobczyk2016")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        speeds = ",".join(f"{v:.5g}" for v in list(np.geomspace(0.01, 0.14, 30)) + [0.35])
        simulate_command(tmp / "sweep", scenario="friction-sweep", speeds=speeds, duration=300.0)
        commands = ",".join(f"{u:.4g}" for u in np.linspace(0.12, 1.0, 25))
        simulate_command(tmp / "valve", scenario="valve-test", commands=commands, duration=60.0)
        sweep_path, valve_path = tmp / "sweep" / "log.mcap", tmp / "valve" / "log.mcap"
        spool_plant = tmp / "spool.toml"
        spooled = dataclasses.replace(setup.plant.valve, spool_frequency=25.0, spool_damping=0.5)
        delayed = dataclasses.replace(setup.plant.sensors, loop_delay=2)
        spool_setup = setup.replace(plant=dataclasses.replace(setup.plant, valve=spooled, sensors=delayed))
        save_setup(spool_setup, spool_plant)
        simulate_command(tmp / "spool", scenario="valve-test", plant_file=spool_plant, seed=1)
        spool_path = tmp / "spool" / "log.mcap"
        limited = dataclasses.replace(spooled, spool_frequency=55.0, spool_rate_limit=30.0)
        delayed_1 = dataclasses.replace(delayed, loop_delay=1)
        save_setup(setup.replace(plant=dataclasses.replace(setup.plant, valve=limited, sensors=delayed_1)), spool_plant)
        simulate_command(tmp / "limited", scenario="valve-test", plant_file=spool_plant, seed=1)
        limited_path = tmp / "limited" / "log.mcap"

        sweep = read_log(sweep_path)
        valve = read_log(valve_path)
        cyl, air = setup.plant.cylinder, setup.plant.air

        def friction_in_memory():
            plateaus = plateaus_of_log(
                sweep, mass=cyl.moving_mass, area=cyl.area, atmospheric_pressure=air.atmospheric_pressure
            )
            fit_static_friction(
                [p.velocity for p in plateaus], [p.friction for p in plateaus], prior=setup.plant.friction
            )

        def valve_in_memory():
            samples = flow_samples(
                valve.time_s,
                valve["pressure_1"],
                valve["pressure_2"],
                valve["valve_command"],
                cylinder=cyl,
                air=air,
                position=valve["position"],
            )
            fit_valve_flows(samples, base=setup.plant.valve)

        emps = scipy.io.loadmat(EMPS)
        emps_args = (emps["t"].ravel(), emps["qm"].ravel(), (emps["gtau"] * emps["vir"]).ravel())

        def idim_emps():
            fit_inverse_dynamics(*emps_args, prior=setup.plant.friction, offset=True)

        def idim_emps_masked():
            fit_inverse_dynamics(*emps_args, prior=setup.plant.friction, offset=True, min_travel=MIN_TRAVEL)

        friction_in_memory()  # compile the jitted helpers once
        valve_in_memory()
        rows = [
            ("friction, 300 s log in memory", _median(friction_in_memory, args.repeats), FRICTION_TARGET),
            ("valve, 60 s test in memory", _median(valve_in_memory, args.repeats), VALVE_TARGET),
            ("idim, EMPS 24.8 s at 1 kHz (published recipe)", _median(idim_emps, args.repeats), None),
            (f"idim, EMPS, row mask (min_travel {MIN_TRAVEL:g})", _median(idim_emps_masked, args.repeats), None),
            ("read 300 s MCAP", _median(lambda: read_log(sweep_path), args.repeats), None),
            ("read 60 s MCAP", _median(lambda: read_log(valve_path), args.repeats), None),
            (
                "identify_friction (read + fit + write)",
                _median(
                    lambda: identify_friction([sweep_path], out=tmp / "f.toml", keep_undetermined=True), args.repeats
                ),
                None,
            ),
            (
                "identify_valve (read + fit + write)",
                _median(lambda: identify_valve([valve_path], out=tmp / "v.toml"), args.repeats),
                None,
            ),
            (
                "identify_valve, flows and spool (22.4 s)",
                _median(lambda: identify_valve([spool_path], out=tmp / "s.toml"), args.repeats),
                None,
            ),
            (
                "identify_valve, ... and rate limit (22.4 s)",
                _median(lambda: identify_valve([limited_path], out=tmp / "l.toml"), args.repeats),
                None,
            ),
        ]
        print(
            f"samples: sweep {len(sweep)} ({sweep.duration_s:.0f} s), valve {len(valve)} "
            f"({valve.duration_s:.0f} s); median of {args.repeats}"
        )
        for label, seconds, target in rows:
            ratio = f"{seconds / target:.2f} of the {target:g} s target" if target else ""
            print(f"{label:42s} {seconds:8.3f} s  {ratio}")


if __name__ == "__main__":
    main()
