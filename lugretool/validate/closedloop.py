"""Closed loop: a recorded tracking run re-simulated on the plant being validated.

The scenario is rebuilt from the log: its reference (``position_ref`` and, where the log has
them, its derivatives; central differences otherwise), the measured start position, and the
schedule from the log's ``mode`` channel (else the controller's). The run goes through
:func:`lugretool.sim.run.simulate`, the simulator itself, on the control grid; when the log is
sampled otherwise, the reference is interpolated onto that grid and the simulated signals are
interpolated back onto the log's own time stamps.

Sensor noise: a log that ``lugretool simulate`` wrote says which noise seed it ran with; the
re-simulation uses that realization (``noise="log"``), so that any difference from the
recording comes from the plant alone, and the run starts where the simulator starts one (at rest
at ``position_ref[0]``). Any other log is re-simulated with ideal sensors, as is every log with
``noise="off"``, from rest at the first measured position. The common-mode pressure p1 + p2 is
not held by the controller: it wanders with the sensor noise and with the start, so the
closed loop's pressures agree only when both are the recording's; the pressure model (its own
level) scores the pressures without that sensitivity.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lugretool.errors import LogError
from lugretool.params import Setup
from lugretool.progress import Advance, within
from lugretool.sim.kernel import CASCADE
from lugretool.sim.run import SimulationResult, simulate
from lugretool.sim.scenarios import Scenario

REFERENCES = ("position_ref", "velocity_ref", "acceleration_ref", "jerk_ref")
NOISE_CHOICES = ("log", "off")
#: relative tolerance of "the log is sampled at the control period"
RATE_TOLERANCE = 1e-6


def schedule_from_modes(time: np.ndarray, modes: np.ndarray, period: float) -> tuple[float, float]:
    """(compensation start, adaptation start) [s] from a recorded ``mode`` channel.

    The first sample in mode >= 1 starts compensation and the first in mode 2 adaptation; a mode
    never reached starts one control period after the end of the log.
    """
    after_end = float(time[-1]) + period
    compensating = np.flatnonzero(modes >= 1)
    adapting = np.flatnonzero(modes >= 2)
    start = float(time[compensating[0]]) if compensating.size else after_end
    adapt = float(time[adapting[0]]) if adapting.size else after_end
    return start, max(adapt, start)


def reference_columns(columns: dict[str, np.ndarray], time: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """(n, 4) reference position, velocity, acceleration, jerk; missing ones by central differences."""
    notes = []
    refs = [np.asarray(columns["position_ref"], dtype=float)]
    for previous, name in zip(REFERENCES[:-1], REFERENCES[1:], strict=True):
        if name in columns:
            refs.append(np.asarray(columns[name], dtype=float))
        else:
            refs.append(np.gradient(refs[-1], time))
            notes.append(f"{name} from central differences of {previous}")
    return np.column_stack(refs), notes


def simulate_recorded_run(
    setup: Setup,
    time: np.ndarray,
    columns: dict[str, np.ndarray],
    seed: int | None,
    schedule: tuple[float, float] | None,
    source: str = "",
    advance: Advance | None = None,
) -> tuple[SimulationResult, dict[str, np.ndarray], list[str]]:
    """Re-simulate a recorded run; return the simulation and its signals on ``time``.

    Parameters
    ----------
    setup : Setup
        The plant being validated with the controller and settings of the run.
    time : array (n,)
        The log's sample times from its first sample. [s]
    columns : dict
        The log's channels (SI): ``position``, ``position_ref`` and optionally its derivatives.
    seed : int or None
        Sensor-noise seed of a simulated recording, which then is re-run from where the simulator
        starts (at rest at ``position_ref[0]``); None for ideal sensors and a start at the first
        measured position.
    schedule : (float, float) or None
        Compensation and adaptation start [s]; None keeps the controller's.
    source : str
        Name of the log, for error messages.
    advance : callable, optional
        Told the share of the simulation done as it advances (1 in all).
    """
    notes: list[str] = []
    if schedule is not None:
        controller = dataclasses.replace(setup.controller, compensation_start=schedule[0], adaptation_start=schedule[1])
        setup = dataclasses.replace(setup, controller=controller)
    period = setup.controller.control_period
    references, derived = reference_columns(columns, time)
    notes.extend(derived)
    steps = np.diff(time)
    on_grid = bool(np.all(np.abs(steps - period) <= RATE_TOLERANCE * period)) and abs(time[0]) <= RATE_TOLERANCE
    if on_grid:
        grid = time
    else:
        grid = np.arange(0.0, time[-1] + 0.5 * period, period)
        grid = grid[grid <= time[-1]]
        if grid.size < 3:
            raise LogError(
                f"{source}: the log spans {time[-1]:g} s, shorter than three control periods of {period:g} s"
            )
        references = np.column_stack([np.interp(grid, time, references[:, i]) for i in range(4)])
        notes.append(
            f"reference interpolated onto the control period {1e3 * period:g} ms, the simulation back onto the "
            "log's time stamps"
        )
    # a run of the simulator started at rest on its reference; any other starts where it was measured
    start = references[0, 0] if seed is not None else columns["position"][0]
    notes.append(
        "start at rest at position_ref[0], as the simulator starts a run"
        if seed is not None
        else "start at rest at the first measured position"
    )
    scenario = Scenario(
        "tracking",
        np.ascontiguousarray(grid, dtype=float),
        np.ascontiguousarray(references, dtype=float),
        CASCADE,
        float(np.clip(start, 0.0, setup.plant.cylinder.stroke)),
        description="recorded reference",
    )
    span = grid.size * period  # the phase "simulating" of simulate [s]
    progress = None if advance is None else within(lambda seconds: advance(seconds / span))
    result = simulate(setup, scenario, seed=0 if seed is None else seed, noise=seed is not None, progress=progress)
    notes.append(f"sensor noise of the recording's seed {seed}" if seed is not None else "ideal sensors (no noise)")
    signals = {name: result[name] for name in result.data}
    if not on_grid:
        signals = {name: np.interp(time, grid, values) for name, values in signals.items()}
    return result, signals, notes
