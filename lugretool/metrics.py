"""Window statistics of runs and logs (the paper's Figs. 5 and 6), and the stability check (33)."""

from __future__ import annotations

import math

import numpy as np

from lugretool._jit import jit
from lugretool.model.lugre import lugre_g, smooth_sign

WINDOW_SECONDS = 15.0


def window_edges(time: np.ndarray, window: float = WINDOW_SECONDS) -> list[tuple[int, int]]:
    """Sample ranges [start, stop) of consecutive windows of ``window`` seconds from time[0].

    A last window shorter than half a window is merged into the previous one.
    """
    if time.size == 0:
        return []
    count = int(np.floor((time[-1] - time[0]) / window + 1e-9)) + 1
    # first sample of each window; the small margin keeps t = k * window in window k
    bounds = np.searchsorted(time - time[0], np.arange(count) * window - 1e-9 * window)
    starts = list(bounds) + [time.size]
    edges = [(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:], strict=True) if b > a]
    if len(edges) > 1:
        span = time[edges[-1][1] - 1] - time[edges[-1][0]]
        if span < 0.5 * window:
            edges[-2] = (edges[-2][0], edges[-1][1])
            edges.pop()
    return edges


def tracking_windows(time, error, estimates: dict[str, np.ndarray], window: float = WINDOW_SECONDS) -> list[dict]:
    """Peak and rms tracking error [m] and the mean of each estimate per window."""
    rows = []
    for start, stop in window_edges(time, window):
        e = error[start:stop]
        row = {
            "start": float(time[start]),
            "stop": float(time[stop - 1] + (time[1] - time[0] if time.size > 1 else 0.0)),
            "peak_error": float(np.max(np.abs(e))),
            "rms_error": float(np.sqrt(np.mean(e * e))),
        }
        for name, values in estimates.items():
            row[f"mean_{name}"] = float(np.mean(values[start:stop]))
        rows.append(row)
    return rows


def stability_conditions(
    velocities: np.ndarray,
    sigma0: float,
    sigma1: float,
    coulomb: float,
    static: float,
    stribeck_velocity: float,
    kv: float,
    observer_gain: float,
    damping_gain: float,
) -> dict:
    """The sufficient conditions (33) of the paper, evaluated over the velocities of a run.

    ``mu0 < 2 sigma0 / sigma1`` and ``KD > sigma1 (S2 / (2 g) - mu0)``, the second over every
    velocity in ``velocities`` [m/s]. Returns the bounds and whether each holds.
    """
    v = np.asarray(velocities, dtype=float)
    v = v[np.isfinite(v)]
    # every speed, repeats and all: the maxima below are those over the distinct speeds, and a
    # sort to find those would cost more than evaluating the repeats
    speeds = np.round(np.abs(v), 6) if v.size else np.zeros(1)
    s2_over_2g = _s2_over_2g(speeds, sigma0, coulomb, static, stribeck_velocity, kv)
    needed = float(np.max(sigma1 * (s2_over_2g - observer_gain))) if speeds.size else 0.0
    mu0_bound = 2.0 * sigma0 / sigma1 if sigma1 > 0 else math.inf
    return {
        "observer_gain_bound": mu0_bound,
        "observer_gain": observer_gain,
        "observer_condition_holds": bool(observer_gain < mu0_bound),
        "damping_gain_needed": max(needed, 0.0),
        "damping_gain": damping_gain,
        "damping_condition_holds": bool(damping_gain > needed),
        "max_speed": float(speeds.max()) if speeds.size else 0.0,
    }


@jit
def _s2_over_2g(speeds, sigma0, coulomb, static, stribeck_velocity, kv):
    """S2(v) / (2 g(v)) = v S0(v) / (2 g(v)) at every speed, eqs. (7), (10)-(11). [1/s]"""
    out = np.empty(speeds.shape[0])
    for i in range(speeds.shape[0]):
        s = speeds[i]
        out[i] = s * smooth_sign(s, kv) / (2.0 * lugre_g(s, sigma0, coulomb, static, stribeck_velocity))
    return out


def monotonic_fraction(values: np.ndarray, edges: list[tuple[int, int]]) -> float:
    """Fraction of consecutive window means that increase (1.0 = rose in every window)."""
    means = np.array([np.mean(values[a:b]) for a, b in edges])
    if means.size < 2:
        return float("nan")
    return float(np.mean(np.diff(means) > 0))
