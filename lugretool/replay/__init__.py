"""Replay recorded logs through the adaptive friction observer, offline.

The observer-and-adaptation step is :func:`lugretool.control.observer_step`, the very function
the simulated controller calls; so is :func:`lugretool.control.tracking_errors`. Replaying a
log written by ``lugretool simulate`` therefore reproduces the simulator's estimates.

Inputs taken from the log: ``position``, ``position_ref`` (its derivatives from the log or by
central differences), ``velocity`` and ``acceleration`` (from the log, or derived by the
simulator's differentiation filter), ``mode`` (or the controller's schedule), and
``pressure_1``/``pressure_2`` or ``force`` for the measured friction. A log sampled at another
rate than the controller's period, or unevenly, is resampled onto the control grid by linear
interpolation (never extrapolated); the report says so.

The package: :mod:`~lugretool.replay.kernel` (the jitted kernel), :mod:`~lugretool.replay.inputs`
(a log onto the control grid), :mod:`~lugretool.replay.schedule` (runs of constant mode and
their windows), :mod:`~lugretool.replay.statistics` (one law over one log, with its diagnostics)
and :mod:`~lugretool.replay.run` (several logs and laws, and their outputs).
"""

from __future__ import annotations

from lugretool.control import observer_step, tracking_errors
from lugretool.replay.inputs import RATE_TOLERANCE, ReplayInputs, measured_friction, prepare_inputs
from lugretool.replay.kernel import (
    ESTIMATES,
    OUT_FRICTION_HAT,
    OUT_SIGMA0_HAT,
    OUT_SIGMA1_HAT,
    OUT_SIGMA2_HAT,
    OUT_Z_HAT,
    OUTPUTS,
    controller_for_law,
    needs_compile,
    replay_kernel,
)
from lugretool.replay.run import ReplayOutcome, output_directories, output_files, replay_logs, result_logs
from lugretool.replay.schedule import (
    MIN_ADAPTIVE_WINDOWS,
    MODE_NAMES,
    ScheduleError,
    mode_runs,
    phase_windows,
    statistics_window,
)
from lugretool.replay.statistics import ReplayResult, drift_diagnostics, replay_inputs, window_slopes

__all__ = [
    "ESTIMATES",
    "MIN_ADAPTIVE_WINDOWS",
    "MODE_NAMES",
    "OUTPUTS",
    "OUT_FRICTION_HAT",
    "OUT_SIGMA0_HAT",
    "OUT_SIGMA1_HAT",
    "OUT_SIGMA2_HAT",
    "OUT_Z_HAT",
    "RATE_TOLERANCE",
    "ReplayInputs",
    "ReplayOutcome",
    "ReplayResult",
    "ScheduleError",
    "controller_for_law",
    "drift_diagnostics",
    "measured_friction",
    "mode_runs",
    "needs_compile",
    "observer_step",
    "output_directories",
    "output_files",
    "phase_windows",
    "prepare_inputs",
    "replay_inputs",
    "replay_kernel",
    "replay_logs",
    "result_logs",
    "statistics_window",
    "tracking_errors",
    "window_slopes",
]
