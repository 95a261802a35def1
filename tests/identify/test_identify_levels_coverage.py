"""Settled Coulomb levels and their batch-means intervals, on simulated back-and-forth strokes.

The bench (sobczyk2016, LuGre friction, sensor noise) slides back and forth at 0.1 m/s (three
strokes each way, 0.3 m); the friction there is the static map at 0.1 m/s, 73.29 N (docs/model.md
section 3). The upstream level (every sample above the mean) averages in the reversal transients
and comes out about 1.1 N low; the settled level (each stroke without 20 % at either end) is
unbiased to a few mN, and its 95 % interval covers the map in at least 18 of 20 seeds (400-419;
a true 95 % interval passes with probability 0.92). Measured: coverage 1.00.
"""

from __future__ import annotations

import numpy as np
import pytest

from lugretool.identify.levels import coulomb_levels, settled_level
from lugretool.model.lugre import static_friction_map
from lugretool.params import preset
from lugretool.sim import scenarios
from lugretool.sim.run import simulate


def test_settled_level_by_hand():
    # two strokes of 100 samples at +5 with a 10-sample transient at each start; the middle 60 %
    # of each is 5 exactly: the level is 5, the interval zero-width
    stroke = np.r_[np.linspace(0.0, 5.0, 10), np.full(90, 5.0)]
    friction = np.r_[stroke, -stroke, stroke]
    level, ci = settled_level(friction, friction > 0)
    assert level == 5.0 and ci == (5.0, 5.0)
    # no stroke of 50 samples: not a number
    assert np.isnan(settled_level(friction[:40], friction[:40] > 0)[0])


@pytest.mark.slow
def test_levels_interval_coverage():
    setup = preset("sobczyk2016")
    f, area = setup.plant.friction, setup.plant.cylinder.area
    truth = static_friction_map(0.1, f.coulomb_friction, f.static_friction, f.stribeck_velocity, f.sigma2)
    program = scenarios.friction_sweep((0.1,) * 3, travel=0.3, pause=0.001)
    hits, errors, upstream = np.zeros(2, int), [], []
    for seed in range(400, 420):
        d = simulate(setup, program, seed=seed).data
        lv = coulomb_levels(area * (np.asarray(d["pressure_1"]) - np.asarray(d["pressure_2"])), drop=15)
        hits[0] += lv.positive_ci95[0] <= truth <= lv.positive_ci95[1]
        hits[1] += lv.negative_ci95[0] <= -truth <= lv.negative_ci95[1]
        errors += [lv.settled_positive - truth, lv.settled_negative + truth]
        upstream.append(lv.positive - truth)
    assert hits[0] >= 18 and hits[1] >= 18, hits
    assert abs(np.mean(errors)) < 0.02
    assert np.mean(upstream) < -0.5  # the upstream method's transient bias
