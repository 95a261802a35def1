"""How well a prediction matches a measurement: the scores identification users expect.

One definition of each score, used by identification (the IDIM relative error) and by
validation (per-channel tables). Each takes the measured ``y`` and the predicted ``y_hat`` as
arrays of one channel, in the same unit, and ignores no sample: select the samples (for example
after an initialization window) before calling.

References
----------
.. [1] MATLAB System Identification Toolbox, ``compare``: fit = 100 (1 - ||y - yhat|| /
   ||y - mean(y)||) (normalized root mean squared error goodness of fit).
.. [2] J. Schoukens, L. Ljung, "Nonlinear system identification: a user-oriented road map",
   IEEE Control Systems Magazine 39(6), 2019 (the nonlinear benchmarks' RMSE and NRMSE).
.. [3] A. Janot, M. Gautier, M. Brunot, "Data set and reference models of EMPS", Workshop on
   Nonlinear System Identification Benchmarks, 2019: relative error 100 ||y - X b|| / ||y||.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from lugretool.errors import LugretoolError


def _pair(y, y_hat) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(y, dtype=float).ravel()
    y_hat = np.asarray(y_hat, dtype=float).ravel()
    if y.shape != y_hat.shape:
        raise LugretoolError(f"cannot score {y_hat.size} predicted samples against {y.size} measured ones")
    if y.size == 0:
        raise LugretoolError("cannot score an empty channel")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(y_hat))):
        raise LugretoolError("cannot score a channel with NaN or infinite samples")
    return y, y_hat


def _scale(*arrays: np.ndarray) -> float:
    """The largest magnitude among ``arrays`` (1 when all are zero)."""
    largest = max(float(np.max(np.abs(a))) for a in arrays)
    return largest if largest > 0 else 1.0


def _norms(y: np.ndarray, y_hat: np.ndarray) -> tuple[float, float, float]:
    """||y - y_hat||, ||y - mean(y)|| and ||y|| without overflow or underflow: each computed on
    the samples divided by their largest magnitude, then scaled back in Python floats (which
    give inf, not a warning, for a norm beyond the float range). A prediction of 1e300 is
    scored as the huge error it is, not as NaN."""
    scale = _scale(y, y_hat)
    residual = scale * float(np.sqrt(np.sum(np.square(y / scale - y_hat / scale))))
    own = _scale(y)
    unit = y / own
    centred = own * float(np.sqrt(np.sum(np.square(unit - np.mean(unit)))))
    size = own * float(np.sqrt(np.sum(np.square(unit))))
    return residual, centred, size


def rmse(y, y_hat) -> float:
    """Root mean squared error sqrt(mean((y - y_hat)^2)). [unit of y]"""
    y, y_hat = _pair(y, y_hat)
    return _norms(y, y_hat)[0] / math.sqrt(y.size)


def nrmse(y, y_hat) -> float:
    """RMSE divided by the standard deviation of ``y`` (NaN for a constant ``y``). [1]"""
    y, y_hat = _pair(y, y_hat)
    residual, centred, _ = _norms(y, y_hat)
    return residual / centred if centred > 0 else math.nan  # (the sqrt(n) of both cancel)


def fit_percent(y, y_hat) -> float:
    """MATLAB ``compare`` fit: 100 (1 - ||y - y_hat|| / ||y - mean(y)||). [%]

    100 is a perfect prediction, 0 is no better than the mean of ``y``; it is unbounded below.
    NaN for a constant ``y`` (the fit is undefined: :func:`lugretool.validate` gates fail on it).
    """
    y, y_hat = _pair(y, y_hat)
    residual, centred, _ = _norms(y, y_hat)
    return 100.0 * (1.0 - residual / centred) if centred > 0 else math.nan


def relative_error(y, y_hat) -> float:
    """Robotics relative error 100 ||y - y_hat|| / ||y|| (EMPS, IDIM-LS). [%]

    NaN for an all-zero ``y``.
    """
    y, y_hat = _pair(y, y_hat)
    residual, _, size = _norms(y, y_hat)
    return 100.0 * residual / size if size > 0 else math.nan


@dataclass(frozen=True)
class Scores:
    """The four scores of one channel."""

    rmse: float
    nrmse: float
    fit_percent: float
    relative_error: float
    samples: int

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def score(y, y_hat) -> Scores:
    """All four scores of one channel (see the module's references)."""
    y, y_hat = _pair(y, y_hat)
    residual, centred, size = _norms(y, y_hat)
    return Scores(
        residual / math.sqrt(y.size),
        residual / centred if centred > 0 else math.nan,
        100.0 * (1.0 - residual / centred) if centred > 0 else math.nan,
        100.0 * residual / size if size > 0 else math.nan,
        int(y.size),
    )
