"""A recorded log checked and brought onto the control grid for replay.

Inputs taken from the log: ``position``, ``position_ref`` (its derivatives from the log or by
central differences), ``velocity`` and ``acceleration`` (from the log, or derived by the
simulator's differentiation filter), ``mode`` (or the controller's schedule), and
``pressure_1``/``pressure_2`` or ``force`` for the measured friction. A log sampled at another
rate than the controller's period, or unevenly, is resampled onto the control grid by linear
interpolation (never extrapolated); the report says so.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lugretool.control import Mode, scheduled_mode
from lugretool.errors import LogError, UsageError
from lugretool.filters import differentiate, differentiator_coefficients
from lugretool.model import pneumatics
from lugretool.params import Controller, Setup, checked_log_parameters, setup_from_dict
from lugretool.params.describe import describe_controller
from lugretool.replay.kernel import ESTIMATES
from lugretool.replay.schedule import ScheduleError

#: relative tolerance of "the log is sampled at the control period"
RATE_TOLERANCE = 1e-6


@dataclass
class ReplayInputs:
    """A log brought onto the control grid: what the observer needs, in SI."""

    source: str
    time_ns: np.ndarray
    time: np.ndarray  # [s] from the first sample
    columns: dict[str, np.ndarray]
    modes: np.ndarray
    setup: Setup
    notes: list[str] = field(default_factory=list)


def _log_setup(log: Any, base: Setup) -> tuple[Setup, bool]:
    """The parameters a log carries (written by simulate), on top of ``base``."""
    parameters = {k: v for k, v in checked_log_parameters(log, base).items() if k != "run"}
    if not parameters:
        return base, False
    return setup_from_dict(parameters, base, f"{log.source} parameters"), True


def _central_derivative(values: np.ndarray, dt: float) -> np.ndarray:
    return np.gradient(values, dt)


def replay_setup(
    log: Any,
    setup: Setup,
    use_log_parameters: bool = True,
    controller_override: Controller | None = None,
    schedule: tuple[float | None, float | None] | None = None,
) -> tuple[Setup, list[str], bool, bool]:
    """The parameters a replay of ``log`` runs with (:func:`prepare_inputs`' first step): the
    parameters the log carries (``log.parameters``) over ``setup``, then ``controller_override``,
    then the ``schedule`` [s]. Returns the setup, its notes, whether the log's parameters were
    used and whether a schedule was given."""
    notes: list[str] = []
    carried = False
    if use_log_parameters:
        setup, carried = _log_setup(log, setup)
        if carried:
            notes.append("controller and plant parameters taken from the log")
    if controller_override is not None:
        setup = dataclasses.replace(setup, controller=controller_override)
        notes.append("controller parameters from the given controller file")
    given = schedule is not None and any(x is not None for x in schedule)
    if given:
        assert schedule is not None
        c = setup.controller
        compensation, adaptation = schedule
        if adaptation is None:
            adaptation = max(c.adaptation_start, float(compensation))  # type: ignore[arg-type]
        if compensation is None:
            compensation = min(c.compensation_start, adaptation)
        if not 0.0 <= compensation <= adaptation:
            raise UsageError(
                f"the schedule needs 0 <= compensation start ({compensation:g} s) "
                f"<= adaptation start ({adaptation:g} s)"
            )
        controller = dataclasses.replace(c, compensation_start=compensation, adaptation_start=adaptation)
        setup = dataclasses.replace(setup, controller=controller)
    return setup, notes, carried, given


def prepare_inputs(
    log: Any,
    setup: Setup,
    use_log_parameters: bool = True,
    controller_override: Controller | None = None,
    schedule: tuple[float | None, float | None] | None = None,
) -> ReplayInputs:
    """Check and align a log for replay; raise ``LogError`` naming what is missing.

    The schedule (the compensation mode of each sample) comes, in this order, from
    ``schedule`` = (compensation start, adaptation start) [s], either of which may be None
    (then the compensation start is at most the adaptation start, and the adaptation start at
    least the compensation start, of the controller's schedule); the log's ``mode`` channel;
    the controller parameters the log carries; the first change of the estimates the log
    recorded (``sigma0_hat``, ``sigma1_hat``, ``sigma2_hat``); the controller's schedule.
    A log that has none of its own and ends before the controller's adaptation starts raises
    :class:`ScheduleError`, since it would never adapt.
    """
    setup, notes, carried, given = replay_setup(log, setup, use_log_parameters, controller_override, schedule)
    if "position_ref" not in log.columns:
        raise LogError(
            f"{log.source}: replay needs the reference trajectory: no channel "
            "'position_ref' (map a channel onto it: position_ref=<channel>)"
        )
    if "position" not in log.columns:
        raise LogError(f"{log.source}: replay needs the measured position: no channel 'position'")
    period = setup.controller.control_period
    t_ns = np.asarray(log.time_ns, dtype=np.int64)
    if t_ns.size < 3:
        raise LogError(f"{log.source}: {t_ns.size} samples are too few to replay")
    t = (t_ns - t_ns[0]) * 1e-9
    steps = np.diff(t)
    uniform = np.all(np.abs(steps - period) <= RATE_TOLERANCE * period)
    columns = {name: np.asarray(values, dtype=float) for name, values in log.columns.items()}
    if not uniform:
        from lugretool.logs.align import MAX_ALIGNED_SAMPLES

        count = float(t[-1]) / period  # (a Python float: inf, not an overflow warning, for a tiny period)
        if not count <= MAX_ALIGNED_SAMPLES:
            raise LogError(
                f"{log.source}: {float(t[-1]):g} s on the control period of {period:g} s would be {count:.3g} "
                f"samples (at most {MAX_ALIGNED_SAMPLES:.0e}): the controller's control_period is wrong"
            )
        grid = np.arange(0.0, t[-1] + 0.5 * period, period)
        grid = grid[grid <= t[-1]]
        if grid.size < 3:
            raise LogError(
                f"{log.source}: the log spans {t[-1]:g} s, shorter than three control periods of {period:g} s"
            )
        median = float(np.median(steps))
        notes.append(
            f"resampled from a median interval of {1e3 * median:.4g} ms onto the control "
            f"period {1e3 * period:g} ms by linear interpolation"
        )
        columns = {name: np.interp(grid, t, values) for name, values in columns.items()}
        if "mode" in columns:  # a mode is a level, not a signal: hold the previous value
            index = np.searchsorted(t, grid, side="right") - 1
            columns["mode"] = np.asarray(log.columns["mode"], dtype=float)[index]
        t_ns = t_ns[0] + np.rint(grid * 1e9).astype(np.int64)
        t = grid
        for name in ("velocity", "acceleration"):  # re-derive on the new grid
            columns.pop(name, None)
    sensors = setup.plant.sensors
    if "velocity" not in columns or "acceleration" not in columns:
        coefficients = differentiator_coefficients(
            sensors.differentiator, period, sensors.cutoff_frequency, sensors.damping_ratio
        )
        velocity, acceleration = differentiate(columns["position"], coefficients)
        columns.setdefault("velocity", velocity)
        columns.setdefault("acceleration", acceleration)
        notes.append(
            f"velocity and acceleration derived by the {sensors.differentiator} differentiator of the simulator"
        )
    if "velocity_ref" not in columns:
        columns["velocity_ref"] = _central_derivative(columns["position_ref"], period)
        notes.append("velocity_ref from central differences of position_ref")
    if "acceleration_ref" not in columns:
        columns["acceleration_ref"] = _central_derivative(columns["velocity_ref"], period)
        notes.append("acceleration_ref from central differences of velocity_ref")
    if "mode" in columns and not given:
        mode = columns["mode"]
        known = np.isin(mode, [float(m) for m in Mode])
        if not np.all(known):
            bad = int(np.nonzero(~known)[0][0])
            raise LogError(f"{log.source}: channel 'mode' must hold 0, 1 or 2; row {bad} has {mode[bad]!r}")
        modes = mode.astype(np.int64)
        notes.append("schedule from the log's mode channel")
    else:
        c = setup.controller
        if given:
            origin = "given"
        elif carried:
            origin = "from the controller parameters the log carries"
        else:
            start = _first_adaptation(t, columns)
            if start is not None:
                c = dataclasses.replace(c, compensation_start=min(c.compensation_start, start), adaptation_start=start)
                setup = dataclasses.replace(setup, controller=c)
                origin = "from the first change of the logged estimates"
            else:
                origin = "of the controller"
        if t[-1] < c.adaptation_start:
            raise ScheduleError(
                f"{log.source}: the log spans {t[-1]:.4g} s and ends before adaptation starts at "
                f"{c.adaptation_start:g} s (schedule {origin}; the log has no mode channel): it would never adapt",
                log.source,
                float(t[-1]),
                c.adaptation_start,
            )
        modes = np.array([scheduled_mode(x, c.compensation_start, c.adaptation_start) for x in t], dtype=np.int64)
        notes.append(
            f"schedule {origin}: compensation from {c.compensation_start:g} s, adaptation from {c.adaptation_start:g} s"
        )
    for name in ("position", "velocity", "acceleration", "position_ref", "velocity_ref", "acceleration_ref"):
        bad = ~np.isfinite(columns[name])
        if np.any(bad):
            row = int(np.nonzero(bad)[0][0])
            raise LogError(f"{log.source}: channel {name!r} is not finite at row {row} (t = {t[row]:.6g} s)")
    schedule_note = next((n for n in notes if n.startswith("schedule")), "")
    notes.insert(
        0, describe_controller(setup.controller, _controller_origin(setup, carried, controller_override), schedule_note)
    )
    return ReplayInputs(log.source, t_ns, t, columns, modes, setup, notes)


def _controller_origin(setup: Setup, carried: bool, override: Controller | None) -> str:
    """Where the controller a replay runs came from, for its notes."""
    from lugretool.params import preset

    if override is not None:
        return "the given controller file"
    if carried:
        return "the log's parameters"
    if setup.controller == preset("sobczyk2016").controller:
        return "preset sobczyk2016 (the log carries none)"
    return "the plant file"


def _first_adaptation(time: np.ndarray, columns: dict[str, np.ndarray]) -> float | None:
    """Time [s] of the first sample at which a logged estimate differs from its first value.

    The recorded estimates are constant until the controller starts adapting; None when the
    log recorded none, or they never change.
    """
    changes = []
    for name in ESTIMATES:
        if name in columns:
            values = columns[name]
            moved = np.nonzero(np.isfinite(values) & (values != values[0]))[0]
            if moved.size:
                changes.append(int(moved[0]))
    if not changes:
        return None
    # the controller logs the estimate it used, before that sample's update (replay_kernel)
    return float(time[max(min(changes) - 1, 0)])


def measured_friction(inputs: ReplayInputs) -> np.ndarray | None:
    """A (p1 - p2) - M a, or force - M a when the log has a force channel. [N]"""
    cylinder = inputs.setup.plant.cylinder
    c = inputs.columns
    if "force" in c:
        return pneumatics.measured_friction(c["force"], c["acceleration"], cylinder.moving_mass)
    if "pressure_1" in c and "pressure_2" in c:
        drive = pneumatics.pneumatic_force(c["pressure_1"], c["pressure_2"], cylinder.area)
        return pneumatics.measured_friction(drive, c["acceleration"], cylinder.moving_mass)
    return None
