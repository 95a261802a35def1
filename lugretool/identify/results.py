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

from lugretool.identify.determinacy import R2_LIMIT_REGRESSION, undetermined_reason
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
    "sigma0": "N/m",
    "sigma1": "N s/m",
}


@dataclass(frozen=True)
class Estimate:
    """One identified (or kept) parameter with its 95 % confidence interval: what every fit
    returns (the friction map and IDIM regressions, ``identify dynamic`` and ``greybox``).

    ``identified`` is False when the data could not determine it: the value is then the prior
    (or, for a refused friction fit, the fitted value that is not written), ``reason`` says why
    and ``hint`` what data would determine it. The simulation-error fits
    (:mod:`lugretool.identify.lsqfit`) also give the ``prior`` they started from and what the
    optimizer ``fitted`` (reported even when not determined); the regressions leave them NaN.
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
    prior: float = math.nan
    fitted: float = math.nan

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
            **({"prior": self.prior, "fitted": self.fitted} if not math.isnan(self.prior) else {}),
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


def t95(dof: float) -> float:
    """Two-sided 95 % quantile of Student's t with ``dof`` degrees of freedom.

    For a whole number of degrees of freedom (every fit's n - p) lugretool's own
    :func:`_t975_whole`, without importing ``scipy.special`` (0.05-0.1 s of a small job); else
    ``scipy.special.stdtrit``, what ``scipy.stats.t.ppf`` evaluates, without ``scipy.stats``.
    """
    if dof <= 0:
        return math.nan
    if float(dof).is_integer() and dof < 2**31:
        return _t975_whole(int(dof))
    from scipy.special import stdtrit

    return float(stdtrit(dof, 0.975))


#: the standard normal's 97.5 % quantile
_Z975 = 1.959963984540054


def _t975_whole(dof: int) -> float:
    """Student's t 97.5 % quantile for a whole ``dof`` >= 1, within 1e-13 of scipy's.

    Below 1000 degrees of freedom: Newton's iteration on the probability of |T| <= t, which is a
    finite sum for whole ``dof`` (Abramowitz & Stegun 26.7.3 and 26.7.4), from Fisher's first
    correction to the normal quantile. From 1000 on: the Cornish-Fisher expansion of the quantile
    in 1/dof to the fourth order (Abramowitz & Stegun 26.7.5), whose next term is below 1e-15.
    """
    z, n = _Z975, float(dof)
    if dof >= 1000:
        return (
            z
            + (z**3 + z) / (4 * n)
            + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * n**2)
            + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * n**3)
            + (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / (92160 * n**4)
        )
    t = {1: 12.7, 2: 4.3}.get(dof, z + (z**3 + z) / (4 * n))
    log_density = math.lgamma((n + 1) / 2) - math.lgamma(n / 2) - 0.5 * math.log(n * math.pi)
    for _ in range(60):
        density = math.exp(log_density - (n + 1) / 2 * math.log1p(t * t / n))
        step = (_central_probability(t, dof) - 0.95) / (2.0 * density)
        t -= step
        if abs(step) <= 1e-15 * t:
            break
    return t


def _central_probability(t: float, dof: int) -> float:
    """P(|T| <= t) of Student's t with a whole ``dof`` (Abramowitz & Stegun 26.7.3, 26.7.4)."""
    theta = math.atan(t / math.sqrt(dof))
    cos2, sin = math.cos(theta) ** 2, math.sin(theta)
    term = total = 1.0
    if dof % 2 == 0:
        for k in range(1, dof // 2):
            term *= cos2 * (2 * k - 1) / (2 * k)
            total += term
        return sin * total
    if dof == 1:
        return 2.0 * theta / math.pi
    for k in range(1, (dof - 1) // 2):
        term *= cos2 * (2 * k) / (2 * k + 1)
        total += term
    return 2.0 / math.pi * (theta + sin * math.cos(theta) * total)


def scaled_condition(jacobian: np.ndarray, scale: np.ndarray) -> float:
    """Condition number of ``jacobian`` with its columns multiplied by ``|scale|`` (relative
    sensitivity; a zero scale counts as 1)."""
    if jacobian.size == 0:
        return math.nan
    j = jacobian * np.where(np.abs(scale) > 0, np.abs(scale), 1.0)
    s = np.linalg.svd(j, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


# ------------------------------------------------------------------------------ refusing to guess


def judged(fit: FitResult, names: tuple[str, ...], hints: dict[str, str]) -> tuple[Estimate, ...]:
    """The estimates of ``fit`` with every one of ``names`` that the data do not determine
    marked ``identified=False``, with its reason and the ``hints`` entry for it.

    The rule is :func:`lugretool.identify.determinacy.undetermined_reason` with the limits of a
    regression (:data:`~lugretool.identify.determinacy.R2_LIMIT_REGRESSION`).
    """
    out = []
    for e in fit.estimates:
        if e.name in names and e.identified:
            reason = undetermined_reason(
                e.value,
                e.ci95,
                unit=e.unit,
                condition_number=fit.condition_number,
                r_squared=fit.r_squared,
                r2_limit=R2_LIMIT_REGRESSION,
            )
        else:
            reason = e.reason if e.name in names else None
        if reason:
            e = dataclasses.replace(e, identified=False, reason=reason, hint=e.hint or hints.get(e.name, ""))
        out.append(e)
    return tuple(out)
