"""``lugretool simulate``: the simulated bench from the command's option values."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from pathlib import Path

from lugretool.errors import UsageError
from lugretool.presets import parse_gain_sets
from lugretool.sim import scenarios
from lugretool.sim.protocol import SimulateOutcome, load_run_setup, simulate_bench
from lugretool.sim.run import replace_substeps

#: what :func:`simulate_command` returns
SimulateSummary = SimulateOutcome


def _floats(text: str | None, option: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise UsageError(f"{option} {text!r} must be comma-separated numbers") from None


def simulate_command(
    out: Path,
    scenario: str = "tracking",
    preset_name: str = "sobczyk2016",
    plant_file: Path | None = None,
    controller_file: Path | None = None,
    gain_set: str = "all",
    duration: float | None = None,
    seed: int = 0,
    noise: bool = True,
    jobs: int = 1,
    log_format: str = "mcap",
    trajectory: str = "sine",
    trajectory_file: Path | None = None,
    speeds: str | None = None,
    commands: str | None = None,
    progress_factory: Callable[[float], contextlib.AbstractContextManager] | None = None,
    status: Callable[[str], None] | None = None,
    substeps: int | None = None,
) -> SimulateSummary:
    """Everything ``lugretool simulate`` does; returns what it wrote and found.

    ``gain_set`` is ``all`` or numbers like ``1,3,5``; ``speeds`` and ``commands`` are
    comma-separated numbers. ``progress_factory(total_seconds)`` returns a context manager whose
    value is called with each increment of simulated time (the CLI passes a progress bar).
    """
    setup = load_run_setup(preset_name, plant_file, controller_file)
    if substeps is not None:
        setup = replace_substeps(setup, substeps)
    period = setup.controller.control_period
    if jobs < 1:
        raise UsageError(f"--jobs {jobs} must be >= 1")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"--duration {duration:g} s must be a positive number")
    if scenario not in scenarios.SCENARIOS:
        raise UsageError(f"unknown scenario {scenario!r}; expected one of {', '.join(scenarios.SCENARIOS)}")
    numbers = parse_gain_sets(gain_set, "--gain-set") if scenario == "tracking" else None
    if scenario == "tracking" and (trajectory != "sine" or trajectory_file is not None):
        if numbers is not None and len(numbers) != 1:
            raise UsageError("a step or CSV trajectory runs one gain set; pass --gain-set N")
        if trajectory == "csv" and trajectory_file is None:
            raise UsageError("the csv trajectory needs a --trajectory-file")
    if duration is not None and scenario != "tracking" and int(round(duration / period)) < 2:
        raise UsageError(f"--duration {duration:g} s is shorter than two control periods")
    return simulate_bench(
        setup,
        out,
        scenario,
        numbers,
        duration,
        seed,
        noise,
        jobs,
        log_format,
        trajectory,
        trajectory_file,
        _floats(speeds, "--speeds") if scenario == "friction-sweep" else None,
        _floats(commands, "--commands") if scenario == "valve-test" else None,
        progress_factory=progress_factory,
        status=status,
    )
