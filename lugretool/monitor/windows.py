"""The statistics windows of a replay, closed one by one as a recording goes on.

:func:`lugretool.replay.schedule.phase_windows` cuts each run of constant mode into windows of
``window`` seconds from the run's first sample, and merges a last window shorter than half a
window into the one before. While a run goes on, a window is final once the window after it
spans half a window or a second one has started: then no later sample can merge into it. Each
final window gets the statistics :func:`lugretool.replay.statistics.replay_inputs` reports for
it, from the same numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lugretool.metrics import window_edges
from lugretool.replay.kernel import ESTIMATES, OUT_FRICTION_HAT, OUTPUTS


def _edges(time: np.ndarray, run: int, first: int, number: int, stop: int, window: float) -> list[tuple[int, int, int]]:
    """Windows ``number``... of the run starting at sample ``run``, from sample ``first`` (the
    start of window ``number``) to ``stop``, as ``window_edges`` cuts the run: (start, stop,
    window number), empty windows left out, no merging."""
    t0 = time[run]
    count = int(np.floor((time[stop - 1] - t0) / window + 1e-9)) + 1
    if count <= number:
        return [(first, stop, number)] if stop > first else []
    offsets = time[first:stop] - t0
    bounds = np.searchsorted(offsets, np.arange(number, count) * window - 1e-9 * window) + first
    starts = [*bounds.tolist(), stop]
    return [(a, b, number + i) for i, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)) if b > a]


class LiveWindows:
    """The windows of the samples processed so far, each handed out once it is final."""

    def __init__(self, window: float):
        self.window = window
        self.run_start = 0
        self.next_start = 0
        self.next_number = 0
        self.scanned = 0

    def advance(self, time: np.ndarray, modes: np.ndarray, final: bool = False) -> list[tuple[int, int, int]]:
        """The windows that became final (start, stop, mode) among ``time``/``modes``, the
        samples processed so far; with ``final`` the recording has ended."""
        n = time.size
        out: list[tuple[int, int, int]] = []
        if n == 0:
            return out
        if self.scanned < n:
            lo = max(self.scanned, self.run_start + 1)
            changes = np.nonzero(modes[lo:n] != modes[lo - 1 : n - 1])[0] + lo if lo < n else np.zeros(0, int)
            for c in changes.tolist():
                out += self._close(time, modes, c)
                self.run_start = self.next_start = c
                self.next_number = 0
            self.scanned = n
        if final:
            out += self._close(time, modes, n)
            self.run_start = self.next_start = n
            self.next_number = 0
            return out
        edges = _edges(time, self.run_start, self.next_start, self.next_number, n, self.window)
        done = len(edges) - 2
        if len(edges) >= 2:
            a, b, _ = edges[-1]
            if time[b - 1] - time[a] >= 0.5 * self.window:
                done += 1
        mode = int(modes[self.run_start])
        for a, b, number in edges[: max(done, 0)]:
            out.append((a, b, mode))
            self.next_start, self.next_number = b, number + 1
        return out

    def _close(self, time: np.ndarray, modes: np.ndarray, stop: int) -> list[tuple[int, int, int]]:
        """The windows left in the run that ends before sample ``stop``, as window_edges cuts
        the whole run."""
        if stop <= self.next_start:
            return []
        mode = int(modes[self.run_start])
        if self.next_start == self.run_start:
            edges = window_edges(time[self.run_start : stop], self.window)
            return [(self.run_start + a, self.run_start + b, mode) for a, b in edges]
        rest = _edges(time, self.run_start, self.next_start, self.next_number, stop, self.window)
        if len(rest) > 1:
            a, b, _ = rest[-1]
            if time[b - 1] - time[a] < 0.5 * self.window:
                rest[-2] = (rest[-2][0], b, rest[-2][2])
                rest.pop()
        return [(a, b, mode) for a, b, _ in rest]


def window_statistics(
    time: np.ndarray, out: np.ndarray, measured: np.ndarray | None, a: int, b: int, mode: int
) -> dict[str, Any]:
    """The statistics of window [a, b) as ``replay_inputs`` reports them (``out``: the replay
    kernel's outputs, ``measured``: the measured friction [N])."""
    stats: dict[str, Any] = {"start": float(time[a]), "stop": float(time[b - 1]), "mode": mode}
    for name in ESTIMATES:
        v = out[a:b, OUTPUTS.index(name)]
        stats[name] = {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())}
    if measured is not None:
        gap = out[a:b, OUT_FRICTION_HAT] - measured[a:b]
        stats["friction_rms_gap"] = float(np.sqrt(np.mean(gap * gap)))
    return stats
