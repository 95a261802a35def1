"""``lugretool warmup``: compile every kernel into the cache, for image builds and CI caches.

A fresh install compiles its numba kernels on first use (about 30 s for ``check``). ``warmup``
runs each kind of job once on a tiny input of its own, in a temporary directory, so that every
kernel the commands use is compiled and cached: the simulator's three loops (tracking,
velocity and pressure), the log writers and readers, replay, the three validation levels, the
valve and friction identifications and the report's decimation. The cache goes where the
command line puts it (``NUMBA_CACHE_DIR``, or beside the sources, or
``~/.cache/lugretool/numba``: :func:`lugretool._cache.configure_cache`); run it as the user
and with the environment that will run the commands.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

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

    def replay() -> Any:
        from lugretool.commands.replay import replay_command

        return replay_command([tracking], work / "replay", compensation_start=0.1, adaptation_start=0.2, jobs=1)

    def validate() -> Any:
        from lugretool.commands.validate import validate_command

        return validate_command([tracking], out=work / "validate", scheduler="serial", init_window=0.05)

    def valve() -> Any:
        from lugretool.identify.valve import identify_valve

        return identify_valve([work / "valve-test" / "log.mcap"], scheduler="serial")

    def friction() -> Any:
        from lugretool.identify.friction import identify_friction

        return identify_friction([work / "friction-sweep" / "log.mcap"], scheduler="serial")

    return [
        ("the simulator (tracking loop), the logs and the report", simulate("tracking", 0.3, gain_sets=[1, 2])),
        ("the simulator (velocity loop)", simulate("friction-sweep", None)),
        ("the simulator (pressure loop)", simulate("presliding", 0.3)),
        ("the simulator (valve test)", simulate("valve-test", None)),
        ("replay", replay),
        ("validation", validate),
        ("valve identification", valve),
        ("friction identification", friction),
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
