"""Coulomb friction levels per direction, as in Zillen's O-ring measurements.

References
----------
.. [1] E. Zillen, "3D-printed pneumatic actuator", MSc thesis, TU Delft, 2021 (O-ring friction).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError
from lugretool.identify.results import t95


@dataclass(frozen=True)
class CoulombLevels:
    """One Coulomb friction level per direction (e.g. one O-ring at one supply pressure)."""

    positive: float  #: mean friction of the samples above the mean [N]
    negative: float  #: mean friction of the samples below the mean (negative) [N]
    positive_std: float  #: [N]
    negative_std: float  #: [N]
    samples_positive: int
    samples_negative: int
    pressure: float  #: mean gauge pressure of the record [Pa]
    source: str = ""
    #: mean of the settled samples above the mean (:func:`settled_level`) [N]
    settled_positive: float = math.nan
    settled_negative: float = math.nan  #: [N]
    #: 95 % intervals of the settled levels (batch means) [N]
    positive_ci95: tuple[float, float] = (math.nan, math.nan)
    negative_ci95: tuple[float, float] = (math.nan, math.nan)

    @property
    def coulomb(self) -> float:
        """Mean magnitude of both levels. [N]"""
        return 0.5 * (self.positive - self.negative)

    @property
    def offset(self) -> float:
        """Mean of both levels (a force bias, or an asymmetry). [N]"""
        return 0.5 * (self.positive + self.negative)


def coulomb_levels(friction: Any, *, drop: int = 15, pressure: Any = None, source: str = "") -> CoulombLevels:
    """Coulomb level per direction: mean of the friction samples above and below their mean.

    Parameters
    ----------
    friction : array
        Friction samples of a back-and-forth motion (e.g. ``F - p A``). [N]
    drop : int
        Samples dropped at the start (the upstream method drops 15).
    pressure : array, optional
        Gauge pressure of the record, to report its mean. [Pa]

    Notes
    -----
    Zillen's O-ring method (github.com/EvaZillen/3D-printed-pneumatic-actuator): friction is
    the load-cell force minus the pressure force, ``F - p A`` with ``A = pi (25.7e-3/2)^2``;
    after dropping the first 15 samples, the samples above the mean are one sliding direction
    and those below it the other.
    """
    f = np.asarray(friction, float)[drop:]
    if f.size < 4:
        raise IdentificationError(f"{source}: {f.size} friction samples after dropping {drop}: too few for two levels")
    mean = f.mean()
    up, down = f[f > mean], f[f < mean]
    if up.size == 0 or down.size == 0:
        raise IdentificationError(f"{source}: the friction is constant: no motion in two directions")
    p = math.nan if pressure is None else float(np.mean(np.asarray(pressure, float)[drop:]))
    (sp, ci_p), (sn, ci_n) = settled_level(f, f > mean), settled_level(f, f < mean)
    return CoulombLevels(
        float(up.mean()),
        float(down.mean()),
        float(up.std()),
        float(down.std()),
        int(up.size),
        int(down.size),
        p,
        source,
        sp,
        sn,
        ci_p,
        ci_n,
    )


#: fraction of each sliding run left out at either end (the reversal transients) [-]
TRIM = 0.2
#: shortest sliding run used by :func:`settled_level` [samples]
MIN_RUN = 50
#: batches of the batch-means interval
BATCHES = 10


def settled_level(friction: np.ndarray, side: np.ndarray) -> tuple[float, tuple[float, float]]:
    """The level of one direction from its settled samples, and its 95 % interval. [N]

    Each contiguous run of ``side`` (one sliding stroke) loses :data:`TRIM` of its samples at
    either end: the reversal transient (bristles crossing over, the Stribeck hump, the loop's
    overshoot) pulls the mean of all samples towards zero, by about a newton on the simulated
    bench at 0.1 m/s. The interval is by batch means: the settled samples in :data:`BATCHES`
    consecutive batches, whose means are nearly independent when a batch is much longer than
    the friction's correlation time, mean +- t(0.975, B - 1) sd(batch means) / sqrt(B). NaN when
    no run is :data:`MIN_RUN` samples long.
    """
    edges = np.flatnonzero(np.diff(np.concatenate(([0], side.astype(np.int8), [0]))))
    keep = np.zeros(friction.size, bool)
    for a, b in zip(edges[0::2], edges[1::2], strict=True):
        if b - a >= MIN_RUN:
            cut = int(TRIM * (b - a))
            keep[a + cut : b - cut] = True
    x = friction[keep]
    if x.size < BATCHES * 2:
        return math.nan, (math.nan, math.nan)
    means = x[: x.size // BATCHES * BATCHES].reshape(BATCHES, -1).mean(axis=1)
    half = float(t95(BATCHES - 1) * means.std(ddof=1) / math.sqrt(BATCHES))
    level = float(x.mean())
    return level, (level - half, level + half)


def levels_trend(levels: Sequence[CoulombLevels]) -> str:
    """One line: does the Coulomb friction rise with supply pressure?"""
    ordered = sorted(levels, key=lambda lv: lv.pressure)
    mags = [lv.coulomb for lv in ordered]
    rising = all(b > a for a, b in zip(mags, mags[1:], strict=False))
    text = ", ".join(f"{lv.pressure / 1e5:.3g} bar: {lv.coulomb:.3f} N" for lv in ordered)
    return f"friction {'rises' if rising else 'does not rise monotonically'} with pressure ({text})"
