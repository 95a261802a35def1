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


def rmse(y, y_hat) -> float:
    """Root mean squared error sqrt(mean((y - y_hat)^2)). [unit of y]"""
    y, y_hat = _pair(y, y_hat)
    return float(np.sqrt(np.mean((y - y_hat) ** 2)))


def nrmse(y, y_hat) -> float:
    """RMSE divided by the standard deviation of ``y`` (NaN for a constant ``y``). [1]"""
    y, y_hat = _pair(y, y_hat)
    spread = float(np.std(y))
    return rmse(y, y_hat) / spread if spread > 0 else math.nan


def fit_percent(y, y_hat) -> float:
    """MATLAB ``compare`` fit: 100 (1 - ||y - y_hat|| / ||y - mean(y)||). [%]

    100 is a perfect prediction, 0 is no better than the mean of ``y``; it is unbounded below.
    NaN for a constant ``y``.
    """
    y, y_hat = _pair(y, y_hat)
    spread = float(np.linalg.norm(y - np.mean(y)))
    return 100.0 * (1.0 - float(np.linalg.norm(y - y_hat)) / spread) if spread > 0 else math.nan


def relative_error(y, y_hat) -> float:
    """Robotics relative error 100 ||y - y_hat|| / ||y|| (EMPS, IDIM-LS). [%]

    NaN for an all-zero ``y``.
    """
    y, y_hat = _pair(y, y_hat)
    size = float(np.linalg.norm(y))
    return 100.0 * float(np.linalg.norm(y - y_hat)) / size if size > 0 else math.nan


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
    return Scores(rmse(y, y_hat), nrmse(y, y_hat), fit_percent(y, y_hat), relative_error(y, y_hat), int(y.size))
