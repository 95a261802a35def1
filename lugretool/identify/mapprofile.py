"""Profile-likelihood intervals of the Stribeck velocity vs and the static friction Fs.

For a fixed vs the static map is linear in (Fc, Fs - Fc, sigma2) (``staticmap._map_basis``),
with Fc, Fs - Fc and sigma2 >= 0, so the least sum of squares at each vs is a non-negative
least-squares problem. Its profile over vs has a flat valley wherever the plateaus cannot tell
vs apart (three speeds for four parameters, no plateau near the hump), which the Jacobian
interval of the best fit does not see: the profile interval holds every vs whose least sum of
squares stays below ``SSE_min (1 + F(0.95; 1, n - p) / (n - p))``, and Fs is read along the
profile inside it. :func:`lugretool.identify.determinacy.interval_reason` then judges both.
:func:`model_error_spread` and :func:`widened` add a bounded error of the plateau friction
(the ripple correction's, :func:`lugretool.identify.ripple.ripple_model_error`) to both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lugretool.identify.staticmap import SPEED_TOLERANCE, _map_basis

#: points of the coarse vs grid, geometric from 1/50 of the slowest speed to 10 times the fastest
PROFILE_POINTS = 120

#: points along the profile inside the interval where Fs is read
FS_POINTS = 60


@dataclass(frozen=True)
class StribeckProfile:
    """The profile-likelihood intervals of one branch of the map."""

    stribeck_velocity: float  #: vs at the least sum of squares of the profile [m/s]
    #: 95 % interval of vs; 0 below when the profile stays low as vs -> 0, inf above when it
    #: stays low up to 10 times the fastest speed [m/s]
    stribeck_ci95: tuple[float, float]
    #: range of Fs = Fc + (Fs - Fc) along the profile inside the vs interval [N]
    static_ci95: tuple[float, float]


def _sse(v: np.ndarray, f: np.ndarray, stribeck_velocity: float, offset: bool) -> tuple[float, np.ndarray]:
    """Least sum of squares [N^2] of the map at a fixed vs [m/s] and its (Fc, Fs - Fc, sigma2)."""
    x = _map_basis(v, stribeck_velocity)
    if offset:  # a free offset as the difference of two non-negative ones
        x = np.column_stack([x, np.ones_like(v), -np.ones_like(v)])
    from scipy import optimize

    coef, norm = optimize.nnls(x, f)
    return float(norm * norm), coef


def stribeck_profile(v: np.ndarray, f: np.ndarray, n_params: int, offset: bool = False) -> StribeckProfile:
    """Profile-likelihood 95 % intervals of vs and Fs of the static map fitted to (v, f).

    Parameters
    ----------
    v : array
        Plateau velocities, either sign. [m/s]
    f : array
        Plateau friction. [N]
    n_params : int
        Parameters of the fit (4, or 5 with an offset). [-]
    offset : bool
        The map has a free constant offset.

    Returns
    -------
    StribeckProfile
        NaN intervals when ``n - n_params < 1`` (no residual degrees of freedom).
    """
    from scipy import optimize
    from scipy.special import fdtri  # what scipy.stats.f.ppf evaluates, without scipy.stats

    dof = v.size - n_params
    speeds = np.abs(v)
    grid = np.geomspace(speeds.min() / 50.0, speeds.max() * 10.0, PROFILE_POINTS)
    sse = np.array([_sse(v, f, g, offset)[0] for g in grid])
    k = int(np.argmin(sse))
    a, b = math.log(grid[max(k - 1, 0)]), math.log(grid[min(k + 1, grid.size - 1)])
    best = optimize.minimize_scalar(
        lambda x: _sse(v, f, math.exp(x), offset)[0], bounds=(a, b), method="bounded", options={"xatol": 1e-10}
    )
    vs_best = math.exp(best.x)
    sse_min = min(float(best.fun), float(sse[k]))
    if dof < 1:
        return StribeckProfile(vs_best, (math.nan, math.nan), (math.nan, math.nan))
    # exact data: the threshold a rounding error above zero, not zero itself
    floor = (1e-12 * float(np.max(np.abs(f)))) ** 2 * dof
    threshold = sse_min + max(sse_min, floor) * float(fdtri(1, dof, 0.95)) / dof  # stats.f.ppf's
    points = np.append(grid, vs_best)
    values = np.append(sse, sse_min)
    order = np.argsort(points)
    points, values = points[order], values[order]
    inside = np.flatnonzero(values <= threshold)
    first, last = int(inside[0]), int(inside[-1])

    def excess(x: float) -> float:
        return _sse(v, f, math.exp(x), offset)[0] - threshold

    lo = 0.0
    if first > 0:
        lo = math.exp(optimize.brentq(excess, math.log(points[first - 1]), math.log(points[first]), xtol=1e-12))
    hi = math.inf
    if last < points.size - 1:
        hi = math.exp(optimize.brentq(excess, math.log(points[last]), math.log(points[last + 1]), xtol=1e-12))
    if lo == 0.0 or not math.isfinite(hi):  # the hump leaves the data: Fs is free along the valley
        return StribeckProfile(vs_best, (lo, hi), (math.nan, math.nan))
    fs = []
    for x in np.append(np.geomspace(lo, hi, FS_POINTS), vs_best):
        value, coef = _sse(v, f, float(x), offset)
        if value <= threshold * (1.0 + 1e-9):
            fs.append(coef[0] + coef[1])
    return StribeckProfile(vs_best, (lo, hi), (float(min(fs)), float(max(fs))))


def stribeck_hint(stribeck_velocity: float) -> str:
    """What data determine Fs and vs: plateaus around the Stribeck velocity."""
    lo, hi = 0.5 * stribeck_velocity, 3.0 * stribeck_velocity
    return (
        f"add plateaus between 0.5 vs and 3 vs ({lo:.3g}..{hi:.3g} m/s for vs = {stribeck_velocity:g} m/s) "
        f"in both directions"
    )


#: what data determine each parameter of the map (Fs and vs: :func:`stribeck_hint`)
MAP_HINTS = {
    "coulomb_friction": "add steady plateaus in both directions, slow and fast",
    "sigma2": "add plateaus over a wider speed range (the viscous slope needs fast ones, up to the top speed)",
}


def _best(v: np.ndarray, f: np.ndarray, near: float, offset: bool) -> tuple[float, float]:
    """(vs [m/s], Fs [N]) at the least sum of squares of the profile within a factor 2 of ``near``."""
    from scipy import optimize

    best = optimize.minimize_scalar(
        lambda x: _sse(v, f, math.exp(x), offset)[0],
        bounds=(math.log(near / 2.0), math.log(near * 2.0)),
        method="bounded",
        options={"xatol": 1e-10},
    )
    coef = _sse(v, f, math.exp(best.x), offset)[1]
    return math.exp(best.x), float(coef[0] + coef[1])


def model_error_spread(
    v: np.ndarray, f: np.ndarray, bound: np.ndarray, stribeck_velocity: float, offset: bool = False
) -> tuple[float, float]:
    """Standard uncertainties of vs [m/s] and Fs [N] from a bounded error of the plateau friction.

    Each plateau's friction magnitude may be off by up to ``bound`` [N]; the bound is taken as a
    rectangular distribution (standard uncertainty ``bound / sqrt(3)``), one per distinct speed
    (both directions of a speed together, the speeds independent). The sensitivity of the
    profile's best (vs, Fs) to each speed's bound is a refit with that speed's friction moved
    by its bound.
    """
    speeds = np.abs(v)
    vs0, fs0 = _best(v, f, stribeck_velocity, offset)
    var_vs = var_fs = 0.0
    group_start = -math.inf
    for s in np.sort(speeds):
        if s <= group_start * (1.0 + SPEED_TOLERANCE):
            continue
        group_start = s
        moved = (speeds >= s) & (speeds <= s * (1.0 + SPEED_TOLERANCE)) & (bound > 0)
        if moved.any():
            vs_k, fs_k = _best(v, f + np.where(moved, np.sign(v) * bound, 0.0), vs0, offset)
            var_vs += (vs_k - vs0) ** 2
            var_fs += (fs_k - fs0) ** 2
    return math.sqrt(var_vs / 3.0), math.sqrt(var_fs / 3.0)


def widened(ci: tuple[float, float], value: float, standard: float) -> tuple[float, float]:
    """A 95 % interval about ``value`` with a standard uncertainty added in quadrature on each side.

    The added term has infinite degrees of freedom: its 95 % half-width is 1.96 ``standard``.
    """
    from scipy.special import ndtri

    extra = float(ndtri(0.975)) * standard
    lo, hi = ci
    return value - math.hypot(value - lo, extra), value + math.hypot(hi - value, extra)
