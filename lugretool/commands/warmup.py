"""``lugretool warmup``: compile every kernel into the cache, for image builds and CI caches.

A fresh install compiles its numba kernels on first use (about 30 s for ``check``). ``warmup``
runs each kind of job once on a tiny input of its own, in a temporary directory, so that every
kernel the commands use is compiled and cached: the simulator's three loops (tracking,
velocity and pressure; with the instant valve and with the spool's dynamics), the log writers
and readers (MCAP and CSV), replay (with velocities recorded and derived), the three validation
levels, the valve, friction, dynamic and grey-box identifications (the grey-box and spool fits'
command-driven plant), the force-driven axis (its loop and its validation) and the report's
decimation: every kernel of :data:`lugretool.cli.console.KERNELS` and
:data:`~lugretool.cli.console.INPUT_KERNELS`.
The cache goes where the command line puts it (``NUMBA_CACHE_DIR``, or beside the sources, or
``~/.cache/lugretool/numba``: :func:`lugretool._cache.configure_cache`); run it as the user
and with the environment that will run the commands.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import LugretoolError


def _steps(work: Path) -> list[tuple[str, Callable[[], Any]]]:
    from lugretool.params import preset

    setup = preset("sobczyk2016")

    def simulate(scenario: str, duration: float | None, **options: Any) -> Callable[[], Any]:
        def run() -> Any:
            from lugretool.report.simreport import write_simulation_report
            from lugretool.sim.protocol import simulate_bench

            outcome = simulate_bench(setup, work / scenario, scenario, duration=duration, **options)
            write_simulation_report(outcome)
            return outcome

        return run

    tracking = work / "tracking" / "gain_set_1" / "log.mcap"

    def spool() -> Any:
        from lugretool.sim.run import compile_simulator

        return compile_simulator(preset("sobczyk2016-rig"))

    def replay() -> Any:
        from lugretool.commands.replay import replay_command

        return replay_command([tracking], work / "replay", compensation_start=0.1, adaptation_start=0.2, jobs=1)

    def validate() -> Any:
        from lugretool.commands.validate import validate_command

        static = work / "validate-static"
        validate_command([tracking], out=static, levels="inverse", friction="static", init_window=0.05)
        return validate_command([tracking], out=work / "validate", scheduler="serial", init_window=0.05)

    def valve() -> Any:
        from lugretool.identify.valve import identify_valve

        return identify_valve([work / "valve-test" / "log.mcap"], scheduler="serial")

    def friction() -> Any:
        from lugretool.identify.friction import identify_friction

        return identify_friction([work / "friction-sweep" / "log.mcap"], scheduler="serial")

    def dynamic() -> Any:
        from lugretool.identify.dynamic import identify_dynamic

        return identify_dynamic([work / "presliding" / "log.mcap"], scheduler="serial")

    def greybox() -> Any:
        from lugretool.identify.greybox import identify_greybox

        return identify_greybox([tracking], ["loop_delay"], scheduler="serial")

    def csv_replay() -> Any:
        from lugretool.commands.replay import replay_command
        from lugretool.logs import read_log, write_log

        log = read_log(tracking)
        columns = {name: values for name, values in log.columns.items() if name not in ("velocity", "acceleration")}
        write_log({"time_ns": log.time_ns, **columns}, work / "csv" / "log.csv", dict(log.parameters))
        return replay_command(
            [work / "csv" / "log.csv"], work / "csv-replay", compensation_start=0.1, adaptation_start=0.2, jobs=1
        )

    def readers() -> Any:
        from lugretool.logs import read_log, write_log
        from lugretool.report.decimate import envelopes

        log = read_log(tracking)
        write_log(log, work / "json.mcap", message_encoding="json")
        read_log(work / "json.mcap")
        ragged = work / "ragged.csv"  # a row short of a value: the reader counts the lines to name it
        ragged.write_text("time,position\n0.0,0.1\n0.001,\n0.002,0.3\n")
        try:
            read_log(ragged)
        except LugretoolError:
            pass
        x = np.arange(20_000, dtype=float)
        return envelopes(x, [np.sin(x), np.where(x > 100, x, np.nan)], 100)  # a report's long lines

    def axis() -> Any:
        from lugretool.logs import read_log
        from lugretool.params.axis import ForcePlant, Mechanics, PositionController, StaticFriction
        from lugretool.sim.axisrun import simulate_axis_run
        from lugretool.validate.axis import validate_axis

        # the published EMPS axis (datasets/emps) and its position controller
        friction = StaticFriction(coulomb_friction=20.4, static_friction=20.4, sigma2=203.5)
        plant = ForcePlant(Mechanics(95.1, -3.16), friction)
        controller = PositionController("position_pd", 160.18, 243.45, 35.15, 10.0, 1e-3, (0.5, 0.5), 1)
        files, _, _ = simulate_axis_run(plant, controller, work / "axis", duration=0.3)
        return validate_axis(read_log(files[0]), plant, controller)

    return [
        ("the simulator (tracking loop), the logs and the report", simulate("tracking", 0.3, gain_sets=[1, 2])),
        ("the simulator (velocity loop)", simulate("friction-sweep", None)),
        ("the simulator (pressure loop)", simulate("presliding", 1.0)),  # pre-sliding for identify dynamic
        ("the simulator (valve test)", simulate("valve-test", None)),
        ("the simulator with the spool's dynamics", spool),  # its own compile (sim.kernel.spool_factors)
        ("replay", replay),
        ("replay of a CSV log without velocities", csv_replay),
        ("validation", validate),
        ("valve identification", valve),
        ("friction identification", friction),
        ("dynamic identification", dynamic),
        ("grey-box identification", greybox),
        ("the force-driven axis and its validation", axis),
        ("the JSON and CSV log readers and the report's decimation", readers),
    ]


def warmup_command(say: Callable[[str], None] = lambda line: None) -> list[tuple[str, float, str]]:
    """Compile and cache every kernel; return (step, seconds, "ok" or why it stopped early).

    A step whose tiny input is too small for its fit still compiles the kernels it reached
    before it stopped; its outcome says so. ``say`` is told each step as it starts.
    """
    from lugretool._cache import configure_cache

    configure_cache()
    done = []
    with tempfile.TemporaryDirectory(prefix="lugretool-warmup-") as directory:
        for name, step in _steps(Path(directory)):
            say(f"compiling {name}")
            start = time.perf_counter()
            try:
                step()
                outcome = "ok"
            except LugretoolError as err:  # a fit refused on the tiny input: its kernels ran
                outcome = f"stopped early: {str(err).splitlines()[0][:120]}"
            done.append((name, time.perf_counter() - start, outcome))
    return done
