"""Slow reference path: the same plant integrated by ``scipy.integrate.solve_ivp``.

It replays a command sequence recorded by the kernel (zero-order hold over each control
period) at tight tolerance, to hold the fixed-step RK4 kernel to an independent solution. It
calls the same right-hand side, :func:`lugretool.sim.kernel.plant_rates`, and models no end
stops: use it on runs that stay inside the stroke.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from lugretool.control import plant_vector, valve_arrays
from lugretool.errors import SimulationError
from lugretool.params import Setup
from lugretool.sim.kernel import plant_rates


def reference_trajectory(
    setup: Setup,
    commands: np.ndarray,
    initial_state: np.ndarray,
    blocked: bool = False,
    rtol: float = 1e-11,
    atol=None,
    method: str = "DOP853",
) -> np.ndarray:
    """Plant states (n + 1, 5) at the start of each control period and after the last one.

    Parameters
    ----------
    commands : array (n,)
        Normalized command held over each control period. [-]
    initial_state : array (5,)
        y [m], v [m/s], p1 [Pa], p2 [Pa], z [m] at t = 0.
    """
    pv = plant_vector(setup.plant)
    max_flow, fp, fu = valve_arrays(setup.plant.valve)
    period = setup.controller.control_period
    if atol is None:
        atol = np.array([1e-12, 1e-11, 1e-6, 1e-6, 1e-15])
    states = np.empty((commands.size + 1, 5))
    states[0] = initial_state
    state = np.array(initial_state, dtype=float)
    for k, command in enumerate(commands):

        def rhs(_t, x, command=float(command)):
            return np.array(plant_rates(pv, max_flow, fp, fu, command, blocked, x[0], x[1], x[2], x[3], x[4]))

        solution = solve_ivp(rhs, (0.0, period), state, method=method, rtol=rtol, atol=atol)
        if not solution.success:
            raise SimulationError(f"reference integration failed at t = {k * period:.4f} s: {solution.message}")
        state = solution.y[:, -1]
        states[k + 1] = state
    return states
