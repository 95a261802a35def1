"""A recording's aligned samples onto the control grid, piece by piece, as
:func:`lugretool.replay.inputs.prepare_inputs` brings the finished log onto it.

Every step of ``prepare_inputs`` gives each sample a value that depends on that sample and
those before it, or on its next one or two, so the pieces are exact:

- the time from the first sample, ``(t_ns - t_ns[0]) * 1e-9``, and the check that the log is
  sampled at the control period, step by step;
- otherwise the grid ``k * period`` and linear interpolation between the two samples around
  each grid point (a grid point waits for the sample after it);
- velocity and acceleration by the simulator's differentiator, whose state is carried from
  piece to piece (:func:`lugretool.filters.differentiate` with ``state``);
- velocity_ref and acceleration_ref by central differences (``numpy.gradient``): each value
  waits for its next neighbour, and the last one for the end of the recording;
- the mode of each sample: the log's mode channel, or the schedule (given, carried by the log,
  or the controller's), or the first change of the logged estimates, which the modes wait for.

What only the whole log decides (whether it is sampled at the control period at all, the
notes) is checked at the end against ``prepare_inputs`` itself (:mod:`lugretool.monitor.live`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from lugretool.control import Mode
from lugretool.errors import LogError
from lugretool.filters import STATE_SIZE, differentiate, differentiator_coefficients
from lugretool.logs.align import MAX_ALIGNED_SAMPLES
from lugretool.model import pneumatics
from lugretool.monitor.buffers import Growing
from lugretool.params import Setup
from lugretool.replay.inputs import RATE_TOLERANCE
from lugretool.replay.kernel import ESTIMATES

#: the kernel's inputs, in the order prepare_inputs checks them
KERNEL_INPUTS = ("position", "velocity", "acceleration", "position_ref", "velocity_ref", "acceleration_ref")
#: further channels held for the measured friction and the alarm rules
EXTRAS = ("pressure_1", "pressure_2", "force", "valve_command")


class Resample(Exception):
    """A step between samples is not the control period: start over on the control grid."""


def schedule_modes(time: np.ndarray, compensation_start: float, adaptation_start: float) -> np.ndarray:
    """:func:`lugretool.control.scheduled_mode` of each time [s], as int64."""
    modes = np.full(time.shape, int(Mode.ADAPTIVE), np.int64)
    modes[time < adaptation_start] = int(Mode.FIXED)
    modes[time < compensation_start] = int(Mode.NONE)
    return modes


class _Gradient:
    """``numpy.gradient(values, dt)`` of a series given in pieces: each value once its next
    one has arrived, the last at :meth:`finish`; the same operations on the same numbers."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.last: list[float] = []  # the value before the pending one, and the pending one

    def push(self, values: np.ndarray) -> np.ndarray:
        if values.size == 0:
            return values
        first = len(self.last) == 0
        joined = np.concatenate([np.array(self.last, np.float64), values])
        if joined.size < 2:
            self.last = joined.tolist()
            return np.zeros(0)
        g = np.gradient(joined, self.dt)
        out = g[0 if first else len(self.last) - 1 : joined.size - 1]
        self.last = joined[-2:].tolist()
        return out

    def finish(self) -> np.ndarray:
        if len(self.last) < 2:
            return np.zeros(0)
        return np.gradient(np.array(self.last, np.float64), self.dt)[-1:]


class LiveInputs:
    """The replay inputs of a recording in progress: :meth:`push` aligned samples,
    :meth:`finish` at the end; ``ready`` rows of every held column are final."""

    def __init__(
        self, setup: Setup, given: bool, carried: bool, names: Any, source: str, resample: bool = False
    ) -> None:
        self.setup = setup
        self.source = source
        self.period = setup.controller.control_period
        self.resample = resample
        names = list(names)
        self.names = names
        self.keep_velocity = not resample and "velocity" in names
        self.keep_acceleration = not resample and "acceleration" in names
        self.coefficients = None
        if not (self.keep_velocity and self.keep_acceleration):
            s = setup.plant.sensors
            self.coefficients = differentiator_coefficients(
                s.differentiator, self.period, s.cutoff_frequency, s.damping_ratio
            )
        self.filter_state = np.zeros(STATE_SIZE)
        self.vref = None if "velocity_ref" in names else _Gradient(self.period)
        self.aref = None if "acceleration_ref" in names else _Gradient(self.period)
        if "mode" in names and not given:
            self.schedule = "channel"
        elif given or carried or not any(e in names for e in ESTIMATES):
            self.schedule = "known"
        else:
            self.schedule = "first change"  # the modes wait for the first change of an estimate
        self.first_values: dict[str, float] = {}
        self.time_ns = Growing(np.int64)
        self.time = Growing()
        self.modes = Growing(np.int64)
        self.columns = {n: Growing() for n in KERNEL_INPUTS + EXTRAS if n in KERNEL_INPUTS or n in names}
        self.measured = Growing() if "force" in names or ("pressure_1" in names and "pressure_2" in names) else None
        self.t0_ns: int | None = None
        self.last_t: float | None = None
        self.tail_t = np.zeros(0)
        self.tail: dict[str, np.ndarray] = {n: np.zeros(0) for n in names}
        self.next_grid = 0
        self.ready = 0
        self.finished = False

    @property
    def schedule_known(self) -> bool:
        return self.schedule != "first change"

    def push(self, time_ns: np.ndarray, columns: dict[str, np.ndarray]) -> None:
        """Aligned samples in time order (``columns``: the held signals); raise
        :class:`Resample` when a step between samples is not the control period."""
        if time_ns.size == 0:
            return
        if self.t0_ns is None:
            self.t0_ns = int(time_ns[0])
        t = (time_ns - self.t0_ns) * 1e-9
        if self.resample:
            self.tail_t = np.concatenate([self.tail_t, t])
            for name in self.names:
                self.tail[name] = np.concatenate([self.tail[name], columns[name]])
            self._grid(final=False)
            return
        previous = t if self.last_t is None else np.concatenate([[self.last_t], t])
        steps = np.diff(previous)
        if not np.all(np.abs(steps - self.period) <= RATE_TOLERANCE * self.period):
            raise Resample
        self.last_t = float(t[-1])
        self._grid_samples(time_ns, t, columns)

    def _grid(self, final: bool) -> None:
        """Grid points k * period up to the last sample (before it, unless ``final``)."""
        if self.tail_t.size == 0:
            return
        limit = self.tail_t[-1]
        if not float(limit) / self.period <= MAX_ALIGNED_SAMPLES:  # as prepare_inputs refuses it
            raise LogError(
                f"{self.source}: {float(limit):g} s on the control period of {self.period:g} s would be "
                f"{float(limit) / self.period:.3g} samples (at most {MAX_ALIGNED_SAMPLES:.0e}): the controller's "
                "control_period is wrong"
            )
        stop = int(limit // self.period) + 2
        grid = np.arange(self.next_grid, max(stop, self.next_grid)) * self.period
        grid = grid[grid <= limit] if final else grid[grid < limit]
        if grid.size == 0:
            return
        columns = {}
        for name in self.names:
            if name == "mode":  # a level: hold the previous value
                index = np.searchsorted(self.tail_t, grid, side="right") - 1
                columns[name] = self.tail[name][index]
            elif name not in ("velocity", "acceleration"):  # re-derived on the grid
                columns[name] = np.interp(grid, self.tail_t, self.tail[name])
        assert self.t0_ns is not None
        time_ns = self.t0_ns + np.rint(grid * 1e9).astype(np.int64)
        self.next_grid += grid.size
        keep = max(int(np.searchsorted(self.tail_t, self.next_grid * self.period, side="right")) - 1, 0)
        self.tail_t = self.tail_t[keep:]
        self.tail = {n: v[keep:] for n, v in self.tail.items()}
        self._grid_samples(time_ns, grid, columns)

    def _grid_samples(self, time_ns: np.ndarray, t: np.ndarray, columns: dict[str, np.ndarray]) -> None:
        """Samples on the control grid: derivatives, modes, the rows that became final."""
        start = len(self.time)
        self.time_ns.extend(time_ns)
        self.time.extend(t)
        velocity = acceleration = np.zeros(0)
        if self.coefficients is not None:
            velocity, acceleration = differentiate(columns["position"], self.coefficients, self.filter_state)
        c = self.columns
        c["position"].extend(columns["position"])
        c["velocity"].extend(columns["velocity"] if self.keep_velocity else velocity)
        c["acceleration"].extend(columns["acceleration"] if self.keep_acceleration else acceleration)
        c["position_ref"].extend(columns["position_ref"])
        vref = columns["velocity_ref"] if self.vref is None else self.vref.push(columns["position_ref"])
        c["velocity_ref"].extend(vref)
        c["acceleration_ref"].extend(columns["acceleration_ref"] if self.aref is None else self.aref.push(vref))
        for name in EXTRAS:
            if name in columns:
                c[name].extend(columns[name])
        self._modes(start, t, columns)
        self._ready()

    def _modes(self, start: int, t: np.ndarray, columns: dict[str, np.ndarray]) -> None:
        if self.schedule == "channel":
            mode = columns["mode"]
            known = np.isin(mode, [float(m) for m in Mode])
            if not np.all(known):
                bad = int(np.nonzero(~known)[0][0])
                raise LogError(
                    f"{self.source}: channel 'mode' must hold 0, 1 or 2; row {start + bad} has {mode[bad]!r}"
                )
            self.modes.extend(mode.astype(np.int64))
            return
        if self.schedule == "first change":
            changed = []
            for name in ESTIMATES:
                if name in columns:
                    values = columns[name]
                    first = self.first_values.setdefault(name, float(values[0]))
                    moved = np.nonzero(np.isfinite(values) & (values != first))[0]
                    if moved.size:
                        changed.append(start + int(moved[0]))
            if not changed:
                return
            # the controller logs the estimate it used, before that sample's update
            at = float(self.time.values[max(min(changed) - 1, 0)])
            c = self.setup.controller
            c = dataclasses.replace(c, compensation_start=min(c.compensation_start, at), adaptation_start=at)
            self.setup = dataclasses.replace(self.setup, controller=c)
            self.schedule = "known"
        c = self.setup.controller
        pending = self.time.values[len(self.modes) :]
        self.modes.extend(schedule_modes(pending, c.compensation_start, c.adaptation_start))

    def _ready(self) -> None:
        c = self.columns
        ready = min(len(self.modes), len(c["velocity_ref"]), len(c["acceleration_ref"]))
        a = self.ready
        if ready <= a:
            return
        for name in KERNEL_INPUTS:
            bad = ~np.isfinite(c[name].values[a:ready])
            if np.any(bad):
                row = a + int(np.nonzero(bad)[0][0])
                raise LogError(
                    f"{self.source}: channel {name!r} is not finite at row {row} (t = {self.time.values[row]:.6g} s)"
                )
        if self.measured is not None:
            cylinder = self.setup.plant.cylinder
            acceleration = c["acceleration"].values[a:ready]
            if "force" in c:
                drive = c["force"].values[a:ready]
            else:
                drive = pneumatics.pneumatic_force(
                    c["pressure_1"].values[a:ready], c["pressure_2"].values[a:ready], cylinder.area
                )
            self.measured.extend(pneumatics.measured_friction(drive, acceleration, cylinder.moving_mass))
        self.ready = ready

    def finish(self) -> None:
        """The recording ended: the last grid points, derivatives and modes."""
        self.finished = True
        if self.resample:
            self._grid(final=True)
        c = self.columns
        if self.vref is not None:
            last = self.vref.finish()
            c["velocity_ref"].extend(last)
            if self.aref is not None:
                c["acceleration_ref"].extend(self.aref.push(last))
        if self.aref is not None:
            c["acceleration_ref"].extend(self.aref.finish())
        if self.schedule == "first change":  # the estimates never changed: the controller's schedule
            self.schedule = "known"
            self._modes(len(self.modes), np.zeros(0), {})
        self._ready()
