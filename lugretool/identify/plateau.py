"""Constant-velocity plateaus of a friction sweep and the friction measured on each.

On a plateau the friction is the mean of eq. (1) solved for it,
``f = A (p1 - p2) - M a`` (or ``force - M a`` with a load cell), evaluated by
:func:`lugretool.model.pneumatics.measured_friction`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError, LogError
from lugretool.filters.zero_phase import sample_rate, zero_phase_derivatives, zero_phase_lowpass
from lugretool.identify.drive import drive_force
from lugretool.model.pneumatics import measured_friction


@dataclass(frozen=True)
class Plateau:
    """A stretch of steady velocity and the friction measured on it."""

    start: int  #: first sample (into the log)
    stop: int  #: one past the last sample
    t_start: float  #: [s] since the log's first sample
    t_stop: float  #: [s]
    velocity: float  #: mean velocity [m/s]
    velocity_std: float  #: [m/s]
    friction: float  #: mean friction [N]
    friction_std: float  #: spread of the samples [N]
    acceleration_rms: float  #: [m/s^2]
    source: str = ""
    #: why it was left out of the fit ("" when it was used)
    reason: str = ""
    #: equal-probability quantiles of the complementary velocity (:func:`complementary_velocity`),
    #: :data:`RIPPLE_QUANTILES` of them; empty when only the mean is known [m/s]
    ripple: tuple[float, ...] = ()

    @property
    def samples(self) -> int:
        return self.stop - self.start


#: equal-probability quantiles of its velocity a plateau keeps for the ripple-averaged map
#: (:func:`lugretool.identify.staticmap.ripple_map`; on the bench their mean of it is within
#: 1e-4 N of the mean over all samples) [-]
RIPPLE_QUANTILES = 32


def complementary_velocity(velocity: Any, force: Any, mass: float, cutoff: float, rate: float) -> np.ndarray:
    """The velocity of one plateau with its ripple above the filter's cutoff restored. [m/s]

    ``LP(v) + (1 - LP)(integral of (drive - mean drive) / M)``: the zero-phase low-pass LP of the
    identification's derivatives (``cutoff`` [Hz], the one ``velocity`` was filtered by) keeps
    the slow part of the measured velocity [m/s]; above the cutoff the velocity is the integral
    of the drive's acceleration (``force`` [N] over the mass ``mass`` [kg]), since the friction
    of slow bristles does not follow the ripple. ``rate`` is the sample rate [Hz].
    """
    v = np.asarray(velocity, float)
    drive = np.asarray(force, float)
    integral = np.cumsum(drive - drive.mean()) / (rate * mass)
    return v + integral - zero_phase_lowpass(integral, cutoff, rate)


def ripple_quantiles(samples: Any, count: int = RIPPLE_QUANTILES) -> tuple[float, ...]:
    """Midpoints of ``count`` equal-probability bins of a plateau's velocity samples. [m/s]"""
    return tuple(float(q) for q in np.quantile(np.asarray(samples, float), (np.arange(count) + 0.5) / count))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of every run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def detect_plateaus(
    time: Any,
    velocity: Any,
    *,
    min_speed: float = 1e-3,
    min_duration: float = 0.5,
    settle: float = 0.3,
    tolerance: float = 0.04,
    cutoff: float = 2.0,
) -> list[tuple[int, int]]:
    """Find stretches of constant velocity; return their (start, stop) sample indices.

    The velocity [m/s] is smoothed by a zero-phase low-pass (``cutoff`` [Hz]); within each run
    of one sign faster than ``min_speed`` [m/s], the longest stretch whose smoothed velocity
    stays within ``tolerance`` (relative) plus ``min_speed / 2`` of its median is a plateau if
    it lasts ``settle + min_duration`` [s]; its first ``settle`` seconds (the settling
    transient) are dropped, and the rest of the run is searched again (staircases of speeds).
    """
    time = np.asarray(time, float)
    velocity = np.asarray(velocity, float)
    rate = sample_rate(time)
    smooth = zero_phase_lowpass(velocity, cutoff, rate)
    n_settle = int(round(settle * rate))
    n_min = max(int(round(min_duration * rate)), 3)
    n_tail = int(round(0.05 * rate))
    found: list[tuple[int, int]] = []
    for sign in (1.0, -1.0):
        for a, b in _runs(sign * smooth > min_speed):
            queue = [(a, b)]
            while queue:
                lo, hi = queue.pop()
                if hi - lo < n_min + n_settle:
                    continue
                level = float(np.median(smooth[lo:hi]))
                band = tolerance * abs(level) + 0.5 * min_speed
                inside = np.abs(smooth[lo:hi] - level) <= band
                runs = _runs(inside)
                if not runs:
                    continue
                s, e = max(runs, key=lambda r: r[1] - r[0])
                s, e = s + lo, e + lo
                if e - s >= n_min + n_settle + n_tail:
                    found.append((s + n_settle, e - n_tail))
                queue += [(lo, s), (e, hi)]
    found.sort()
    return found


def log_motion(log: Any, cutoff: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time [s], velocity [m/s] and acceleration [m/s^2] of a log, zero phase.

    From ``position`` when the log has it (zero-phase derivatives, ``cutoff`` [Hz]), else from
    ``velocity``.
    """
    t = log.time_s
    if len(log) < 8:
        raise IdentificationError(f"{log.source}: {len(log)} samples are too few to identify")
    if "position" in log.columns:
        _, v, a = zero_phase_derivatives(t, log["position"], cutoff)
    elif "velocity" in log.columns:
        v = zero_phase_lowpass(log["velocity"], cutoff, sample_rate(t))
        a = np.gradient(v, t)
    else:
        log.require("position", command="to identify friction (or a velocity channel)")
        raise AssertionError  # pragma: no cover
    return t, v, a


def plateaus_of_log(
    log: Any,
    *,
    mass: float,
    area: float,
    atmospheric_pressure: float,
    segments: Any = None,
    drive: str = "auto",
    min_speed: float = 1e-3,
    min_duration: float = 0.5,
    settle: float = 0.3,
    tolerance: float = 0.04,
    cutoff: float = 20.0,
    max_variation: float = 0.06,
    rejected: list | None = None,
    trace: list | None = None,
) -> list[Plateau]:
    """Plateaus of one log with their friction ``drive - M a`` (see :func:`drive_force`).

    Parameters
    ----------
    log : Log
        Canonical channels.
    mass, area : float
        Moving mass M [kg] and piston area A [m^2].
    atmospheric_pressure : float
        P0 of the plant, for a chamber without a channel. [Pa]
    segments : list of (float, float), optional
        (start, stop) times [s since the first sample] to use instead of detecting them; they
        are taken as given (no settling time dropped, no steadiness test).
    min_speed, min_duration, settle, tolerance : float
        Plateau detection, see :func:`detect_plateaus`. [m/s, s, s, -]
    cutoff : float
        Zero-phase filter cutoff of the derivatives. [Hz]
    max_variation : float
        A detected plateau whose velocity varies by more than this fraction of its mean
        (std / |mean|: stick-slip, a velocity loop that does not hold the speed) is not steady
        and is left out; it is appended to ``rejected`` with its reason. [-]
    trace : list, optional
        Receives ``(source, time [s], velocity [m/s])`` of the log, for a plot of the sweep.
    """
    t, v, a = log_motion(log, cutoff)
    if trace is not None:
        trace.append((log.source, t, v))
    force, _ = drive_force(log, area, drive, atmospheric_pressure=atmospheric_pressure)
    friction = measured_friction(np.ascontiguousarray(force, dtype=np.float64), a, float(mass))
    if segments is None:
        # the steady test runs on the measured velocity, smoothed independently
        spans = detect_plateaus(
            t, v, min_speed=min_speed, min_duration=min_duration, settle=settle, tolerance=tolerance
        )
    else:
        spans = []
        for t0, t1 in segments:
            i0, i1 = int(np.searchsorted(t, t0)), int(np.searchsorted(t, t1))
            if not (0 <= t0 < t1) or i1 - i0 < 3:
                raise IdentificationError(
                    f"{log.source}: segment {t0:g}-{t1:g} s holds fewer than 3 samples (the log spans 0-{t[-1]:g} s)"
                )
            spans.append((i0, i1))
    rate = sample_rate(t)
    out = []
    for s, e in spans:
        plateau = Plateau(
            s,
            e,
            float(t[s]),
            float(t[e - 1]),
            float(v[s:e].mean()),
            float(v[s:e].std()),
            float(friction[s:e].mean()),
            float(friction[s:e].std()),
            float(np.sqrt(np.mean(a[s:e] ** 2))),
            log.source,
            ripple=ripple_quantiles(complementary_velocity(v[s:e], force[s:e], mass, cutoff, rate)),
        )
        ripple = plateau.velocity_std / abs(plateau.velocity)
        if segments is None and ripple > max_variation:
            if rejected is not None:
                rejected.append(
                    _left_out(
                        plateau, f"velocity ripple {100 * ripple:.3g} % of the mean (limit {100 * max_variation:g} %)"
                    )
                )
            continue
        out.append(plateau)
    return out


def _left_out(plateau: Plateau, reason: str) -> Plateau:
    from dataclasses import replace

    return replace(plateau, reason=reason)


#: a plateau whose friction is further than this fraction off the map through the others is an outlier
OUTLIER_FRACTION = 0.05


def friction_outliers(plateaus: list[Plateau], prior: Any) -> tuple[list[Plateau], list[Plateau]]:
    """Split plateaus into those whose friction agrees with their neighbours and the outliers.

    A robust fit of the static map (``soft_l1`` loss with a residual scale of 1 % of the median
    friction) runs through all plateaus; one whose friction lies more than
    :data:`OUTLIER_FRACTION` of its value and five robust standard deviations (1.4826 MAD) off
    that map is an outlier (a plateau the loop did not hold, a disturbance). Needs six plateaus
    or more; with fewer, or when the robust fit fails, none is judged.

    Returns
    -------
    (kept, outliers) : lists of Plateau
        The outliers carry their reason.
    """
    from lugretool.errors import LugretoolError
    from lugretool.identify.mapfit import fit_static_friction

    if len(plateaus) < 6:
        return list(plateaus), []
    v = np.array([p.velocity for p in plateaus])
    f = np.array([p.friction for p in plateaus])
    try:
        fit = fit_static_friction(
            v, f, prior=prior, loss="soft_l1", f_scale=max(0.01 * float(np.median(np.abs(f))), 1e-9)
        )
    except LugretoolError:
        return list(plateaus), []
    moving = v != 0.0
    residual = np.zeros_like(f)
    residual[moving] = fit.residuals
    mad = 1.4826 * float(np.median(np.abs(residual - np.median(residual))))
    kept, out = [], []
    for p, r in zip(plateaus, residual, strict=True):
        if abs(r) > OUTLIER_FRACTION * abs(p.friction) and abs(r) > 5.0 * mad:
            out.append(
                _left_out(
                    p,
                    f"friction {p.friction:.4g} N is {100 * abs(r) / abs(p.friction):.3g} % off the map "
                    f"through the other plateaus (limit {100 * OUTLIER_FRACTION:g} %)",
                )
            )
        else:
            kept.append(p)
    return kept, out


def segments_from_file(path: Path, sources: list[str]) -> dict[int, list[tuple[float, float]]]:
    """CSV with ``start`` and ``stop`` [s since each log's first sample] and an optional
    ``log`` column (file name or 0-based index of the log on the command line)."""
    import pandas as pd

    try:
        frame = pd.read_csv(path, sep=None, engine="python", comment="#")
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise LogError(f"cannot read segments file {path}: {err}") from None
    cols = {str(c).split("[")[0].strip().lower(): c for c in frame.columns}
    for name in ("start", "stop"):
        if name not in cols:
            raise LogError(
                f"segments file {path} has no column {name!r} (columns: "
                f"{', '.join(map(str, frame.columns))}); expected start, stop [s] "
                f"and optionally log"
            )
    out: dict[int, list[tuple[float, float]]] = {}
    names = [Path(s).name for s in sources]
    for row, (_, r) in enumerate(frame.iterrows()):
        index = 0
        if "log" in cols:
            key = str(r[cols["log"]]).strip()
            if key in names:
                index = names.index(key)
            elif key.isdigit() and int(key) < len(sources):
                index = int(key)
            else:
                raise LogError(f"segments file {path} row {row + 1}: log {key!r} is none of {', '.join(names)}")
        try:
            t0, t1 = float(r[cols["start"]]), float(r[cols["stop"]])
        except (TypeError, ValueError):
            raise LogError(f"segments file {path} row {row + 1}: start and stop must be numbers [s]") from None
        out.setdefault(index, []).append((t0, t1))
    return out
