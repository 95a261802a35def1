"""Inverse-dynamics identification (IDIM-LS): linear least squares over the samples.

``drive = M a + Fv v + Fc sign(v) + F0`` to the recipe published with the EMPS benchmark
(:func:`fit_inverse_dynamics`): Butterworth filter forward and backward, central differences,
parallel decimation of the columns and the force, least squares.

References
----------
.. [1] M. Gautier, "Dynamic identification of robots with power model", Proc. IEEE ICRA 1997
   (inverse dynamics, filtering and parallel decimation of the identification model).
.. [2] A. Janot, M. Gautier, M. Brunot, "Data set and reference models of EMPS", Workshop on
   Nonlinear System Identification Benchmarks, 2019 (EMPS_Description.pdf, Script_IDIM_LS.m).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError, UsageError
from lugretool.filters.zero_phase import matlab_decimate, published_idim_columns, sample_rate
from lugretool.identify.covariance import bandwidth, newey_west
from lugretool.identify.results import UNITS, Estimate, FitResult, t95
from lugretool.params import Friction
from lugretool.scores import relative_error


class NotAFrictionError(IdentificationError):
    """The fit gives a negative Coulomb or viscous friction: a drive force of the wrong sign or
    the wrong make-up."""


@dataclass(frozen=True, kw_only=True)
class InverseDynamicsFit(FitResult):
    """Result of :func:`fit_inverse_dynamics` (linear least squares, all samples).

    ``friction`` is the Friction record: Fc and sigma2 = Fv identified; Fs = Fc (a Coulomb and
    viscous model has no Stribeck hump: Fs keeps the prior when it is above Fc), vs, sigma0,
    sigma1 and kv from the prior. ``mass`` is the fitted (or given) moving mass [kg].
    """

    mass: float
    #: 100 ||y - X b|| / ||y|| of the decimated force y (the benchmark's figure) [%]
    relative_error: float
    samples: int
    cutoff: float
    decimation: int
    #: order of the Butterworth filter and samples dropped at the start of each record
    order: int = 4
    border: int = 50
    velocity: np.ndarray
    drive: np.ndarray
    fitted: np.ndarray
    #: decimated friction samples, drive - M a with the mass used [N]
    friction_samples: np.ndarray
    #: the friction part of the model at those samples, Fv v + Fc sign(v) (+ offset) [N]
    friction_model: np.ndarray

    @property
    def residuals(self) -> np.ndarray:
        return self.drive - self.fitted

    def _extra(self) -> dict[str, Any]:
        return {
            "mass": self.mass,
            "relative_error": self.relative_error,
            "samples": self.samples,
            "cutoff": self.cutoff,
            "decimation": self.decimation,
        }


def _pieces(time: Any, position: Any, drive: Any) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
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


def fit_inverse_dynamics(
    time: Any,
    position: Any,
    drive: Any,
    *,
    prior: Friction,
    mass: float | None = None,
    offset: bool = True,
    asymmetric: bool = False,
    cutoff: float | None = None,
    decimation: int | None = None,
    min_speed: float | None = None,
    min_travel: float | None = None,
    order: int = 4,
    border: int = 50,
) -> InverseDynamicsFit:
    """Inverse-dynamics identification, IDIM-LS: ``drive = M a + Fv v + Fc sign(v) + F0``.

    Parameters
    ----------
    time : array or list of arrays
        Sample times, one array per record (each record is filtered on its own). [s]
    position : array or list of arrays
        Measured position. [m]
    drive : array or list of arrays
        Force that drives the axis (e.g. ``A (p1 - p2)`` or a load cell). [N]
    prior : Friction
        Supplies what the model does not identify (vs, sigma0, sigma1, kv, model kind).
    mass : float, optional
        Moving mass [kg]; fitted when not given.
    offset : bool
        Fit a constant force offset F0. [N]
    asymmetric : bool
        Separate viscous and Coulomb friction per direction, Fv+, Fc+, Fv-, Fc- (the record
        holds the means of both directions).
    cutoff : float, optional
        Cutoff of the Butterworth filter on the position (default: a tenth of the sample rate,
        the published 100 Hz at 1 kHz). [Hz]
    decimation : int, optional
        Decimation factor of the columns and the force (default: ``round(rate / cutoff)``, the
        published 10 at 1 kHz).
    min_speed : float, optional
        Rows slower than this (after decimation) are left out. Default: none, as published. [m/s]
    min_travel : float, optional
        Leave out the rows the Coulomb + viscous model does not describe on a LuGre axis: keep a
        row only if, within :data:`GUARD` decimation steps of it, the filtered position has
        travelled at least ``min_travel`` x Fs/sigma0 (of ``prior``) since the last reversal of
        the velocity and the speed is at least :data:`SPEED_FLOOR` x vs; the intervals are then
        Newey-West (:func:`lugretool.identify.covariance.newey_west`). None or 0: every row and
        s^2 (X^T X)^-1, as published. [-]
    order : int
        Order of the Butterworth filter (the published 4).
    border : int
        Samples dropped at the start of each record (the published 50).

    Notes
    -----
    The recipe published with the EMPS benchmark (Janot, Gautier, Brunot 2019,
    ``Script_IDIM_LS.m``): the position is filtered forward and backward by a Butterworth
    low-pass (:func:`lugretool.filters.zero_phase.butterworth_filtfilt`), differentiated by
    central differences; each column of the observation matrix ``[a, v, sign(v), 1]`` and the
    force are decimated in parallel as MATLAB's ``decimate`` does
    (:func:`lugretool.filters.zero_phase.matlab_decimate`), so the linear model is
    unchanged; ordinary least squares then gives the estimates, ``s^2 (X^T X)^-1`` their
    covariance (95 % intervals with the t quantile), ``R^2``, the relative error
    ``100 ||y - X b|| / ||y||`` and the condition number of ``X`` with columns scaled to unit
    norm.
    """
    if offset and asymmetric:
        raise UsageError(
            "an offset cannot be identified with separate Coulomb levels (asymmetric): they are confounded"
        )
    rows_v, rows_a, rows_y = [], [], []
    rows_x: list[np.ndarray] = []
    rows_keep: list[np.ndarray] = []
    used_cutoff, used_step = math.nan, 1
    for t, y, d in _pieces(time, position, drive):
        rate = sample_rate(t)
        fc = 0.1 * rate if cutoff is None else float(cutoff)
        step = max(int(round(rate / fc)), 1) if decimation is None else int(decimation)
        if step < 1:
            raise UsageError(f"decimation {step} must be >= 1")
        q, v, a, keep = published_idim_columns(y, rate, fc, order, border)
        if min_travel:
            rows_keep.append(settled_rows(q, v, step, min_travel, prior))
        columns = _columns(v, a, asymmetric, offset)
        rows_x.append(np.column_stack([matlab_decimate(c, step) for c in columns]))
        rows_v.append(matlab_decimate(v, step))
        rows_a.append(matlab_decimate(a, step))
        rows_y.append(matlab_decimate(d[keep], step))
        used_cutoff, used_step = fc, step
    x = np.concatenate(rows_x)
    v, a, target = np.concatenate(rows_v), np.concatenate(rows_a), np.concatenate(rows_y)
    if min_speed is not None:
        fast = np.abs(v) > min_speed
        if fast.sum() < 20:
            raise IdentificationError(
                f"only {int(fast.sum())} samples faster than {min_speed:g} m/s: the axis barely moves"
            )
        x, v, a, target = x[fast], v[fast], a[fast], target[fast]
    blocks = None
    if min_travel:
        settled = np.concatenate(rows_keep)[fast] if min_speed is not None else np.concatenate(rows_keep)
        if settled.sum() < 20:
            raise IdentificationError(
                f"only {int(settled.sum())} samples lie {min_travel:g} Fs/sigma0 of travel after a reversal and above "
                f"{SPEED_FLOOR:g} vs: the axis never moves far enough in one direction (lower --min-travel)"
            )
        blocks = np.cumsum(np.r_[0, np.diff(np.flatnonzero(settled)) > 1])
        x, v, a, target = x[settled], v[settled], a[settled], target[settled]
        note = (
            f"{int(settled.sum())} of {settled.size} rows used: {min_travel:g} Fs/sigma0 = "
            f"{min_travel * prior.static_friction / prior.sigma0:.3g} m of travel after each velocity reversal and "
            f"above {SPEED_FLOOR:g} vs (the bristles' transition and the Stribeck hump are no Coulomb + viscous "
            "friction); Newey-West intervals"
        )
    fit = _least_squares_fit(x, v, a, target, prior, mass, offset, asymmetric, used_cutoff, used_step, blocks)
    fit = dataclasses.replace(fit, order=int(order), border=int(border))
    return fit if blocks is None else dataclasses.replace(fit, warnings=(note, *fit.warnings))


#: reach of the decimation filter, in decimated rows, over which a row must be settled [-]
GUARD = 4
#: slowest row kept with ``min_travel``, as a multiple of the prior's Stribeck velocity [-]
SPEED_FLOOR = 2.0


def reversal_travel(position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Distance travelled since the last change of sign of the velocity, sample by sample. [m]

    The sum of |position steps|, restarted (at the step into it) at each sample whose velocity
    sign differs from the one before.
    """
    step = np.abs(np.diff(position, prepend=position[0]))
    total = np.cumsum(step)
    sign = np.sign(velocity)
    restart = np.r_[True, sign[1:] != sign[:-1]]
    return total - np.maximum.accumulate(np.where(restart, total - step, -np.inf))


def settled_rows(
    position: np.ndarray, velocity: np.ndarray, step: int, min_travel: float, prior: Friction
) -> np.ndarray:
    """Which decimated rows (``matlab_decimate``'s samples of ``step``) are settled friction.

    LuGre friction equals the static map only once the bristles have crossed over after a
    reversal (about 2 Fs/sigma0 of travel) and relaxed (a few more; 8 leave less than 0.01 N),
    and away from the Stribeck hump; the decimation filter spreads each row over
    :data:`GUARD` rows either side, so the worst sample within that reach decides.
    """
    from scipy.ndimage import minimum_filter1d

    width = 2 * GUARD * step + 1
    travel = minimum_filter1d(reversal_travel(position, velocity), width)
    speed = minimum_filter1d(np.abs(velocity), width)
    ok = (travel >= min_travel * prior.static_friction / prior.sigma0) & (
        speed >= SPEED_FLOOR * prior.stribeck_velocity
    )
    n = velocity.size
    first = step - (step * -(-n // step) - n) - 1  # the samples matlab_decimate keeps
    return ok[first::step]


def _columns(v: np.ndarray, a: np.ndarray, asymmetric: bool, offset: bool) -> list[np.ndarray]:
    """Undecimated columns [a, v, sign(v)] (or [a, v+, 1+, v-, -1-] for separate directions),
    and a column of ones for the offset. The ones are decimated like every other column: the
    decimation filter's gain at 0 Hz (0.9886 for the published Chebyshev filter, its ripple
    applied twice) then scales the column as it scales the force, and the offset comes out in
    newtons."""
    if asymmetric:
        pos, neg = (v > 0).astype(float), (v < 0).astype(float)
        cols = [a, v * pos, pos, v * neg, -neg]
    else:
        cols = [a, v, np.sign(v)]
    return cols + ([np.ones_like(v)] if offset else [])


def _least_squares_fit(
    x_all: Any,
    v: Any,
    a: Any,
    target: Any,
    prior: Any,
    mass: Any,
    offset: Any,
    asymmetric: Any,
    cutoff: Any,
    decimation: Any,
    blocks: np.ndarray | None = None,
) -> InverseDynamicsFit:
    """Ordinary least squares on the decimated columns ``x_all`` (acceleration first); with
    ``blocks`` (the contiguous runs of rows kept) a Newey-West covariance."""
    if not (np.any(v > 0) and np.any(v < 0)):
        raise IdentificationError(
            "the axis moves in one direction only: Coulomb friction and "
            "a force offset cannot be separated; move both ways"
        )
    names = (
        ["viscous+", "coulomb_friction+", "viscous-", "coulomb_friction-"]
        if asymmetric
        else ["viscous", "coulomb_friction"]
    )
    cols = [x_all[:, i] for i in range(1, x_all.shape[1])]
    y = np.asarray(target, float)
    if mass is None:
        names.insert(0, "mass")
        cols.insert(0, x_all[:, 0])
    else:
        target = y - mass * x_all[:, 0]
    if offset:
        names.append("offset")
    x = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(x, target, rcond=None)
    fitted = x @ coef
    res = target - fitted
    n, p = x.shape
    dof = n - p
    s2 = float(res @ res / dof)
    cov = np.linalg.pinv(x.T @ x) * s2 if blocks is None else newey_west(x, res, bandwidth(res), blocks)
    tq = t95(dof)
    norms = np.linalg.norm(x, axis=0)
    sv = np.linalg.svd(x / np.where(norms > 0, norms, 1.0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    ss_tot = float(np.sum((target - target.mean()) ** 2))
    r2 = 1.0 - float(res @ res) / ss_tot if ss_tot > 0 else math.nan
    rel = relative_error(y, y - res)
    est = []
    values = dict(zip(names, coef.tolist(), strict=True))
    for i, name in enumerate(names):
        se = float(math.sqrt(max(cov[i, i], 0.0)))
        base, branch = (
            (name[:-1], "positive" if name.endswith("+") else "negative") if name.endswith(("+", "-")) else (name, "")
        )
        unit = UNITS.get(base, "N")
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
    if "mass" in values and values["mass"] <= 0:
        notes.append(
            f"the fitted mass {values['mass']:.4g} kg is not positive: the motion does "
            f"not excite the inertia (too little acceleration); pass the mass"
        )
    if asymmetric:
        fc = 0.5 * (values["coulomb_friction+"] + values["coulomb_friction-"])
        fv = 0.5 * (values["viscous+"] + values["viscous-"])
    else:
        fc, fv = values["coulomb_friction"], values["viscous"]
    if fc <= 0 or fv < 0:
        raise NotAFrictionError(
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
        friction=record,
        estimates=tuple(est),
        mass=float(fitted_mass),
        offset=float(values.get("offset", 0.0)),
        r_squared=r2,
        relative_error=rel,
        rms_residual=float(np.sqrt(np.mean(res**2))),
        condition_number=cond,
        samples=int(n),
        cutoff=float(cutoff),
        decimation=int(decimation),
        velocity=v,
        drive=target,
        fitted=fitted,
        friction_samples=y - float(fitted_mass) * x_all[:, 0],
        friction_model=fitted - (float(fitted_mass) * x_all[:, 0] if mass is None else 0.0),
        warnings=tuple(notes),
    )
