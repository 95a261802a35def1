"""Covariances of linear least squares whose residuals are not white.

A regression over a recorded trajectory has residuals correlated over tens of samples (the
filtering of the derivatives, and what the model leaves out), and s^2 (X^T X)^-1 then counts
more independent samples than there are. The Newey-West estimator (heteroskedasticity and
autocorrelation consistent, Bartlett weights) replaces s^2 X^T X by the residuals' own
long-run covariance.

References
----------
.. [1] W. K. Newey, K. D. West, "A simple, positive semi-definite, heteroskedasticity and
   autocorrelation consistent covariance matrix", Econometrica 55 (3), 1987, 703-708.
"""

from __future__ import annotations

import math

import numpy as np

from lugretool.identify.lsqfit import autocorrelation_time


def newey_west(x: np.ndarray, residuals: np.ndarray, lags: int, blocks: np.ndarray | None = None) -> np.ndarray:
    """Newey-West covariance of the least-squares coefficients of ``x``. (p, p)

    ``(X^T X)^-1 S (X^T X)^-1 n / (n - p)`` with ``S = G_0 + sum_l w_l (G_l + G_l^T)``,
    ``G_l = sum_i u_i u_{i-l}^T``, ``u_i = x_i r_i``, ``w_l = 1 - l / (lags + 1)``.

    Parameters
    ----------
    x : ndarray
        Regressors, one row per sample, shape (n, p). [their units]
    residuals : ndarray
        Least-squares residuals. (n,) [the target's unit]
    lags : int
        Largest lag (0: White's heteroskedasticity-consistent sandwich).
    blocks : ndarray, optional
        A label per row [-]: lag products are taken only between rows of the same label (rows left
        out of a regression split the sequence into blocks).
    """
    x = np.asarray(x, float)
    r = np.asarray(residuals, float)
    n, p = x.shape
    bread = np.linalg.pinv(x.T @ x)
    u = x * r[:, None]
    meat = u.T @ u
    for lag in range(1, int(lags) + 1):
        if lag >= n:
            break
        same = np.ones(n - lag, bool) if blocks is None else blocks[lag:] == blocks[:-lag]
        g = u[lag:][same].T @ u[:-lag][same]
        meat += (1.0 - lag / (lags + 1.0)) * (g + g.T)
    return bread @ meat @ bread * (n / (n - p) if n > p else math.nan)


def bandwidth(residuals: np.ndarray) -> int:
    """Newey-West lag: twice the residuals' integrated autocorrelation time, at least 1. [samples]"""
    return max(1, int(math.ceil(2.0 * autocorrelation_time(residuals))))
