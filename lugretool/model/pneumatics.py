"""Chamber dynamics (2)-(6) and piston mechanics (1) of a double-acting cylinder.

Chamber 1 is at the ``y = 0`` end: ``V1 = V10 + A y``, ``V2 = V20 + A (L - y)``. Pressures are
absolute [Pa], mass flows are positive into the chamber [kg/s]. ``heat_ratio`` r [-],
``gas_constant`` R [J/(kg K)], ``temperature`` T [K].
"""

from __future__ import annotations

from lugretool._jit import jit


@jit(inline=True)
def chamber_volumes(position, area, stroke, dead_volume_1, dead_volume_2):
    """V1 = V10 + A y and V2 = V20 + A (L - y). [m^3]"""
    return dead_volume_1 + area * position, dead_volume_2 + area * (stroke - position)


@jit(inline=True)
def chamber_pressure_rates(
    position,
    velocity,
    pressure_1,
    pressure_2,
    flow_1,
    flow_2,
    area,
    stroke,
    dead_volume_1,
    dead_volume_2,
    heat_ratio,
    gas_constant,
    temperature,
):
    """Pressure rates of both chambers, eqs. (2)-(3). [Pa/s]

    p1d = -r A yd p1 / V1 + r R T qm1 / V1 and p2d = r A yd p2 / V2 + r R T qm2 / V2.
    """
    v1, v2 = chamber_volumes(position, area, stroke, dead_volume_1, dead_volume_2)
    rrt = heat_ratio * gas_constant * temperature
    p1_rate = (-heat_ratio * area * velocity * pressure_1 + rrt * flow_1) / v1
    p2_rate = (heat_ratio * area * velocity * pressure_2 + rrt * flow_2) / v2
    return p1_rate, p2_rate


@jit(inline=True)
def motion_pressure_term(
    position, velocity, pressure_1, pressure_2, area, stroke, dead_volume_1, dead_volume_2, heat_ratio
):
    """h = -r A yd (p1/V1 + p2/V2), the motion part of the differential pressure rate (5). [Pa/s]"""
    v1, v2 = chamber_volumes(position, area, stroke, dead_volume_1, dead_volume_2)
    return -heat_ratio * area * velocity * (pressure_1 / v1 + pressure_2 / v2)


@jit(inline=True)
def piston_acceleration(pressure_1, pressure_2, friction, area, mass):
    """ydd from M ydd + f = A (p1 - p2), eq. (1). [m/s^2]"""
    return (area * (pressure_1 - pressure_2) - friction) / mass


@jit(inline=True)
def chamber_flow_from_pressure(
    position,
    velocity,
    pressure,
    pressure_rate,
    chamber,
    area,
    stroke,
    dead_volume_1,
    dead_volume_2,
    heat_ratio,
    gas_constant,
    temperature,
):
    """Mass flow into a chamber from its pressure rate: eqs. (2)-(3) solved for qm. [kg/s]

    qm = (V pd + r A yd p s) / (r R T), with s = +1 for chamber 1 and -1 for chamber 2: the
    blocked-piston identification of docs/model.md section 7 plus its motion term.
    """
    v1, v2 = chamber_volumes(position, area, stroke, dead_volume_1, dead_volume_2)
    rrt = heat_ratio * gas_constant * temperature
    if chamber == 1:
        return (v1 * pressure_rate + heat_ratio * area * velocity * pressure) / rrt
    return (v2 * pressure_rate - heat_ratio * area * velocity * pressure) / rrt


@jit(inline=True)
def pneumatic_force(pressure_1, pressure_2, area):
    """A (p1 - p2), the pneumatic force that drives the piston in eq. (1). [N]

    Works on scalars and, called from Python or jitted code, on arrays of equal shape.
    """
    return area * (pressure_1 - pressure_2)


@jit(inline=True)
def measured_friction(drive_force, acceleration, mass):
    """f = F - M ydd: eq. (1) solved for the friction. [N]

    ``drive_force`` is what drives the piston: ``A (p1 - p2)`` (:func:`pneumatic_force`) or a
    load-cell force [N]; ``acceleration`` [m/s^2]; ``mass`` the moving mass M [kg]. Works on
    scalars and on arrays of equal shape.
    """
    return drive_force - mass * acceleration
