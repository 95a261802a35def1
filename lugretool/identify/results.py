"""What a friction fit returns: estimates with their intervals, and one fit-result type.

Every fit (:func:`lugretool.identify.mapfit.fit_static_friction`,
:func:`lugretool.identify.idim.fit_inverse_dynamics`) returns a :class:`FitResult`: ``.friction``
is the :class:`lugretool.params.Friction` record the model takes, ``.estimates`` every
parameter with its 95 % interval, ``.warnings`` what the data could not tell, ``to_dict()`` a
JSON-ready summary.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from lugretool.params import Friction

#: units of the parameters an identification estimates
UNITS = {
    "coulomb_friction": "N",
    "static_friction": "N",
    "stribeck_velocity": "m/s",
    "sigma2": "N s/m",
    "offset": "N",
    "mass": "kg",
    "viscous": "N s/m",
}


@dataclass(frozen=True)
class Estimate:
    """One identified (or kept) parameter with its 95 % confidence interval.

    ``identified`` is False when the data could not determine it: the value is then the prior
    (or, for a refused fit, the fitted value that is not written), ``reason`` says why and
    ``hint`` what data would determine it.
    """

    name: str
    value: float
    unit: str
    std_error: float = math.nan
    ci95: tuple[float, float] = (math.nan, math.nan)
    identified: bool = True
    branch: str = ""
    reason: str = ""
    hint: str = ""

    @property
    def label(self) -> str:
        return f"{self.name}{'[' + self.branch + ']' if self.branch else ''}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "branch": self.branch,
            "value": self.value,
            "unit": self.unit,
            "std_error": self.std_error,
            "ci95": list(self.ci95),
            "identified": self.identified,
            "reason": self.reason,
            "hint": self.hint,
        }


@dataclass(frozen=True, kw_only=True)
class FitResult:
    """Common part of every friction fit.

    ``r_squared`` of the fitted quantity, ``rms_residual`` [N], ``condition_number`` of the
    (scaled) regressor matrix or Jacobian, ``offset`` the constant force offset identified
    (0 when none) [N].
    """

    friction: Friction
    estimates: tuple[Estimate, ...]
    r_squared: float
    rms_residual: float
    condition_number: float
    offset: float = 0.0
    warnings: tuple[str, ...] = ()

    def estimate(self, name: str, branch: str = "") -> Estimate:
        """The estimate ``name`` (of ``branch`` when given)."""
        for e in self.estimates:
            if e.name == name and (not branch or e.branch == branch):
                return e
        raise KeyError(name)

    def _extra(self) -> dict[str, Any]:
        return {}

    def to_dict(self) -> dict[str, Any]:
        return {
            "friction": dataclasses.asdict(self.friction),
            "estimates": [e.to_dict() for e in self.estimates],
            "r_squared": self.r_squared,
            "rms_residual": self.rms_residual,
            "condition_number": self.condition_number,
            "offset": self.offset,
            "warnings": list(self.warnings),
            **self._extra(),
        }


def t95(dof: int) -> float:
    """Two-sided 95 % quantile of Student's t with ``dof`` degrees of freedom."""
    return float(stats.t.ppf(0.975, dof)) if dof > 0 else math.nan


def scaled_condition(jacobian: np.ndarray, scale: np.ndarray) -> float:
    """Condition number of ``jacobian`` with its columns multiplied by ``|scale|`` (relative
    sensitivity; a zero scale counts as 1)."""
    if jacobian.size == 0:
        return math.nan
    j = jacobian * np.where(np.abs(scale) > 0, np.abs(scale), 1.0)
    s = np.linalg.svd(j, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


# ------------------------------------------------------------------------------ refusing to guess

#: a fit whose (scaled) condition number is above this does not determine its parameters
CONDITION_LIMIT = 1e6
#: a fit that explains less than this fraction of the variance does not determine them either
R2_LIMIT = 0.8


def interval_problem(e: Estimate) -> str:
    """Why the 95 % interval of ``e`` says the data do not determine it ("" when they do):
    the interval is NaN, contains 0, or is wider than the value."""
    lo, hi = e.ci95
    if not (math.isfinite(e.value) and math.isfinite(lo) and math.isfinite(hi)):
        return "its 95 % interval is not finite (NaN)"
    if lo <= 0.0 <= hi:
        return f"its 95 % interval {lo:.4g}..{hi:.4g} {e.unit} contains 0"
    if hi - lo > abs(e.value):
        return f"its 95 % interval {lo:.4g}..{hi:.4g} {e.unit} is wider than the value {e.value:.4g}"
    return ""


def fit_problem(fit: FitResult) -> str:
    """Why the fit as a whole determines nothing ("" when it is sound): a condition number
    above :data:`CONDITION_LIMIT` or an R^2 below :data:`R2_LIMIT`."""
    if not math.isfinite(fit.condition_number) or fit.condition_number > CONDITION_LIMIT:
        return f"the condition number {fit.condition_number:.3g} is above the limit {CONDITION_LIMIT:g}"
    if not math.isfinite(fit.r_squared) or fit.r_squared < R2_LIMIT:
        return f"R^2 = {fit.r_squared:.4g} is below the limit {R2_LIMIT:g}"
    return ""


def judged(fit: FitResult, names: tuple[str, ...], hints: dict[str, str]) -> tuple[Estimate, ...]:
    """The estimates of ``fit`` with every one of ``names`` that the data do not determine
    marked ``identified=False``, with its reason and the ``hints`` entry for it."""
    whole = fit_problem(fit)
    out = []
    for e in fit.estimates:
        if e.name in names:
            reason = e.reason if not e.identified else (whole or interval_problem(e))
            if reason:
                e = dataclasses.replace(e, identified=False, reason=reason, hint=e.hint or hints.get(e.name, ""))
        out.append(e)
    return tuple(out)
