"""LuGre friction: the original model (7)-(9) and the continuous version (10)-(18).

All functions are scalar and numba-compiled. Argument names follow the parameter records:
``sigma0`` [N/m] bristle stiffness, ``sigma1`` [N s/m] bristle damping, ``sigma2`` [N s/m]
viscous coefficient, ``coulomb`` [N] Coulomb friction Fc, ``static`` [N] static friction Fs,
``stribeck_velocity`` [m/s] vs, ``kv`` [s/m] steepness of the smooth sign S0.

References
----------
.. [1] C. Canudas de Wit, H. Olsson, K. J. Astrom, P. Lischinsky, "A new model for control of
   systems with friction", IEEE Trans. Automatic Control 40(3), 1995.
.. [2] M. R. Sobczyk, V. I. Gervini, E. A. Perondi, M. A. B. Cunha, "A continuous version of the
   LuGre friction model applied to the adaptive control of a pneumatic servo system",
   J. Franklin Institute 353, 2016. doi:10.1016/j.jfranklin.2016.06.003
"""

from __future__ import annotations

import math

from lugretool._jit import jit

#: exp(-x) is exactly 0.0 in double precision for every x beyond this (it underflows past the
#: subnormals near 745.13); libm's underflow path is several times slower than a normal exp,
#: and sliding at v >> vs lands there on every call
_EXP_ZERO_BEYOND = 746.0


@jit(inline=True)
def stribeck_decay(velocity, stribeck_velocity):
    """exp(-(v/vs)^2), computed exactly (the shortcut returns the 0.0 exp itself would). [-]"""
    ratio = velocity / stribeck_velocity
    square = ratio * ratio
    if square > _EXP_ZERO_BEYOND:
        return 0.0
    return math.exp(-square)


@jit(inline=True)
def stribeck_curve(velocity, coulomb, static, stribeck_velocity):
    """Steady-state sliding friction magnitude Fc + (Fs - Fc) exp(-(v/vs)^2). [N]

    Parameters
    ----------
    velocity : float
        Sliding velocity. [m/s]
    coulomb, static : float
        Coulomb and static friction levels. [N]
    stribeck_velocity : float
        Stribeck velocity. [m/s]
    """
    return coulomb + (static - coulomb) * stribeck_decay(velocity, stribeck_velocity)


@jit(inline=True)
def static_friction_map(velocity, coulomb, static, stribeck_velocity, sigma2):
    """Static friction map F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v. [N]

    This is the steady sliding force of both LuGre versions (``kv`` -> inf for the continuous
    one) and the curve that static identification fits (docs/model.md section 7). F(0) = 0.
    """
    if velocity == 0.0:
        return 0.0
    sign = 1.0 if velocity > 0.0 else -1.0
    return sign * stribeck_curve(velocity, coulomb, static, stribeck_velocity) + sigma2 * velocity


@jit(inline=True)
def lugre_g(velocity, sigma0, coulomb, static, stribeck_velocity):
    """g(v) = (Fc + (Fs - Fc) exp(-(v/vs)^2)) / sigma0, eq. (7). [m]"""
    return stribeck_curve(velocity, coulomb, static, stribeck_velocity) / sigma0


@jit(inline=True)
def lugre_g_rate(velocity, acceleration, sigma0, coulomb, static, stribeck_velocity):
    """d g / dt along a trajectory, eq. (18). [m/s]"""
    return (
        -2.0
        * (static - coulomb)
        / (sigma0 * stribeck_velocity * stribeck_velocity)
        * velocity
        * acceleration
        * stribeck_decay(velocity, stribeck_velocity)
    )


@jit(inline=True)
def lugre_z_rate(velocity, z, sigma0, coulomb, static, stribeck_velocity):
    """Bristle deflection rate of the original LuGre model, zd = v - |v| z / g(v), eq. (8). [m/s]"""
    g = lugre_g(velocity, sigma0, coulomb, static, stribeck_velocity)
    return velocity - abs(velocity) * z / g


@jit(inline=True)
def lugre_force(z, z_rate, velocity, sigma0, sigma1, sigma2):
    """Friction force f = sigma0 z + sigma1 zd + sigma2 v, eq. (9). [N]"""
    return sigma0 * z + sigma1 * z_rate + sigma2 * velocity


@jit(inline=True)
def smooth_sign(velocity, kv):
    """S0(v) = (2/pi) atan(kv v), the continuous sign of eq. (10). [-]"""
    return 2.0 / math.pi * math.atan(kv * velocity)


@jit(inline=True)
def smooth_sign_rate(velocity, acceleration, kv):
    """dS0/dt = 2 kv vd / (pi (1 + (kv v)^2)), eq. (15). [1/s]"""
    kvv = kv * velocity
    return 2.0 * kv * acceleration / (math.pi * (1.0 + kvv * kvv))


@jit(inline=True)
def continuous_z_rate(velocity, z, sigma0, coulomb, static, stribeck_velocity, kv):
    """Bristle deflection rate of the continuous LuGre model, eq. (10)-(11). [m/s]

    zd = v S1 - (S2 / g) z with S0 = (2/pi) atan(kv v), S1 = S0^2, S2 = v S0.
    """
    s0 = smooth_sign(velocity, kv)
    g = lugre_g(velocity, sigma0, coulomb, static, stribeck_velocity)
    return velocity * s0 * s0 - velocity * s0 / g * z


@jit(inline=True)
def continuous_z_accel(velocity, acceleration, z, z_rate, sigma0, coulomb, static, stribeck_velocity, kv):
    """Second derivative of the bristle deflection, eqs. (13)-(18). [m/s^2]

    zdd = S1d v + S1 vd - (Gd z + G zd), with G = S2/g, S1d = 2 S0 S0d, S2d = S0d v + S0 vd and
    Gd = (S2d g - S2 gd) / g^2. ``z_rate`` is the zd that goes with ``z`` (for an observer it
    carries the observer's correction term; the caller adds that term's derivative).
    """
    s0 = smooth_sign(velocity, kv)
    s0_rate = smooth_sign_rate(velocity, acceleration, kv)
    s1 = s0 * s0
    s1_rate = 2.0 * s0 * s0_rate
    s2 = velocity * s0
    s2_rate = s0_rate * velocity + s0 * acceleration
    g = lugre_g(velocity, sigma0, coulomb, static, stribeck_velocity)
    g_rate = lugre_g_rate(velocity, acceleration, sigma0, coulomb, static, stribeck_velocity)
    big_g = s2 / g
    big_g_rate = (s2_rate * g - s2 * g_rate) / (g * g)
    return s1_rate * velocity + s1 * acceleration - (big_g_rate * z + big_g * z_rate)


@jit(inline=True)
def continuous_force_rate(z_rate, z_accel, acceleration, sigma0, sigma1, sigma2):
    """Friction force rate fd = sigma0 zd + sigma1 zdd + sigma2 vd, eq. (12). [N/s]"""
    return sigma0 * z_rate + sigma1 * z_accel + sigma2 * acceleration


@jit(inline=True)
def z_rate(model, velocity, z, sigma0, coulomb, static, stribeck_velocity, kv):
    """Bristle rate of either model: ``model`` 0 is the original LuGre, 1 the continuous one."""
    if model == 0:
        return lugre_z_rate(velocity, z, sigma0, coulomb, static, stribeck_velocity)
    return continuous_z_rate(velocity, z, sigma0, coulomb, static, stribeck_velocity, kv)


#: integer codes of the friction models, as the kernels take them
MODEL_CODES = {"lugre": 0, "continuous": 1}
