"""Covariance of the static map's least-squares fit to plateau means (docs/model.md, "plateau map").

One pooled residual variance, ``s^2 (J^T J)^-1``, or, given the plateaus' durations, the
heteroscedastic sandwich for plateau means whose variance falls as ``1 / T^2``.
"""

from __future__ import annotations

import math

import numpy as np

#: the variance of a plateau's mean friction falls as its duration T to this power: the mean of
#: ``M a`` over a plateau is ``M (v_end - v_start) / T``, and the velocity's error at the two ends
#: outweighs the noise that averages out as 1/T (batch means of the plateau samples grow with
#: the number of batches; docs/model.md, "plateau map") [-]
PLATEAU_VARIANCE = 2.0


def map_covariance(
    jac: np.ndarray, res: np.ndarray, n: int, p: int, duration: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """Covariance of a least-squares fit and its (effective) degrees of freedom.

    Without ``duration``: ``s^2 (J^T J)^-1`` on ``n - p``. With the plateaus' durations [s]:
    the sandwich ``(J^T J)^-1 J^T V J (J^T J)^-1`` of the unweighted fit for plateau-mean
    variances ``V = s^2 diag(D)``, ``D ~ 1 / T^2`` (:data:`PLATEAU_VARIANCE`). The scale is
    ``s^2 = r^T D^-1 r / tr(Q)``, ``Q = D^-1/2 (I - H) D (I - H) D^-1/2`` (unbiased for the
    residuals ``r`` of the unweighted fit, hat matrix ``H``); its Satterthwaite degrees of
    freedom ``tr(Q)^2 / tr(Q^2)`` are the t quantile's.

    Parameters
    ----------
    jac : array, (n, p)
        Jacobian of the residuals in the fit vector at the optimum. [N per parameter unit]
    res : array, (n,)
        Residuals at the optimum. [N]
    n, p : int
        Plateaus and free parameters. [-]
    duration : array, (n,), optional
        Duration of each plateau. [s]

    Returns
    -------
    (array, float)
        The covariance (NaN without residual degrees of freedom) and the degrees of freedom. [-]
    """
    dof = n - p
    if dof <= 0:
        return np.full((p, p), math.nan), float(dof)
    try:
        inverse = np.linalg.pinv(jac.T @ jac)
    except np.linalg.LinAlgError:  # pragma: no cover - pinv of a finite matrix converges
        return np.full((p, p), math.nan), float(dof)
    if duration is None:
        return inverse * float(np.sum(res**2) / dof), float(dof)
    d = np.asarray(duration, float) ** -PLATEAU_VARIANCE
    d = d / d.mean()
    residual_maker = np.eye(n) - jac @ inverse @ jac.T
    # covariance of the standardized residuals r / sqrt(D), over s^2
    root = np.sqrt(d)
    q = (residual_maker / root[:, None]) @ (d[:, None] * residual_maker) / root[None, :]
    scale = float(np.sum(res**2 / d) / np.trace(q))
    sandwich = inverse @ (jac.T @ (d[:, None] * jac)) @ inverse
    return sandwich * scale, float(np.trace(q) ** 2 / np.trace(q @ q))
