"""The fast command changes of blocked-piston valve tests, and the pieces of a record the spool
fit (:mod:`lugretool.identify.spoolfit`) compares around them.

A fast change (:func:`fast_changes`) is a command jump the spool's lag and the loop delay
show in the pressures; so is a stretch of a sweep (:func:`sweep_windows`: a chirp, sines or
fast ramps) whose command moves fast at frequencies near the spool's. The :data:`WINDOW` after
each one is compared, over segments of
:data:`HORIZON` reset to the recorded pressures. A record is cut into pieces (:func:`pieces`)
around them so that long holds cost no prediction, and the coarse profile compares a share
of the windows (:func:`thinned`). :func:`fastest_speed` is the speed a spool without a rate
limit reaches after the changes: a limit above it is not seen.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from lugretool._jit import jit
from lugretool.identify.prediction import PredictionRun, prepare_prediction
from lugretool.model.valve import spool_motion
from lugretool.params import Setup

#: a command change at least this large within one sample is a fast change [-]
FAST_CHANGE = 0.02
#: ... when the command then holds (within :data:`HOLD_TOLERANCE`) this long [s]
HOLD = 0.02
HOLD_TOLERANCE = 0.005
#: ... and both chambers' normalized pressures lie within this range at the change
PRESSURE_RANGE = (0.03, 0.97)
#: samples compared after each fast change [s]
WINDOW = 0.03
#: segment length: pressures reset to the record this often [s]
HORIZON = 0.01
#: a piece of a valve test starts this long before a fast change the command held still for as long [s]
SETTLE = 0.2
#: a sweep window's command moves at least this fast (root mean square rate) [1/s]
SWEEP_RATE = 5.0
#: ... at this frequency or above (root mean square acceleration over rate, over 2 pi): the
#: coarse profile's lowest spool frequency is 10 Hz [Hz]
SWEEP_FREQUENCY = 12.0
#: substeps per sample of the free spool of :func:`fastest_speed`
SPEED_SUBSTEPS = 10


def fast_changes(command: np.ndarray, pressures: Sequence[np.ndarray], period: float) -> np.ndarray:
    """Samples at which the command jumps by :data:`FAST_CHANGE` or more within one sample and then
    holds :data:`HOLD`, both normalized pressures (``pressures``, [-]) within
    :data:`PRESSURE_RANGE`."""
    u = np.asarray(command, float)
    hold = max(1, int(round(HOLD / period)))
    jumps = np.flatnonzero(np.abs(np.diff(u)) >= FAST_CHANGE) + 1
    low, high = PRESSURE_RANGE
    kept = []
    for k in jumps:
        if k + hold > u.size or np.max(np.abs(u[k : k + hold] - u[k])) > HOLD_TOLERANCE:
            continue
        if all(low <= p[k] <= high for p in pressures):
            kept.append(k)
    return np.asarray(kept, dtype=np.int64)


def sweep_windows(command: np.ndarray, pressures: Sequence[np.ndarray], period: float) -> np.ndarray:
    """First samples of the consecutive windows of :data:`WINDOW` in which the command moves at
    every sample, at a root mean square rate of :data:`SWEEP_RATE` or more and at
    :data:`SWEEP_FREQUENCY` or above, with both normalized pressures (``pressures``, [-]) within
    :data:`PRESSURE_RANGE` throughout. A held command (steps) has none."""
    u = np.asarray(command, float)
    width = max(2, int(round(WINDOW / period)))
    low, high = PRESSURE_RANGE
    inside = np.logical_and.reduce([(p >= low) & (p <= high) for p in pressures])
    kept = []
    for k in range(1, u.size - width - 1, width):
        rate = np.diff(u[k - 1 : k + width + 1]) / period  # the rates into and out of each sample
        if np.any(rate == 0.0) or not np.all(inside[k : k + width]):
            continue
        acceleration = np.diff(rate) / period
        rms_rate = math.sqrt(float(np.mean(rate[1:] ** 2)))
        frequency = math.sqrt(float(np.mean(acceleration**2))) / rms_rate / (2.0 * math.pi)
        if rms_rate >= SWEEP_RATE and frequency >= SWEEP_FREQUENCY:
            kept.append(k)
    return np.asarray(kept, dtype=np.int64)


def spool_runs(source: str, setup: Setup, command: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> list[PredictionRun]:
    """A valve test prepared for :func:`fit_spool`: segments of :data:`HORIZON`, the windows
    after each fast change and the sweep windows (:func:`sweep_windows`) compared, one block each.

    The record is cut into pieces (:func:`pieces`) that start :data:`SETTLE` before a fast
    change the command held still for at least as long, and end with the last window before
    the next such change; the rest of the record (long holds) is left out. The prediction
    starts each piece's spool at rest at zero: over the held command it settles where the
    valve's did.
    """
    period = setup.controller.control_period
    air = setup.plant.air
    span = air.supply_pressure - air.atmospheric_pressure
    command, p1, p2 = (np.asarray(x, float) for x in (command, p1, p2))
    normalized = [(p - air.atmospheric_pressure) / span for p in (p1, p2)]
    changes = fast_changes(command, normalized, period)
    width = max(2, int(round(WINDOW / period)))
    sweeps = sweep_windows(command, normalized, period)
    if sweeps.size:  # those that no step's window overlaps
        near = np.searchsorted(changes, sweeps + width) - np.searchsorted(changes, sweeps - width, side="right")
        changes = np.union1d(changes, sweeps[near == 0])
    runs = []
    for first, stop in pieces(command, changes, width, period):
        inside = changes[(changes >= first) & (changes < stop)] - first
        run = prepare_prediction(
            source,
            setup,
            command[first:stop],
            {"pressure_1": p1[first:stop], "pressure_2": p2[first:stop]},
            blocked=True,
            horizon=HORIZON,
        )
        n = run.command.size
        window = np.zeros(n, bool)
        for k in inside:
            window[k : k + width] = True
        keep = run.keep & window
        owner = np.searchsorted(inside, np.arange(n), side="right") - 1
        # the plant is stepped from the reset before each window to its end; elsewhere the spool only
        active = window.copy()
        for k in inside:
            start = run.starts[np.searchsorted(run.starts, k, side="right") - 1]
            active[start:k] = True
        runs.append(dataclasses.replace(run, keep=keep, blocks=owner[keep], active=active))
    return runs


def pieces(command: np.ndarray, changes: np.ndarray, width: int, period: float) -> list[tuple[int, int]]:
    """The pieces (first sample, end) of a record for :func:`spool_runs`.

    A piece starts :data:`SETTLE` [s] before the end of a hold of the command at least that
    long (the spool is at rest at its end), the latest one before a fast change, and ends
    ``width`` samples after the last change before the next such start; with no such hold
    before it, a change belongs to the piece before (or the first piece starts at the record's
    start).
    """
    u = np.asarray(command, float)
    m = max(1, int(round(SETTLE / period)))
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(u)) + 1, [u.size]])
    ends = bounds[1:][np.diff(bounds) >= m]  # ends of the holds of at least SETTLE
    out: list[tuple[int, int]] = []
    for k in (int(c) for c in changes):
        i = int(np.searchsorted(ends, k, side="right")) - 1
        start = int(ends[i]) - m if i >= 0 else -1
        if not out:
            out.append((max(start, 0), k + width))
        elif start >= out[-1][1]:
            out.append((start, k + width))
        else:  # the spool carries on from the piece before
            out[-1] = (out[-1][0], k + width)
    return [(a, min(b, u.size)) for a, b in out]


@jit
def _free_speeds(
    applied: np.ndarray, period: float, substeps: int, natural_frequency: float, damping_ratio: float, out: np.ndarray
) -> None:
    """The fastest |xs'| [1/s] within each sample of a spool without a rate limit driven by
    ``applied`` [-] (the simulator's :func:`~lugretool.model.valve.spool_motion`, ``substeps``
    per ``period`` [s]), from rest at the first command; wn [rad/s], zeta [1]."""
    h = period / substeps
    xs = min(max(applied[0], -1.0), 1.0)
    xr = 0.0
    for k in range(applied.size):
        top = 0.0
        for _ in range(substeps):
            xs, xr = spool_motion(applied[k], xs, xr, h, natural_frequency, damping_ratio, math.inf)
            top = max(top, abs(xr))
        out[k] = top


def fastest_speed(runs: Sequence[PredictionRun], frequency: float, damping: float, delay: int) -> float:
    """The fastest speed a spool of ``frequency`` [Hz] and ``damping`` [1] without a rate limit
    reaches in the compared windows of ``runs`` under their commands delayed by ``delay``
    [samples]: a rate limit above it is not seen. [1/s]"""
    from lugretool.sim.command_driven import applied_command

    top = 0.0
    for run in runs:
        applied = np.ascontiguousarray(applied_command(run.command, delay))
        speeds = np.empty(applied.size)
        period = run.setup.controller.control_period
        _free_speeds(applied, period, SPEED_SUBSTEPS, 2.0 * math.pi * frequency, damping, speeds)
        if np.any(run.keep):
            top = max(top, float(np.max(speeds[run.keep])))
    return top


def thinned(run: PredictionRun, every: int) -> PredictionRun:
    """``run`` comparing every ``every``-th of its windows (blocks) only, the plant stepped only there."""
    dropped = np.zeros(run.command.size, bool)
    dropped[run.keep] = run.blocks % every != 0
    active = None if run.active is None else run.active & ~dropped
    return dataclasses.replace(run, keep=run.keep & ~dropped, blocks=run.blocks[run.blocks % every == 0], active=active)
