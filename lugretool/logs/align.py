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


def time_stats(times: list[np.ndarray], factor: float = 5.0) -> list[dict]:
    """For each int64 ns time array: ``start_ns``, ``duration_s``, ``rate_hz`` (1 / median
    interval, None unless positive) and, when strictly increasing, ``gaps`` as
    :func:`find_gaps` gives them; ``{}`` for an empty array. All arrays at once, so the cost does
    not grow with a Python step per array."""
    sizes = np.array([len(t) for t in times], np.int64)
    out: list[dict] = [{} for _ in times]
    if not sizes.sum():
        return out
    all_t = np.concatenate([np.asarray(t, np.int64) for t in times])
    group = np.repeat(np.arange(len(times)), sizes)
    same = group[1:] == group[:-1]
    at = np.flatnonzero(same)  # diff i is all_t[at[i] + 1] - all_t[at[i]]
    d = all_t[at + 1] - all_t[at]
    dg = group[at]
    k = np.maximum(sizes - 1, 0)
    first = np.cumsum(k) - k
    ds = d[np.lexsort((d, dg))]
    has = k > 0
    med = np.full(len(times), np.nan)
    mid = first + k // 2
    hk = np.flatnonzero(has)
    odd = hk[k[hk] % 2 == 1]
    even = hk[k[hk] % 2 == 0]
    med[odd] = ds[mid[odd]].astype(np.float64)
    med[even] = (ds[mid[even] - 1].astype(np.float64) + ds[mid[even]].astype(np.float64)) / 2
    increasing = np.zeros(len(times), bool)
    if hk.size:
        increasing[hk] = np.minimum.reduceat(d, first[hk]) > 0
    eligible = increasing & (sizes >= 3) & (med > 0)
    limit = np.where(eligible, factor * np.where(eligible, med, 0.0), np.inf)
    gap_at = np.flatnonzero(d > limit[dg])
    gaps: dict[int, list[tuple[int, int]]] = {}
    for g, i in zip(dg[gap_at].tolist(), at[gap_at].tolist(), strict=True):
        gaps.setdefault(g, []).append((int(all_t[i]), int(all_t[i + 1])))
    starts = np.cumsum(sizes) - sizes
    lo = all_t[np.minimum(starts, len(all_t) - 1)].tolist()
    hi = all_t[np.maximum(starts + sizes - 1, 0)].tolist()
    rates = np.where(med > 0, 1e9 / np.where(med > 0, med, 1.0), np.nan).tolist()
    for g, (n, a, b, r, inc) in enumerate(zip(sizes.tolist(), lo, hi, rates, increasing.tolist(), strict=True)):
        if n == 0:
            continue
        entry = {"start_ns": a, "duration_s": (float(b) - float(a)) / 1e9, "rate_hz": None if r != r else r}
        if n > 1 and inc:
            entry["gaps"] = gaps.get(g, [])
        out[g] = entry
    return out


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


#: the most samples a fixed-rate time base may have (8 bytes each per channel: 800 MB)
MAX_ALIGNED_SAMPLES = 100_000_000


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
        count = np.floor((end - start) / step + 1e-9) + 1
        if count > MAX_ALIGNED_SAMPLES:
            raise LogError(
                f"{where}: resampling {(end - start) / 1e9:.4g} s at {rate:g} Hz gives {count:.3g} samples, which "
                f"would need {8 * count / 1e9:.3g} GB per channel (at most {MAX_ALIGNED_SAMPLES:.0e} samples): "
                "choose a lower rate"
            )
        n = int(count)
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
