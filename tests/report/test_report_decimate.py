"""Display decimation: min/max envelopes per pixel column and thinned scatters.

Expected indices are derived by hand for small series, and for random ones from a plain numpy
reference written from the definition (columns of equal width in x, each keeping its first
smallest and first largest finite sample and its first gap, plus the first and last sample).
Properties (hypothesis) hold for any series: every finite sample lies within the envelope of its
column, the series' extremes are kept exactly, and decimating again changes nothing.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from lugretool.report.decimate import column_bounds, envelope, envelope_indices, envelopes, thin_scatter


def reference(x: np.ndarray, y: np.ndarray, columns: int) -> np.ndarray:
    """Kept indices from the definition, with numpy (no shortcut for short series)."""
    n = x.size
    edges = x[0] + np.arange(columns) * ((x[-1] - x[0]) / columns)
    column = np.searchsorted(edges, x, side="right") - 1  # the last edge at or below x
    y = np.where(np.isfinite(y), y, np.nan)
    keep = {0, n - 1}
    for c in range(columns):
        members = np.flatnonzero(column == c)
        if members.size == 0:
            continue
        values = y[members]
        finite = np.isfinite(values)
        if finite.any():
            keep.add(int(members[np.nanargmin(values)]))
            keep.add(int(members[np.nanargmax(values)]))
        if not finite.all():
            keep.add(int(members[np.flatnonzero(~finite)[0]]))
    return np.array(sorted(keep), dtype=np.int64)


def kernel(x, y, columns) -> np.ndarray:
    """The kernel's indices, also for series the wrapper would return whole."""
    x = np.asarray(x, dtype=np.float64)
    y = np.where(np.isinf(y), np.nan, np.asarray(y, dtype=np.float64))
    keep = np.empty(3 * columns + 2, dtype=np.int64)
    count = envelope_indices(y, column_bounds(x, columns), bool(np.isnan(y).any()), keep)
    return keep[:count]


def test_envelope_by_hand():
    # 12 samples on x = 0..11 in 2 columns of width 5.5: samples 0-5 and 6-11
    x = np.arange(12.0)
    y = np.array([0, 3, -1, 2, 5, 1, 4, -2, 7, 0, 1, 6], dtype=float)
    e = envelope(x, y, 2)
    # first; column 0: min -1 at 2, max 5 at 4; column 1: min -2 at 7, max 7 at 8; last
    assert e.index.tolist() == [0, 2, 4, 7, 8, 11]
    assert e.y.tolist() == [0, -1, 5, -2, 7, 6]
    assert e.samples == 12 and e.points == 6 and e.factor == 2.0


def test_gaps_are_kept_once_per_column():
    x = np.arange(12.0)
    y = np.array([0, 3, -1, np.nan, 5, np.nan, 4, -2, np.inf, 0, 1, 6], dtype=float)
    e = envelope(x, y, 2)
    # column 0 keeps -1 (2), its first gap (3) and 5 (4); column 1: -2 (7), gap (8), max 6 = last
    assert e.index.tolist() == [0, 2, 3, 4, 7, 8, 11]
    assert np.isnan(e.y[[2, 5]]).all()  # the +inf at 8 is drawn as a gap
    assert e.y[~np.isnan(e.y)].tolist() == [0, -1, 5, -2, 6]


def test_short_series_are_drawn_whole():
    x = np.linspace(0.0, 1.0, 8)
    e = envelope(x, np.sin(x), 3)  # 8 <= 2 * 3 + 2
    assert e.points == 8 and e.factor == 1.0 and not e.decimated
    assert np.array_equal(e.index, np.arange(8))


def test_protocol_sized_series_keeps_a_one_sample_spike():
    n = 300_001
    x = np.arange(n) * 1e-3
    y = np.sin(2 * np.pi * x / 7.0)
    y[123_457] = 5.0
    y[200_001] = -4.0
    e = envelope(x, y, 1000)
    assert e.points <= 2 * 1000 + 2
    assert 123_457 in e.index and 200_001 in e.index
    assert e.y.max() == 5.0 and e.y.min() == -4.0
    assert np.array_equal(e.index, reference(x, y, 1000))


def test_several_series_on_one_time_base():
    x = np.arange(1000.0)
    rng = np.random.default_rng(1)
    ys = [rng.standard_normal(1000), np.cumsum(rng.standard_normal(1000))]
    both = envelopes(x, ys, 20)
    for y, e in zip(ys, both, strict=True):
        assert np.array_equal(e.index, reference(x, y, 20))


@pytest.mark.parametrize("seed", range(5))
def test_kernel_matches_numpy_reference_on_irregular_time(seed):
    rng = np.random.default_rng(seed)
    n = 5000
    x = np.cumsum(rng.exponential(1.0, n) * (rng.random(n) > 0.1))  # repeated times too
    y = rng.standard_normal(n)
    y[rng.integers(0, n, 40)] = np.nan
    y[rng.integers(0, n, 5)] = -np.inf
    columns = int(rng.integers(1, 300))
    assert np.array_equal(kernel(x, y, columns), reference(x, y, columns))


@pytest.mark.parametrize(
    ("x", "where"),
    [
        (np.array([0.0, 1.0, 0.5, 2.0] * 3), "x[2] = 0.5"),
        (np.array([0.0, 1.0, np.nan] + [2.0] * 9), "x[2] = nan"),
        (np.array([-np.inf] + [1.0] * 11), "x[0] = -inf"),
    ],
)
def test_time_must_be_finite_and_non_decreasing(x, where):
    with pytest.raises(ValueError, match=re.escape(f"finite and non-decreasing; {where} is not")):
        envelope(x, np.zeros(x.size), 2)


def test_misshapen_arguments_are_refused():
    with pytest.raises(ValueError, match="shape of x"):
        envelope(np.arange(10.0), np.arange(9.0), 2)
    with pytest.raises(ValueError, match="columns must be at least 1"):
        envelope(np.arange(10.0), np.arange(10.0), 0)


def test_empty_series():
    e = envelope(np.array([]), np.array([]), 10)
    assert e.points == 0 and e.samples == 0 and e.factor == 1.0


@st.composite
def series(draw):
    n = draw(st.integers(1, 400))
    steps = draw(hnp.arrays(np.float64, n, elements=st.sampled_from([0.0, 0.25, 1.0, 3.5])))
    x = np.cumsum(steps) + draw(st.floats(-1e3, 1e3))
    y = draw(
        hnp.arrays(np.float64, n, elements=st.one_of(st.floats(-1e6, 1e6), st.sampled_from([np.nan, np.inf, -np.inf])))
    )
    return x, y, draw(st.integers(1, 60))


@settings(max_examples=300, deadline=None)
@given(series())
def test_envelope_properties(case):
    x, y, columns = case
    e = envelope(x, y, columns)
    n = x.size
    index = e.index
    assert np.all(np.diff(index) > 0) and index[0] == 0 and index[-1] == n - 1  # in order, first and last
    assert np.array_equal(e.x, x[index])
    shown = np.where(np.isfinite(y), y, np.nan)
    assert np.array_equal(e.y, shown[index], equal_nan=True)
    finite = np.isfinite(y)
    if e.decimated:
        assert e.points <= 3 * columns + 2
        if finite.all():
            assert e.points <= 2 * columns + 2
    if finite.any():  # the series' extremes are kept exactly
        assert np.nanmax(e.y) == y[finite].max() and np.nanmin(e.y) == y[finite].min()
    # every sample lies within the envelope of its column; a column with a gap shows one
    edges = x[0] + np.arange(columns) * ((x[-1] - x[0]) / columns)
    column = np.searchsorted(edges, x, side="right") - 1
    kept_column = column[index]
    for c in np.unique(column):
        members = column == c
        drawn = e.y[kept_column == c]
        if finite[members].any():
            assert np.nanmin(drawn) <= y[members & finite].min() and y[members & finite].max() <= np.nanmax(drawn)
        if e.decimated and not finite[members].all():
            assert np.isnan(drawn).any()
    # decimating the envelope again over the same columns keeps all of it
    again = envelope(e.x, e.y, columns)
    assert np.array_equal(again.y, e.y, equal_nan=True)


@settings(max_examples=150, deadline=None)
@given(series())
def test_kernel_properties_match_reference(case):
    x, y, columns = case
    assert np.array_equal(kernel(x, y, columns), reference(x, y, columns))


def test_thin_scatter_by_hand():
    # 4 x 4 px plot, 2 px cells: a 2 x 2 grid of cells over the data range [0, 1] x [0, 1]
    x = np.array([0.0, 0.1, 0.9, 1.0, 0.2, np.nan, 0.6])
    y = np.array([0.0, 0.1, 0.1, 1.0, 0.3, 0.5, 0.9])
    e = thin_scatter(x, y, 4, 4, cell=2.0)
    # cells: (0,0) holds 0, 1, 4 -> 0; (1,0): 2; (1,1): 3, 6 -> 3; the NaN point is dropped
    assert e.index.tolist() == [0, 2, 3]
    assert e.samples == 7


@settings(max_examples=100, deadline=None)
@given(
    hnp.arrays(np.float64, st.integers(1, 500), elements=st.floats(-10, 10)),
    st.integers(1, 200),
    st.integers(1, 200),
)
def test_thin_scatter_keeps_a_point_in_every_occupied_cell(values, width, height):
    x = values
    y = np.roll(values, 1) ** 2
    e = thin_scatter(x, y, width, height, cell=3.0)
    assert np.all(np.diff(e.index) > 0)
    nx, ny = max(int(width / 3.0), 1), max(int(height / 3.0), 1)

    def cells(vx, vy):
        def b(v, ref, count):
            lo, hi = ref.min(), ref.max()
            return (
                np.zeros(v.size, int) if hi <= lo else np.minimum(((v - lo) / (hi - lo) * count).astype(int), count - 1)
            )

        return set(zip(b(vx, x, nx).tolist(), b(vy, y, ny).tolist(), strict=True))

    assert cells(e.x, e.y) == cells(x, y)
    assert e.x.min() == x.min() and e.x.max() == x.max() and e.y.min() == y.min() and e.y.max() == y.max()
