"""Inverse-dynamics identification (IDIM-LS): linear least squares over all samples.

``drive = M a + Fv v + Fc sign(v) + F0`` with the derivatives of a zero-phase Butterworth
filter, parallel decimation, and samples below a speed threshold left out
(:func:`fit_inverse_dynamics`).

References
----------
.. [1] M. Gautier, "Dynamic identification of robots with power model", Proc. IEEE ICRA 1997
   (inverse dynamics, filtering and parallel decimation of the identification model).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError, UsageError
from lugretool.identify.derivatives import sample_rate, zero_phase_derivatives, zero_phase_lowpass
from lugretool.identify.results import UNITS, Estimate, FitResult, t95
from lugretool.params import Friction


@dataclass(frozen=True, kw_only=True)
class InverseDynamicsFit(FitResult):
    """Result of :func:`fit_inverse_dynamics` (linear least squares, all samples).

    ``friction`` is the Friction record: Fc and sigma2 = Fv identified; Fs = Fc (a Coulomb and
    viscous model has no Stribeck hump: Fs keeps the prior when it is above Fc), vs, sigma0,
    sigma1 and kv from the prior. ``mass`` is the fitted (or given) moving mass [kg].
    """

    mass: float
    samples: int
    cutoff: float
    decimation: int
    velocity: np.ndarray
    drive: np.ndarray
    fitted: np.ndarray

    @property
    def residuals(self) -> np.ndarray:
        return self.drive - self.fitted

    def _extra(self) -> dict[str, Any]:
        return {
            "mass": self.mass,
            "samples": self.samples,
            "cutoff": self.cutoff,
            "decimation": self.decimation,
        }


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
    if offset and asymmetric:
        raise UsageError(
            "an offset cannot be identified with separate Coulomb levels (asymmetric): they are confounded"
        )
    pieces = _pieces(time, position, drive)
    rows_v, rows_a, rows_d = [], [], []
    decimation_used = 1
    for t, y, d in pieces:
        rate = sample_rate(t)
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
    if min_speed is None:
        min_speed = max(0.02 * float(np.max(np.abs(v))), 1e-3)
    keep = np.abs(v) > min_speed
    if keep.sum() < 20:
        raise IdentificationError(
            f"only {int(keep.sum())} samples faster than {min_speed:g} m/s: the axis barely moves"
        )
    v, a, df = v[keep], a[keep], df[keep]
    return _least_squares_fit(v, a, df, prior, mass, offset, asymmetric, cutoff, decimation_used)


def _regressors(v, a, target, mass, offset, asymmetric) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names, observation matrix and target of the linear model."""
    if not (np.any(v > 0) and np.any(v < 0)):
        raise IdentificationError(
            "the axis moves in one direction only: Coulomb friction and "
            "a force offset cannot be separated; move both ways"
        )
    names, cols = [], []
    target = np.asarray(target, float).copy()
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
    if offset:
        names.append("offset")
        cols.append(np.ones_like(v))
    return names, np.column_stack(cols), target


def _least_squares_fit(v, a, drive, prior, mass, offset, asymmetric, cutoff, decimation) -> InverseDynamicsFit:
    names, x, target = _regressors(v, a, drive, mass, offset, asymmetric)
    coef, *_ = np.linalg.lstsq(x, target, rcond=None)
    fitted = x @ coef
    res = target - fitted
    n, p = x.shape
    dof = n - p
    s2 = float(res @ res / dof)
    cov = np.linalg.pinv(x.T @ x) * s2
    tq = t95(dof)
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
        friction=record,
        estimates=tuple(est),
        mass=float(fitted_mass),
        offset=float(values.get("offset", 0.0)),
        r_squared=r2,
        rms_residual=float(np.sqrt(np.mean(res**2))),
        condition_number=cond,
        samples=int(n),
        cutoff=float(cutoff),
        decimation=int(decimation),
        velocity=v,
        drive=target,
        fitted=fitted,
        warnings=tuple(notes),
    )
