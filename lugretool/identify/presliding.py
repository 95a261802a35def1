"""The pre-sliding model of the dynamic friction fit: stick stretches, prepared logs, and the
simulated displacement of a segment (docs/model.md, eqs. (1) and (7)-(10))."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

#: the fitted parameters (friction group) and their units
PARAMETERS = ("sigma0", "sigma1")
#: time at the start of each stick stretch left out of the residual (start-up transient) [s]
BURN_IN = 0.3
#: RK4 steps of the simulated piston per sample period (at 1 kHz one step stays within 0.2 um
#: of the simulated bench driven by its true pressures)
SUBSTEPS = 1
#: shortest residual piece of a stretch (shorter ones are left out) [s]
MIN_PIECE = 0.02


@dataclass(frozen=True)
class StickSegment:
    """A stick stretch of one log: samples ``start .. stop`` (burn-in included), simulated
    continuously; ``anchors`` are the samples where a new residual piece (a free offset) begins."""

    log: int
    start: int
    stop: int
    force_range: float  #: range of the (filtered) force in it after the burn-in [N]
    content: bool  #: True when it is pre-sliding content (enters the fit)
    anchors: tuple[int, ...] = ()

    def pieces(self, period: float) -> list[tuple[int, int]]:
        """The residual pieces ``(a, b)``, relative to ``start``: after the burn-in, split at the
        anchors, each at least :data:`MIN_PIECE` long."""
        bounds = [int(round(BURN_IN / period)), *(a - self.start for a in self.anchors), self.stop - self.start]
        shortest = max(2, int(round(MIN_PIECE / period)))
        return [(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b - a >= shortest]

    def to_dict(self, period: float) -> dict:
        return {
            "log": self.log,
            "start_s": self.start * period,
            "stop_s": self.stop * period,
            "force_range_N": self.force_range,
            "content": self.content,
            "pieces": len(self.pieces(period)),
        }


@dataclass
class DynamicRecord:
    """One log prepared for the fit: time [s], position [m], drive pressures [Pa], force [N]."""

    source: str
    period: float
    time: np.ndarray
    position: np.ndarray
    pressure_1: np.ndarray  #: or the force channel divided by the area, with pressure_2 = 0
    pressure_2: np.ndarray
    force: np.ndarray  #: area (pressure_1 - pressure_2) [N]
    drive: str
    area: float  #: piston area [m^2]


def simulate_segment(plant_vec: Any, record: DynamicRecord, segment: StickSegment) -> np.ndarray:
    """Simulated (y, v, z) of a stick stretch started at rest at the measured force. (3, n)"""
    from lugretool.sim.mechanics import pressure_driven_motion

    a, b = segment.start, segment.stop
    out = np.empty((3, b - a))
    z0 = record.force[a] / plant_vec.sigma0
    state = np.array([record.position[a], 0.0, z0])
    pressure_driven_motion(
        plant_vec, record.period, SUBSTEPS, record.pressure_1[a:b], record.pressure_2[a:b], state, out
    )
    return out
