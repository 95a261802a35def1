"""The plateau map's intervals: the ripple-averaged map, the profile of vs, and their coverage.

The bench (sobczyk2016, LuGre friction, sensor noise) runs the shipped sweep's speeds
(+-0.012, 0.025, 0.2, 0.35 m/s, 34 s); the truth is the preset's map, Fc 64.3 N, Fs 75 N,
vs 0.02 m/s, sigma2 89.9 N s/m (docs/model.md section 3). Its velocity loop holds each
plateau with a noise-driven ripple of about 1.5 mm/s, 12 % of the speed at 0.012 m/s, which
the bristles do not follow: the plateau friction is the ripple-averaged map, 0.1 N below the
map at the mean speed (docs/model.md, "plateau map"). Without that correction Fs and vs covered
the truth in 0 and 10 of 20 seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lugretool.errors import IdentificationError
from lugretool.identify.determinacy import interval_reason
from lugretool.identify.mapfit import MAP_PARAMETERS, fit_static_friction
from lugretool.identify.mapprofile import MAP_HINTS, stribeck_profile
from lugretool.identify.plateau import friction_outliers, plateaus_of_log
from lugretool.identify.results import judged
from lugretool.identify.ripple import fit_plateau_map
from lugretool.identify.staticmap import ripple_map, static_map
from lugretool.logs.benchlog import BenchLog
from lugretool.params import preset
from lugretool.sim import scenarios
from lugretool.sim.run import simulate

# a map other than the preset's: Fc 55 N, Fs 90 N, vs 0.03 m/s, sigma2 70 N s/m
OTHER = (55.0, 90.0, 0.03, 70.0)


def test_ripple_map_by_hand():
    fc, fs, vs, s2 = OTHER
    # two velocities, 0.01 and 0.03 m/s, with the bristles steady over both: the mean of
    # zd = v - |v| z / g(v) vanishes, so sigma0 z = mean(v) / mean(|v| / s(v)), s the Stribeck curve
    s_slow, s_fast = fc + (fs - fc) * math.exp(-1 / 9), fc + (fs - fc) * math.exp(-1)
    expected = 0.02 / (0.5 * (0.01 / s_slow + 0.03 / s_fast)) + s2 * 0.02
    assert ripple_map([[0.01, 0.03]], *OTHER, sigma0=4e4)[0] == pytest.approx(expected, rel=1e-14)
    # sigma0 cancels; one velocity (no ripple) is the static map, in both directions
    assert ripple_map([[0.01, 0.03]], *OTHER, sigma0=1.0)[0] == pytest.approx(expected, rel=1e-14)
    v = np.array([-0.2, -0.02, 0.005, 0.04])
    np.testing.assert_allclose(ripple_map(v[:, None].repeat(3, axis=1), *OTHER), static_map(v, *OTHER), rtol=1e-14)
    # a symmetric ripple lowers the mean friction below the map at the mean speed (|v|/g is convex)
    assert expected < static_map(np.array([0.02]), *OTHER)[0]


def test_profile_of_exact_map_data_is_the_truth():
    fc, fs, vs, s2 = OTHER
    v = np.array([0.015, 0.03, 0.05, 0.1, 0.3])
    v = np.r_[v, -v]
    profile = stribeck_profile(v, static_map(v, *OTHER), 4)
    lo, hi = profile.stribeck_ci95
    assert lo <= vs <= hi and hi - lo < 1e-6 * vs
    lo, hi = profile.static_ci95
    assert lo - 1e-6 <= fs <= hi + 1e-6 and hi - lo < 1e-5


def test_profile_of_three_speeds_does_not_determine_vs():
    # three |v| for four parameters: a valley of (vs, Fs) the data cannot tell apart
    rng = np.random.default_rng(5)
    v = np.array([0.01, 0.05, 0.2, -0.01, -0.05, -0.2])
    profile = stribeck_profile(v, static_map(v, *OTHER) + 0.01 * rng.standard_normal(6), 4)
    # measured: vs 0.00037..0.061 m/s around 0.03, Fs over hundreds of newtons
    assert "wider than the value" in interval_reason(0.03, profile.stribeck_ci95)
    assert interval_reason(90.0, profile.static_ci95) is not None


def _sweep_log(setup, seed, speeds=(0.012, 0.025, 0.2, 0.35)):
    run = simulate(setup, scenarios.friction_sweep(speeds), seed=seed)
    columns = {k: run.data[k] for k in ("position", "pressure_1", "pressure_2")}
    return BenchLog(time_ns=np.round(run.time * 1e9).astype(np.int64), columns=columns, source=f"seed {seed}")


def _coverage(speeds, kept_plateaus, slow_plateaus, branches=None):
    """Seeds 740-759 whose 95 % interval contains the truth, per map parameter; with a dict
    ``branches``, also those of the per-direction fit (``--asymmetric``) of the same plateaus, per
    (parameter, branch), counted into it."""
    setup = preset("sobczyk2016")
    plant, truth = setup.plant, setup.plant.friction
    hits = dict.fromkeys(MAP_PARAMETERS, 0)
    for seed in range(740, 760):
        plateaus = plateaus_of_log(
            _sweep_log(setup, seed, speeds),
            mass=plant.cylinder.moving_mass,
            area=plant.cylinder.area,
            atmospheric_pressure=plant.air.atmospheric_pressure,
        )
        fit, kept, slow = fit_plateau_map(friction_outliers(plateaus, truth)[0], prior=truth)
        assert len(kept) == kept_plateaus and all(abs(p.velocity) < 0.5 * truth.stribeck_velocity for p in slow)
        assert slow_plateaus is None or len(slow) == slow_plateaus
        for e in judged(fit, MAP_PARAMETERS, MAP_HINTS):
            assert e.identified, e
            hits[e.name] += e.ci95[0] <= getattr(truth, e.name) <= e.ci95[1]
        if branches is not None:
            fit = fit_plateau_map(friction_outliers(plateaus, truth)[0], prior=truth, asymmetric=True)[0]
            for e in judged(fit, MAP_PARAMETERS, MAP_HINTS):
                assert e.identified and e.branch in ("positive", "negative"), e
                key = (e.name, e.branch)
                branches[key] = branches.get(key, 0) + (e.ci95[0] <= getattr(truth, e.name) <= e.ci95[1])
    return hits


@pytest.mark.slow
def test_plateau_map_interval_coverage():
    """Fc, Fs, vs and sigma2 cover the truth in at least 18 of 20 seeds (740-759); a true 95 %
    interval passes that with probability 0.92. Measured: 0.95, 0.90, 0.95, 0.95 (seeds 900-919:
    0.95, 0.95, 1.00, 0.95). sigma2's interval is the sandwich for plateau means whose variance
    falls as 1/T^2 (docs/model.md, "plateau map"); with one pooled residual variance it covered
    0.80 on seeds 900-919."""
    hits = _coverage((0.012, 0.025, 0.2, 0.35), 8, 0)  # 0.012 m/s is 0.6 vs: kept
    assert min(hits.values()) >= 18, hits


@pytest.mark.slow
def test_plateau_map_interval_coverage_default_sweep():
    """The same on the default nine speeds (4 mm/s to 0.35 m/s; 0.004 and 0.008 m/s are slower
    than 0.5 vs and left out), and the per-direction fit of the same plateaus. Measured: 1.00,
    1.00, 0.95, 1.00 (seeds 900-919: 1.00, 0.95, 0.95, 1.00). Fs keeps a bias of +0.008-0.012 N
    (sd 0.013 N) from the ripple correction's own error at 0.015 m/s; without that error's bound
    in its interval Fs covered 0.75 (0.80)."""
    branches: dict[tuple[str, str], int] = {}
    hits = _coverage(scenarios.DEFAULT_SWEEP_SPEEDS, 14, None, branches)  # some 0.004 m/s plateaus are outliers
    assert min(hits.values()) >= 18, hits
    # the per-direction fit, seven plateaus per branch for four parameters (3 residual degrees of
    # freedom): each of its eight intervals covers at least 17 of 20 (a true 95 % interval does with
    # probability 0.98), 148 of the 160 together. Measured: 17-20 each, 152 in all (vs negative 17);
    # seeds 900-919 and 1000-1019: 18-20 each, 157 and 154 (over the 60, every one 0.93-1.00).
    assert len(branches) == 8 and min(branches.values()) >= 17 and sum(branches.values()) >= 148, branches


def test_equal_plateau_durations_give_the_pooled_intervals():
    # D = I: Q = I - H, tr(Q) = tr(Q^2) = n - p, so the sandwich is s^2 (J^T J)^-1 on n - p dof;
    # the durations' scale cancels (D is normalized to mean 1)
    rng = np.random.default_rng(3)
    v = np.array([0.015, 0.03, 0.05, 0.1, 0.3])
    v = np.r_[v, -v]
    f = static_map(v, *OTHER) + 0.01 * rng.standard_normal(v.size)
    pooled = fit_static_friction(v, f, prior=preset("sobczyk2016").plant.friction)
    equal = fit_static_friction(v, f, prior=preset("sobczyk2016").plant.friction, duration=np.full(v.size, 7.0))
    for a, b in zip(pooled.estimates, equal.estimates, strict=True):
        assert a.value == b.value
        np.testing.assert_allclose(b.ci95, a.ci95, rtol=1e-9)


def test_plateau_durations_weight_the_variance_not_the_estimates():
    # the two plateaus at +-0.3 m/s last a third of the others: their means are taken 9 times as
    # noisy, so sigma2 (which they carry) gets a wider interval; the estimates stay those of the
    # unweighted fit
    rng = np.random.default_rng(4)
    v = np.array([0.015, 0.03, 0.05, 0.1, 0.3])
    v = np.r_[v, -v]
    f = static_map(v, *OTHER) + 0.01 * rng.standard_normal(v.size)
    prior = preset("sobczyk2016").plant.friction
    pooled = {e.name: e for e in fit_static_friction(v, f, prior=prior).estimates}
    duration = np.where(np.abs(v) > 0.2, 1.0, 3.0)
    weighted = {e.name: e for e in fit_static_friction(v, f, prior=prior, duration=duration).estimates}
    assert weighted["sigma2"].value == pooled["sigma2"].value
    assert weighted["sigma2"].std_error > pooled["sigma2"].std_error
    with pytest.raises(IdentificationError, match="duration must hold 10 positive numbers"):
        fit_static_friction(v, f, prior=prior, duration=np.r_[duration[:-1], 0.0])


def test_per_direction_fit_of_four_speeds_says_no_residual_is_left():
    # four speeds per branch for Fc, Fs, vs and sigma2: the map passes through every plateau, so
    # no interval can be had and nothing is determined (the shipped four-speed sweep with --asymmetric)
    v = np.array([0.012, 0.025, 0.2, 0.35])
    v = np.r_[v, -v]
    fit = fit_static_friction(v, static_map(v, *OTHER), prior=preset("sobczyk2016").plant.friction, asymmetric=True)
    estimates = judged(fit, MAP_PARAMETERS, MAP_HINTS)
    assert len(estimates) == 8 and not any(e.identified for e in estimates)
    for e in estimates:
        assert e.reason == f"4 plateaus ({e.branch} branch) for 4 parameters: no residual left", e
