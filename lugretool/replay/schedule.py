"""The compensation schedule of a replayed log: its runs of constant mode and their windows."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lugretool.control import Mode
from lugretool.errors import LogError
from lugretool.metrics import window_edges

#: fewest statistics windows wanted in the adaptive phase; a longer window is shrunk to give them
MIN_ADAPTIVE_WINDOWS = 4
MODE_NAMES = {Mode.NONE: "no compensation", Mode.FIXED: "fixed estimates", Mode.ADAPTIVE: "adaptive"}


class ScheduleError(LogError):
    """A log without a schedule of its own ends before the controller's adaptation starts.

    ``duration`` [s] is the log's span and ``adaptation_start`` [s] the schedule it was
    compared with, so that a caller can say how to give the log a schedule.
    """

    def __init__(self, message: str, source: str, duration: float, adaptation_start: float) -> None:
        super().__init__(message)
        self.source = source
        self.duration = duration
        self.adaptation_start = adaptation_start

    def __reduce__(self) -> Any:  # keeps the fields across process pools
        return (type(self), (str(self), self.source, self.duration, self.adaptation_start))


def mode_runs(modes: np.ndarray) -> list[tuple[int, int, int]]:
    """Runs [start, stop) of constant compensation mode, each with its mode."""
    if modes.size == 0:
        return []
    cuts = np.nonzero(np.diff(modes))[0] + 1
    starts = np.concatenate([[0], cuts])
    stops = np.concatenate([cuts, [modes.size]])
    return [(int(a), int(b), int(modes[a])) for a, b in zip(starts, stops, strict=True)]


def statistics_window(time: np.ndarray, modes: np.ndarray, window: float) -> float:
    """``window`` [s], shrunk when needed so that the longest adaptive phase holds
    :data:`MIN_ADAPTIVE_WINDOWS` windows (floored to three significant digits)."""
    period = float(np.median(np.diff(time))) if time.size > 1 else 0.0
    phases = [(b - a) * period for a, b, m in mode_runs(modes) if m == Mode.ADAPTIVE]
    if not phases or period <= 0:
        return window
    wanted = max(phases) / MIN_ADAPTIVE_WINDOWS
    if window <= wanted or wanted <= 0:
        return window
    exponent = math.floor(math.log10(wanted)) - 2
    return math.floor(wanted / 10.0**exponent * (1 + 1e-12)) * 10.0**exponent


def phase_windows(time: np.ndarray, modes: np.ndarray, window: float) -> list[tuple[int, int, int]]:
    """Windows [start, stop) of ``window`` seconds inside each run of constant mode, with the
    mode: no window straddles a change of mode."""
    out = []
    for a, b, mode in mode_runs(modes):
        out += [(a + x, a + y, mode) for x, y in window_edges(time[a:b], window)]
    return out
