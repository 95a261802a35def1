"""The ripple correction's own error bound and its share of the vs and Fs intervals.

docs/model.md, "plateau map": the correction holds the bristle deflection steady over a plateau;
the deflection relaxes at ``sigma0 |v| / g(v)`` and follows a ripple of angular frequency w by
at most that rate over w, of the way to the quasi-static mean (the map averaged over the ripple).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lugretool.identify.mapfit import fit_static_friction
from lugretool.identify.mapprofile import model_error_spread, widened
from lugretool.identify.plateau import RIPPLE_QUANTILES, Plateau
from lugretool.identify.ripple import RIPPLE_FREQUENCY, ripple_model_error
from lugretool.identify.staticmap import static_map
from lugretool.params import preset

# a map other than the preset's: Fc 55 N, Fs 90 N, vs 0.03 m/s, sigma2 70 N s/m
OTHER = (55.0, 90.0, 0.03, 70.0)


def _plateau(ripple: tuple[float, ...]) -> Plateau:
    mean = float(np.mean(ripple))
    return Plateau(0, 10, 0.0, 1.0, mean, 0.0, 0.0, 0.0, 0.0, ripple=ripple)


def test_ripple_model_error_by_hand():
    fc, fs, vs, s2 = OTHER
    friction = dataclasses.replace(
        preset("sobczyk2016").plant.friction,
        coulomb_friction=fc,
        static_friction=fs,
        stribeck_velocity=vs,
        sigma2=s2,
        sigma0=4e4,
    )
    half = RIPPLE_QUANTILES // 2
    # half the samples at 0.01 m/s, half at 0.03 m/s (mean 0.02), in both directions
    ripple = (0.01,) * half + (0.03,) * half
    s_slow, s_fast = fc + (fs - fc) * math.exp(-1 / 9), fc + (fs - fc) * math.exp(-1)
    steady = 0.02 / (0.5 * (0.01 / s_slow + 0.03 / s_fast)) + s2 * 0.02  # sigma0 z + sigma2 mean(v)
    following = 0.5 * (s_slow + s_fast) + s2 * 0.02  # the map averaged over the ripple
    g = fc + (fs - fc) * math.exp(-((0.02 / vs) ** 2))
    fraction = 4e4 * 0.02 / g / (2 * math.pi * RIPPLE_FREQUENCY)  # 0.082
    expected = fraction * abs(following - steady)
    negative = tuple(-x for x in ripple)
    bound = ripple_model_error([_plateau(ripple), _plateau(negative), _plateau((0.02,) * RIPPLE_QUANTILES)], friction)
    assert bound[0] == pytest.approx(expected, rel=1e-12)
    assert bound[1] == pytest.approx(expected, rel=1e-12)
    assert bound[2] == pytest.approx(0.0, abs=1e-12)  # no ripple: no correction, no error (to rounding)
    # a plateau given as its mean only gets no correction and no error either
    assert ripple_model_error([Plateau(0, 10, 0.0, 1.0, 0.02, 0.0, 0.0, 0.0, 0.0)], friction)[0] == pytest.approx(
        0.0, abs=1e-12
    )


def test_model_error_spread_is_the_refit_of_each_speed_moved_by_its_bound():
    v = np.array([0.015, 0.03, 0.05, 0.1, 0.3])
    v = np.r_[v, -v]
    f = static_map(v, *OTHER)
    prior = preset("sobczyk2016").plant.friction
    bound = np.where(np.abs(v) == 0.015, 0.004, 0.0)
    u_vs, u_fs = model_error_spread(v, f, bound, 0.03)
    # the reference: the nonlinear least-squares fit of the data with 0.015 m/s moved by its bound,
    # a rectangular distribution of half-width |shift| (standard uncertainty |shift| / sqrt(3))
    moved = fit_static_friction(v, f + np.sign(v) * bound, prior=prior).friction
    assert u_fs == pytest.approx(abs(moved.static_friction - OTHER[1]) / math.sqrt(3), rel=1e-4)
    assert u_vs == pytest.approx(abs(moved.stribeck_velocity - OTHER[2]) / math.sqrt(3), rel=1e-4)
    assert u_fs > 1e-3
    # two speeds: their shares add in quadrature
    both = np.where(np.isin(np.abs(v), (0.015, 0.1)), 0.004, 0.0)
    single = np.where(np.abs(v) == 0.1, 0.004, 0.0)
    assert model_error_spread(v, f, both, 0.03)[1] == pytest.approx(
        math.hypot(u_fs, model_error_spread(v, f, single, 0.03)[1]), rel=1e-6
    )
    assert model_error_spread(v, f, np.zeros_like(v), 0.03) == (0.0, 0.0)


def test_widened_by_hand():
    # 1.959964 * 0.5 = 0.979982 added in quadrature to each side's half-width (1 below, 2 above)
    lo, hi = widened((1.0, 4.0), 2.0, 0.5)
    assert lo == pytest.approx(2.0 - math.hypot(1.0, 0.9799820), rel=1e-7)
    assert hi == pytest.approx(2.0 + math.hypot(2.0, 0.9799820), rel=1e-7)
    assert widened((1.0, 4.0), 2.0, 0.0) == (1.0, 4.0)
