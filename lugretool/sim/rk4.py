"""The classical Runge-Kutta update, written once: the simulator's plant step
(:func:`lugretool.sim.plant.rk4_step`, which sums the rates stage by stage), the
pressure-driven mechanics (:mod:`lugretool.sim.mechanics`) and the inverse and pressure models of validation
(:mod:`lugretool.validate.inverse`, :mod:`lugretool.validate.pressure`) each evaluate their own
four stages, and advance every state with this update."""

from __future__ import annotations

from lugretool._jit import jit


@jit(inline=True)
def rk4_sum_update(x, h, weighted_sum):
    """:func:`rk4_update` with the rates already summed: ``x + h/6 weighted_sum``.

    Parameters
    ----------
    x : float
        The state at the start of the step. [unit of x]
    h : float
        Step length. [s]
    weighted_sum : float
        ``k1 + 2 k2 + 2 k3 + k4``, summed from the left as :func:`rk4_update` sums it (so the
        same bits). [unit of x / s]
    """
    return x + h / 6.0 * weighted_sum


@jit(inline=True)
def rk4_update(x, h, k1, k2, k3, k4):
    """``x + h/6 (k1 + 2 k2 + 2 k3 + k4)``: one state advanced by one RK4 step of length ``h``.

    Parameters
    ----------
    x : float
        The state at the start of the step. [unit of x]
    h : float
        Step length. [s]
    k1, k2, k3, k4 : float
        Its rate at the four stages (start, twice the middle, end). [unit of x / s]
    """
    return rk4_sum_update(x, h, k1 + 2.0 * k2 + 2.0 * k3 + k4)
