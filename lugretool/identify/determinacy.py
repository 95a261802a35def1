"""When a fitted parameter counts as determined by the data: one rule for every fit.

A parameter is *not determined* when its 95 % confidence interval is NaN, contains 0 or is
wider than the value itself, when the fit's condition number exceeds
:data:`MAX_CONDITION_NUMBER`, or when its R^2 is below :data:`MIN_R_SQUARED`. Such a parameter
is reported with the reason and keeps its prior value; it is never written as identified.
"""

from __future__ import annotations

import math

#: largest condition number of the Jacobian (columns scaled by the parameter values, i.e. the
#: Jacobian in log-parameters) a fit may have. The normal equations square it: beyond 1e6
#: fewer than 4 of the 16 significant digits of the covariance survive, and the interval of
#: at least one combination of the parameters is a million times wider than the best one's.
MAX_CONDITION_NUMBER = 1e6

#: smallest R^2 (fraction of the variance of the fitted data the model explains) of a fit
#: whose parameters may be called determined; below it the residuals are mostly what the
#: model does not describe, and a Jacobian interval says nothing about the truth.
MIN_R_SQUARED = 0.9


def undetermined_reason(
    value: float,
    ci95: tuple[float, float],
    *,
    condition_number: float = math.nan,
    r_squared: float = math.nan,
) -> str | None:
    """Why a fitted parameter is not determined by the data, or None if it is.

    Parameters
    ----------
    value : float
        The fitted value. [unit of the parameter]
    ci95 : (float, float)
        Its 95 % confidence interval. [unit of the parameter]
    condition_number : float, optional
        Condition number of the fit's scaled Jacobian (NaN: not checked). [-]
    r_squared : float, optional
        Coefficient of determination of the fit (NaN: not checked). [-]

    Returns
    -------
    str or None
        A short reason ("its 95 % CI ... contains 0", ...), or None when determined.
    """
    low, high = (float(c) for c in ci95)
    if not (math.isfinite(value) and math.isfinite(low) and math.isfinite(high)):
        return "its confidence interval is NaN (the fitted data do not depend on it)"
    if low <= 0.0 <= high:
        return f"its 95 % CI {low:.4g} .. {high:.4g} contains 0"
    if high - low > abs(value):
        return f"its 95 % CI {low:.4g} .. {high:.4g} is wider than the value {value:.4g}"
    if not math.isnan(condition_number) and not condition_number <= MAX_CONDITION_NUMBER:
        return f"the fit's condition number {condition_number:.3g} exceeds {MAX_CONDITION_NUMBER:.0e}"
    if not math.isnan(r_squared) and r_squared < MIN_R_SQUARED:
        return f"the fit's R^2 {r_squared:.4g} is below {MIN_R_SQUARED:g}"
    return None
