"""Stick stretches of a pre-sliding log: where ``identify dynamic`` compares its simulation.

A log is cut only at *gross slides*: runs of motion (zero-phase filtered speed above
:data:`SLIP_FRACTION` x vs) that carry the piston further than :data:`SLIDE_TRAVEL` x Fs/sigma0
of the base plant. Creep near break-away (the bristle velocity z'/(1 - z/g) reaches about vs at
0.9 Fs) and the ringing of the bristles after a fast force step move it by a millimetre or so
and are *not* cuts: they are what carries sigma1. Each stretch is simulated continuously from
rest at its start. Inside a stretch, every run of motion begins a new *piece*: the residual's
mean is removed per piece, a free offset after each creep or ringing event, because there the
steep creep-versus-force slope turns the measured force's noise into a position offset that
the model cannot be asked to follow. A stretch is pre-sliding content when its force range is at
least :data:`MIN_SWING` x Fs; its shape does not matter (ramps, triangles, steps, sines).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lugretool.filters.iir import filtfilt
from lugretool.filters.iir_design import butterworth_polynomials
from lugretool.identify.presliding import BURN_IN, DynamicRecord, StickSegment

#: the piston moves where its filtered speed exceeds this fraction of the Stribeck velocity
SLIP_FRACTION = 0.5
#: a run of motion is a gross slide (a cut) when it carries the filtered position further than
#: this many times the largest pre-sliding deflection Fs/sigma0 of the base plant [-]
SLIDE_TRAVEL = 4.0
#: shortest stick stretch kept, after the burn-in [s]
MIN_SEGMENT = 0.5
#: a stretch is pre-sliding content when its force spans at least this fraction of Fs
MIN_SWING = 0.2
#: zero-phase low-pass cutoff of the position before differentiation, for the slip detector [Hz]
SPEED_CUTOFF = 10.0
#: the slip detector's filter smears a start or stop over about this time [s]
GUARD = 0.05


def lowpass(values: np.ndarray, cutoff: float, period: float) -> np.ndarray:
    """Zero-phase second-order Butterworth low-pass (the signal itself above Nyquist)."""
    nyquist = 0.5 / period
    if cutoff >= nyquist or values.size < 16:
        return values.copy()
    b, a = butterworth_polynomials(2, cutoff / nyquist)
    return filtfilt(b, a, values)


def motion_runs(record: DynamicRecord, stribeck_velocity: float) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """The filtered position [m] and the runs ``(start, stop)`` in which the piston moves."""
    filtered = lowpass(record.position, SPEED_CUTOFF, record.period)
    moving = np.abs(np.gradient(filtered, record.period)) > SLIP_FRACTION * stribeck_velocity
    edges = np.flatnonzero(np.diff(np.concatenate(([0], moving.astype(np.int8), [0]))))
    return filtered, [(int(a), int(b)) for a, b in zip(edges[0::2], edges[1::2], strict=True)]


def gross_slides(record: DynamicRecord, friction: Any) -> list[tuple[int, int]]:
    """The runs of motion that travel further than :data:`SLIDE_TRAVEL` x Fs/sigma0."""
    filtered, runs = motion_runs(record, friction.stribeck_velocity)
    limit = SLIDE_TRAVEL * friction.static_friction / friction.sigma0
    return [(a, b) for a, b in runs if abs(filtered[b - 1] - filtered[a]) > limit]


def stick_stretches(record: DynamicRecord, index: int, friction: Any) -> list[StickSegment]:
    """The stick stretches of one record (cut at gross slides), each with its piece starts and
    whether it is pre-sliding content. ``friction`` is the base plant's friction record."""
    period, n = record.period, record.time.size
    guard = int(round(GUARD / period))
    burn = int(round(BURN_IN / period))
    shortest = burn + int(round(MIN_SEGMENT / period))
    force = lowpass(record.force, SPEED_CUTOFF, period)
    _, runs = motion_runs(record, friction.stribeck_velocity)
    cuts = [0, *(x for run in gross_slides(record, friction) for x in run), n]
    out = []
    for start, stop in zip(cuts[0::2], cuts[1::2], strict=True):
        start, stop = start + (guard if start > 0 else 0), stop - (guard if stop < n else 0)
        if stop - start < shortest:
            continue
        span = float(np.ptp(force[start + burn : stop]))
        anchors = tuple(a for a, _ in runs if start + burn < a < stop)
        out.append(StickSegment(index, start, stop, span, span >= MIN_SWING * friction.static_friction, anchors))
    return out
