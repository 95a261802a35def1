"""When a fitted parameter counts as determined by the data: one rule for every fit.

A parameter is *not determined* when the fit as a whole determines nothing, i.e. its condition
number exceeds :data:`CONDITION_LIMIT` or its R^2 is below the R^2 limit of its kind of fit
(:data:`R2_LIMIT_REGRESSION`, :data:`R2_LIMIT_SIMULATION`), or when its own 95 % confidence
interval is NaN, contains 0 or is wider than the value itself. Such a parameter is reported
with the reason and keeps its prior value; it is never written as identified.
:func:`undetermined_reason` is the rule; the plateau and inverse-dynamics friction fits
(:func:`lugretool.identify.results.judged`), the valve flow fit and the simulation-error fits
of ``identify dynamic`` and ``identify greybox`` (:mod:`lugretool.identify.lsqfit`) all call it.
"""

from __future__ import annotations

import math

#: largest condition number of the Jacobian or regressor matrix (columns scaled by the
#: parameter values, i.e. the Jacobian in log-parameters) a fit may have. The normal equations
#: square it: beyond 1e6 fewer than 4 of the 16 significant digits of the covariance survive,
#: and the interval of at least one combination of the parameters is a million times wider
#: than the best one's.
CONDITION_LIMIT = 1e6

#: smallest R^2 of a *regression* on measured quantities whose parameters may be called
#: determined: the static friction map fitted to steady plateaus, the inverse-dynamics (IDIM)
#: least squares, the valve flow cubics fitted to flow samples. Their targets (force, flow) are
#: derived from differentiated, filtered signals whose own noise takes a sizeable share of the
#: variance, so a sound fit of a real bench can explain as little as 80 % of it.
R2_LIMIT_REGRESSION = 0.8

#: smallest R^2 of a *simulation-error* fit (``identify dynamic``, ``identify greybox``): the
#: fitted data are measured positions and pressures, little noisier than their sensors, and a
#: model that explains less than 90 % of their variance leaves residuals that are mostly what
#: it does not describe; a Jacobian interval then says nothing about the truth.
R2_LIMIT_SIMULATION = 0.9


def fit_reason(condition_number: float | None, r_squared: float | None, r2_limit: float) -> str | None:
    """Why a fit as a whole determines none of its parameters, or None if it is sound.

    Parameters
    ----------
    condition_number : float or None
        Condition number of the fit's scaled Jacobian or regressor matrix; None: not checked,
        NaN: could not be computed (the fit determines nothing). [-]
    r_squared : float or None
        Coefficient of determination of the fit; None: not checked, NaN: undefined. [-]
    r2_limit : float
        Smallest R^2 of the kind of fit (:data:`R2_LIMIT_REGRESSION` or
        :data:`R2_LIMIT_SIMULATION`). [-]
    """
    if condition_number is not None and not condition_number <= CONDITION_LIMIT:
        return f"the condition number {condition_number:.3g} is above the limit {CONDITION_LIMIT:g}"
    if r_squared is not None and not r_squared >= r2_limit:
        return f"R^2 = {r_squared:.4g} is below the limit {r2_limit:g}"
    return None


def interval_reason(value: float, ci95: tuple[float, float], unit: str = "") -> str | None:
    """Why the 95 % interval of one parameter says the data do not determine it, or None:
    the interval is NaN, contains 0, or is wider than the value. [``value``, ``ci95`` in ``unit``]"""
    low, high = (float(c) for c in ci95)
    u = f" {unit}" if unit else ""
    if not (math.isfinite(value) and math.isfinite(low) and math.isfinite(high)):
        return "its 95 % interval is not finite (NaN: the fitted data do not depend on it)"
    if low <= 0.0 <= high:
        return f"its 95 % interval {low:.4g}..{high:.4g}{u} contains 0"
    if high - low > abs(value):
        return f"its 95 % interval {low:.4g}..{high:.4g}{u} is wider than the value {value:.4g}"
    return None


def undetermined_reason(
    value: float,
    ci95: tuple[float, float],
    *,
    unit: str = "",
    condition_number: float | None = None,
    r_squared: float | None = None,
    r2_limit: float = R2_LIMIT_SIMULATION,
) -> str | None:
    """Why a fitted parameter is not determined by the data, or None if it is.

    The fit as a whole is judged first (:func:`fit_reason`), then the parameter's own interval
    (:func:`interval_reason`).

    Parameters
    ----------
    value : float
        The fitted value. [unit of the parameter]
    ci95 : (float, float)
        Its 95 % confidence interval. [unit of the parameter]
    unit : str, optional
        The parameter's unit, for the message.
    condition_number : float or None, optional
        Condition number of the fit's scaled Jacobian (None: not checked; NaN fails). [-]
    r_squared : float or None, optional
        Coefficient of determination of the fit (None: not checked; NaN fails). [-]
    r2_limit : float, optional
        R^2 limit of the kind of fit: :data:`R2_LIMIT_SIMULATION` (default) or
        :data:`R2_LIMIT_REGRESSION`. [-]

    Returns
    -------
    str or None
        A short reason ("its 95 % interval ... contains 0", ...), or None when determined.
    """
    return fit_reason(condition_number, r_squared, r2_limit) or interval_reason(value, ci95, unit)
