"""Putting streams at different rates onto one time base, and finding gaps."""

from __future__ import annotations

import numpy as np

from lugretool.errors import LogError


def find_gaps(time_ns: np.ndarray, threshold_s: float | None = None, factor: float = 5.0) -> list[tuple[int, int]]:
    """Intervals between consecutive samples longer than ``threshold_s`` (default: ``factor``
    times the median sample interval), as ``(start_ns, end_ns)``."""
    if time_ns.size < 3:
        return []
    dt = np.diff(time_ns)
    if threshold_s is None:
        med = float(np.median(dt))
        if med <= 0:
            return []
        limit = factor * med
    else:
        limit = threshold_s * 1e9
    idx = np.flatnonzero(dt > limit)
    return [(int(time_ns[i]), int(time_ns[i + 1])) for i in idx.tolist()]


def merge_gaps(gaps: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for a, b in sorted(gaps):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def common_span(times: list[np.ndarray]) -> tuple[int, int]:
    start = max(int(t[0]) for t in times)
    end = min(int(t[-1]) for t in times)
    return start, end


def base_times(times: list[np.ndarray], base: int | None, rate: float | None, where: str) -> np.ndarray:
    """The target time axis: stream ``base``'s samples, or a fixed ``rate`` [Hz] grid, inside
    the span every stream covers (no extrapolation)."""
    start, end = common_span(times)
    if start > end:
        raise LogError(f"{where}: the mapped channels do not overlap in time, nothing to align")
    if rate is not None:
        if not rate > 0 or not np.isfinite(rate):
            raise LogError(f"{where}: rate must be a positive number of Hz, got {rate}")
        step = 1e9 / rate
        n = int(np.floor((end - start) / step + 1e-9)) + 1
        return start + np.rint(np.arange(n) * step).astype(np.int64)
    t = times[base if base is not None else 0]
    return t[(t >= start) & (t <= end)]


def interpolate(t_new: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Linear interpolation on int64 ns times, exact at coinciding samples."""
    if t.size == t_new.size and np.array_equal(t, t_new):
        return y
    t0 = t[0]
    out = np.interp((t_new - t0).astype(np.float64), (t - t0).astype(np.float64), y)
    # np.interp treats NaN neighbours as NaN already; keep exact values where times coincide
    pos = np.searchsorted(t, t_new)
    hit = (pos < t.size) & (t[np.minimum(pos, t.size - 1)] == t_new)
    out[hit] = y[pos[hit]]
    return out
