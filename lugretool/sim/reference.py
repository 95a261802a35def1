"""Slow reference path: the same plant integrated by ``scipy.integrate.solve_ivp``.

It replays a command sequence recorded by the kernel (zero-order hold over each control
period) at tight tolerance, to hold the fixed-step RK4 kernel to an independent solution. It
calls the same right-hand side, :func:`lugretool.sim.plant.plant_rates` (with the spool
dynamics of :func:`lugretool.model.valve.spool_rates` when the setup has them), applies the
loop delay by shifting the command sequence, and models no end stops: use it on runs that stay
inside the stroke.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lugretool.control import plant_vector, valve_arrays
from lugretool.errors import SimulationError
from lugretool.params import Setup
from lugretool.sim.inputs import full_plant_state
from lugretool.sim.plant import PLANT_STATE_SIZE, plant_rates


def reference_trajectory(
    setup: Setup,
    commands: np.ndarray,
    initial_state: np.ndarray,
    blocked: bool = False,
    rtol: float = 1e-11,
    atol: Any = None,
    method: str = "DOP853",
) -> np.ndarray:
    """Plant states (n + 1, 7) at the start of each control period and after the last one.

    Parameters
    ----------
    commands : array (n,)
        Normalized command computed at each sample [-]; the one held over period k is
        ``commands[k - d]`` (0 for k < d) with d = ``setup.plant.sensors.loop_delay``.
    initial_state : array (5,) or (7,)
        y [m], v [m/s], p1 [Pa], p2 [Pa], z [m] (and spool position [-], rate [1/s], else 0)
        at t = 0.
    """
    from scipy.integrate import solve_ivp

    pv = plant_vector(setup.plant)
    max_flow, fp, fu = valve_arrays(setup.plant.valve)
    period = setup.controller.control_period
    if atol is None:
        atol = np.array([1e-12, 1e-11, 1e-6, 1e-6, 1e-15, 1e-12, 1e-9])
    commands = np.asarray(commands, dtype=float)
    delay = setup.plant.sensors.loop_delay
    if delay > 0:
        commands = np.concatenate([np.zeros(min(delay, commands.size)), commands[: max(commands.size - delay, 0)]])
    states = np.empty((commands.size + 1, PLANT_STATE_SIZE))
    state = full_plant_state(initial_state)
    states[0] = state
    for k, command in enumerate(commands):

        def rhs(_t: Any, x: Any, command: Any = float(command)) -> Any:
            return np.array(
                plant_rates(pv, max_flow, fp, fu, command, blocked, x[0], x[1], x[2], x[3], x[4], x[5], x[6])
            )

        solution = solve_ivp(rhs, (0.0, period), state, method=method, rtol=rtol, atol=atol)
        if not solution.success:
            raise SimulationError(f"reference integration failed at t = {k * period:.4f} s: {solution.message}")
        state = solution.y[:, -1]
        states[k + 1] = state
    return states
