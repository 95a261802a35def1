"""Fit of the static friction map to plateau means (the paper's Fig. 2, docs/model.md section 7).

``F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v`` (+ an optional offset F0),
evaluated by :func:`lugretool.model.lugre.static_friction_map`, fitted by
:func:`scipy.optimize.least_squares` from a variable-projection start (:func:`fit_static_friction`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError, UsageError
from lugretool.identify.determinacy import interval_reason
from lugretool.identify.mapcovariance import map_covariance
from lugretool.identify.mapprofile import StribeckProfile, stribeck_hint, stribeck_profile
from lugretool.identify.results import UNITS, Estimate, FitResult, scaled_condition, t95
from lugretool.identify.staticmap import _map_basis, distinct_speeds, static_map
from lugretool.params import Friction

LOSSES = ("linear", "soft_l1", "huber")

#: the parameters of the static map, in the order of the fit vector
MAP_PARAMETERS = ("coulomb_friction", "static_friction", "stribeck_velocity", "sigma2")

#: a Stribeck hump is only seen by plateaus slower than this many Stribeck velocities
STRIBECK_REACH = 2.0


@dataclass(frozen=True)
class BranchFit:
    """Fit of one branch (``both``, ``positive`` or ``negative``) of the static map."""

    branch: str
    coulomb_friction: float
    static_friction: float
    stribeck_velocity: float
    sigma2: float
    estimates: tuple[Estimate, ...]
    velocity: np.ndarray
    friction: np.ndarray
    fitted: np.ndarray
    offset: float = 0.0


@dataclass(frozen=True, kw_only=True)
class FrictionFit(FitResult):
    """Result of :func:`fit_static_friction`.

    ``friction`` is the :class:`~lugretool.params.Friction` record the model takes: the fitted
    Fc, Fs, vs and sigma2 (the mean of both branches when fitted separately), with sigma0,
    sigma1, kv and the model kind of the prior. ``estimates`` lists every parameter with its
    95 % interval (see :func:`fit_static_friction`); ``r_squared`` and ``condition_number`` (of the Jacobian
    with columns scaled by the parameter values) describe the fit.
    """

    branches: tuple[BranchFit, ...]
    velocity: np.ndarray
    friction_data: np.ndarray
    residuals: np.ndarray
    loss: str
    #: subtracted from each plateau's friction before the fit (the velocity ripple, see
    #: :func:`lugretool.identify.ripple.fit_plateau_map`; empty: none) [N]
    ripple_correction: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    def _extra(self) -> dict[str, Any]:
        return {"loss": self.loss}


@dataclass(frozen=True)
class _Parametrization:
    """Which map parameters are free, their bounds, and how a fit vector unpacks."""

    free_hump: bool
    offset: bool
    prior: Friction
    top_speed: float
    #: why the hump is not free ("" when it is)
    hump_reason: str = ""

    @property
    def names(self) -> list[str]:
        names = (
            ["coulomb_friction", "hump", "stribeck_velocity", "sigma2"]
            if self.free_hump
            else ["coulomb_friction", "sigma2"]
        )
        return names + (["offset"] if self.offset else [])

    def bounds(self) -> tuple[list[float], list[float]]:
        off_lo, off_hi = ([-np.inf], [np.inf]) if self.offset else ([], [])
        if self.free_hump:
            return [0.0, 0.0, 1e-7, 0.0] + off_lo, [np.inf, np.inf, 10.0 * self.top_speed + 1.0, np.inf] + off_hi
        return [0.0, 0.0] + off_lo, [np.inf, np.inf] + off_hi

    def unpack(self, theta: Any) -> tuple[float, float, float, float, float]:
        """(Fc, Fs - Fc, vs, sigma2, offset) of a fit vector."""
        if self.free_hump:
            fc, dfs, vs, s2 = theta[:4]
            rest = theta[4:]
        else:
            fc, s2 = theta[:2]
            rest = theta[2:]
            dfs, vs = self.prior.static_friction - self.prior.coulomb_friction, self.prior.stribeck_velocity
        off = float(rest[0]) if self.offset else 0.0
        return float(fc), float(dfs), float(vs), float(s2), off


def _free_parameters(
    speeds: np.ndarray, n: int, prior: Friction, offset: bool, where: str, notes: list[str]
) -> tuple[bool, str]:
    """Whether the plateaus can determine the Stribeck hump (vs and Fs), and why not; raises
    when not even Coulomb and viscous friction are."""
    distinct = distinct_speeds(speeds)  # +-v of one reference are one speed
    if distinct < 2:
        raise IdentificationError(
            f"{distinct} distinct plateau speed{where}: need at least 2 to separate Coulomb "
            f"friction from viscous friction (sigma2)"
        )
    free_hump = bool(np.any(speeds < STRIBECK_REACH * prior.stribeck_velocity))
    n_free = (4 if free_hump else 2) + (1 if offset else 0)
    why = ""
    if not free_hump:
        why = f"no plateau{where} is slower than {STRIBECK_REACH:g} vs, where the Stribeck hump shows"
        notes.append(
            f"no plateau below {STRIBECK_REACH:g} x vs = {STRIBECK_REACH * prior.stribeck_velocity:g} "
            f"m/s{where} (slowest {speeds.min():.4g} m/s): the data cannot determine the Stribeck "
            f"velocity vs nor the static friction Fs; kept the prior values "
            f"vs = {prior.stribeck_velocity:g} m/s, Fs = {prior.static_friction:g} N"
        )
    if distinct < n_free - (1 if offset else 0) or n < n_free:
        if free_hump:
            why = f"only {distinct} distinct plateau speeds{where} for the 4 map parameters"
            notes.append(
                f"only {distinct} distinct plateau speeds{where} for 4 map parameters: the "
                f"Stribeck velocity vs and Fs cannot be separated; kept the prior values "
                f"vs = {prior.stribeck_velocity:g} m/s, Fs = {prior.static_friction:g} N"
            )
            free_hump = False
            n_free = 2 + (1 if offset else 0)
        if n < n_free:
            raise IdentificationError(f"{n} plateaus{where} for {n_free} parameters")
    return free_hump, why


def _start_values(v: np.ndarray, f: np.ndarray, par: _Parametrization) -> np.ndarray:
    """Start of the nonlinear fit: variable projection over a grid of vs (for a fixed vs the
    map is linear in Fc, Fs - Fc and sigma2); with vs and Fs fixed, linear least squares."""
    ones = np.ones_like(v)
    prior = par.prior
    speeds = np.abs(v)

    def design(vs: Any) -> Any:
        basis = _map_basis(v, vs)
        cols = [basis[:, 0], basis[:, 2]]
        if par.free_hump:
            cols.insert(1, basis[:, 1])
        if par.offset:
            cols.append(ones)
        return np.column_stack(cols)

    if par.free_hump:
        grid = np.geomspace(max(speeds.min() / 4, 1e-6), max(speeds.max(), speeds.min() * 2), 60)
        best = None
        for vs in grid:
            x = design(vs)
            coef, *_ = np.linalg.lstsq(x, f, rcond=None)
            if coef[1] < 0:  # Fs < Fc is no Stribeck hump
                continue
            cost = float(np.sum((x @ coef - f) ** 2))
            if best is None or cost < best[0]:
                best = (cost, vs, coef)
        if best is None:
            best = (0.0, prior.stribeck_velocity, np.linalg.lstsq(design(prior.stribeck_velocity), f, rcond=None)[0])
            best[2][1] = 0.0
        _, vs0, coef0 = best
        return np.array([coef0[0], max(coef0[1], 0.0), vs0, coef0[2]] + ([coef0[3]] if par.offset else []))
    x = np.column_stack([_map_basis(v, prior.stribeck_velocity)[:, 0], v] + ([ones] if par.offset else []))
    # keep the prior hump (Fs - Fc of the prior) while fitting Fc, sigma2
    hump = static_map(v, 0.0, prior.static_friction - prior.coulomb_friction, prior.stribeck_velocity, 0.0)
    coef0, *_ = np.linalg.lstsq(x, f - hump, rcond=None)
    return np.array(list(coef0))


def _branch_estimates(
    theta: np.ndarray,
    cov: np.ndarray,
    dof: float,
    par: _Parametrization,
    speeds: np.ndarray,
    branch: str,
    where: str,
    notes: list[str],
    profile: StribeckProfile | None = None,
) -> tuple[list[Estimate], tuple[float, float, float, float, float]]:
    """Estimates with 95 % intervals: Fc and sigma2 from the covariance, vs and Fs from the
    ``profile``; vs (and Fs) fall back on the prior when the plateaus do not determine them (none
    is determined by as many plateaus as parameters). Returns the estimates and (Fc, Fs - Fc, vs,
    sigma2, offset) of the map to use."""
    prior = par.prior
    fc, dfs, vs, s2, off = par.unpack(theta)
    t = t95(dof)
    index = {n: i for i, n in enumerate(par.names)}
    tag = "" if branch == "both" else branch

    def se(name: str) -> Any:
        i = index[name]
        return float(math.sqrt(cov[i, i])) if cov[i, i] >= 0 else math.nan

    est: list[Estimate] = []
    no_dof = f"{speeds.size} plateaus{where} for {theta.size} parameters: no residual left" if dof <= 0 else ""

    def add(name: str, value: Any, std: Any, identified: bool = True) -> None:
        identified = identified and not no_dof
        ci = (value - t * std, value + t * std) if identified else (math.nan, math.nan)
        est.append(Estimate(name, value, UNITS[name], std if identified else math.nan, ci, identified, tag, no_dof))

    add("coulomb_friction", fc, se("coulomb_friction"))
    if par.free_hump:
        # Fs = Fc + dFs: var = var(Fc) + var(dFs) + 2 cov
        i, k = index["coulomb_friction"], index["hump"]
        var_fs = cov[i, i] + cov[k, k] + 2 * cov[i, k]
        hump_zero = dfs <= 1e-9 * max(fc, 1.0)
        vs_se = se("stribeck_velocity")
        assert profile is not None
        vs_why = no_dof or interval_reason(vs, profile.stribeck_ci95, "m/s")
        if vs < 0.5 * speeds.min() / STRIBECK_REACH:
            vs_why = f"the fitted value {vs:.4g} m/s lies below the slowest plateau"
        vs_ok = not hump_zero and vs_why is None
        if hump_zero:
            notes.append(
                f"the plateaus show no Stribeck hump{where} (Fs = Fc fits best): "
                f"the Stribeck velocity vs cannot be determined; kept the prior "
                f"vs = {prior.stribeck_velocity:g} m/s"
            )
        elif not vs_ok:
            notes.append(
                f"the fitted Stribeck velocity vs = {vs:.4g} m/s{where} is not "
                f"determined by the plateaus ({vs_why}); kept the prior "
                f"vs = {prior.stribeck_velocity:g} m/s"
            )
        add("static_friction", fc + dfs, math.sqrt(var_fs) if var_fs >= 0 else math.nan)
        est[-1] = dataclasses.replace(est[-1], ci95=profile.static_ci95)
        add("stribeck_velocity", vs if vs_ok else prior.stribeck_velocity, vs_se, vs_ok)
        if vs_ok:
            est[-1] = dataclasses.replace(est[-1], ci95=profile.stribeck_ci95)
        else:
            why = "the plateaus show no Stribeck hump (Fs = Fc fits best)" if hump_zero else str(vs_why)
            est[-1] = dataclasses.replace(est[-1], reason=why, hint=stribeck_hint(prior.stribeck_velocity))
        if not vs_ok:
            vs = prior.stribeck_velocity
    else:
        fs = prior.static_friction
        if fs < fc:
            notes.append(
                f"the prior static friction Fs = {fs:g} N is below the identified "
                f"Coulomb friction Fc = {fc:.4g} N{where}: Fs set to Fc (no hump)"
            )
            fs = fc
        dfs = fs - fc
        hint = stribeck_hint(prior.stribeck_velocity)
        est.append(
            Estimate("static_friction", fs, "N", identified=False, branch=tag, reason=par.hump_reason, hint=hint)
        )
        est.append(
            Estimate(
                "stribeck_velocity",
                prior.stribeck_velocity,
                "m/s",
                identified=False,
                branch=tag,
                reason=par.hump_reason,
                hint=hint,
            )
        )
    add("sigma2", s2, se("sigma2"))
    if par.offset:
        add("offset", off, se("offset"))
    return est, (fc, dfs, vs, s2, off)


def _fit_branch(
    v: np.ndarray,
    f: np.ndarray,
    prior: Friction,
    branch: str,
    offset: bool,
    loss: str,
    f_scale: float | None,
    notes: list[str],
    duration: np.ndarray | None = None,
) -> tuple[BranchFit, np.ndarray, np.ndarray]:
    """Fit one branch; returns the fit, the Jacobian of the free parameters and their scale."""
    speeds = np.abs(v)
    where = "" if branch == "both" else f" ({branch} branch)"
    free_hump, why = _free_parameters(speeds, v.size, prior, offset, where, notes)
    par = _Parametrization(free_hump, offset, prior, float(speeds.max()), why)
    theta0 = _start_values(v, f, par)
    lower, upper = par.bounds()
    theta0 = np.clip(theta0, np.array(lower) + 1e-12 * (np.array(lower) > -np.inf), upper)
    theta0[~np.isfinite(theta0)] = 0.0

    def residual(theta: Any) -> Any:
        fc, dfs, vs, s2, off = par.unpack(theta)
        return static_map(v, fc, fc + dfs, vs, s2) + off - f

    scale = f_scale if f_scale is not None else max(float(np.std(f - np.sign(v) * np.median(np.abs(f)))), 1e-3)
    result = _least_squares(residual, theta0, (lower, upper), loss, scale)
    theta = result.x
    cov, dof = map_covariance(result.jac, residual(theta), v.size, theta.size, duration)
    profile = stribeck_profile(v, f, theta.size, offset) if free_hump else None
    est, (fc, dfs, vs, s2, off) = _branch_estimates(theta, cov, dof, par, speeds, branch, where, notes, profile)
    fitted = static_map(v, fc, fc + dfs, vs, s2) + off
    fit = BranchFit(branch, fc, fc + dfs, vs, s2, tuple(est), v, f, fitted, off)
    return fit, result.jac, np.abs(theta)


def _least_squares(residual: Callable, theta0: np.ndarray, bounds: Any, loss: str, scale: float) -> Any:
    from scipy import optimize

    return optimize.least_squares(
        residual,
        theta0,
        bounds=bounds,
        loss=loss,
        f_scale=scale,
        jac="3-point",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=2000,
    )


def fit_static_friction(
    velocity: Any,
    friction: Any,
    *,
    prior: Friction,
    asymmetric: bool = False,
    offset: bool = False,
    loss: str = "linear",
    f_scale: float | None = None,
    duration: Any = None,
) -> FrictionFit:
    """Fit the static friction map to steady-state (velocity, friction) pairs.

    Parameters
    ----------
    velocity : array
        Steady velocities, e.g. the means of constant-velocity plateaus. [m/s]
    friction : array
        Friction at those velocities, e.g. the plateau means of ``A (p1 - p2) - M a``. [N]
    prior : Friction
        What the fit starts from and falls back on: the values the data cannot determine (a
        warning says which), and sigma0, sigma1, kv and the model kind, which a static map does
        not contain.
    asymmetric : bool
        Fit the positive and the negative branch separately; the returned record holds the
        mean of the two (the model is symmetric), the estimates hold both.
    offset : bool
        Add a constant force offset F0 (e.g. a load-cell or pressure-sensor bias) to the map.
        Not identifiable together with ``asymmetric`` (it is one more Coulomb level).
    loss : str
        ``linear`` (least squares), ``soft_l1`` or ``huber`` (robust to outlier plateaus).
    f_scale : float, optional
        Residual scale of the robust losses (default: the spread of the data about the mean
        Coulomb level). [N]
    duration : array, optional
        Duration of each plateau; given, the intervals of Fc and sigma2 (and the offset) are
        those of plateau means whose variance falls as ``1 / duration^2``, not of one pooled
        residual variance (see Notes). [s]

    Returns
    -------
    FrictionFit

    Notes
    -----
    The map of docs/model.md section 7 (the paper's Fig. 2), evaluated by
    :func:`lugretool.model.lugre.static_friction_map`::

        F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v   (+ F0)

    fitted with Fs - Fc >= 0, Fc >= 0, sigma2 >= 0 by :func:`scipy.optimize.least_squares`,
    started from a variable-projection grid over vs. The intervals of Fc and sigma2 (and the
    offset) are ``t(0.975, n - p)`` times the standard errors of ``s^2 (J^T J)^-1``; with
    ``duration``, of the heteroscedastic sandwich of
    :func:`~lugretool.identify.mapcovariance.map_covariance` (the estimates are the
    same), on its Satterthwaite degrees of freedom. Those of vs
    and Fs are profile-likelihood intervals (:func:`lugretool.identify.mapprofile.stribeck_profile`),
    their standard errors still the Jacobian's. A Stribeck hump is only seen by plateaus slower
    than about 2 vs; without any, vs and Fs keep the prior values. The condition number is that
    of the Jacobian with its columns scaled by the parameter values (relative sensitivity).

    Raises
    ------
    IdentificationError
        Fewer than two distinct speeds (per branch), a single direction only, or invalid data.
    UsageError
        An unknown ``loss``, or ``asymmetric`` together with ``offset``.
    """
    v = np.asarray(velocity, float).ravel()
    f = np.asarray(friction, float).ravel()
    if v.shape != f.shape:
        raise IdentificationError(f"velocity has {v.size} values, friction {f.size}")
    if v.size == 0:
        raise IdentificationError("no plateaus to fit the friction map to")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(f))):
        raise IdentificationError("velocity and friction must be finite numbers")
    check_loss(loss)
    if asymmetric and offset:
        raise UsageError(
            "an offset cannot be identified with separate branches (asymmetric): "
            "it is confounded with the two Coulomb levels; drop one of them"
        )
    moving = v != 0.0
    v, f = v[moving], f[moving]
    t_plateau = None
    if duration is not None:
        t_plateau = np.asarray(duration, float).ravel()
        if t_plateau.shape != moving.shape or not np.all(np.isfinite(t_plateau) & (t_plateau > 0)):
            raise IdentificationError(f"duration must hold {moving.size} positive numbers, one per plateau [s]")
        t_plateau = t_plateau[moving]
    positive, negative = v > 0, v < 0
    if not positive.any() or not negative.any():
        side = "positive" if positive.any() else "negative"
        raise IdentificationError(
            f"all {v.size} plateaus are in the {side} direction: the static map needs plateaus "
            f"in both directions (a single direction cannot separate friction from a force "
            f"offset)"
        )
    notes: list[str] = []
    if asymmetric:
        tp, tn = (None, None) if t_plateau is None else (t_plateau[positive], t_plateau[negative])
        fp, jp, sp = _fit_branch(v[positive], f[positive], prior, "positive", False, loss, f_scale, notes, tp)
        fn, jn, sn = _fit_branch(v[negative], f[negative], prior, "negative", False, loss, f_scale, notes, tn)
        branches: tuple[BranchFit, ...] = (fp, fn)
        est = fp.estimates + fn.estimates
        cond = max(scaled_condition(jp, sp), scaled_condition(jn, sn))
        fc = 0.5 * (fp.coulomb_friction + fn.coulomb_friction)
        fs = 0.5 * (fp.static_friction + fn.static_friction)
        vs = 0.5 * (fp.stribeck_velocity + fn.stribeck_velocity)
        s2 = 0.5 * (fp.sigma2 + fn.sigma2)
        fitted = np.empty_like(v)
        fitted[positive], fitted[negative] = fp.fitted, fn.fitted
        off = 0.0
    else:
        fb, jb, sb = _fit_branch(v, f, prior, "both", offset, loss, f_scale, notes, t_plateau)
        branches = (fb,)
        est = fb.estimates
        cond = scaled_condition(jb, sb)
        fc, fs, vs, s2, off = (fb.coulomb_friction, fb.static_friction, fb.stribeck_velocity, fb.sigma2, fb.offset)
        fitted = fb.fitted
    residuals = f - fitted
    ss_tot = float(np.sum((f - f.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residuals**2)) / ss_tot if ss_tot > 0 else math.nan
    try:
        record = dataclasses.replace(
            prior, coulomb_friction=fc, static_friction=max(fs, fc), stribeck_velocity=vs, sigma2=s2
        )
    except Exception as err:  # ParameterError: a fitted value outside the record's range
        raise IdentificationError(f"the fitted friction map is not a valid parameter set: {err}") from None
    if fc <= 0:
        raise IdentificationError(
            f"the fitted Coulomb friction is {fc:g} N: the plateaus show no "
            f"friction (check the sign of the force and the mapping)"
        )
    return FrictionFit(
        friction=record,
        estimates=tuple(est),
        branches=branches,
        velocity=v,
        friction_data=f,
        residuals=residuals,
        r_squared=r2,
        rms_residual=float(np.sqrt(np.mean(residuals**2))),
        condition_number=cond,
        loss=loss,
        offset=off,
        warnings=tuple(notes),
    )


def check_loss(loss: str) -> None:
    """Raise UsageError when ``loss`` is none of :data:`LOSSES`."""
    if loss not in LOSSES:
        raise UsageError(f"unknown loss {loss!r}; expected one of {', '.join(LOSSES)}")
