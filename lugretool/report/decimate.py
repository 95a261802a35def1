"""Decimation for display: min/max envelopes per pixel column, one point per cell of a scatter.

A line of 300 000 samples drawn 1000 pixels wide paints, in each pixel column, one vertical
stroke from the smallest to the largest sample that falls in it. Keeping those two samples per
column (in their order) paints the same picture from 2 000 points, and no peak is lost: the
series' own maximum and minimum are always among the points kept. The exact data stay in the
logs; a page says how far it decimated (:attr:`Envelope.factor`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lugretool._jit import jit


@jit
def envelope_indices(y, bounds, gaps, keep):
    """Indices of the samples a min/max envelope keeps, column by column.

    Column ``c`` holds the samples ``bounds[c] <= i < bounds[c + 1]``. Each column keeps its
    first smallest and first largest non-NaN sample and, when ``gaps``, its first NaN (so the
    drawn line breaks there too), in increasing order. The first sample and the last are
    always kept.

    Parameters
    ----------
    y : numpy.ndarray
        Ordinates (float64); NaN marks a gap, +-inf must already be NaN. [any unit]
    bounds : numpy.ndarray
        int64, non-decreasing, ``bounds[0] == 0`` and ``bounds[-1] == len(y)``: one more entry
        than there are columns.
    gaps : bool
        Whether ``y`` holds any NaN (when not, the search for one is skipped).
    keep : numpy.ndarray
        Output, int64 of at least ``min(len(y), 3 (len(bounds) - 1) + 2)`` entries.

    Returns
    -------
    int
        How many entries of ``keep`` were written.
    """
    n = y.shape[0]
    if n == 0:
        return 0
    keep[0] = 0
    count = 1
    for c in range(bounds.shape[0] - 1):
        a = bounds[c]
        b = bounds[c + 1]
        # values first: min/max without indices vectorize (min(v_lo, NaN) keeps v_lo)
        v_lo = math.inf
        v_hi = -math.inf
        for j in range(a, b):
            v_lo = min(v_lo, y[j])
            v_hi = max(v_hi, y[j])
        lo = -1
        hi = -1
        gap = -1
        if v_lo <= v_hi:  # the column holds a number
            for j in range(a, b):
                if y[j] == v_lo:
                    lo = j
                    break
            for j in range(a, b):
                if y[j] == v_hi:
                    hi = j
                    break
        if gaps:
            for j in range(a, b):
                if y[j] != y[j]:
                    gap = j
                    break
        # lo, hi and gap in increasing order, each once, after what is kept already
        for _ in range(3):
            last = keep[count - 1]
            best = n
            if last < lo < best:
                best = lo
            if last < hi < best:
                best = hi
            if last < gap < best:
                best = gap
            if best == n:
                break
            keep[count] = best
            count += 1
    if keep[count - 1] != n - 1:
        keep[count] = n - 1
        count += 1
    return count


@dataclass(frozen=True)
class Envelope:
    """A series decimated for display.

    Attributes
    ----------
    x : numpy.ndarray
        Abscissae of the points kept (a subset of the input's, in order). [unit of the input]
    y : numpy.ndarray
        Their ordinates. [unit of the input]
    samples : int
        Length of the series given.
    index : numpy.ndarray
        Indices of the points kept into the series given (int64, increasing).
    """

    x: np.ndarray
    y: np.ndarray
    samples: int
    index: np.ndarray

    @property
    def points(self) -> int:
        """Points kept."""
        return int(self.y.size)

    @property
    def factor(self) -> float:
        """Samples per point kept (1 when nothing was dropped). [1]"""
        return self.samples / self.points if self.points else 1.0

    @property
    def decimated(self) -> bool:
        return self.points < self.samples


def _as_series(x, y) -> tuple[np.ndarray, np.ndarray]:
    xs = np.ascontiguousarray(x, dtype=np.float64)
    ys = np.ascontiguousarray(y, dtype=np.float64)
    if xs.ndim != 1 or ys.ndim != 1 or xs.shape != ys.shape:
        raise ValueError(f"x and y must be 1-D of the same length; got shapes {xs.shape} and {ys.shape}")
    return xs, ys


def column_bounds(x: np.ndarray, columns: int) -> np.ndarray:
    """Where each of ``columns`` equal pixel columns over ``x[0] .. x[-1]`` starts.

    Column ``c`` spans ``x[0] + c w <= x < x[0] + (c + 1) w`` with ``w = (x[-1] - x[0]) /
    columns``; the last column also holds ``x[-1]``.

    Parameters
    ----------
    x : numpy.ndarray
        Abscissae, finite and non-decreasing. [any unit]
    columns : int
        Number of columns.

    Returns
    -------
    numpy.ndarray
        int64 indices, ``columns + 1`` of them: column ``c`` is ``x[bounds[c]:bounds[c + 1]]``.
    """
    width = (x[-1] - x[0]) / columns if x.size else 0.0
    bounds = np.empty(columns + 1, dtype=np.int64)
    bounds[:-1] = np.searchsorted(x, x[0] + np.arange(columns) * width, side="left") if x.size else 0
    bounds[0] = 0
    bounds[-1] = x.size
    return bounds


def _check_abscissae(x: np.ndarray) -> None:
    if x.size and not (math.isfinite(x[0]) and math.isfinite(x[-1]) and bool(np.all(x[1:] >= x[:-1]))):
        bad = np.flatnonzero(~np.isfinite(x) | np.concatenate(([False], ~(x[1:] >= x[:-1]))))
        raise ValueError(f"x must be finite and non-decreasing; x[{bad[0]}] = {float(x[bad[0]])!r} is not")


def envelopes(x, series, columns: int) -> list[Envelope]:
    """Min/max envelopes of several lines on one abscissa ``x`` over ``columns`` pixel columns.

    ``x`` is checked and cut into columns (:func:`column_bounds`) once for all of them. A line
    of at most ``2 columns + 2`` samples is returned whole (it is no heavier than its
    envelope). A longer one keeps, per column, its smallest and largest finite sample and its
    first gap (see :func:`envelope_indices`), plus its first and last sample: at most
    ``3 columns + 2`` points, ``2 columns + 2`` without gaps.

    Parameters
    ----------
    x : array_like
        Abscissae, finite and non-decreasing (time). [any unit]
    series : sequence of array_like
        Ordinates, each as long as ``x``; NaN and +-inf are gaps (drawn as NaN). [any unit]
    columns : int
        Pixel columns the lines span (at least 1; more keeps more detail when zoomed in).

    Returns
    -------
    list of Envelope
        The points kept of each line and how far it was decimated.

    Raises
    ------
    ValueError
        For a line whose length differs from ``x``'s, ``columns < 1``, or an ``x`` that is
        not finite and non-decreasing (the message names the first bad index).
    """
    xs = np.ascontiguousarray(x, dtype=np.float64)
    if xs.ndim != 1:
        raise ValueError(f"x must be 1-D; got shape {xs.shape}")
    columns = int(columns)
    if columns < 1:
        raise ValueError(f"columns must be at least 1; got {columns}")
    _check_abscissae(xs)
    n = xs.size
    bounds = column_bounds(xs, columns) if n > 2 * columns + 2 else None
    out = []
    for y in series:
        ys = np.ascontiguousarray(y, dtype=np.float64)
        if ys.shape != xs.shape:
            raise ValueError(f"y must have the shape of x {xs.shape}; got {ys.shape}")
        finite = bool(np.isfinite(ys).all())
        if not finite:
            ys = np.where(np.isinf(ys), np.nan, ys)
        if bounds is None:
            out.append(Envelope(xs, ys, n, np.arange(n, dtype=np.int64)))
            continue
        keep = np.empty(min(n, 3 * columns + 2), dtype=np.int64)
        count = envelope_indices(ys, bounds, not finite, keep)
        index = keep[:count].copy()
        out.append(Envelope(xs[index], ys[index], n, index))
    return out


def envelope(x, y, columns: int) -> Envelope:
    """Min/max envelope of the line ``(x, y)`` over ``columns`` pixel columns.

    See :func:`envelopes`, which decimates several lines on one ``x`` at once.

    Parameters
    ----------
    x : array_like
        Abscissae, finite and non-decreasing (time). [any unit]
    y : array_like
        Ordinates, the same length; NaN and +-inf are gaps. [any unit]
    columns : int
        Pixel columns the line spans (at least 1).

    Returns
    -------
    Envelope
        The points kept and how far the line was decimated.
    """
    return envelopes(x, [y], columns)[0]


def thin_scatter(x, y, width: int, height: int, cell: float = 3.0) -> Envelope:
    """One point per occupied cell of a ``width`` x ``height`` pixel plot, for scatter plots.

    The plot's data range (of the finite points) is cut into cells of ``cell`` pixels, about a
    marker's size; each occupied cell keeps its first point, so every region that holds points
    still shows one, and the outermost points (the data range) are kept. Points with a
    non-finite coordinate are dropped (a scatter has no gaps to show).

    Parameters
    ----------
    x, y : array_like
        Coordinates of the points, the same length. [any unit]
    width, height : int
        Size of the plotting area. [px]
    cell : float
        Side of a cell. [px]

    Returns
    -------
    Envelope
        The points kept in their original order, and how far the cloud was thinned.
    """
    xs, ys = _as_series(x, y)
    n = xs.size
    finite = np.isfinite(xs) & np.isfinite(ys)
    index = np.flatnonzero(finite)
    if index.size == 0:
        return Envelope(xs[index], ys[index], n, index)
    fx, fy = xs[index], ys[index]
    nx = max(int(width / cell), 1)
    ny = max(int(height / cell), 1)
    extremes = [int(np.argmin(fx)), int(np.argmax(fx)), int(np.argmin(fy)), int(np.argmax(fy))]

    def bins(v: np.ndarray, count: int) -> np.ndarray:
        lo, hi = float(v.min()), float(v.max())
        if hi <= lo:
            return np.zeros(v.size, dtype=np.int64)
        # the share of the span first: count / (hi - lo) overflows on a span of a few subnormals
        return np.minimum(((v - lo) / (hi - lo) * count).astype(np.int64), count - 1)

    key = bins(fx, nx) * ny + bins(fy, ny)
    first = np.unique(key, return_index=True)[1]
    chosen = np.union1d(first, extremes)
    kept = index[chosen]
    return Envelope(xs[kept], ys[kept], n, kept)
