"""Inverse dynamics on a closed-loop pneumatic log: the rows away from velocity reversals.

On the tool's own tracking log (datasets/tracking: the sobczyk2016 bench, gain set 5, M 3.66 kg,
Fc 64.3 N, sigma2 89.9 N s/m) least squares over every row gives M 3.32 (3.13..3.51), Fc 49.5
and sigma2 113.1, with the truth outside every interval. The same happens without noise, and on
the noise-free signals: it is not a closed-loop noise bias but the LuGre friction itself, which
is not Fc sign(v) + Fv v for about 2-5 Fs/sigma0 of travel after each reversal (the bristles
cross over and relax) nor near the Stribeck hump. Left out, with Newey-West intervals for the
correlated residuals, the fit covers the truth.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from lugretool.identify.covariance import newey_west
from lugretool.identify.friction import identify_friction
from lugretool.identify.idim import fit_inverse_dynamics, reversal_travel
from lugretool.identify.options import IdimOptions
from lugretool.params import preset
from lugretool.params.presets import with_gain_set
from lugretool.sim.run import simulate
from lugretool.sim.scenarios import tracking

TRACKING = Path(__file__).resolve().parents[2] / "datasets" / "tracking" / "log.mcap"
TRUTH = {"mass": 3.66, "coulomb_friction": 64.3, "sigma2": 89.9}


def _covers(estimates, rel):
    values = {e.name: e for e in estimates}
    for name, true in TRUTH.items():
        e = values[name]
        assert e.ci95[0] <= true <= e.ci95[1], (name, e.value, e.ci95)
        assert e.value == pytest.approx(true, rel=rel), name


def test_tracking_log_covers_the_truth():
    result = identify_friction([TRACKING], method="idim", options=IdimOptions(offset=True))
    # observed: 3.6577 (3.633..3.683), 64.339 (64.24..64.44), 89.82 (89.66..89.98)
    _covers(result.fit.estimates, rel=0.01)
    assert any("rows used: 8 Fs/sigma0" in w for w in result.warnings)
    # every row, as published: the structural bias, truth outside the intervals
    every = identify_friction([TRACKING], method="idim", options=IdimOptions(offset=True, min_travel=0.0))
    mass = next(e for e in every.fit.estimates if e.name == "mass")
    assert mass.ci95[1] < 3.6  # 3.32 (3.13..3.51)


def test_reversal_travel_by_hand():
    position = np.array([0.0, 1.0, 3.0, 2.0, 0.0, 1.0])
    velocity = np.array([1.0, 1.0, 1.0, -1.0, -1.0, 1.0])
    # steps 0, 1, 2 | 1, 2 | 1: the sum restarts at each change of sign, with the step into it
    np.testing.assert_array_equal(reversal_travel(position, velocity), [0.0, 1.0, 3.0, 1.0, 3.0, 1.0])


def test_newey_west_by_hand():
    rng = np.random.default_rng(7)
    x = np.column_stack([np.ones(6), np.arange(6.0)])
    r = np.array([0.5, -1.0, 0.25, 0.75, -0.5, 0.0])
    # lag 0: White's sandwich (X^T X)^-1 X^T diag(r^2) X (X^T X)^-1 n / (n - p)
    bread = np.linalg.inv(x.T @ x)
    white = bread @ (x.T * r**2) @ x @ bread * 6 / 4
    np.testing.assert_allclose(newey_west(x, r, 0), white, rtol=1e-12)
    # lag 1 by hand: S = sum u_i u_i^T + 0.5 sum (u_i u_{i-1}^T + u_{i-1} u_i^T)
    u = x * r[:, None]
    g = sum(np.outer(u[i], u[i - 1]) for i in range(1, 6))
    s = u.T @ u + 0.5 * (g + g.T)
    np.testing.assert_allclose(newey_west(x, r, 1), bread @ s @ bread * 6 / 4, rtol=1e-12)
    # blocks: no products across a block boundary (rows 0-2 and 3-5)
    blocks = np.array([0, 0, 0, 1, 1, 1])
    g = sum(np.outer(u[i], u[i - 1]) for i in (1, 2, 4, 5))
    s = u.T @ u + 0.5 * (g + g.T)
    np.testing.assert_allclose(newey_west(x, r, 1, blocks), bread @ s @ bread * 6 / 4, rtol=1e-12)
    # AR(1) residuals with rho 0.5 about a mean: the variance of the mean widens by the
    # Bartlett-weighted long-run factor 1 + 2 sum_l (1 - l/(L+1)) rho^l (2.92 for L = 40,
    # against (1 + rho)/(1 - rho) = 3 without weights)
    # (the estimate's own spread over seeds is about 1 % at this length)
    n, rho, lags = 400_000, 0.5, 40
    ar = signal.lfilter([1.0], [1.0, -rho], rng.standard_normal(n))  # ar_i = rho ar_(i-1) + e_i
    ones = np.ones((n, 1))
    ratio = newey_west(ones, ar - ar.mean(), lags)[0, 0] / newey_west(ones, ar - ar.mean(), 0)[0, 0]
    factor = 1 + 2 * sum((1 - k / (lags + 1)) * rho**k for k in range(1, lags + 1))
    assert ratio == pytest.approx(factor, rel=0.03)


@pytest.mark.slow
def test_idim_interval_coverage():
    """95 % intervals of M, Fc and sigma2 over 20 noise seeds of a 16 s closed-loop tracking run
    (the dataset's set-up) contain the truth in at least 18 (a true 95 % interval passes with
    probability 0.92). Seeds 200-219."""
    base = preset("sobczyk2016")
    controller = dataclasses.replace(base.controller, compensation_start=4.0, adaptation_start=8.0)
    setup = with_gain_set(dataclasses.replace(base, controller=controller), 5)
    area = setup.plant.cylinder.area
    hits = dict.fromkeys(TRUTH, 0)
    for seed in range(200, 220):
        run = simulate(setup, tracking(duration=16.0), seed=seed, noise=True)
        d = run.data
        fit = fit_inverse_dynamics(
            run.time,
            d["position"],
            area * (np.asarray(d["pressure_1"]) - np.asarray(d["pressure_2"])),
            prior=setup.plant.friction,
            offset=True,
            min_travel=8.0,
        )
        for e in fit.estimates:
            if e.name in hits:
                hits[e.name] += bool(e.ci95[0] <= TRUTH[e.name] <= e.ci95[1])
    assert all(h >= 18 for h in hits.values()), hits
