"""Bounded, multi-start nonlinear least squares in log-parameters, with Jacobian intervals.

Shared by ``identify dynamic`` and ``identify greybox``: the parameters are positive and fitted
as their logarithms (so that a bound of a factor 1000 either side of the prior is a box), from
several starting points; the best optimum gives the covariance s^2 (J^T J)^-1, s^2 the residual
variance (optionally scaled by the residuals' integrated autocorrelation time: a re-simulation
that drifts from the record has fewer independent residuals than samples), and each parameter
a 95 % interval value +- t s_theta (first-order, in the parameter's own unit).
:func:`lugretool.identify.determinacy.undetermined_reason` then decides which values are
determined. Every residual evaluation is kept as the optimizer trace.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError
from lugretool.identify.determinacy import undetermined_reason
from lugretool.identify.results import Estimate, t95
from lugretool.params import Setup
from lugretool.results import ResultMethods, estimates_frame

#: the fit may move a parameter this factor either side of its prior
BOUND_FACTOR = 1e3
#: starting points: the prior, and the prior scaled by these factors (alternating signs of the
#: exponent over the parameters, so that each start moves every parameter)
START_FACTORS = (1.0, 3.0, 1.0 / 3.0)


@dataclass
class LogFit:
    """Result of :func:`fit_log_parameters`."""

    parameters: list[Estimate]
    residuals: np.ndarray
    jacobian: np.ndarray
    cost: float
    rms_residual: float
    condition_number: float
    r_squared: float
    #: one row per residual evaluation: start, evaluation, cost, then the parameter values
    trace: np.ndarray
    starts: list[dict] = field(default_factory=list)

    def by_name(self, name: str) -> Estimate:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)


@dataclass(kw_only=True)
class FitIdentification(ResultMethods):
    """What ``identify dynamic`` and ``identify greybox`` have in common: the logs, the base
    (text and setup), the plant written, the fit and its parameters, warnings and files."""

    sources: list[str]
    base: str
    setup: Setup  #: the plant written: the base with the determined parameters replaced
    prior: Setup  #: the base setup
    fit: LogFit | None
    parameters: list[Estimate]
    warnings: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    @property
    def undetermined(self) -> list[Estimate]:
        return [p for p in self.parameters if not p.identified]

    def to_pandas(self) -> Any:
        """The fitted parameters with their 95 % intervals."""
        return estimates_frame(self.parameters)


def autocorrelation_time(residuals: np.ndarray, max_lag: int = 5000) -> float:
    """Integrated autocorrelation time 1 + 2 sum(rho_k) of a residual sequence. [samples]

    The sum runs over the lags before the first non-positive autocorrelation (the initial
    positive sequence); white residuals give 1. Correlated residuals carry fewer independent
    samples than their count, and s^2 (J^T J)^-1 must be scaled by this factor.
    """
    r = np.asarray(residuals, float) - np.mean(residuals)
    n = r.size
    if n < 4 or not np.any(r):
        return 1.0
    size = 1 << int(2 * n - 1).bit_length()
    spectrum = np.fft.rfft(r, size)
    acf = np.fft.irfft(spectrum * np.conj(spectrum), size)[: min(n, max_lag + 1)]
    rho = acf / acf[0]
    stop = np.flatnonzero(rho[1:] <= 0.0)
    last = int(stop[0]) if stop.size else rho.size - 1
    return float(max(1.0, 1.0 + 2.0 * np.sum(rho[1 : last + 1])))


def scaled_condition(jacobian: np.ndarray) -> float:
    """Condition number of a Jacobian in log-parameters (columns already scaled). [-]"""
    if jacobian.size == 0 or not np.all(np.isfinite(jacobian)):
        return math.nan
    s = np.linalg.svd(jacobian, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def fit_log_parameters(
    residual: Callable[[np.ndarray], np.ndarray],
    names: Sequence[str],
    priors: Sequence[float] | np.ndarray,
    units: Sequence[str],
    data_variance: float,
    *,
    starts: Sequence[Sequence[float] | np.ndarray] | None = None,
    max_nfev: int = 60,
    extra_covariance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    correlated: bool = False,
    blocks: np.ndarray | None = None,
) -> LogFit:
    """Minimize ``sum(residual(values)^2)`` over positive ``values`` from several starts.

    Parameters
    ----------
    residual : callable
        Maps the parameter values (n,) [their units] to the residual vector.
    names, priors, units : sequences
        Parameter names, prior values (> 0) and units.
    data_variance : float
        Variance of the fitted data around their own means, for R^2. [residual unit^2]
    starts : sequence of value vectors, optional
        Starting points (default: the prior and the prior moved by :data:`START_FACTORS`).
    max_nfev : int
        Largest number of residual evaluations per start (finite differences excluded).
    extra_covariance : callable, optional
        ``f(values, jacobian)`` -> a (k, k) covariance of the log-parameters added to
        s^2 (J^T J)^-1: what the residual variance does not see, e.g. the noise of a measured
        input propagated through the fit.
    correlated : bool
        Scale s^2 by :func:`autocorrelation_time` of the residuals (for residuals that are not
        white by construction, e.g. a closed-loop re-simulation against a record).
    blocks : int array, optional
        Block of each residual: the covariance is then :func:`block_covariance`'s (the
        residuals of different blocks taken as independent, those within one as correlated
        in any way) with t quantiles of G - 1 degrees of freedom, G the number of blocks.

    Raises
    ------
    IdentificationError
        If a prior is not a positive number or no start yields finite residuals.
    """
    prior = np.asarray(priors, float)
    if np.any(~np.isfinite(prior)) or np.any(prior <= 0):
        bad = int(np.flatnonzero(~(np.isfinite(prior) & (prior > 0)))[0])
        raise IdentificationError(f"{names[bad]} {prior[bad]!r} must be a positive number to be fitted (log scale)")
    k = prior.size
    lower, upper = np.log(prior / BOUND_FACTOR), np.log(prior * BOUND_FACTOR)
    if starts is None:
        signs = np.where(np.arange(k) % 2 == 0, 1.0, -1.0)
        starts = [prior * np.asarray(f) ** (signs if f != 1.0 else 1.0) for f in START_FACTORS]
    rows: list[list[float]] = []
    current = [0]

    def wrapped(theta: np.ndarray) -> np.ndarray:
        values = np.exp(theta)
        r = np.asarray(residual(values), float)
        cost = float(0.5 * np.dot(r, r)) if np.all(np.isfinite(r)) else math.inf
        rows.append([current[0], len(rows), cost, *values])
        if not np.isfinite(cost):
            return np.full(r.size, 1e10)  # keeps the optimizer away without a NaN
        return r

    from scipy import optimize

    best = None
    summaries = []
    for i, start in enumerate(starts):
        current[0] = i
        x0 = np.clip(np.log(np.asarray(start, float)), lower + 1e-9, upper - 1e-9)
        try:
            sol = optimize.least_squares(
                wrapped, x0, bounds=(lower, upper), x_scale=1.0, diff_step=1e-4, max_nfev=max_nfev
            )
        except ValueError as err:
            summaries.append({"start": i, "message": str(err), "cost": math.inf})
            continue
        summaries.append(
            {
                "start": i,
                "from": [float(v) for v in np.exp(x0)],
                "to": [float(v) for v in np.exp(sol.x)],
                "cost": float(sol.cost),
                "nfev": int(sol.nfev),
                "message": str(sol.message),
            }
        )
        if np.isfinite(sol.cost) and (best is None or sol.cost < best.cost):
            best = sol
    if best is None or not np.all(np.isfinite(best.fun)) or best.cost >= 1e19:
        raise IdentificationError("no starting point gave a finite fit (the simulation failed everywhere)")
    residuals = np.asarray(best.fun, float)
    jac = np.asarray(best.jac, float)
    n = residuals.size
    dof = max(n - k, 0)
    s2 = float(residuals @ residuals / dof) if dof > 0 else math.nan
    # a parameter the residuals do not depend on has a zero column: NaN for it, the rest from
    # the other columns (otherwise one dead column would make every interval NaN)
    norms = np.linalg.norm(jac, axis=0) if jac.size else np.zeros(k)
    active = np.flatnonzero(norms > 1e-12 * max(float(norms.max(initial=0.0)), 1e-300))
    std_log = np.full(k, np.nan)
    condition = scaled_condition(jac[:, active]) if active.size else math.nan
    if active.size:
        try:
            part = jac[:, active]
            if blocks is not None:
                cov, _ = block_covariance(part, residuals, blocks)
            else:
                inflation = autocorrelation_time(residuals) if correlated else 1.0
                cov = s2 * inflation * np.linalg.inv(part.T @ part)
            if extra_covariance is not None and active.size == k:
                cov = cov + extra_covariance(np.exp(best.x), jac)
            diag = np.diag(cov)
            std_log[active] = np.sqrt(np.where(diag >= 0, diag, np.nan))
        except np.linalg.LinAlgError:
            pass
    if blocks is not None:
        dof = max(int(np.unique(blocks).size) - 1, 0)
    t = t95(dof)
    r_squared = 1.0 - float(residuals @ residuals) / (n * data_variance) if data_variance > 0 else math.nan
    values = np.exp(best.x)
    params = []
    for j in range(k):
        std = float(values[j] * std_log[j])  # first order: d value = value d log(value)
        ci = (float(values[j] - t * std), float(values[j] + t * std))
        reason = undetermined_reason(
            float(values[j]), ci, unit=units[j], condition_number=condition, r_squared=r_squared
        )
        params.append(
            Estimate(
                names[j],
                float(values[j]) if reason is None else float(prior[j]),
                units[j],
                std_error=std,
                ci95=ci,
                identified=reason is None,
                reason=reason or "",
                prior=float(prior[j]),
                fitted=float(values[j]),
            )
        )
    return LogFit(
        params,
        residuals,
        jac,
        float(best.cost),
        float(np.sqrt(np.mean(residuals**2))) if n else math.nan,
        condition,
        r_squared,
        np.asarray(rows, float).reshape(-1, 3 + k),
        summaries,
    )


def block_covariance(jacobian: np.ndarray, residuals: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, int]:
    """Cluster-robust covariance of least-squares parameters in jackknife form, and its degrees of freedom.

    Residuals of one block may be correlated in any way, those of different blocks not: the
    covariance is that of the leave-one-block-out estimates (the CR3 or cluster jackknife
    sandwich), each to first order, theta - theta_(-g) = (J^T J - J_g^T J_g)^-1 J_g^T r_g, times
    (G - 1) / G, G the number of blocks, with G - 1 degrees of freedom.

    Parameters
    ----------
    jacobian : array (n, k)
        Jacobian of the residuals at the optimum. [residual unit per parameter unit]
    residuals : array (n,)
        Residuals at the optimum. [residual unit]
    blocks : int array (n,)
        Block of each residual.

    Returns
    -------
    (array (k, k), int)
        Covariance of the parameters [parameter unit^2] and G - 1.

    Raises
    ------
    numpy.linalg.LinAlgError
        If J^T J without one of the blocks is singular.
    """
    shifts = block_shifts(jacobian, residuals, blocks)
    count = shifts.shape[0]
    centred = shifts - shifts.mean(axis=0)
    return (count - 1) / count * centred.T @ centred, count - 1


def block_shifts(jacobian: np.ndarray, residuals: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """The one-step leave-one-block-out shifts theta - theta_(-g) of :func:`block_covariance`,
    one row per block (in the order of ``np.unique(blocks)``). [parameter unit]

    Raises
    ------
    numpy.linalg.LinAlgError
        If J^T J without one of the blocks is singular.
    """
    labels, index = np.unique(np.asarray(blocks), return_inverse=True)
    count, k = labels.size, jacobian.shape[1]
    scores = np.zeros((count, k))
    np.add.at(scores, index, jacobian * residuals[:, None])
    products = np.zeros((count, k, k))
    for i in range(k):
        for j in range(i, k):
            column = np.zeros(count)
            np.add.at(column, index, jacobian[:, i] * jacobian[:, j])
            products[:, i, j] = products[:, j, i] = column
    whole = jacobian.T @ jacobian
    return np.array([np.linalg.solve(whole - products[g], scores[g]) for g in range(count)]).reshape(count, k)


def fit_determined(
    residual: Callable[[np.ndarray], np.ndarray],
    names: Sequence[str],
    priors: Sequence[float],
    units: Sequence[str],
    data_variance: float,
    extra: Callable[[np.ndarray, np.ndarray, list[int]], np.ndarray] | None = None,
    **options: Any,
) -> LogFit:
    """:func:`fit_log_parameters`, then refit without the parameters found undetermined.

    ``extra(all_values, jacobian, free_indices)``, when given, is the extra covariance of the
    free log-parameters (see ``extra_covariance``).

    An undetermined parameter is held at its prior and the others are fitted again (their
    intervals must not rest on a value the data do not give), until every parameter still
    free is determined or none is left. ``residual`` always takes all the values.
    """
    prior = np.asarray(priors, float)
    free = list(range(prior.size))
    held: dict[int, Estimate] = {}
    traces: list[np.ndarray] = []
    while True:

        def partial(values: np.ndarray, free: Any = tuple(free)) -> np.ndarray:
            full = prior.copy()
            full[list(free)] = values
            return residual(full)

        more = dict(options)
        if options.get("starts") is not None:
            more["starts"] = [np.asarray(start, float)[free] for start in options["starts"]]
        if extra is not None:

            def extra_free(values: np.ndarray, jac: np.ndarray, free: Any = tuple(free)) -> np.ndarray:
                full = prior.copy()
                full[list(free)] = values
                return extra(full, jac, list(free))

            more["extra_covariance"] = extra_free
        fit = fit_log_parameters(
            partial, [names[i] for i in free], prior[free], [units[i] for i in free], data_variance, **more
        )
        traces.append(_widened_trace(fit.trace, free, prior, traces))
        undetermined = [i for i, p in zip(free, fit.parameters, strict=True) if not p.identified]
        if not undetermined or len(undetermined) == len(free):
            break
        for i, p in zip(free, fit.parameters, strict=True):
            if not p.identified:
                held[i] = p
        free = [i for i in free if i not in held]
    by_index = dict(zip(free, fit.parameters, strict=True)) | held
    fit.parameters = [by_index[i] for i in range(prior.size)]
    fit.trace = np.concatenate(traces)
    return fit


def _widened_trace(
    trace: np.ndarray, free: Sequence[int], prior: np.ndarray, earlier: Sequence[np.ndarray]
) -> np.ndarray:
    """One round's trace with a column for every parameter (held ones at their prior), its
    starts numbered after those of the ``earlier`` rounds."""
    wide = np.tile(np.r_[0.0, 0.0, 0.0, prior], (trace.shape[0], 1))
    wide[:, :3] = trace[:, :3]
    wide[:, 3 + np.asarray(free, int)] = trace[:, 3:]
    wide[:, 0] += sum(int(t[:, 0].max()) + 1 for t in earlier if t.size)
    return wide


def parameter_lines(parameters: Sequence[Estimate]) -> list[str]:
    """One terminal line per fitted parameter: value and interval, or why it is not determined."""
    lines = []
    for p in parameters:
        if p.identified:
            lines.append(f"{p.name} = {p.value:.6g} {p.unit}  (95 % CI {p.ci95[0]:.6g} .. {p.ci95[1]:.6g})")
        else:
            lines.append(f"{p.name} = {p.value:.6g} {p.unit}  (not determined: {p.reason}; prior kept)")
    return lines


def refuse_undetermined(
    parameters: Sequence[Estimate], keep_undetermined: bool, remedy: Callable[[Estimate], str], notes: list[str]
) -> None:
    """Raise for the parameters the data do not determine, or (``keep_undetermined``) note them.

    Raises
    ------
    IdentificationError
        Naming each undetermined parameter, why, and (``remedy``) what data would determine it.
    """
    undetermined = [p for p in parameters if not p.identified]
    if not undetermined:
        return
    if not keep_undetermined:
        raise IdentificationError(
            "not determined: "
            + "; ".join(f"{p.name}: {p.reason}; to determine it, {remedy(p)}" for p in undetermined)
            + " (--keep-undetermined writes the plant file with the priors kept)"
        )
    notes.append("not determined, prior kept: " + ", ".join(f"{p.name} = {p.value:.6g} {p.unit}" for p in undetermined))
