"""Differential-pressure loop of the presliding test: the pressure law (22) with no position loop.

The piston is free and no position is commanded: the loop makes ``p1 - p2`` follow a reference,
so the force on the piston is the reference times the area (docs/model.md, eqs. (5)-(6) and
(22)). Slow ramps of that force below break-away move the piston by its pre-sliding
displacement only, which is what the bristle stiffness sigma0 and damping sigma1 show in.
"""

from __future__ import annotations

from lugretool._jit import jit
from lugretool.control import pressure_demand, valve_command


@jit
def pressure_loop_command(
    plant,
    ctrl,
    max_flow,
    pressure_cubics,
    command_cubics,
    position,
    velocity,
    pressure_1,
    pressure_2,
    pressure_difference_ref,
    pressure_difference_rate_ref,
):
    """Valve command that makes ``p1 - p2`` follow ``pressure_difference_ref``. [-]

    The pressure law (22) with the mechanical law (21) reduced to its friction term: with
    e = s = 0 and a_ref = j_ref = 0, pDd_ref = fh / A, so passing fh = A pD_ref and
    fhd = A pDd_ref gives uh* = -h - KP (pD - pD_ref) + pDd_ref.

    Parameters
    ----------
    plant : PlantVector
    ctrl : ControllerVector
        Its ``pressure_gain`` KP [1/s] is the loop gain.
    position, velocity : float
        Measured position [m] and differentiated velocity [m/s] (for the motion term h).
    pressure_1, pressure_2 : float
        Measured absolute chamber pressures. [Pa]
    pressure_difference_ref, pressure_difference_rate_ref : float
        Reference of p1 - p2 [Pa] and its rate [Pa/s].
    """
    area = plant.area
    demand, _ = pressure_demand(
        plant,
        ctrl,
        position,
        velocity,
        pressure_1,
        pressure_2,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        area * pressure_difference_ref,
        area * pressure_difference_rate_ref,
    )
    return valve_command(plant, max_flow, pressure_cubics, command_cubics, position, pressure_1, pressure_2, demand)
