"""A mass driven by a known force, with static friction per direction: the mechanics of a
force-driven axis (an electric drive, EMPS eq. (3)).

    M a = F - f(v) - offset,   f(v) = the static map of the direction of v

``F`` [N] is the drive force plus any external force, ``offset`` [N] a constant force opposing
the drive (the offset of the identified model, EMPS eq. (1)), and ``f`` the static friction map
(:func:`lugretool.model.lugre.static_friction_map`) with the values of v > 0 or v < 0. With
Fs = Fc it is Coulomb + viscous friction, f(v) = Fv v + Fc sign(v), f(0) = 0.

References
----------
.. [1] A. Janot, M. Gautier, M. Brunot, "Data set and reference models of EMPS", Workshop on
   Nonlinear System Identification Benchmarks, 2019, eqs. (1), (3) and (12).
"""

from __future__ import annotations

from lugretool._jit import jit
from lugretool.model.lugre import static_friction_map


@jit(inline=True)
def axis_friction(velocity, fc_pos, fs_pos, fv_pos, fc_neg, fs_neg, fv_neg, stribeck_velocity):
    """Static friction of a force-driven axis with per-direction values. [N]

    Parameters
    ----------
    velocity : float
        Axis velocity. [m/s]
    fc_pos, fs_pos, fv_pos : float
        Coulomb [N], static [N] friction and viscous coefficient [N s/m] for v > 0.
    fc_neg, fs_neg, fv_neg : float
        The same for v < 0. [N], [N], [N s/m]
    stribeck_velocity : float
        Stribeck velocity vs (no effect when Fs = Fc). [m/s]
    """
    if velocity > 0.0:
        return static_friction_map(velocity, fc_pos, fs_pos, stribeck_velocity, fv_pos)
    return static_friction_map(velocity, fc_neg, fs_neg, stribeck_velocity, fv_neg)


@jit(inline=True)
def axis_acceleration(velocity, force, mass, offset, fc_pos, fs_pos, fv_pos, fc_neg, fs_neg, fv_neg, stribeck_velocity):
    """a = (F - f(v) - offset) / M of a force-driven axis. [m/s^2]

    Parameters
    ----------
    velocity : float
        Axis velocity. [m/s]
    force : float
        Drive force plus external force. [N]
    mass : float
        Moving mass M. [kg]
    offset : float
        Constant force opposing the drive. [N]
    fc_pos, fs_pos, fv_pos, fc_neg, fs_neg, fv_neg, stribeck_velocity : float
        See :func:`axis_friction`. [N], [N], [N s/m], [N], [N], [N s/m], [m/s]
    """
    friction = axis_friction(velocity, fc_pos, fs_pos, fv_pos, fc_neg, fs_neg, fv_neg, stribeck_velocity)
    return (force - friction - offset) / mass
