"""Piston mechanics driven by recorded chamber pressures: the plant's motion without its air.

Given the measured absolute pressures, the piston and its bristles obey eq. (1) with the
friction of eqs. (7)-(10) (docs/model.md); the pressures themselves are not integrated. This is
the simulated displacement an identification of the dynamic friction compares with the measured
one. The kernel is dumb: float arrays in, a preallocated array out, fixed-step RK4 with the
pressures interpolated linearly within each sample period.
"""

from __future__ import annotations

from lugretool._jit import jit
from lugretool.model.pneumatics import piston_acceleration
from lugretool.sim.plant import friction_force
from lugretool.sim.rk4 import rk4_update


@jit(inline=True)
def mechanics_rates(plant, pressure_1, pressure_2, velocity, z):
    """(y', v', z') of the free piston at the given pressures, eqs. (1) and (7)-(10)."""
    friction, bristle_rate = friction_force(plant, velocity, z)
    return velocity, piston_acceleration(pressure_1, pressure_2, friction, plant.area, plant.mass), bristle_rate


@jit
def pressure_driven_motion(plant, period, substeps, pressure_1, pressure_2, state, out):
    """Integrate the piston from ``state`` (y [m], v [m/s], z [m]) over the pressure samples.

    Parameters
    ----------
    plant : PlantVector
        Geometry, mass and the friction parameters.
    period : float
        Sample period of the pressures. [s]
    substeps : int
        RK4 steps per sample period.
    pressure_1, pressure_2 : arrays (n,)
        Absolute chamber pressures at the samples. [Pa]
    state : array (3,)
        Initial y [m], v [m/s], z [m]; advanced in place to the last sample.
    out : array (3, n)
        Receives y, v and z at each sample (row 0 position [m], 1 velocity [m/s], 2 z [m]).
    """
    n = pressure_1.shape[0]
    h = period / substeps
    y, v, z = state[0], state[1], state[2]
    for k in range(n):
        out[0, k] = y
        out[1, k] = v
        out[2, k] = z
        if k == n - 1:
            break
        a1, a2 = pressure_1[k], pressure_2[k]
        d1 = (pressure_1[k + 1] - a1) / substeps
        d2 = (pressure_2[k + 1] - a2) / substeps
        for j in range(substeps):
            p1a, p2a = a1 + j * d1, a2 + j * d2
            p1m, p2m = p1a + 0.5 * d1, p2a + 0.5 * d2
            p1b, p2b = p1a + d1, p2a + d2
            ya, va, za = mechanics_rates(plant, p1a, p2a, v, z)
            hh = 0.5 * h
            yb, vb, zb = mechanics_rates(plant, p1m, p2m, v + hh * va, z + hh * za)
            yc, vc, zc = mechanics_rates(plant, p1m, p2m, v + hh * vb, z + hh * zb)
            yd, vd, zd = mechanics_rates(plant, p1b, p2b, v + h * vc, z + h * zc)
            y = rk4_update(y, h, ya, yb, yc, yd)
            v = rk4_update(v, h, va, vb, vc, vd)
            z = rk4_update(z, h, za, zb, zc, zd)
    state[0] = y
    state[1] = v
    state[2] = z
