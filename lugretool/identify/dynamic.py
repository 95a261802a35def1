"""Dynamic friction identification: sigma0 and sigma1 from pre-sliding displacement.

While the piston sticks, the force on it moves it only by the deflection of the bristles: up to
Fs/sigma0, with the transients at each force reversal damped by sigma1 (docs/model.md, eqs.
(1) and (7)-(10)). The fit simulates that displacement with the plant's own model, driven by the
*measured* force (A (p1 - p2) from the chamber pressures, or a force channel), and minimizes its
distance to the measured position; the static map, the mass and the area come from the base
plant and are not changed.

The measured force is the input and the position the output because, on a pneumatic bench, the
pressures give the force to a fraction of a newton while the position noise, seen through the
bristle stiffness, is worth about a newton: output error keeps the noise where it is, in the
output, and is unbiased. Driving LuGre by the measured motion instead would integrate the
position noise into the bristle state (the |v| z / g term drains it), biasing sigma0 low.

**Stick stretches** (:mod:`lugretool.identify.stretches`). A log is cut only where the piston
slides grossly (further than a few Fs/sigma0); each remaining stretch, whatever the shape of its
force programme, is simulated continuously from rest at the measured force (sigma0 z = F, v = 0),
leaves out its first :data:`BURN_IN` seconds (the start-up transient of a state that was not
quite at rest), and is compared piece by piece: each run of creep or ringing begins a new piece
whose mean offset is removed, so that the offset the force noise gives a creep cannot leak into
sigma0 and sigma1. A stretch whose force spans at least :data:`MIN_SWING` x Fs is pre-sliding
content; a log without any is "not determined".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._compat import renamed_keywords
from lugretool.errors import IdentificationError, LogError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.identify.inputs import per_log, read_logs
from lugretool.identify.lsqfit import FitIdentification, LogFit, fit_determined, parameter_lines, refuse_undetermined
from lugretool.identify.plantfile import base_setup, preset_note, write_fitted_plant
from lugretool.identify.presliding import BURN_IN as BURN_IN  # re-exported
from lugretool.identify.presliding import PARAMETERS, DynamicRecord, StickSegment, simulate_segment
from lugretool.identify.presliding import SUBSTEPS as SUBSTEPS  # re-exported
from lugretool.identify.results import UNITS, Estimate
from lugretool.identify.stretches import MIN_SWING, SLIP_FRACTION, stick_stretches
from lugretool.params import Setup

#: synthetic draws of the drive's noise that propagate it into the intervals
INPUT_NOISE_DRAWS = 32
#: a sample period may differ from the median one by this fraction
PERIOD_TOLERANCE = 0.01

REMEDY = {
    "sigma0": "record any force programme that loads the bristles by at least 0.2 Fs below break-away "
    "while the piston sticks (ramps, triangles, steps or sines; 'lugretool simulate --scenario presliding' "
    "shows one)",
    "sigma1": "add fast force changes below break-away that ring the bristles (steps of a few tenths of Fs "
    "in tens of milliseconds, or ramps of about Fs in 0.5 s)",
}


@dataclass(kw_only=True)
class DynamicIdentification(FitIdentification):
    """What :func:`identify_dynamic` found (and wrote)."""

    records: list[DynamicRecord]
    segments: list[StickSegment]

    def summary(self) -> str:
        lines = [f"base: {self.base}", *parameter_lines(self.parameters)]
        used = [s for s in self.segments if s.content]
        pieces = sum(len(s.pieces(self.records[s.log].period)) for s in used)
        lines.append(f"{len(used)} pre-sliding stretch(es) of {len(self.segments)} stick stretch(es) ({pieces} pieces)")
        if self.fit is not None:
            lines.append(
                f"rms residual {1e6 * self.fit.rms_residual:.3g} um, R^2 = {self.fit.r_squared:.6f}, "
                f"condition number {self.fit.condition_number:.3g}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        period = self.records[0].period if self.records else math.nan
        return {
            "sources": self.sources,
            "base": self.base,
            "parameters": [p.to_dict() for p in self.parameters],
            "segments": [s.to_dict(period) for s in self.segments],
            "rms_residual_m": None if self.fit is None else self.fit.rms_residual,
            "r_squared": None if self.fit is None else self.fit.r_squared,
            "condition_number": None if self.fit is None else self.fit.condition_number,
            "starts": [] if self.fit is None else self.fit.starts,
            "warnings": self.warnings,
        }


# ------------------------------------------------------------------------------ preparation


def uniform_period(time: np.ndarray, source: str) -> float:
    """The sample period of a uniformly sampled log. [s]"""
    if time.size < 3:
        raise LogError(f"{source}: {time.size} samples are too few")
    dt = np.diff(time)
    period = float(np.median(dt))
    worst = int(np.argmax(np.abs(dt - period)))
    if abs(dt[worst] - period) > PERIOD_TOLERANCE * period:
        raise LogError(
            f"{source}: sample {worst + 1} comes {dt[worst]:.6g} s after the one before, the median period is "
            f"{period:.6g} s (expected uniform sampling within {100 * PERIOD_TOLERANCE:g} %)"
        )
    return period


def prepare_record(log: Any, area: float, drive: str = "auto") -> DynamicRecord:
    """Position and the force driving the piston, from a :class:`~lugretool.logs.BenchLog`.

    ``drive``: ``auto`` (the force channel when the log has one, else the chamber pressures),
    ``pneumatic`` (A (p1 - p2)) or ``force`` (the force channel).
    """
    if drive not in ("auto", "pneumatic", "force"):
        raise UsageError(f"unknown drive {drive!r}; expected auto, pneumatic or force")
    log.require("position", command="to identify the dynamic friction")
    time = log.time_s
    period = uniform_period(time, log.source)
    use_force = drive == "force" or (drive == "auto" and "force" in log.columns)
    if use_force:
        log.require("force", command="with --drive force")
        force = np.array(log["force"], float)
        p1, p2 = force / area, np.zeros_like(force)
        text = "force channel"
    else:
        if "pressure_1" not in log.columns or "pressure_2" not in log.columns:
            raise LogError(
                f"{log.source}: identify dynamic needs the force on the piston: the channels pressure_1 "
                "and pressure_2, or a force channel (it has "
                f"{', '.join(log.columns) or 'none'}); without them fit the whole plant with identify greybox"
            )
        p1, p2 = np.array(log["pressure_1"], float), np.array(log["pressure_2"], float)
        force = area * (p1 - p2)
        text = "A (p1 - p2)"
    position = np.array(log["position"], float)
    for name, values in (("position", position), ("drive force", force)):
        if not np.all(np.isfinite(values)):
            i = int(np.flatnonzero(~np.isfinite(values))[0])
            raise LogError(f"{log.source}: {name} at sample {i} is not a number (expected finite values)")
    return DynamicRecord(log.source, period, time, position, p1, p2, force, text, area)


def plant_with(setup: Setup, sigma0: float, sigma1: float) -> Setup:
    """``setup`` with the bench friction's sigma0 [N/m] and sigma1 [N s/m] replaced."""
    friction = dataclasses.replace(setup.plant.friction, sigma0=float(sigma0), sigma1=float(sigma1))
    return setup.replace(plant=dataclasses.replace(setup.plant, friction=friction))


def segment_residuals(plant_vec: Any, records: Sequence[DynamicRecord], segments: Sequence[StickSegment]) -> np.ndarray:
    """Measured minus simulated displacement, each piece's mean removed, burn-in left out. [m]"""
    parts = []
    for seg in segments:
        record = records[seg.log]
        e = record.position[seg.start : seg.stop] - simulate_segment(plant_vec, record, seg)[0]
        parts += [e[a:b] - e[a:b].mean() for a, b in seg.pieces(record.period)]
    return np.concatenate(parts) if parts else np.zeros(0)


def fit_dynamic_friction(
    records: Sequence[DynamicRecord], base: Setup, segments: Sequence[StickSegment]
) -> tuple[LogFit | None, list[Estimate]]:
    """Fit sigma0 and sigma1 on the pre-sliding ``segments``; the static map, mass and area of
    ``base`` are kept. Returns the fit (None without content) and one entry per parameter."""
    from lugretool.control import plant_vector

    friction = base.plant.friction
    priors = [friction.sigma0, friction.sigma1]
    used = [s for s in segments if s.content]
    if not used:
        reason = (
            f"the logs hold no pre-sliding content (no stretch between slides, speed below "
            f"{SLIP_FRACTION:g} vs = {SLIP_FRACTION * friction.stribeck_velocity:.3g} m/s apart from creep, "
            f"in which the force spans {MIN_SWING:g} Fs = {MIN_SWING * friction.static_friction:.3g} N)"
        )
        nan2 = (math.nan, math.nan)
        return None, [
            Estimate(n, p, UNITS[n], ci95=nan2, identified=False, reason=reason, prior=p)
            for n, p in zip(PARAMETERS, priors, strict=True)
        ]
    vector = plant_vector(base.plant)
    parts = []
    for seg in used:
        record = records[seg.log]
        y = record.position[seg.start : seg.stop]
        parts += [y[a:b] - y[a:b].mean() for a, b in seg.pieces(record.period)]
    data = np.concatenate(parts)
    variance = float(np.mean(data**2))

    def residual(values: np.ndarray) -> np.ndarray:
        return segment_residuals(vector._replace(sigma0=values[0], sigma1=values[1]), records, used)

    def extra(values: np.ndarray, jac: np.ndarray, free: list[int]) -> np.ndarray:
        return input_noise_covariance(vector._replace(sigma0=values[0], sigma1=values[1]), records, used, jac)

    fit = fit_determined(
        residual, PARAMETERS, priors, [UNITS[n] for n in PARAMETERS], variance, extra=extra, correlated=True
    )
    return fit, fit.parameters


def noise_level(values: np.ndarray) -> float:
    """White measurement noise of a smooth signal: 1.4826 MAD of its second differences / sqrt(6)."""
    d2 = np.diff(values, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0)) if d2.size else 0.0


def input_noise_covariance(
    plant_vec: Any, records: Sequence[DynamicRecord], segments: Sequence[StickSegment], jacobian: np.ndarray
) -> np.ndarray:
    """Covariance of the log-parameters due to the noise of the measured drive. (k, k)

    The simulated displacement is driven by a measured, hence noisy, force, and s^2 (J^T J)^-1
    counts only the position noise. Each of :data:`INPUT_NOISE_DRAWS` draws adds white noise of
    the drive's own level (:func:`noise_level` of each pressure) and moves the optimum by the
    Gauss-Newton step -(J^T J)^-1 J^T (r_draw - r); the mean outer product of those steps is
    the covariance the measured noise gives the estimate.
    """
    rng = np.random.default_rng(0)
    base = segment_residuals(plant_vec, records, segments)
    solve = np.linalg.pinv(jacobian)
    levels = [(noise_level(r.pressure_1), noise_level(r.pressure_2)) for r in records]
    steps = []
    for _ in range(INPUT_NOISE_DRAWS):
        noisy = []
        for record, (n1, n2) in zip(records, levels, strict=True):
            p1 = record.pressure_1 + n1 * rng.standard_normal(record.pressure_1.size)
            p2 = record.pressure_2 + (n2 * rng.standard_normal(record.pressure_2.size) if n2 > 0 else 0.0)
            force = record.area * (p1 - p2)
            noisy.append(dataclasses.replace(record, pressure_1=p1, pressure_2=p2, force=force))
        steps.append(-solve @ (segment_residuals(plant_vec, noisy, segments) - base))
    d = np.asarray(steps)
    return d.T @ d / d.shape[0]


def _log_record(task: Any) -> tuple[DynamicRecord, list[StickSegment]]:
    """The record of one log and its stick stretches (one task of :func:`identify_dynamic`)."""
    log, index, area, drive, friction = task
    record = prepare_record(log, area, drive)
    return record, stick_stretches(record, index, friction)


# ------------------------------------------------------------------------------ library entry


@renamed_keywords(plant_file="plant", preset_name="preset")
def identify_dynamic(
    logs: Sequence[str | Path],
    mapping: Any = None,
    *,
    out: str | Path | None = None,
    plant: str | Path | None = None,
    preset: str = "sobczyk2016",
    drive: str = "auto",
    keep_undetermined: bool = False,
    scheduler: str = SERIAL,
    workers: int | None = None,
) -> DynamicIdentification:
    """Identify sigma0 and sigma1 from pre-sliding logs and write a plant file.

    The report is written by :func:`lugretool.report.dynamicreport.write_dynamic_report` from
    the result (or from the ``result`` of the :class:`~lugretool.errors.IdentificationError`
    raised when the fit refuses).

    Parameters
    ----------
    logs : list of paths
        Bench logs (CSV/TSV/TXT, Parquet, MCAP) with position and the chamber pressures (or a
        force channel), uniformly sampled.
    mapping : optional
        Channel mapping for :func:`lugretool.logs.read_log`.
    out : path, optional
        Plant file to write: the base with sigma0 and sigma1 replaced where determined.
    plant : path, optional
        Base plant (static map, mass, area and every value not identified); else the logs' own
        parameters, else ``preset``.
    preset : str
        Built-in parameter set of the base when neither ``plant`` nor the logs give one.
    drive : str
        ``auto``, ``pneumatic`` or ``force``: see :func:`prepare_record`.
    keep_undetermined : bool
        Write the plant file even when a parameter is not determined (it keeps its prior).
    scheduler : str
        Where each log is read and prepared (its record and stick stretches), one task per log:
        ``serial`` (the default, in this process), ``local`` or ``tcp://HOST:PORT`` (see
        :func:`lugretool.executor.executor`; one log always runs in this process). The joint
        fit runs here; the result is the same on every scheduler.
    workers : int, optional
        Worker threads of the local cluster (default: the cores).

    Raises
    ------
    IdentificationError
        When a parameter is not determined and ``keep_undetermined`` is False; the message names
        each one, why, and what data would determine it. No plant file is written then; its
        ``result`` holds the fit, for a report.
    """
    names_in = [str(p) for p in logs]
    if not names_in:
        raise UsageError("give at least one log")
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(names_in), threads=True) as ex:
        logs, notes = read_logs(names_in, mapping, ex)
        origin, more = base_setup(logs, plant, preset)
        notes += more + preset_note(origin)
        base, base_text = origin.setup, origin.description
        area, friction = base.plant.cylinder.area, base.plant.friction
        tasks = [(log, i, area, drive, friction) for i, log in enumerate(logs)]
        prepared = per_log(ex, _log_record, tasks, names_in)
    records = [record for record, _ in prepared]
    segments = [segment for _, found in prepared for segment in found]
    fit, parameters = fit_dynamic_friction(records, base, segments)
    values = {p.name: p.value for p in parameters}
    setup = plant_with(base, values["sigma0"], values["sigma1"])
    result = DynamicIdentification(
        sources=names_in,
        base=base_text,
        setup=setup,
        prior=base,
        records=records,
        segments=segments,
        fit=fit,
        parameters=parameters,
        warnings=notes,
    )
    try:
        refuse_undetermined(parameters, keep_undetermined, lambda p: REMEDY[p.name], result.warnings)
    except IdentificationError as err:
        err.result = result  # for a report of the refusal
        raise
    if out is not None:
        keys = [f"friction.{p.name}" for p in parameters]
        result.files.append(write_fitted_plant(setup, Path(out), "dynamic", names_in, parameters, keys, origin))
    return result
