"""Pressure model: chamber pressures integrated from the measured motion and the valve command.

Eqs. (2)-(3) of docs/model.md, with the plant's valve flows (A.1)-(A.3), are integrated over a
recorded run. The piston does not move by the model here: its position is the measured one,
taken as linear between samples (so the velocity is constant within each sample interval), and
the recorded valve command is held over each interval (zero-order hold, as the controller
applies it). Only the two pressures are states; they start from the first measured pressures.
The command must therefore be logged at the rate it was applied: a 1 kHz command logged at
500 Hz loses every other command, and the pressures drift off.

:func:`integrate_pressures_kernel` is the dumb loop (arrays in, preallocated arrays out);
:func:`predict_pressures` validates, allocates and builds the result.
"""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit
from lugretool.control import plant_vector, valve_arrays
from lugretool.errors import LogError
from lugretool.params import Plant
from lugretool.params.records import DEFAULT_SUBSTEPS
from lugretool.sim.plant import pressure_rates
from lugretool.sim.rk4 import rk4_update

#: kernel status codes
OK, DIVERGED = 0, 1


@jit
def integrate_pressures_kernel(
    plant, max_flow, pressure_cubics, command_cubics, time, position, command, substeps, p1_out, p2_out
):
    """RK4 over each sample interval of ``time`` [s] (``substeps`` steps per interval).

    ``p1_out[0]``, ``p2_out[0]`` hold the initial pressures [Pa]; the rest is written. Within
    interval k the position is ``position[k] + (t - time[k]) * v_k`` with
    ``v_k = (position[k+1] - position[k]) / (time[k+1] - time[k])``, clipped to the stroke, and
    the command is ``command[k]``. Returns (status, index): ``DIVERGED`` and the sample at
    which a pressure left [0, 2 Ps] or became non-finite.
    """
    upper = 2.0 * plant.supply_pressure
    p1 = p1_out[0]
    p2 = p2_out[0]
    for k in range(time.shape[0] - 1):
        dt = time[k + 1] - time[k]
        velocity = (position[k + 1] - position[k]) / dt
        h = dt / substeps
        u = command[k]
        for j in range(substeps):
            y0 = position[k] + velocity * (j * h)
            ym = y0 + 0.5 * h * velocity
            y1 = y0 + h * velocity
            y0 = min(max(y0, 0.0), plant.stroke)
            ym = min(max(ym, 0.0), plant.stroke)
            y1 = min(max(y1, 0.0), plant.stroke)
            a1, b1 = pressure_rates(plant, max_flow, pressure_cubics, command_cubics, u, y0, velocity, p1, p2)
            a2, b2 = pressure_rates(
                plant, max_flow, pressure_cubics, command_cubics, u, ym, velocity, p1 + 0.5 * h * a1, p2 + 0.5 * h * b1
            )
            a3, b3 = pressure_rates(
                plant, max_flow, pressure_cubics, command_cubics, u, ym, velocity, p1 + 0.5 * h * a2, p2 + 0.5 * h * b2
            )
            a4, b4 = pressure_rates(
                plant, max_flow, pressure_cubics, command_cubics, u, y1, velocity, p1 + h * a3, p2 + h * b3
            )
            p1 = rk4_update(p1, h, a1, a2, a3, a4)
            p2 = rk4_update(p2, h, b1, b2, b3, b4)
        if not (0.0 <= p1 <= upper and 0.0 <= p2 <= upper):  # also false for NaN
            return DIVERGED, k + 1
        p1_out[k + 1] = p1
        p2_out[k + 1] = p2
    return OK, time.shape[0]


def predict_pressures(
    plant: Plant,
    time: np.ndarray,
    position: np.ndarray,
    command: np.ndarray,
    initial_pressures: tuple[float, float],
    substeps: int = DEFAULT_SUBSTEPS,
    source: str = "",
) -> tuple[np.ndarray, np.ndarray]:
    """Chamber pressures of ``plant`` along a measured run, eqs. (2)-(3). [Pa]

    Parameters
    ----------
    plant : Plant
        Cylinder, air and valve of the plant being validated.
    time : array (n,)
        Sample times, strictly increasing. [s]
    position : array (n,)
        Measured piston position. [m]
    command : array (n,)
        Recorded normalized valve command, held over each sample interval. [-]
    initial_pressures : (float, float)
        Absolute pressures of chambers 1 and 2 at ``time[0]``. [Pa]
    substeps : int
        RK4 steps per sample interval.
    source : str
        Name of the log, for error messages.

    Returns
    -------
    (pressure_1, pressure_2) : arrays (n,)
        Predicted absolute chamber pressures on ``time``. [Pa]

    Raises
    ------
    LogError
        If the inputs are not finite, the times do not increase, or the integration leaves
        [0, 2 Ps] (the message gives the time).
    """
    t = np.ascontiguousarray(time, dtype=np.float64)
    y = np.ascontiguousarray(position, dtype=np.float64)
    u = np.ascontiguousarray(command, dtype=np.float64)
    if not (t.shape == y.shape == u.shape) or t.size < 2:
        raise LogError(f"{source}: the pressure model needs at least two samples of time, position and valve_command")
    if np.any(np.diff(t) <= 0):
        raise LogError(f"{source}: time must increase strictly for the pressure model")
    for name, values in (("position", y), ("valve_command", u)):
        if not np.all(np.isfinite(values)):
            row = int(np.flatnonzero(~np.isfinite(values))[0])
            raise LogError(f"{source}: channel {name!r} is not finite at row {row}")
    if not isinstance(substeps, int) or substeps < 1:
        raise LogError(f"pressure model substeps {substeps!r} must be an integer >= 1")
    p1 = np.empty_like(t)
    p2 = np.empty_like(t)
    p1[0], p2[0] = float(initial_pressures[0]), float(initial_pressures[1])
    if not (np.isfinite(p1[0]) and np.isfinite(p2[0])):
        raise LogError(f"{source}: the initial pressures are not finite")
    max_flow, fp, fu = valve_arrays(plant.valve)
    status, index = integrate_pressures_kernel(plant_vector(plant), max_flow, fp, fu, t, y, u, substeps, p1, p2)
    if status == DIVERGED:
        raise LogError(
            f"{source}: the pressure model left [0, {2 * plant.air.supply_pressure:g}] Pa at "
            f"t = {t[index] - t[0]:.6g} s; check the plant's valve and cylinder parameters"
        )
    return p1, p2
