"""Scores of a prediction, checked against values derived by hand."""

import math

import numpy as np
import pytest

from lugretool.errors import LugretoolError
from lugretool.scores import fit_percent, nrmse, relative_error, rmse, score


def test_scores_by_hand():
    # y = (1, 2, 3, 4), y_hat = (1, 2, 3, 6): residual (0, 0, 0, -2), ||r|| = 2
    # mean(y) = 2.5, ||y - mean|| = sqrt(2.25 + 0.25 + 0.25 + 2.25) = sqrt(5)
    # ||y|| = sqrt(30); rmse = sqrt(4 / 4) = 1; std(y) = sqrt(5 / 4)
    y, y_hat = [1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0, 6.0]
    assert rmse(y, y_hat) == pytest.approx(1.0, rel=1e-15)
    assert nrmse(y, y_hat) == pytest.approx(1.0 / math.sqrt(1.25), rel=1e-15)
    assert fit_percent(y, y_hat) == pytest.approx(100.0 * (1.0 - 2.0 / math.sqrt(5.0)), rel=1e-15)
    assert relative_error(y, y_hat) == pytest.approx(100.0 * 2.0 / math.sqrt(30.0), rel=1e-15)
    assert score(y, y_hat).samples == 4


def test_perfect_and_mean_predictions():
    y = np.sin(np.linspace(0.0, 6.0, 50))
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full_like(y, y.mean())) == pytest.approx(0.0, abs=1e-12)


def test_undefined_scores_are_nan_not_errors():
    assert math.isnan(fit_percent([2.0, 2.0], [2.0, 3.0]))
    assert math.isnan(relative_error([0.0, 0.0], [1.0, 0.0]))


@pytest.mark.parametrize("y_hat", [[1.0], [1.0, math.nan]])
def test_bad_pairs_are_errors(y_hat):
    with pytest.raises(LugretoolError):
        rmse([1.0, 2.0], y_hat)
