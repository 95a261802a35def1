"""Student's t 97.5 % quantile of the 95 % intervals (:func:`lugretool.identify.results.t95`):
lugretool's own for whole degrees of freedom, against ``scipy.special.stdtrit`` (the reference,
what ``scipy.stats.t.ppf`` evaluates) over every dof from 1 to 1200 and far beyond, and against
printed tables; other dof go to scipy itself."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import stdtrit

from lugretool.identify.results import t95


def test_whole_degrees_of_freedom_agree_with_scipy():
    dofs = np.concatenate([np.arange(1, 1201), [1500, 2000, 3000, 5000, 10**4, 123_457, 10**6, 10**9, 2**31 - 1]])
    ours = np.array([t95(int(d)) for d in dofs])
    np.testing.assert_allclose(ours, stdtrit(dofs.astype(float), 0.975), rtol=1e-13, atol=0)
    # a whole dof given as a float (n - p computed in floats) is the same number
    assert t95(30.0) == t95(30)


@pytest.mark.parametrize(
    ("dof", "table"),
    # two-sided 95 % critical values of Student's t, as printed in the NIST/SEMATECH e-Handbook
    # of Statistical Methods, table 1.3.6.7.2 (upper 2.5 % points)
    [(1, 12.706), (2, 4.303), (5, 2.571), (10, 2.228), (30, 2.042), (100, 1.984)],
)
def test_printed_table(dof, table):
    assert round(t95(dof), 3) == table


def test_other_degrees_of_freedom_are_scipy_s():
    for dof in (0.5, 2.5, 17.25, math.inf, 2.0**31):
        assert t95(dof) == float(stdtrit(dof, 0.975))
    assert math.isnan(t95(0)) and math.isnan(t95(-3))
