"""Validation of a force-driven plant (:class:`~lugretool.params.axis.ForcePlant`) on a log.

Two levels, each when the log has what it needs:

- ``inverse``: the model the plant file holds, ``M a + f(v) + offset`` (minus an external force
  channel), against the log's ``force`` channel, on the derivatives of the recipe the plant was
  identified with (its ``[identification]`` group:
  :func:`lugretool.filters.zero_phase.published_idim_columns`) and scored on the force and the
  prediction decimated as the fit decimated them. On the estimation log this is exactly the
  relative error identification reported (EMPS: 4.0834 %, Janot, Gautier, Brunot 2019). A
  plant without a recipe is scored with the benchmark's defaults (100 Hz at 1 kHz, 4th order,
  border 50, decimation 10 scaled to the rate).
- ``closed_loop``: the run re-simulated with a linear position controller
  (:class:`~lugretool.params.axis.PositionController`,
  :func:`lugretool.sim.axisloop.simulate_axis_loop`) on the log's ``position_ref``, from rest
  at the first measured position; the simulated drive force (output gain x applied command)
  against the ``force`` channel, the simulated position against the measured one low-passed
  by the recipe's zero-phase filter (as the benchmark scores it), and the tracking error
  (RMSE only: its mean is about zero), on the samples from the recipe's border on.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lugretool.errors import LogError
from lugretool.filters.zero_phase import butterworth_filtfilt, matlab_decimate, published_idim_columns, sample_rate
from lugretool.model.axis import axis_friction
from lugretool.params.axis import ForcePlant, Identification, PositionController
from lugretool.scores import score
from lugretool.sim.axisloop import DEFAULT_AXIS_SUBSTEPS, plant_vector, simulate_axis_loop
from lugretool.validate import LevelResult, ValidationResult, channel_score
from lugretool.validate.closedloop import RATE_TOLERANCE

AXIS_LEVELS = ("inverse", "closed_loop")


def default_recipe(rate: float) -> Identification:
    """The benchmark's recipe at ``rate`` [Hz]: cutoff rate / 10, 4th order, border 50, decimation 10."""
    return Identification("idim", 0.1 * rate, 4, 50, 10, 0.0)


def _friction(plant: ForcePlant, velocity: np.ndarray) -> np.ndarray:
    p = plant_vector(plant)
    return np.array([axis_friction(v, p[2], p[3], p[4], p[5], p[6], p[7], p[8]) for v in velocity])


def _inverse(log: Any, plant: ForcePlant, recipe: Identification, recorded: bool) -> LevelResult:
    level = LevelResult("inverse")
    columns = log.columns
    if "force" not in columns:
        level.skipped = "needs channel 'force' (the drive force)"
        return level
    time = log.time_s
    rate = sample_rate(time)
    _, velocity, acceleration, keep = published_idim_columns(
        np.asarray(columns["position"], float), rate, recipe.cutoff, recipe.order, recipe.border
    )
    m = plant.mechanics
    predicted_kept = m.moving_mass * acceleration + _friction(plant, velocity) + m.force_offset
    if "external_force" in columns:
        predicted_kept = predicted_kept - np.asarray(columns["external_force"], float)[keep]
    force = np.asarray(columns["force"], float)
    predicted = np.full(force.shape, math.nan)
    predicted[keep] = predicted_kept
    level.measured["force"] = force
    level.predicted["force"] = predicted
    step = recipe.decimation
    level.scores["force"] = score(matlab_decimate(force[keep], step), matlab_decimate(predicted_kept, step))
    where = "the plant file's [identification] recipe" if recorded else "the benchmark's default recipe"
    level.notes.append(
        f"M a + f(v) + offset (static map, the model the plant file holds) against the force channel; "
        f"velocity and acceleration by central differences after a zero-phase {recipe.cutoff:.6g} Hz "
        f"order-{recipe.order} Butterworth low-pass, from sample {recipe.border}, force and prediction "
        f"decimated by {step} ({where}); the first {recipe.border - 1} samples have no prediction"
    )
    if "external_force" in columns:
        level.notes.append("the external_force channel is subtracted from the model's force")
    return level


def _closed_loop(
    log: Any, plant: ForcePlant, controller: PositionController | None, recipe: Identification, substeps: int
) -> LevelResult:
    level = LevelResult("closed_loop")
    columns = log.columns
    if controller is None:
        level.skipped = (
            'needs a position controller (--controller with [controller] kind = "position_pd"): '
            "a force-driven plant file holds none"
        )
        return level
    if "position_ref" not in columns:
        level.skipped = "needs channel 'position_ref'"
        return level
    time = log.time_s
    period = controller.control_period
    steps = np.diff(time)
    on_grid = bool(np.all(np.abs(steps - period) <= 1e-3 * period)) and abs(time[0]) <= RATE_TOLERANCE
    grid = time if on_grid else np.arange(0.0, time[-1] + 0.5 * period, period)
    grid = grid[grid <= time[-1] + 1e-12]
    if grid.size < 3:
        raise LogError(f"{log.source}: the log spans {time[-1]:g} s, shorter than three control periods")
    reference = np.interp(grid, time, np.asarray(columns["position_ref"], float))
    external = None
    if "external_force" in columns:
        external = np.interp(grid, time, np.asarray(columns["external_force"], float))
        level.notes.append("the external_force channel adds to the drive force")
    position = np.asarray(columns["position"], float)
    run = simulate_axis_loop(
        plant, controller, reference, external_force=external, substeps=substeps, start=float(position[0])
    )
    if on_grid:
        sim_position, sim_force = run.position, run.force
    else:
        sim_position, sim_force = np.interp(time, grid, run.position), np.interp(time, grid, run.force)
        level.notes.append(
            f"reference interpolated onto the control period {1e3 * period:g} ms, the simulation back onto the log's "
            "time stamps"
        )
    rate = sample_rate(time)
    filtered = butterworth_filtfilt(position, recipe.cutoff, rate, recipe.order)
    level.measured["position"] = filtered
    level.predicted["position"] = sim_position
    reference_log = np.asarray(columns["position_ref"], float)
    level.measured["tracking_error"] = position - reference_log
    level.predicted["tracking_error"] = sim_position - reference_log
    if "force" in columns:
        level.measured["force"] = np.asarray(columns["force"], float)
        level.predicted["force"] = sim_force
    keep = slice(max(recipe.border - 1, 0), None)
    for channel in level.predicted:
        level.scores[channel] = channel_score(channel, level.measured[channel][keep], level.predicted[channel][keep])
    level.notes.append(
        f"linear position law, kp {controller.position_gain:g} 1/s, kv {controller.velocity_gain:g} V/(m/s), "
        f"saturation {controller.command_limit:g} V, output gain {controller.output_gain:.6g} N/V, loop delay "
        f"{controller.loop_delay} period(s); RK4, {substeps} steps per period, sign(v); from rest at the first "
        f"measured position; position against the measured one after the zero-phase {recipe.cutoff:.6g} Hz "
        f"low-pass; scored from sample {recipe.border}"
    )
    return level


def validate_axis(
    log: Any,
    plant: ForcePlant,
    controller: PositionController | None = None,
    *,
    levels: tuple[str, ...] | None = None,
    substeps: int = DEFAULT_AXIS_SUBSTEPS,
) -> ValidationResult:
    """Score the force-driven ``plant`` on one recorded run (see the module docstring).

    Parameters
    ----------
    log : BenchLog
        The recording: ``position`` and ``force`` [N] (the drive force), ``position_ref`` for
        the closed loop, optionally ``external_force`` [N].
    plant : ForcePlant
        The axis under test.
    controller : PositionController, optional
        The run's controller, for the closed loop.
    levels : tuple of str, optional
        Levels to run (of :data:`AXIS_LEVELS`); by default every level that can.
    substeps : int
        RK4 steps per control period of the closed loop.

    Raises
    ------
    LogError
        If the log lacks ``position``, a named level cannot run, or none can.
    """
    if "position" not in log.columns:
        raise LogError(f"{log.source}: validate needs channel 'position'")
    time = log.time_s
    if time.size < 100:
        raise LogError(f"{log.source}: {time.size} samples are too few to validate a force-driven axis (need 100)")
    wanted = AXIS_LEVELS if levels is None else tuple(levels)
    for name in wanted:
        if name not in AXIS_LEVELS:
            raise LogError(f"{log.source}: a force-driven plant has no {name} level; it has {', '.join(AXIS_LEVELS)}")
    recorded = plant.identification is not None
    recipe = plant.identification if plant.identification is not None else default_recipe(sample_rate(time))
    runners = {
        "inverse": lambda: _inverse(log, plant, recipe, recorded),
        "closed_loop": lambda: _closed_loop(log, plant, controller, recipe, substeps),
    }
    results: dict[str, LevelResult] = {}
    for name in wanted:
        level = runners[name]()
        if not level.ran and levels is not None:
            raise LogError(f"{log.source}: the {name} level {level.skipped}")
        for channel, values in level.measured.items():
            if not np.all(np.isfinite(values)):
                row = int(np.flatnonzero(~np.isfinite(values))[0])
                raise LogError(f"{log.source}: channel {channel!r} is not finite at row {row}")
        results[name] = level
    if not any(level.ran for level in results.values()):
        reasons = "; ".join(f"the {name} level {level.skipped}" for name, level in results.items())
        raise LogError(f"{log.source}: no validation level can run: {reasons}")
    notes = [f"Scores from sample {recipe.border} (the recipe's border); force-driven plant"]
    return ValidationResult(log.source, np.asarray(log.time_ns), time, 0.0, results, notes)
