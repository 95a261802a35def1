"""The velocity ripple of a plateau and the static map fitted to ripple-corrected plateau friction.

A velocity loop holds a plateau's mean speed, not every sample of it: on the simulated bench the
sensor noise drives a ripple of about 1.5 mm/s above 20 Hz, 12 % of the speed at 0.012 m/s.
Slow bristles (relaxation rate ``|v|/g``, 8 1/s at 0.012 m/s) do not follow it, and the mean
LuGre friction of such a plateau lies about 0.1 N below the static map at its mean speed; with
as many distinct speeds as map parameters that bias passes straight into Fs and vs
(docs/model.md, "plateau map"). Here each plateau keeps the distribution of its velocity
(:func:`~lugretool.identify.plateau.ripple_quantiles` of
:func:`~lugretool.identify.plateau.complementary_velocity`), and its friction is corrected by
the difference between the ripple-averaged map (:func:`lugretool.identify.staticmap.ripple_map`)
and the map at its mean speed, both at the fitted parameters, before the map is fitted again
(:func:`fit_plateau_map`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lugretool.errors import IdentificationError
from lugretool.identify.mapfit import STRIBECK_REACH, FrictionFit, fit_static_friction
from lugretool.identify.mapprofile import model_error_spread, widened
from lugretool.identify.plateau import RIPPLE_QUANTILES, Plateau
from lugretool.identify.staticmap import distinct_speeds, ripple_map, static_map
from lugretool.params import Friction

#: passes of "correct the plateau friction at the fitted map, fit the map again"; the correction
#: changes by less than 1e-4 N after the second on the bench [-]
RIPPLE_PASSES = 3

#: plateaus slower than this many fitted Stribeck velocities are left out: at 0.4 vs (ripple
#: 19 % of the speed) even the exact velocity leaves a bias of 0.03-0.07 N in the
#: ripple-averaged map (the bristles start to follow the ripple's slow part) [-]
SLOW_PLATEAU = 0.5


def _rows_and_map(plateaus: list[Plateau], friction: Friction) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The plateaus' velocity quantiles, a row each (a plateau given as its mean only: that speed
    throughout), and the static map's (Fc, Fs, vs, sigma2) of ``friction``."""
    rows = np.array(
        [p.ripple if len(p.ripple) == RIPPLE_QUANTILES else (p.velocity,) * RIPPLE_QUANTILES for p in plateaus]
    )
    return rows, (friction.coulomb_friction, friction.static_friction, friction.stribeck_velocity, friction.sigma2)


def ripple_correction(plateaus: list[Plateau], friction: Friction) -> np.ndarray:
    """Ripple-averaged map minus the map at the mean speed, per plateau, at ``friction``'s map. [N]

    A plateau without velocity quantiles (given as a mean only) gets no correction.
    """
    rows, args = _rows_and_map(plateaus, friction)
    return ripple_map(rows, *args, sigma0=friction.sigma0) - static_map(rows.mean(axis=1), *args)


#: lowest frequency of the restored ripple: the cutoff of the derivatives' filter, above which
#: :func:`~lugretool.identify.plateau.complementary_velocity` restores it
#: (:func:`~lugretool.identify.plateau.plateaus_of_log`'s default) [Hz]
RIPPLE_FREQUENCY = 20.0


def ripple_model_error(plateaus: list[Plateau], friction: Friction) -> np.ndarray:
    """Bound of the ripple correction's own error, per plateau, at ``friction``'s map. [N]

    :func:`ripple_correction` holds the bristle deflection steady over the plateau. Linearised,
    the deflection relaxes at ``lambda = sigma0 |v| / g(v)`` and follows a ripple of angular
    frequency ``w`` by at most ``lambda / w`` of the way to the quasi-static response, whose mean
    friction is the static map averaged over the ripple. The bound is that fraction, at the
    ripple's lowest frequency (:data:`RIPPLE_FREQUENCY`), of the difference between the two
    means (docs/model.md, "plateau map"). A plateau without velocity quantiles gets 0.
    """
    rows, args = _rows_and_map(plateaus, friction)
    following = static_map(rows.ravel(), *args).reshape(rows.shape).mean(axis=1)
    steady = ripple_map(rows, *args, sigma0=friction.sigma0)
    speed = np.abs(rows.mean(axis=1))
    g = np.abs(static_map(speed, *args)) - friction.sigma2 * speed
    fraction = np.minimum(friction.sigma0 * speed / g / (2.0 * math.pi * RIPPLE_FREQUENCY), 1.0)
    return fraction * np.abs(following - steady)


def _with_model_error(fit: FrictionFit, plateaus: list[Plateau], offset: bool) -> FrictionFit:
    """The fit with the ripple correction's error bound (:func:`ripple_model_error`) in the
    intervals of vs and Fs (:func:`~lugretool.identify.mapprofile.model_error_spread`)."""
    v_all = np.array([p.velocity for p in plateaus])
    bound = ripple_model_error(plateaus, fit.friction)[v_all != 0.0]
    v_all = v_all[v_all != 0.0]
    estimates = list(fit.estimates)
    for branch in fit.branches:
        mask = np.ones(v_all.size, bool) if branch.branch == "both" else np.sign(v_all) == np.sign(branch.velocity[0])
        tag = "" if branch.branch == "both" else branch.branch
        found = {e.name: i for i, e in enumerate(estimates) if e.branch == tag}
        vs_i, fs_i = found.get("stribeck_velocity"), found.get("static_friction")
        if vs_i is None or fs_i is None or not estimates[vs_i].identified:
            continue
        u_vs, u_fs = model_error_spread(branch.velocity, branch.friction, bound[mask], branch.stribeck_velocity, offset)
        for i, u in ((vs_i, u_vs), (fs_i, u_fs)):
            e = estimates[i]
            if all(math.isfinite(x) for x in e.ci95):
                estimates[i] = dataclasses.replace(e, ci95=widened(e.ci95, e.value, u))
    return dataclasses.replace(fit, estimates=tuple(estimates))


def _corrected_fit(plateaus: list[Plateau], prior: Friction, options: dict) -> tuple[FrictionFit, np.ndarray]:
    v = np.array([p.velocity for p in plateaus])
    f = np.array([p.friction for p in plateaus])
    fit = fit_static_friction(v, f, prior=prior, **options)
    correction = np.zeros_like(f)
    # a segment given as one sample lasts one sample's time, not zero
    duration = np.array([max(p.t_stop - p.t_start, 1e-9) for p in plateaus])
    for _ in range(RIPPLE_PASSES):
        correction = ripple_correction(plateaus, fit.friction)
        fit = fit_static_friction(v, f - correction, prior=prior, duration=duration, **options)
    return fit, correction


def fit_plateau_map(
    plateaus: list[Plateau],
    *,
    prior: Friction,
    asymmetric: bool = False,
    offset: bool = False,
    loss: str = "linear",
) -> tuple[FrictionFit, list[Plateau], list[Plateau]]:
    """The static map fitted to the plateaus' friction corrected for their velocity ripple.

    The correction (:func:`ripple_correction`) is evaluated at the map fitted in the previous
    pass (:data:`RIPPLE_PASSES`, starting from the uncorrected plateaus) and held fixed in each
    fit; the bound of its own error (:func:`ripple_model_error`) is added to the intervals of vs
    and Fs. The fit gets
    the plateaus' durations: the intervals of Fc and sigma2 allow for the shorter (fast) plateaus
    being noisier (:func:`lugretool.identify.mapcovariance.map_covariance`). When the fit
    determines vs, plateaus slower than :data:`SLOW_PLATEAU` vs are left out if the others still
    hold four distinct speeds, one of them slower than 2 vs; otherwise they stay, with a warning.

    Parameters
    ----------
    plateaus : list of Plateau
        The plateaus, with their velocity quantiles (``ripple``).
    prior : Friction
        See :func:`lugretool.identify.mapfit.fit_static_friction`.
    asymmetric, offset : bool
        See :func:`~lugretool.identify.mapfit.fit_static_friction`.
    loss : str
        See :func:`~lugretool.identify.mapfit.fit_static_friction`.

    Returns
    -------
    (FrictionFit, list of Plateau, list of Plateau)
        The fit (its ``ripple_correction`` per plateau fitted [N]), the plateaus fitted, and
        those left out as too slow (with their reason).
    """
    options = {"asymmetric": asymmetric, "offset": offset, "loss": loss}
    fit, correction = _corrected_fit(plateaus, prior, options)
    vs = next((e for e in fit.estimates if e.name == "stribeck_velocity"), None)
    notes: list[str] = []
    left_out: list[Plateau] = []
    if vs is not None and vs.identified:
        stribeck = fit.friction.stribeck_velocity
        limit = SLOW_PLATEAU * stribeck
        slow = [abs(p.velocity) < limit for p in plateaus]
        rest = [p for p, s in zip(plateaus, slow, strict=True) if not s]
        speeds = np.array([abs(p.velocity) for p in rest])
        if any(slow) and distinct_speeds(speeds) >= 4 and np.any(speeds < STRIBECK_REACH * stribeck):
            try:
                fit, correction = _corrected_fit(rest, prior, options)
            except IdentificationError:
                pass
            else:
                reason = (
                    f"slower than {SLOW_PLATEAU:g} vs = {limit:.4g} m/s, where the ripple-averaged map leaves a bias"
                )
                left_out = [dataclasses.replace(p, reason=reason) for p, s in zip(plateaus, slow, strict=True) if s]
                plateaus = rest
        elif any(slow):
            notes.append(
                f"kept {sum(slow)} plateau(s) slower than {SLOW_PLATEAU:g} vs = {limit:.4g} m/s: without them "
                f"the others do not determine the Stribeck hump; their friction may be biased by the velocity "
                f"ripple beyond the intervals"
            )
    fit = _with_model_error(fit, list(plateaus), offset)
    fit = dataclasses.replace(fit, ripple_correction=correction, warnings=fit.warnings + tuple(notes))
    return fit, list(plateaus), left_out
