"""Static friction identification (MODEL.md section 7): plateaus, inverse dynamics, levels.

Three procedures, from bench logs in canonical signals:

- **plateau** (the paper's): hold constant velocities, take the friction of each plateau as the
  mean of ``A (p1 - p2) - M a`` (or ``force - M a`` with a load cell), and fit the static map
  ``F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v`` to the plateau means with
  :func:`scipy.optimize.least_squares` (:func:`fit_static_friction`).
- **idim** (inverse dynamics, identification model, linear least squares over all samples):
  ``drive = M a + Fv v + Fc sign(v) + offset`` with the derivatives of a zero-phase Butterworth
  filter, parallel decimation, and samples below a speed threshold left out
  (:func:`fit_inverse_dynamics`).
- **levels**: one Coulomb level per direction, the mean of the friction samples above and below
  their mean, as in Zillen's O-ring measurements (:func:`coulomb_levels`).

Every ``fit_*`` returns a result whose ``.friction`` is a :class:`lugretool.params.Friction`
record (what the model takes); a parameter the data cannot determine keeps its prior value and
the result says so in ``warnings``.

References
----------
.. [1] M. R. Sobczyk, V. I. Gervini, E. A. Perondi, M. A. B. Cunha, "A continuous version of the
   LuGre friction model applied to the adaptive control of a pneumatic servo system",
   J. Franklin Institute 353, 2016. doi:10.1016/j.jfranklin.2016.06.003
.. [2] M. Gautier, "Dynamic identification of robots with power model", Proc. IEEE ICRA 1997
   (inverse dynamics, filtering and parallel decimation of the identification model).
.. [3] E. Zillen, "3D-printed pneumatic actuator", MSc thesis, TU Delft, 2021 (O-ring friction).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import optimize, signal, stats

from lugretool._jit import jit
from lugretool.errors import IdentificationError, LogError, UsageError
from lugretool.model.lugre import static_friction_map
from lugretool.params import Friction, Setup

METHODS = ("plateau", "idim", "levels")
LOSSES = ("linear", "soft_l1", "huber")
DRIVES = ("auto", "pneumatic", "force", "force+pneumatic")

#: the parameters of the static map, in the order of the fit vector
MAP_PARAMETERS = ("coulomb_friction", "static_friction", "stribeck_velocity", "sigma2")
_UNITS = {
    "coulomb_friction": "N",
    "static_friction": "N",
    "stribeck_velocity": "m/s",
    "sigma2": "N s/m",
    "offset": "N",
    "mass": "kg",
    "viscous": "N s/m",
}

#: a Stribeck hump is only seen by plateaus slower than this many Stribeck velocities
STRIBECK_REACH = 2.0


# ------------------------------------------------------------------------------ filtering


def sample_rate(time: np.ndarray) -> float:
    """Median sample rate of ``time`` [s]. [Hz]"""
    dt = np.diff(np.asarray(time, float))
    dt = dt[dt > 0]
    if dt.size == 0:
        raise IdentificationError("the log has fewer than two distinct time stamps")
    return 1.0 / float(np.median(dt))


def zero_phase_lowpass(values: np.ndarray, cutoff: float, rate: float, order: int = 2) -> np.ndarray:
    """Butterworth low-pass run forward and backward (``filtfilt``): no phase lag.

    Parameters
    ----------
    values : array
        Samples on a (near) uniform grid. [any unit: the result has the same]
    cutoff : float
        Cutoff frequency; capped at 0.45 of the Nyquist frequency. [Hz]
    rate : float
        Sample rate. [Hz]
    order : int
        Order of the Butterworth filter (the effective order is twice this).
    """
    values = np.asarray(values, float)
    wn = min(cutoff / (0.5 * rate), 0.45)
    sos = signal.butter(order, wn, output="sos")
    padlen = min(3 * (2 * order + 1) * 4, values.size - 1)
    if values.size < 4:
        return values.copy()
    return signal.sosfiltfilt(sos, values, padlen=padlen)


def zero_phase_derivatives(
    time: np.ndarray, position: np.ndarray, cutoff: float, order: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filtered position, velocity and acceleration of a position record (zero phase).

    The position is low-passed by :func:`zero_phase_lowpass`, then differentiated twice by
    central differences on the actual time stamps. [m, m/s, m/s^2]
    """
    time = np.asarray(time, float)
    rate = sample_rate(time)
    smooth = zero_phase_lowpass(position, cutoff, rate, order)
    velocity = np.gradient(smooth, time)
    acceleration = np.gradient(velocity, time)
    return smooth, velocity, acceleration


# ------------------------------------------------------------------------------ the map


@jit
def _map_into(velocity, coulomb, static, stribeck_velocity, sigma2, out):
    for i in range(velocity.size):
        out[i] = static_friction_map(velocity[i], coulomb, static, stribeck_velocity, sigma2)


def static_map(velocity, coulomb: float, static: float, stribeck_velocity: float, sigma2: float) -> np.ndarray:
    """:func:`lugretool.model.lugre.static_friction_map` over an array of velocities. [N]"""
    v = np.ascontiguousarray(velocity, dtype=np.float64)
    out = np.empty_like(v)
    _map_into(v.ravel(), float(coulomb), float(static), float(stribeck_velocity), float(sigma2), out.ravel())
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


# ------------------------------------------------------------------------------ results


@dataclass(frozen=True)
class Estimate:
    """One identified (or kept) parameter with its 95 % confidence interval."""

    name: str
    value: float
    unit: str
    std_error: float = math.nan
    ci95: tuple[float, float] = (math.nan, math.nan)
    #: False when the data could not determine it and the prior value was kept
    identified: bool = True
    branch: str = ""

    @property
    def label(self) -> str:
        return f"{self.name}{'[' + self.branch + ']' if self.branch else ''}"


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


@dataclass(frozen=True)
class FrictionFit:
    """Result of :func:`fit_static_friction`.

    ``friction`` is the :class:`~lugretool.params.Friction` record the model takes: the fitted
    Fc, Fs, vs and sigma2 (the mean of both branches when fitted separately), with sigma0,
    sigma1, kv and the model kind of the prior. ``estimates`` lists every parameter with its
    95 % interval from the Jacobian; ``r_squared`` and ``condition_number`` (of the Jacobian
    with columns scaled by the parameter values) describe the fit.
    """

    friction: Friction
    estimates: tuple[Estimate, ...]
    branches: tuple[BranchFit, ...]
    velocity: np.ndarray
    friction_data: np.ndarray
    residuals: np.ndarray
    r_squared: float
    rms_residual: float
    condition_number: float
    loss: str
    offset: float = 0.0
    warnings: tuple[str, ...] = ()

    def estimate(self, name: str, branch: str = "") -> Estimate:
        for e in self.estimates:
            if e.name == name and (not branch or e.branch == branch):
                return e
        raise KeyError(name)

    def to_dict(self) -> dict:
        return {
            "friction": dataclasses.asdict(self.friction),
            "estimates": [_estimate_dict(e) for e in self.estimates],
            "r_squared": self.r_squared,
            "rms_residual": self.rms_residual,
            "condition_number": self.condition_number,
            "loss": self.loss,
            "offset": self.offset,
            "warnings": list(self.warnings),
        }


def _estimate_dict(e: Estimate) -> dict:
    return {
        "name": e.name,
        "branch": e.branch,
        "value": e.value,
        "unit": e.unit,
        "std_error": e.std_error,
        "ci95": list(e.ci95),
        "identified": e.identified,
    }


# ------------------------------------------------------------------------------ map fit


def _t95(dof: int) -> float:
    return float(stats.t.ppf(0.975, dof)) if dof > 0 else math.nan


def _scaled_condition(jacobian: np.ndarray, scale: np.ndarray) -> float:
    if jacobian.size == 0:
        return math.nan
    j = jacobian * np.where(np.abs(scale) > 0, np.abs(scale), 1.0)
    s = np.linalg.svd(j, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def _fit_branch(
    v: np.ndarray,
    f: np.ndarray,
    prior: Friction,
    branch: str,
    offset: bool,
    loss: str,
    f_scale: float | None,
    notes: list[str],
) -> tuple[BranchFit, np.ndarray, np.ndarray]:
    """Fit one branch; returns the fit, the Jacobian of the free parameters and their scale."""
    speeds = np.abs(v)
    distinct = np.unique(np.round(speeds, 12)).size
    where = "" if branch == "both" else f" ({branch} branch)"
    # can the plateaus see the Stribeck hump at all?
    hump_seen = bool(np.any(speeds < STRIBECK_REACH * prior.stribeck_velocity))
    free_hump = hump_seen
    n_free = (4 if free_hump else 2) + (1 if offset else 0)
    if distinct < 2:
        raise IdentificationError(
            f"{distinct} distinct plateau speed{where}: need at least 2 to separate Coulomb "
            f"friction from viscous friction (sigma2)"
        )
    if not free_hump:
        notes.append(
            f"no plateau below {STRIBECK_REACH:g} x vs = {STRIBECK_REACH * prior.stribeck_velocity:g} "
            f"m/s{where} (slowest {speeds.min():.4g} m/s): the data cannot determine the Stribeck "
            f"velocity vs nor the static friction Fs; kept the prior values "
            f"vs = {prior.stribeck_velocity:g} m/s, Fs = {prior.static_friction:g} N"
        )
    if distinct < n_free - (1 if offset else 0) or v.size < n_free:
        if free_hump:
            notes.append(
                f"only {distinct} distinct plateau speeds{where} for 4 map parameters: the "
                f"Stribeck velocity vs and Fs cannot be separated; kept the prior values "
                f"vs = {prior.stribeck_velocity:g} m/s, Fs = {prior.static_friction:g} N"
            )
            free_hump = False
            n_free = 2 + (1 if offset else 0)
        if v.size < n_free:
            raise IdentificationError(f"{v.size} plateaus{where} for {n_free} parameters")

    ones = np.ones_like(v)

    def design(vs):
        basis = _map_basis(v, vs)
        cols = [basis[:, 0], basis[:, 2]]
        if free_hump:
            cols.insert(1, basis[:, 1])
        if offset:
            cols.append(ones)
        return np.column_stack(cols)

    # start: variable projection over a grid of vs (linear in the rest for a fixed vs)
    if free_hump:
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
        theta0 = np.array([coef0[0], max(coef0[1], 0.0), vs0, coef0[2]] + ([coef0[3]] if offset else []))
    else:
        x = np.column_stack([_map_basis(v, prior.stribeck_velocity)[:, 0], v] + ([ones] if offset else []))
        # keep the prior hump (Fs - Fc of the prior) while fitting Fc, sigma2
        hump = static_map(v, 0.0, prior.static_friction - prior.coulomb_friction, prior.stribeck_velocity, 0.0)
        coef0, *_ = np.linalg.lstsq(x, f - hump, rcond=None)
        theta0 = np.array(list(coef0))

    def unpack(theta):
        if free_hump:
            fc, dfs, vs, s2 = theta[:4]
            rest = theta[4:]
        else:
            fc, s2 = theta[:2]
            rest = theta[2:]
            dfs, vs = prior.static_friction - prior.coulomb_friction, prior.stribeck_velocity
        off = float(rest[0]) if offset else 0.0
        return float(fc), float(dfs), float(vs), float(s2), off

    def model(theta):
        fc, dfs, vs, s2, off = unpack(theta)
        return static_map(v, fc, fc + dfs, vs, s2) + off

    def residual(theta):
        return model(theta) - f

    if free_hump:
        lower = [0.0, 0.0, 1e-7, 0.0] + ([-np.inf] if offset else [])
        upper = [np.inf, np.inf, 10.0 * speeds.max() + 1.0, np.inf] + ([np.inf] if offset else [])
    else:
        lower = [0.0, 0.0] + ([-np.inf] if offset else [])
        upper = [np.inf, np.inf] + ([np.inf] if offset else [])
    theta0 = np.clip(theta0, np.array(lower) + 1e-12 * (np.array(lower) > -np.inf), upper)
    theta0[~np.isfinite(theta0)] = 0.0
    scale = f_scale if f_scale is not None else max(float(np.std(f - np.sign(v) * np.median(np.abs(f)))), 1e-3)
    result = optimize.least_squares(
        residual,
        theta0,
        bounds=(lower, upper),
        loss=loss,
        f_scale=scale,
        jac="3-point",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=2000,
    )
    theta = result.x
    fc, dfs, vs, s2, off = unpack(theta)
    jac = result.jac
    res = residual(theta)
    dof = v.size - theta.size
    sigma2_res = float(np.sum(res**2) / dof) if dof > 0 else math.nan
    try:
        cov = np.linalg.pinv(jac.T @ jac) * sigma2_res
    except np.linalg.LinAlgError:  # pragma: no cover - pinv of a finite matrix converges
        cov = np.full((theta.size, theta.size), math.nan)
    t = _t95(dof)
    names = ["coulomb_friction", "hump", "stribeck_velocity", "sigma2"] if free_hump else ["coulomb_friction", "sigma2"]
    if offset:
        names.append("offset")
    index = {n: i for i, n in enumerate(names)}

    def se(name):
        i = index[name]
        return float(math.sqrt(cov[i, i])) if cov[i, i] >= 0 else math.nan

    est: list[Estimate] = []
    tag = "" if branch == "both" else branch

    def add(name, value, std, identified=True):
        ci = (value - t * std, value + t * std) if identified else (math.nan, math.nan)
        est.append(Estimate(name, value, _UNITS[name], std if identified else math.nan, ci, identified, tag))

    add("coulomb_friction", fc, se("coulomb_friction"))
    hump_zero = False
    if free_hump:
        # Fs = Fc + dFs: var = var(Fc) + var(dFs) + 2 cov
        i, k = index["coulomb_friction"], index["hump"]
        var_fs = cov[i, i] + cov[k, k] + 2 * cov[i, k]
        hump_zero = dfs <= 1e-9 * max(fc, 1.0)
        vs_se = se("stribeck_velocity")
        vs_ok = not hump_zero and vs >= 0.5 * speeds.min() / STRIBECK_REACH and math.isfinite(vs_se) and t * vs_se < vs
        if hump_zero:
            notes.append(
                f"the plateaus show no Stribeck hump{where} (Fs = Fc fits best): "
                f"the Stribeck velocity vs cannot be determined; kept the prior "
                f"vs = {prior.stribeck_velocity:g} m/s"
            )
        elif not vs_ok:
            notes.append(
                f"the fitted Stribeck velocity vs = {vs:.4g} m/s{where} is not "
                f"determined by the plateaus (95 % interval wider than the value, or "
                f"below the slowest plateau {speeds.min():.4g} m/s); kept the prior "
                f"vs = {prior.stribeck_velocity:g} m/s"
            )
        add("static_friction", fc + dfs, math.sqrt(var_fs) if var_fs >= 0 else math.nan)
        add("stribeck_velocity", vs if vs_ok else prior.stribeck_velocity, vs_se, vs_ok)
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
        est.append(Estimate("static_friction", fs, "N", identified=False, branch=tag))
        est.append(Estimate("stribeck_velocity", prior.stribeck_velocity, "m/s", identified=False, branch=tag))
    add("sigma2", s2, se("sigma2"))
    if offset:
        add("offset", off, se("offset"))
    fitted = static_map(v, fc, fc + dfs, vs, s2) + off
    fit = BranchFit(branch, fc, fc + dfs, vs, s2, tuple(est), v, f, fitted, off)
    scale_vec = np.abs(theta)
    return fit, jac, scale_vec


def fit_static_friction(
    velocity,
    friction,
    *,
    prior: Friction,
    asymmetric: bool = False,
    offset: bool = False,
    loss: str = "linear",
    f_scale: float | None = None,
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
        ``linear`` (least squares), ``soft_l1`` or ``huber`` (robust to outlier plateaus);
        ``f_scale`` [N] is the residual scale of the robust losses (default: the spread of the
        data about the mean Coulomb level).

    Returns
    -------
    FrictionFit

    Notes
    -----
    The map of MODEL.md section 7 (the paper's Fig. 2), evaluated by
    :func:`lugretool.model.lugre.static_friction_map`::

        F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v   (+ F0)

    fitted with Fs - Fc >= 0, Fc >= 0, sigma2 >= 0 by :func:`scipy.optimize.least_squares`,
    started from a variable-projection grid over vs (for a fixed vs the map is linear in Fc,
    Fs - Fc and sigma2). Intervals are ``t(0.975, n - p)`` times the standard errors of
    ``s^2 (J^T J)^-1``. A Stribeck hump is only seen by plateaus slower than about 2 vs; without
    any, vs and Fs keep the prior values. The condition number is that of the Jacobian with its
    columns scaled by the parameter values (relative sensitivity).

    Raises
    ------
    IdentificationError
        Fewer than two distinct speeds (per branch), a single direction only, or invalid data.
    """
    v = np.asarray(velocity, float).ravel()
    f = np.asarray(friction, float).ravel()
    if v.shape != f.shape:
        raise IdentificationError(f"velocity has {v.size} values, friction {f.size}")
    if v.size == 0:
        raise IdentificationError("no plateaus to fit the friction map to")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(f))):
        raise IdentificationError("velocity and friction must be finite numbers")
    if loss not in LOSSES:
        raise UsageError(f"unknown loss {loss!r}; expected one of {', '.join(LOSSES)}")
    if asymmetric and offset:
        raise UsageError(
            "an offset cannot be identified with separate branches (asymmetric): "
            "it is confounded with the two Coulomb levels; drop one of them"
        )
    moving = v != 0.0
    v, f = v[moving], f[moving]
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
        fp, jp, sp = _fit_branch(v[positive], f[positive], prior, "positive", False, loss, f_scale, notes)
        fn, jn, sn = _fit_branch(v[negative], f[negative], prior, "negative", False, loss, f_scale, notes)
        branches: tuple[BranchFit, ...] = (fp, fn)
        est = fp.estimates + fn.estimates
        cond = max(_scaled_condition(jp, sp), _scaled_condition(jn, sn))
        fc = 0.5 * (fp.coulomb_friction + fn.coulomb_friction)
        fs = 0.5 * (fp.static_friction + fn.static_friction)
        vs = 0.5 * (fp.stribeck_velocity + fn.stribeck_velocity)
        s2 = 0.5 * (fp.sigma2 + fn.sigma2)
        fitted = np.empty_like(v)
        fitted[positive], fitted[negative] = fp.fitted, fn.fitted
        off = 0.0
    else:
        fb, jb, sb = _fit_branch(v, f, prior, "both", offset, loss, f_scale, notes)
        branches = (fb,)
        est = fb.estimates
        cond = _scaled_condition(jb, sb)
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
        record,
        tuple(est),
        branches,
        v,
        f,
        residuals,
        r2,
        float(np.sqrt(np.mean(residuals**2))),
        cond,
        loss,
        off,
        tuple(notes),
    )


# ------------------------------------------------------------------------------ plateaus


@dataclass(frozen=True)
class Plateau:
    """A stretch of steady velocity and the friction measured on it."""

    start: int  #: first sample (into the log)
    stop: int  #: one past the last sample
    t_start: float  #: [s] since the log's first sample
    t_stop: float  #: [s]
    velocity: float  #: mean velocity [m/s]
    velocity_std: float  #: [m/s]
    friction: float  #: mean friction [N]
    friction_std: float  #: spread of the samples [N]
    acceleration_rms: float  #: [m/s^2]
    source: str = ""

    @property
    def samples(self) -> int:
        return self.stop - self.start


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of every run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def detect_plateaus(
    time,
    velocity,
    *,
    min_speed: float = 1e-3,
    min_duration: float = 0.5,
    settle: float = 0.3,
    tolerance: float = 0.04,
    cutoff: float = 2.0,
) -> list[tuple[int, int]]:
    """Find stretches of constant velocity; return their (start, stop) sample indices.

    The velocity is smoothed by a zero-phase low-pass (``cutoff`` [Hz]); within each run of one
    sign faster than ``min_speed`` [m/s], the longest stretch whose smoothed velocity stays
    within ``tolerance`` (relative) plus ``min_speed / 2`` of its median is a plateau if it
    lasts ``settle + min_duration`` [s]; its first ``settle`` seconds (the settling transient)
    are dropped, and the rest of the run is searched again (staircases of speeds).
    """
    time = np.asarray(time, float)
    velocity = np.asarray(velocity, float)
    rate = sample_rate(time)
    smooth = zero_phase_lowpass(velocity, cutoff, rate)
    n_settle = int(round(settle * rate))
    n_min = max(int(round(min_duration * rate)), 3)
    n_tail = int(round(0.05 * rate))
    found: list[tuple[int, int]] = []
    for sign in (1.0, -1.0):
        for a, b in _runs(sign * smooth > min_speed):
            queue = [(a, b)]
            while queue:
                lo, hi = queue.pop()
                if hi - lo < n_min + n_settle:
                    continue
                level = float(np.median(smooth[lo:hi]))
                band = tolerance * abs(level) + 0.5 * min_speed
                inside = np.abs(smooth[lo:hi] - level) <= band
                runs = _runs(inside)
                if not runs:
                    continue
                s, e = max(runs, key=lambda r: r[1] - r[0])
                s, e = s + lo, e + lo
                if e - s >= n_min + n_settle + n_tail:
                    found.append((s + n_settle, e - n_tail))
                queue += [(lo, s), (e, hi)]
    found.sort()
    return found


def drive_force(
    log, area: float, drive: str = "auto", atmospheric_pressure: float | None = None
) -> tuple[np.ndarray, str]:
    """The force that drives the piston, and a description of it. [N]

    ``pneumatic``: ``A (p1 - p2)``; ``force``: the ``force`` channel (a load cell);
    ``force+pneumatic``: ``force + A (p1 - p2)`` with a chamber that has no pressure channel at
    atmosphere (e.g. Zillen's bench, where friction = F - p A: map the gauge pressure to
    ``pressure_2``); ``auto``: ``force`` when the log has one, else ``pneumatic``.
    """
    from lugretool.logs import ATMOSPHERIC_PRESSURE

    p0 = ATMOSPHERIC_PRESSURE if atmospheric_pressure is None else atmospheric_pressure
    if drive not in DRIVES:
        raise UsageError(f"unknown drive {drive!r}; expected one of {', '.join(DRIVES)}")
    if drive == "auto":
        drive = "force" if "force" in log.columns else "pneumatic"
    if drive == "force":
        log.require("force", command="to take friction from the load cell (drive force)")
        return np.asarray(log["force"], float), "force"
    if drive == "pneumatic":
        log.require("pressure_1", "pressure_2", command="for the pneumatic force A (p1 - p2) (or map a force channel)")
        return area * (log["pressure_1"] - log["pressure_2"]), "A (p1 - p2)"
    log.require("force", command="for the drive force + pneumatic")
    if "pressure_1" not in log.columns and "pressure_2" not in log.columns:
        raise LogError(f"{log.source}: drive force+pneumatic needs pressure_1 or pressure_2")
    p1 = log["pressure_1"] if "pressure_1" in log.columns else np.full(len(log), p0)
    p2 = log["pressure_2"] if "pressure_2" in log.columns else np.full(len(log), p0)
    return log["force"] + area * (p1 - p2), "force + A (p1 - p2)"


def log_motion(log, cutoff: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time [s], velocity [m/s] and acceleration [m/s^2] of a log, zero phase.

    From ``position`` when the log has it (zero-phase derivatives), else from ``velocity``.
    """
    t = log.time_s
    if len(log) < 8:
        raise IdentificationError(f"{log.source}: {len(log)} samples are too few to identify")
    if "position" in log.columns:
        _, v, a = zero_phase_derivatives(t, log["position"], cutoff)
    elif "velocity" in log.columns:
        v = zero_phase_lowpass(log["velocity"], cutoff, sample_rate(t))
        a = np.gradient(v, t)
    else:
        log.require("position", command="to identify friction (or a velocity channel)")
        raise AssertionError  # pragma: no cover
    return t, v, a


def plateaus_of_log(
    log,
    *,
    mass: float,
    area: float,
    segments=None,
    drive: str = "auto",
    min_speed: float = 1e-3,
    min_duration: float = 0.5,
    settle: float = 0.3,
    tolerance: float = 0.04,
    cutoff: float = 20.0,
    max_variation: float = 0.15,
    rejected: list | None = None,
) -> list[Plateau]:
    """Plateaus of one log with their friction ``drive - M a`` (see :func:`drive_force`).

    ``segments``: (start, stop) times [s since the first sample] to use instead of detecting
    them; they are taken as given (no settling time dropped). A detected plateau whose velocity
    (filtered at ``cutoff``) varies by more than ``max_variation`` of its mean (std / |mean|:
    stick-slip, a velocity loop that does not hold the speed) is not steady and is left out;
    it is appended to ``rejected``.
    """
    t, v, a = log_motion(log, cutoff)
    force, _ = drive_force(log, area, drive)
    friction = force - mass * a
    if segments is None:
        # the steady test runs on the measured velocity, smoothed independently
        spans = detect_plateaus(
            t, v, min_speed=min_speed, min_duration=min_duration, settle=settle, tolerance=tolerance
        )
    else:
        spans = []
        for t0, t1 in segments:
            i0, i1 = int(np.searchsorted(t, t0)), int(np.searchsorted(t, t1))
            if not (0 <= t0 < t1) or i1 - i0 < 3:
                raise IdentificationError(
                    f"{log.source}: segment {t0:g}-{t1:g} s holds fewer than 3 samples (the log spans 0-{t[-1]:g} s)"
                )
            spans.append((i0, i1))
    out = []
    for s, e in spans:
        plateau = Plateau(
            s,
            e,
            float(t[s]),
            float(t[e - 1]),
            float(v[s:e].mean()),
            float(v[s:e].std()),
            float(friction[s:e].mean()),
            float(friction[s:e].std()),
            float(np.sqrt(np.mean(a[s:e] ** 2))),
            log.source,
        )
        if segments is None and plateau.velocity_std > max_variation * abs(plateau.velocity):
            if rejected is not None:
                rejected.append(plateau)
            continue
        out.append(plateau)
    return out


# ------------------------------------------------------------------------------ inverse dynamics


@dataclass(frozen=True)
class InverseDynamicsFit:
    """Result of :func:`fit_inverse_dynamics` (linear least squares, all samples).

    ``friction`` is the Friction record: Fc and sigma2 = Fv identified; Fs = Fc (a Coulomb and
    viscous model has no Stribeck hump: Fs keeps the prior when it is above Fc), vs, sigma0,
    sigma1 and kv from the prior.
    """

    friction: Friction
    estimates: tuple[Estimate, ...]
    mass: float
    offset: float
    r_squared: float
    rms_residual: float
    condition_number: float
    samples: int
    cutoff: float
    decimation: int
    velocity: np.ndarray
    drive: np.ndarray
    fitted: np.ndarray
    warnings: tuple[str, ...] = ()

    def estimate(self, name: str, branch: str = "") -> Estimate:
        for e in self.estimates:
            if e.name == name and (not branch or e.branch == branch):
                return e
        raise KeyError(name)

    @property
    def residuals(self) -> np.ndarray:
        return self.drive - self.fitted

    def to_dict(self) -> dict:
        return {
            "friction": dataclasses.asdict(self.friction),
            "estimates": [_estimate_dict(e) for e in self.estimates],
            "mass": self.mass,
            "offset": self.offset,
            "r_squared": self.r_squared,
            "rms_residual": self.rms_residual,
            "condition_number": self.condition_number,
            "samples": self.samples,
            "cutoff": self.cutoff,
            "decimation": self.decimation,
            "warnings": list(self.warnings),
        }


def fit_inverse_dynamics(
    time,
    position,
    drive,
    *,
    prior: Friction,
    mass: float | None = None,
    offset: bool = True,
    asymmetric: bool = False,
    cutoff: float = 10.0,
    decimation: int | None = None,
    min_speed: float | None = None,
) -> InverseDynamicsFit:
    """Inverse-dynamics identification: ``drive = M a + Fv v + Fc sign(v) + F0``.

    Parameters
    ----------
    time : array
        Sample times. [s]
    position : array
        Measured position. [m]
    drive : array
        Force that drives the axis (e.g. ``A (p1 - p2)`` or a load cell). [N]
    prior : Friction
        Supplies what the model does not identify (vs, sigma0, sigma1, kv, model kind).
    mass : float, optional
        Moving mass [kg]; fitted when not given.
    offset : bool
        Fit a constant force offset F0. [N]
    asymmetric : bool
        Separate Coulomb levels Fc+ and Fc- (the record holds their mean).
    cutoff : float
        Cutoff of the zero-phase Butterworth filter applied to the position and, identically,
        to the drive force. [Hz]
    decimation : int, optional
        Keep every n-th filtered sample (default: down to about 5 x ``cutoff``).
    min_speed : float, optional
        Samples slower than this are left out (sign(v) undefined; stiction). Default:
        max(2 % of the largest speed, 1e-3 m/s). [m/s]

    Notes
    -----
    Gautier's IDIM-LS: the observation matrix and the force are filtered by the same zero-phase
    low-pass and decimated in parallel, so the linear model is unchanged; ordinary least
    squares then gives the estimates, ``s^2 (X^T X)^-1`` their covariance (standard errors,
    95 % intervals with the t quantile), ``R^2`` and the condition number of ``X`` with columns
    scaled to unit norm.
    """
    pieces = _pieces(time, position, drive)
    rows_v, rows_a, rows_d = [], [], []
    rates = []
    for t, y, d in pieces:
        rate = sample_rate(t)
        rates.append(rate)
        _, v, a = zero_phase_derivatives(t, y, cutoff)
        df = zero_phase_lowpass(d, cutoff, rate)
        step = decimation
        if step is None:
            step = max(int(rate // (5.0 * min(cutoff, 0.45 * 0.5 * rate))), 1)
        if step < 1:
            raise UsageError(f"decimation {step} must be >= 1")
        rows_v.append(v[::step])
        rows_a.append(a[::step])
        rows_d.append(df[::step])
        decimation_used = step
    v, a, df = np.concatenate(rows_v), np.concatenate(rows_a), np.concatenate(rows_d)
    decimation = decimation_used
    if min_speed is None:
        min_speed = max(0.02 * float(np.max(np.abs(v))), 1e-3)
    keep = np.abs(v) > min_speed
    if keep.sum() < 20:
        raise IdentificationError(
            f"only {int(keep.sum())} samples faster than {min_speed:g} m/s: the axis barely moves"
        )
    v, a, df = v[keep], a[keep], df[keep]
    if not (np.any(v > 0) and np.any(v < 0)):
        raise IdentificationError(
            "the axis moves in one direction only: Coulomb friction and "
            "a force offset cannot be separated; move both ways"
        )
    names, cols = [], []
    target = df.copy()
    if mass is None:
        names.append("mass")
        cols.append(a)
    else:
        target = target - mass * a
    names.append("viscous")
    cols.append(v)
    if asymmetric:
        names += ["coulomb_friction+", "coulomb_friction-"]
        cols += [(v > 0).astype(float), -(v < 0).astype(float)]
    else:
        names.append("coulomb_friction")
        cols.append(np.sign(v))
    if offset and not asymmetric:
        names.append("offset")
        cols.append(np.ones_like(v))
    elif offset and asymmetric:
        raise UsageError(
            "an offset cannot be identified with separate Coulomb levels (asymmetric): they are confounded"
        )
    x = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(x, target, rcond=None)
    fitted = x @ coef
    res = target - fitted
    n, p = x.shape
    dof = n - p
    s2 = float(res @ res / dof)
    cov = np.linalg.pinv(x.T @ x) * s2
    tq = _t95(dof)
    norms = np.linalg.norm(x, axis=0)
    sv = np.linalg.svd(x / np.where(norms > 0, norms, 1.0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    ss_tot = float(np.sum((target - target.mean()) ** 2))
    r2 = 1.0 - float(res @ res) / ss_tot if ss_tot > 0 else math.nan
    est = []
    values = dict(zip(names, coef.tolist(), strict=True))
    for i, name in enumerate(names):
        se = float(math.sqrt(max(cov[i, i], 0.0)))
        base, branch = (
            (name[:-1], "positive" if name.endswith("+") else "negative") if name.endswith(("+", "-")) else (name, "")
        )
        unit = _UNITS.get(base, "N")
        est.append(
            Estimate(
                base if base != "viscous" else "sigma2",
                coef[i],
                unit,
                se,
                (coef[i] - tq * se, coef[i] + tq * se),
                True,
                branch,
            )
        )
    notes = []
    fitted_mass = values.get("mass", mass)
    assert fitted_mass is not None  # the mass is a regressor exactly when it is not given
    if "mass" in values and values["mass"] <= 0:
        notes.append(
            f"the fitted mass {values['mass']:.4g} kg is not positive: the motion does "
            f"not excite the inertia (too little acceleration); pass the mass"
        )
    if asymmetric:
        fc = 0.5 * (values["coulomb_friction+"] + values["coulomb_friction-"])
    else:
        fc = values["coulomb_friction"]
    fv = values["viscous"]
    if fc <= 0 or fv < 0:
        raise IdentificationError(
            f"inverse dynamics gives Fc = {fc:.4g} N, Fv = {fv:.4g} N s/m: not a friction "
            f"(check the sign of the drive force and the mapping)"
        )
    fs = prior.static_friction if prior.static_friction >= fc else fc
    notes.append(
        "inverse dynamics identifies Coulomb and viscous friction only: the static "
        f"friction Fs = {fs:g} N and the Stribeck velocity vs = "
        f"{prior.stribeck_velocity:g} m/s are kept from the prior"
        + (" (Fs raised to Fc)" if fs == fc and prior.static_friction < fc else "")
    )
    record = dataclasses.replace(prior, coulomb_friction=float(fc), static_friction=float(fs), sigma2=float(fv))
    return InverseDynamicsFit(
        record,
        tuple(est),
        float(fitted_mass),
        float(values.get("offset", 0.0)),
        r2,
        float(np.sqrt(np.mean(res**2))),
        cond,
        int(n),
        float(cutoff),
        int(decimation),
        v,
        target,
        fitted,
        tuple(notes),
    )


# ------------------------------------------------------------------------------ levels


@dataclass(frozen=True)
class CoulombLevels:
    """One Coulomb friction level per direction (e.g. one O-ring at one supply pressure)."""

    positive: float  #: mean friction of the samples above the mean [N]
    negative: float  #: mean friction of the samples below the mean (negative) [N]
    positive_std: float
    negative_std: float
    samples_positive: int
    samples_negative: int
    pressure: float  #: mean gauge pressure of the record [Pa]
    source: str = ""

    @property
    def coulomb(self) -> float:
        """Mean magnitude of both levels. [N]"""
        return 0.5 * (self.positive - self.negative)

    @property
    def offset(self) -> float:
        """Mean of both levels (a force bias, or an asymmetry). [N]"""
        return 0.5 * (self.positive + self.negative)


def coulomb_levels(friction, *, drop: int = 15, pressure=None, source: str = "") -> CoulombLevels:
    """Coulomb level per direction: mean of the friction samples above and below their mean.

    Parameters
    ----------
    friction : array
        Friction samples of a back-and-forth motion (e.g. ``F - p A``). [N]
    drop : int
        Samples dropped at the start (the upstream method drops 15).
    pressure : array, optional
        Gauge pressure of the record, to report its mean. [Pa]

    Notes
    -----
    Zillen's O-ring method (github.com/EvaZillen/3D-printed-pneumatic-actuator): friction is
    the load-cell force minus the pressure force, ``F - p A`` with ``A = pi (25.7e-3/2)^2``;
    after dropping the first 15 samples, the samples above the mean are one sliding direction
    and those below it the other.
    """
    f = np.asarray(friction, float)[drop:]
    if f.size < 4:
        raise IdentificationError(f"{source}: {f.size} friction samples after dropping {drop}: too few for two levels")
    mean = f.mean()
    up, down = f[f > mean], f[f < mean]
    if up.size == 0 or down.size == 0:
        raise IdentificationError(f"{source}: the friction is constant: no motion in two directions")
    p = math.nan if pressure is None else float(np.mean(np.asarray(pressure, float)[drop:]))
    return CoulombLevels(
        float(up.mean()),
        float(down.mean()),
        float(up.std()),
        float(down.std()),
        int(up.size),
        int(down.size),
        p,
        source,
    )


# ------------------------------------------------------------------------------ library entry


@dataclass
class FrictionIdentification:
    """What :func:`identify_friction` found and wrote."""

    method: str
    sources: list[str]
    base: str  #: where the values not identified came from
    setup: Setup  #: the full Setup written (plant groups)
    fit: FrictionFit | InverseDynamicsFit | None
    plateaus: list[Plateau] = field(default_factory=list)
    #: detected but not steady enough (left out of the fit)
    rejected: list[Plateau] = field(default_factory=list)
    levels: list[CoulombLevels] = field(default_factory=list)
    mass: float = math.nan
    area: float = math.nan
    drive: str = ""
    warnings: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    out: Path | None = None
    #: the friction record of the base setup (start values and fall-backs)
    prior: Friction | None = None

    @property
    def friction(self) -> Friction:
        return self.setup.plant.friction

    def summary(self) -> str:
        lines = []
        if self.fit is not None:
            for e in self.fit.estimates:
                if e.identified:
                    lines.append(f"{e.label} = {e.value:.6g} {e.unit}  (95 % CI {e.ci95[0]:.6g} .. {e.ci95[1]:.6g})")
                else:
                    lines.append(f"{e.label} = {e.value:.6g} {e.unit}  (not identified: prior kept)")
            lines.append(
                f"R^2 = {self.fit.r_squared:.6f}, condition number "
                f"{self.fit.condition_number:.3g}, rms residual "
                f"{self.fit.rms_residual:.4g} N"
            )
        for lv in self.levels:
            lines.append(
                f"{Path(lv.source).name}: {lv.pressure / 1e5:.3g} bar gauge: +{lv.positive:.4f} N / {lv.negative:.4f} N"
            )
        if len(self.levels) > 1:
            lines.append(levels_trend(self.levels))
        return "\n".join(lines)


def levels_trend(levels: Sequence[CoulombLevels]) -> str:
    """One line: does the Coulomb friction rise with supply pressure?"""
    ordered = sorted(levels, key=lambda lv: lv.pressure)
    mags = [lv.coulomb for lv in ordered]
    rising = all(b > a for a, b in zip(mags, mags[1:], strict=False))
    text = ", ".join(f"{lv.pressure / 1e5:.3g} bar: {lv.coulomb:.3f} N" for lv in ordered)
    return f"friction {'rises' if rising else 'does not rise monotonically'} with pressure ({text})"


def _read(path, mapping, required=()):
    from lugretool.logs import LogWarning, read_log

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LogWarning)
        log = read_log(path, mapping, required=required)
    return log, [str(w.message) for w in caught]


def base_setup(logs, plant_file=None, preset_name: str = "sobczyk2016"):
    """The setup whose values an identification keeps: the first log's own parameters, else
    ``plant_file``, else the preset. Returns (setup, description, warnings)."""
    from lugretool.params import load_setup, preset, setup_from_dict

    notes = []
    base = preset(preset_name)
    for log in logs:
        params = {k: v for k, v in (log.parameters or {}).items() if k != "run"}
        if params:
            setup = setup_from_dict(params, base, f"{log.source} parameters")
            if plant_file is not None:
                notes.append(
                    f"the log {log.source} carries its own parameters: they are the base; "
                    f"--plant {plant_file} is not used"
                )
            return setup, f"the parameters stored in {Path(log.source).name}", notes
    if plant_file is not None:
        return load_setup(plant_file, base=base), f"plant file {Path(plant_file).name}", notes
    return base, f"preset {preset_name}", notes


def _segments_from_file(path: Path, sources: list[str]) -> dict[int, list[tuple[float, float]]]:
    """CSV with ``start`` and ``stop`` [s since each log's first sample] and an optional
    ``log`` column (file name or 0-based index of the log on the command line)."""
    import pandas as pd

    try:
        frame = pd.read_csv(path, sep=None, engine="python", comment="#")
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise LogError(f"cannot read segments file {path}: {err}") from None
    cols = {str(c).split("[")[0].strip().lower(): c for c in frame.columns}
    for name in ("start", "stop"):
        if name not in cols:
            raise LogError(
                f"segments file {path} has no column {name!r} (columns: "
                f"{', '.join(map(str, frame.columns))}); expected start, stop [s] "
                f"and optionally log"
            )
    out: dict[int, list[tuple[float, float]]] = {}
    names = [Path(s).name for s in sources]
    for row, (_, r) in enumerate(frame.iterrows()):
        index = 0
        if "log" in cols:
            key = str(r[cols["log"]]).strip()
            if key in names:
                index = names.index(key)
            elif key.isdigit() and int(key) < len(sources):
                index = int(key)
            else:
                raise LogError(f"segments file {path} row {row + 1}: log {key!r} is none of {', '.join(names)}")
        try:
            t0, t1 = float(r[cols["start"]]), float(r[cols["stop"]])
        except (TypeError, ValueError):
            raise LogError(f"segments file {path} row {row + 1}: start and stop must be numbers [s]") from None
        out.setdefault(index, []).append((t0, t1))
    return out


def identify_friction(
    paths: Sequence[str | Path],
    mapping=None,
    *,
    method: str = "plateau",
    out: str | Path | None = None,
    report: str | Path | None = None,
    plant_file: str | Path | None = None,
    preset_name: str = "sobczyk2016",
    asymmetric: bool = False,
    offset: bool = False,
    loss: str = "linear",
    segments=None,
    mass: float | None = None,
    area: float | None = None,
    drive: str = "auto",
    min_speed: float | None = None,
    min_duration: float = 0.5,
    settle: float = 0.3,
    tolerance: float = 0.04,
    cutoff: float | None = None,
    max_variation: float = 0.15,
    drop: int = 15,
) -> FrictionIdentification:
    """Identify friction from bench logs and write a plant parameter file (and a report).

    Parameters
    ----------
    paths : list of paths
        Bench logs (CSV/TSV/TXT, Parquet, MCAP).
    mapping : optional
        Channel mapping for :func:`lugretool.logs.read_log` (TOML path, dict, or strings).
    method : str
        ``plateau`` (static map from constant-velocity plateaus, the paper's), ``idim``
        (inverse dynamics over all samples) or ``levels`` (Coulomb level per direction and log,
        Zillen's method; the plant file gets the mean Coulomb level of all logs as Fc, with the
        drive ``force+pneumatic`` unless another is given).
    out : path, optional
        Plant parameter file to write (the PLANT_GROUPS, ``lugretool simulate --plant``).
    report : path, optional
        Directory for the report (Markdown, HTML, PNG plots, JSON).
    plant_file : path, optional
        Base plant when the logs carry no parameters of their own.
    segments : path or list, optional
        Explicit plateaus: a CSV (``start``, ``stop`` [s], optional ``log``) or a list of
        (start, stop) [s] for the first log, or a dict {log index: [(start, stop), ...]}.
    mass, area : float, optional
        Moving mass [kg] and piston area [m^2] (default: the base setup's; ``idim`` fits the
        mass when it is not given).
    drive : str
        What drives the piston: see :func:`drive_force`.
    min_speed, min_duration, settle, tolerance, max_variation : float
        Plateau detection (see :func:`detect_plateaus` and :func:`plateaus_of_log`); min_speed
        [m/s] also bounds the samples of ``idim``.
    cutoff : float, optional
        Zero-phase filter cutoff [Hz] for the derivatives (plateau: 20, idim: 10).
    drop : int
        Samples dropped at the start of each log by ``levels``.
    """
    from lugretool.params import PLANT_GROUPS, save_setup

    if method not in METHODS:
        raise UsageError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if loss not in LOSSES:
        raise UsageError(f"unknown loss {loss!r}; expected one of {', '.join(LOSSES)}")
    log_paths = [str(p) for p in paths]
    if not log_paths:
        raise UsageError("give at least one log")
    notes: list[str] = []
    logs = []
    for p in log_paths:
        log, caught = _read(p, mapping)
        notes += caught
        logs.append(log)
    setup, base_text, more = base_setup(logs, plant_file, preset_name)
    notes += more
    cyl = setup.plant.cylinder
    m = cyl.moving_mass if mass is None else float(mass)
    a_ = cyl.area if area is None else float(area)
    for name, value in (("mass", m), ("area", a_)):
        if not (value > 0 and math.isfinite(value)):
            raise UsageError(f"--{name} {value:g} must be a positive number")
    prior = setup.plant.friction
    result = FrictionIdentification(
        method, log_paths, base_text, setup, None, mass=m, area=a_, warnings=notes, prior=prior
    )
    if method == "levels":
        for log in logs:
            force, text = drive_force(log, a_, "force+pneumatic" if drive == "auto" else drive)
            result.drive = text
            gauge = None
            for name in ("pressure_1", "pressure_2"):
                if name in log.columns:
                    from lugretool.logs import ATMOSPHERIC_PRESSURE

                    gauge = log[name] - ATMOSPHERIC_PRESSURE
            result.levels.append(coulomb_levels(force, drop=drop, pressure=gauge, source=log.source))
        mean_level = float(np.mean([lv.coulomb for lv in result.levels]))
        try:
            fs = max(prior.static_friction, mean_level)
            friction = dataclasses.replace(prior, coulomb_friction=mean_level, static_friction=fs)
        except Exception as err:
            raise IdentificationError(f"the Coulomb levels give no valid friction: {err}") from None
        result.setup = setup.replace(plant=dataclasses.replace(setup.plant, friction=friction))
        if len(result.levels) > 1:
            notes.append(
                "levels: the plant file holds the mean Coulomb level of all logs "
                "(one per supply pressure in the report)"
            )
    elif method == "plateau":
        explicit: dict[int, list[tuple[float, float]]] = {}
        if isinstance(segments, str | Path):
            explicit = _segments_from_file(Path(segments), log_paths)
        elif isinstance(segments, dict):
            explicit = {int(k): list(v) for k, v in segments.items()}
        elif segments is not None:
            explicit = {0: list(segments)}
        for i, log in enumerate(logs):
            given = explicit.get(i) if explicit else None
            if explicit and given is None:
                continue
            result.plateaus += plateaus_of_log(
                log,
                mass=m,
                area=a_,
                segments=given,
                drive=drive,
                min_speed=1e-3 if min_speed is None else min_speed,
                min_duration=min_duration,
                settle=settle,
                tolerance=tolerance,
                cutoff=20.0 if cutoff is None else cutoff,
                max_variation=max_variation,
                rejected=result.rejected,
            )
        if result.rejected:
            notes.append(
                f"left out {len(result.rejected)} unsteady plateau(s) (velocity varying by more "
                f"than {100 * max_variation:g} % of its mean: stick-slip?) at "
                + ", ".join(f"{p.velocity:.4g} m/s" for p in result.rejected)
            )
        result.drive = drive_force(logs[0], a_, drive)[1]
        if not result.plateaus:
            raise IdentificationError(
                f"no constant-velocity plateaus found in {', '.join(log_paths)} (steady for "
                f"{settle + min_duration:g} s within {100 * tolerance:g} % of its speed, faster "
                f"than {1e-3 if min_speed is None else min_speed:g} m/s): hold constant speeds in "
                f"both directions, or give the plateaus with --segments"
            )
        v = np.array([p.velocity for p in result.plateaus])
        f = np.array([p.friction for p in result.plateaus])
        fit = fit_static_friction(v, f, prior=prior, asymmetric=asymmetric, offset=offset, loss=loss)
        result.fit = fit
        notes += list(fit.warnings)
        result.setup = setup.replace(plant=dataclasses.replace(setup.plant, friction=fit.friction))
    else:
        ts, ys, ds = [], [], []
        for log in logs:
            log.require("position", command="for inverse dynamics")
            force, text = drive_force(log, a_, drive)
            result.drive = text
            ts.append(log.time_s)
            ys.append(log["position"])
            ds.append(force)
        idim = fit_inverse_dynamics(
            ts,
            ys,
            ds,
            prior=prior,
            mass=mass,
            offset=offset,
            asymmetric=asymmetric,
            cutoff=10.0 if cutoff is None else cutoff,
            min_speed=min_speed,
        )
        result.fit = idim
        result.mass = idim.mass
        notes += list(idim.warnings)
        result.setup = setup.replace(plant=dataclasses.replace(setup.plant, friction=idim.friction))
    if out is not None:
        out = Path(out)
        header = _header(result)
        sources = _sources(result)
        result.files.append(save_setup(result.setup, out, groups=PLANT_GROUPS, sources=sources, header=header))
        result.out = out
    if report is not None:
        from lugretool.identify.report import write_friction_report

        result.files += write_friction_report(result, Path(report))
    return result


def _pieces(time, position, drive) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """One (time, position, drive) triple per record; each record is filtered on its own."""
    if isinstance(time, list | tuple):
        triples = list(zip(time, position, drive, strict=True))
    else:
        triples = [(time, position, drive)]
    out = []
    for t, y, d in triples:
        t, y, d = (np.asarray(x, float) for x in (t, y, d))
        if not (t.size == y.size == d.size):
            raise IdentificationError("time, position and drive must have the same length")
        if t.size < 50:
            raise IdentificationError(f"{t.size} samples are too few for inverse dynamics (need 50)")
        out.append((t, y, d))
    return out


def _header(result: FrictionIdentification) -> str:
    names = ", ".join(Path(s).name for s in result.sources)
    lines = [f"Plant identified by lugretool identify friction --method {result.method}", f"from {names}."]
    if result.fit is not None:
        ided = [e.label for e in result.fit.estimates if e.identified and e.name in MAP_PARAMETERS]
        kept = [e.label for e in result.fit.estimates if not e.identified]
        lines.append(f"Identified: {', '.join(ided) or 'none'} (friction group).")
        if kept:
            lines.append(f"Not determined by the data (prior kept): {', '.join(kept)}.")
        if isinstance(result.fit, FrictionFit) and len(result.fit.branches) == 2:
            lines.append("Branches fitted separately; the file holds their mean.")
        if result.fit.offset:
            lines.append(f"Force offset {result.fit.offset:.4g} N identified (not a model parameter, not written).")
    if result.levels:
        lines.append("Identified: friction.coulomb_friction (mean Coulomb level).")
    lines.append(f"Base (every other value: sigma0, sigma1, kv, cylinder, air, valve, sensors): {result.base}.")
    return "\n".join(lines)


def _sources(result: FrictionIdentification) -> dict[str, str]:
    from lugretool.params import flatten

    names = ", ".join(Path(s).name for s in result.sources)
    out = {key: "kept from the base" for key, _, _ in flatten(result.setup)}
    if result.fit is not None:
        for e in result.fit.estimates:
            key = f"friction.{e.name}"
            if e.name in MAP_PARAMETERS and e.identified:
                out[key] = f"identified, {result.method}, 95 % CI {e.ci95[0]:.4g}..{e.ci95[1]:.4g}, from {names}"
            elif e.name in MAP_PARAMETERS:
                out[key] = f"not determined by {names}: kept from the base"
        if isinstance(result.fit, InverseDynamicsFit):
            out["friction.static_friction"] = "not identified by idim: kept from the base"
            out["friction.stribeck_velocity"] = "not identified by idim: kept from the base"
    if result.levels:
        out["friction.coulomb_friction"] = f"identified, mean Coulomb level of {names}"
    return out
