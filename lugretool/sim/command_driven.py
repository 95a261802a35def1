"""The plant driven by a recorded valve command, in segments reset from the record.

The prediction of a recorded run that identification fits (``identify greybox`` on running
logs, ``identify valve`` on the spool's dynamics): no controller, the recorded command applied
to the plant through :func:`lugretool.sim.plant.plant_step` (the simulator's own step), in
segments. At each segment's start the measured states (position and chamber pressures) are
reset to the recorded samples; the unmeasured ones (velocity, bristle deflection, spool position
and rate) carry on from the previous segment's end, so the spool, which follows the command
alone, is exact over the whole record.
"""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit
from lugretool.model.valve import spool_motion, spool_propagator
from lugretool.sim.plant import (
    MAX_STEP_EVENTS,
    P1,
    P2,
    PLANT_STATE_SIZE,
    SPOOL,
    SPOOL_RATE,
    V,
    Y,
    _spool_kink,
    plant_step,
)

#: rows of :func:`command_driven`'s output
PREDICTED = ("position", "velocity", "pressure_1", "pressure_2", "spool")


@jit
def spool_step(state, plant, command_cubics, command, h, full):
    """Advance only the spool of the plant ``state`` (7,) by ``h`` [s] under ``command`` [-], as
    :func:`lugretool.sim.plant.plant_step` moves it (to each kink of its regime, then on), for
    the samples whose pressures are not compared. ``full`` is the spool propagator of ``h``."""
    wn, zeta, limit = plant.spool_omega, plant.spool_damping, plant.spool_rate_limit
    if wn <= 0.0:
        return
    remaining = h
    for event in range(MAX_STEP_EVENTS + 1):
        xs, xr = state[SPOOL], state[SPOOL_RATE]
        if event < MAX_STEP_EVENTS:
            factors = full if event == 0 else spool_propagator(remaining, wn, zeta)
            step, xs_end, xr_end = _spool_kink(command, xs, xr, remaining, factors, wn, zeta, limit, command_cubics)
        else:
            step = remaining
            xs_end, xr_end = spool_motion(command, xs, xr, remaining, wn, zeta, limit)
        state[SPOOL], state[SPOOL_RATE] = xs_end, xr_end
        remaining -= step
        if remaining <= 0.0:
            return


@jit
def command_driven(
    plant,
    max_flow,
    pressure_cubics,
    command_cubics,
    substeps,
    period,
    applied,
    blocked,
    starts,
    y0,
    p10,
    p20,
    v0,
    active,
    out,
):
    """Predict a record sample by sample from its applied command, in segments.

    Parameters
    ----------
    plant, max_flow, pressure_cubics, command_cubics
        The plant record and valve arrays (:func:`lugretool.sim.inputs.kernel_inputs`).
    substeps : int
        Plant steps per sample.
    period : float
        Sample period. [s]
    applied : array (n,)
        Normalized valve command applied over each sample (the recorded one, delayed). [-]
    blocked : bool
        The piston is held (a valve test).
    starts : int array (m,)
        First sample of each segment, increasing; a segment ends where the next starts.
    y0, p10, p20 : arrays (m,)
        Position [m] and chamber pressures [Pa] each segment starts from.
    v0 : float
        Velocity at the first sample. [m/s]
    active : bool array (n,)
        Samples whose plant is stepped; over the others only the spool moves
        (:func:`spool_step`) and the rest of the state is held (not to be compared: a segment
        that follows restarts from the record).
    out : array (5, n)
        Written with :data:`PREDICTED` at every sample from ``starts[0]`` on (the state at the
        sample's start, before its command acts). [m, m/s, Pa, Pa, -]

    Returns
    -------
    int
        The first sample at which a pressure left [0, 2 Ps] or the state became non-finite, or
        -1.
    """
    n = applied.shape[0]
    h = period / substeps
    full = half = (1.0, 1.0, 0.0)  # unused with the instant valve
    if plant.spool_omega > 0.0:
        full = spool_propagator(h, plant.spool_omega, plant.spool_damping)
        half = spool_propagator(0.5 * h, plant.spool_omega, plant.spool_damping)
    upper = 2.0 * plant.supply_pressure
    state = np.zeros(PLANT_STATE_SIZE)
    state[V] = v0
    m = starts.shape[0]
    for j in range(m):
        state[Y] = y0[j]
        state[P1] = p10[j]
        state[P2] = p20[j]
        stop = starts[j + 1] if j + 1 < m else n
        for k in range(starts[j], stop):
            out[0, k] = state[Y]
            out[1, k] = state[V]
            out[2, k] = state[P1]
            out[3, k] = state[P2]
            out[4, k] = state[SPOOL]
            if not active[k]:
                for _ in range(substeps):
                    spool_step(state, plant, command_cubics, applied[k], h, full)
                continue
            for _ in range(substeps):
                plant_step(state, plant, max_flow, pressure_cubics, command_cubics, applied[k], blocked, h, full, half)
            p1, p2 = state[P1], state[P2]
            if not (np.isfinite(p1) and np.isfinite(p2) and np.isfinite(state[Y]) and np.isfinite(state[V])):
                return k
            if p1 < 0.0 or p2 < 0.0 or p1 > upper or p2 > upper:
                return k
    return -1


def applied_command(command: np.ndarray, delay: int) -> np.ndarray:
    """The command the valve got over each sample: ``command`` computed ``delay`` samples
    earlier, 0 before the first one arrives (as :func:`lugretool.sim.kernel.closed_loop`). [-]"""
    command = np.asarray(command, float)
    if delay <= 0:
        return command.copy()
    return np.concatenate([np.zeros(min(delay, command.size)), command[: max(command.size - delay, 0)]])
