"""The static friction map over arrays (docs/model.md section 7), from the model function.

``F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v``, evaluated sample by sample by
:func:`lugretool.model.lugre.static_friction_map`; and its average over a rippling velocity
(:func:`ripple_map`), from :func:`lugretool.model.lugre.lugre_g` and
:func:`~lugretool.model.lugre.lugre_force`.
"""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit
from lugretool.model.lugre import lugre_force, lugre_g, static_friction_map


@jit
def _map_into(velocity, coulomb, static, stribeck_velocity, sigma2, out):
    for i in range(velocity.size):
        out[i] = static_friction_map(velocity[i], coulomb, static, stribeck_velocity, sigma2)


def static_map(velocity, coulomb: float, static: float, stribeck_velocity: float, sigma2: float) -> np.ndarray:
    """:func:`lugretool.model.lugre.static_friction_map` over an array of velocities [m/s]. [N]"""
    v = np.ascontiguousarray(velocity, dtype=np.float64)
    out = np.empty_like(v)
    _map_into(v.ravel(), float(coulomb), float(static), float(stribeck_velocity), float(sigma2), out.ravel())
    return out


@jit
def _ripple_map_into(samples, sigma0, coulomb, static, stribeck_velocity, sigma2, out):
    count = samples.shape[1]
    for k in range(samples.shape[0]):
        mean_v = 0.0
        relax = 0.0
        for j in range(count):
            v = samples[k, j]
            mean_v += v
            relax += abs(v) / lugre_g(v, sigma0, coulomb, static, stribeck_velocity)
        mean_v /= count
        relax /= count
        z = mean_v / relax if relax > 0.0 else 0.0
        out[k] = lugre_force(z, 0.0, mean_v, sigma0, 0.0, sigma2)


def ripple_map(
    samples, coulomb: float, static: float, stribeck_velocity: float, sigma2: float, sigma0: float = 1.0
) -> np.ndarray:
    """Mean LuGre friction of plateaus whose velocity ripples faster than the bristles relax. [N]

    Each row of ``samples`` [m/s] is the velocity distribution of one plateau (samples or
    equal-probability quantiles). With the bristle deflection z steady over the plateau, the
    mean of eq. (8) vanishes, ``mean(v) = z mean(|v| / g(v))``, so ``z = mean(v) / mean(|v| /
    g(v))`` and the mean friction is eq. (9) with ``mean(zd) = 0``: ``sigma0 z + sigma2
    mean(v)``. ``sigma0`` [N/m] cancels. A row of one velocity gives the static map there.
    """
    v = np.ascontiguousarray(np.atleast_2d(samples), dtype=np.float64)
    out = np.empty(v.shape[0])
    _ripple_map_into(v, float(sigma0), float(coulomb), float(static), float(stribeck_velocity), float(sigma2), out)
    return out


def _map_basis(velocity: np.ndarray, stribeck_velocity: float) -> np.ndarray:
    """Columns of the map that are linear in (Fc, Fs - Fc, sigma2) for a fixed vs."""
    return np.column_stack(
        [
            static_map(velocity, 1.0, 1.0, stribeck_velocity, 0.0),  # sign(v)
            static_map(velocity, 0.0, 1.0, stribeck_velocity, 0.0),  # sign(v) exp(-(v/vs)^2)
            static_map(velocity, 0.0, 0.0, stribeck_velocity, 1.0),  # v
        ]
    )


#: a plateau speed |v| within this relative difference of the first speed of a group is in the
#: group (the two directions of one reference speed differ by the loop's noise, 1e-4 or less;
#: sweeps space their speeds by 10 % or more) [-]
SPEED_TOLERANCE = 0.05


def distinct_speeds(speeds: np.ndarray, rtol: float = SPEED_TOLERANCE) -> int:
    """Number of distinct plateau speeds |v|: sorted, a new group begins at the first speed more
    than ``rtol`` above the group's first speed (groups do not chain). [-]

    Plateaus at one reference speed in both directions differ in their mean speeds by the
    loop's noise only (0.009997 against -0.009994 m/s): counted apart, three reference speeds
    would look like six, enough for the four map parameters, and the fit would follow the noise
    along a flat valley of (vs, Fs) with an interval that does not see the valley.

    Parameters
    ----------
    speeds : array_like
        Plateau mean speeds (either sign). [m/s]
    rtol : float
        Relative tolerance. [-]
    """
    count, first = 0, -np.inf
    for v in np.sort(np.abs(np.asarray(speeds, float))):
        if v > first * (1.0 + rtol):
            count, first = count + 1, v
    return count
