"""Grey-box fit of recorded runs: named plant parameters from the runs' command-driven prediction.

Each recorded run's plant is driven by the run's *recorded* valve command, delayed by the loop
delay, with no controller, over segments of 0.1 s reset to the recorded position and pressures
(:mod:`lugretool.identify.prediction`; velocity, bristle state and spool carried over). The
named plant parameters (their TOML names, e.g. ``friction.sigma0`` or ``valve.fill_1.max_flow``;
a bare name such as ``sigma0`` when it is unique) are fitted, jointly over all logs, to the
recorded position and chamber pressures, each channel weighted by its white-noise level, one
parameter at a time (the most sensitive first) and then jointly. ``sensors.loop_delay``, an
integer, is profiled: the other parameters are fitted at each delay near the best one.

A parameter the prediction does not respond to is "not determined" without a fit. Intervals
are the cluster (block) jackknife sandwich of the prediction-error scores over blocks of 0.5 s
(:func:`lugretool.identify.lsqfit.block_covariance`); the refusal rules are those of every fit
(:mod:`lugretool.identify.determinacy`), and fewer than :data:`MIN_BLOCKS` blocks give no
interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._compat import renamed_keywords
from lugretool.errors import IdentificationError, LogError, LugretoolError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.identify.inputs import per_log, read_logs
from lugretool.identify.lsqfit import (
    FitIdentification,
    LogFit,
    autocorrelation_time,
    fit_determined,
    fit_log_parameters,
    parameter_lines,
    refuse_undetermined,
)
from lugretool.identify.plantfile import base_setup, preset_note, write_fitted_plant
from lugretool.identify.prediction import (
    CHANNELS,
    PredictionRun,
    prepare_prediction,
    residual_blocks,
    safe_residuals,
)
from lugretool.identify.results import Estimate
from lugretool.params import PLANT_GROUPS, Setup, checked_log_parameters, flatten, setup_from_dict, setup_to_dict

#: scenario names of logs written by lugretool and the loop each ran (when the log does not say);
#: kind 2 (the valve test) holds the piston
SCENARIO_KINDS = {"tracking": 0, "friction-sweep": 1, "valve-test": 2, "presliding": 3}
_KINDS = (0, 1, 2, 3)
#: the integer plant parameter that is profiled, not fitted
DELAY_KEY = "sensors.loop_delay"
#: largest loop delay the profile tries [control periods]
MAX_DELAY = 10
#: chi-square quantile (95 %, one degree of freedom) by which both neighbours of the best
#: delay must be worse, after dividing by the residuals' autocorrelation time
DELAY_CHI2 = 3.84
#: fewest blocks of the interval's sandwich for an interval
MIN_BLOCKS = 20
#: relative change of a parameter that must change the prediction for it to be fitted
RESPONSE_STEP = 0.01

#: what data determine a greybox parameter
GREYBOX_REMEDY = (
    "record runs whose position or pressures depend on it "
    "(e.g. reversals and stops for friction, fast pressure transients for the valve)"
)


@dataclass(kw_only=True)
class GreyboxIdentification(FitIdentification):
    """What :func:`identify_greybox` found (and wrote)."""

    names: list[str]
    runs: list[PredictionRun]
    fit: LogFit
    delay: int  #: loop delay of the fit (profiled or the base's) [control periods]
    #: weighted sum of squares at each delay profiled, delay -> value [-]
    delay_profile: dict[int, float]

    def summary(self) -> str:
        lines = [f"base: {self.base}", *parameter_lines(self.parameters)]
        lines.append(
            f"rms weighted residual {self.fit.rms_residual:.4g}, R^2 = {self.fit.r_squared:.6f}, "
            f"condition number {self.fit.condition_number:.3g}"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "sources": self.sources,
            "base": self.base,
            "parameters": [p.to_dict() for p in self.parameters],
            "rms_weighted_residual": self.fit.rms_residual,
            "r_squared": self.fit.r_squared,
            "condition_number": self.fit.condition_number,
            "loop_delay": self.delay,
            "delay_profile": {str(k): v for k, v in sorted(self.delay_profile.items())},
            "starts": self.fit.starts,
            "scales": [{"source": r.source, **r.scales} for r in self.runs],
            "warnings": self.warnings,
        }


def resolve_names(setup: Setup, names: Sequence[str]) -> list[tuple[str, str]]:
    """(TOML key, unit) of each name: a dotted plant key, or a bare name that ends one key.

    Raises
    ------
    UsageError
        If a name is unknown, ambiguous, not a number, or given twice.
    """
    rows = {key: (value, unit) for key, value, unit in flatten(setup, PLANT_GROUPS)}
    out: list[tuple[str, str]] = []
    for raw in names:
        name = raw.strip()
        if name in rows:
            key = name
        else:
            matches = [k for k in rows if k.endswith("." + name)]
            if len(matches) != 1:
                what = "is ambiguous: " + ", ".join(matches) if matches else "is no plant parameter"
                raise UsageError(f"--fit {name!r} {what} (plant parameters: {', '.join(rows)})")
            key = matches[0]
        value = rows[key][0]
        if key != DELAY_KEY and (isinstance(value, bool) or not isinstance(value, float)):
            raise UsageError(f"--fit {name!r}: {key} = {value!r} is not a number that can be fitted")
        if key in [k for k, _ in out]:
            raise UsageError(f"--fit names {key} twice")
        out.append((key, rows[key][1]))
    if not out:
        raise UsageError("--fit needs at least one parameter name, e.g. --fit sigma0,valve.fill_1.max_flow")
    return out


def with_values(setup: Setup, keys: Sequence[str], values: Sequence[float] | np.ndarray) -> Setup:
    """``setup`` with the plant parameters ``keys`` set to ``values`` (validated; the loop
    delay rounded to its integer)."""
    data = setup_to_dict(setup, PLANT_GROUPS)
    for key, value in zip(keys, values, strict=True):
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node[part]
        node[parts[-1]] = int(round(float(value))) if key == DELAY_KEY else float(value)
    return setup_from_dict(data, setup, "the grey-box fit")


def prepare_run(log: Any, base: Setup, controller_file: str | Path | None = None) -> PredictionRun:
    """The setup (the log's control period) and segments that predict ``log`` on ``base``'s plant.

    Raises
    ------
    LogError
        If the log has no valve command or position, carries no controller and none is given,
        or is not sampled once per control period.
    """
    from lugretool.identify.dynamic import uniform_period
    from lugretool.params import load_setup

    log.require("position", command="for a grey-box fit")
    log.require("valve_command", command="for a grey-box fit (the prediction is driven by the recorded command)")
    carried = {k: v for k, v in checked_log_parameters(log, base).items() if k in ("controller", "simulation")}
    setup = setup_from_dict(carried, base, f"{log.source} parameters") if carried else base
    if controller_file is not None:
        setup = load_setup(controller_file, base=setup)
        setup = setup.replace(plant=base.plant)
    elif "controller" not in carried:
        raise LogError(
            f"{log.source} carries no controller parameters: give the controller that ran it with --controller"
        )
    run = (log.parameters or {}).get("run", {}) or {}
    kind = run.get("kind")
    if kind is None:
        kind = SCENARIO_KINDS.get(run.get("scenario", "tracking"), 0)
    if isinstance(kind, bool) or kind not in _KINDS:
        raise LogError(f"{log.source}: run kind {kind!r} is none of {list(_KINDS)}")
    period = uniform_period(log.time_s, log.source)
    control = setup.controller.control_period
    if abs(period - control) > 1e-6 * control:
        raise LogError(
            f"{log.source}: samples every {period:.6g} s, but the controller's control period is {control:.6g} s "
            "(the prediction runs on the control grid; expected one sample per control period)"
        )
    command = np.array(log["valve_command"], float)
    if not np.all(np.isfinite(command)):
        row = int(np.flatnonzero(~np.isfinite(command))[0])
        raise LogError(f"{log.source}: valve_command is not finite at row {row} (expected a normalized command)")
    channels = {name: np.array(log[name], float) for name in CHANNELS if name in log.columns}
    return prepare_prediction(log.source, setup, command, channels, blocked=int(kind) == 2)


def _log_run(task: Any) -> PredictionRun:
    """:func:`prepare_run` of one log (one task of :func:`identify_greybox`)."""
    log, base, controller_file = task
    return prepare_run(log, base, controller_file)


def _not_determined(name: str, unit: str, prior: float, reason: str, fitted: float = math.nan) -> Estimate:
    return Estimate(name, prior, unit, identified=False, reason=reason, prior=prior, fitted=fitted)


def _responds(residual: Callable[[np.ndarray], np.ndarray], values: np.ndarray) -> np.ndarray:
    """How much the weighted residuals move when each value moves by :data:`RESPONSE_STEP`
    (0 where the prediction does not depend on it, NaN where it fails). [-]"""
    base = residual(values)
    out = np.zeros(values.size)
    for i in range(values.size):
        moved = values.copy()
        moved[i] *= 1.0 + RESPONSE_STEP
        change = residual(moved) - base
        out[i] = float(np.linalg.norm(change)) if np.all(np.isfinite(change)) else math.nan
    return out


def _staged(
    residual: Callable[[np.ndarray], np.ndarray], keys: list[str], start: np.ndarray, order: Sequence[int]
) -> np.ndarray:
    """A joint fit's start: each parameter fitted alone in turn (``order``), the others held.
    A joint fit from far off can fall into another valley; one at a time it does not."""
    values = start.copy()
    for i in order:

        def alone(v: np.ndarray, i: int = i) -> np.ndarray:
            full = values.copy()
            full[i] = v[0]
            return residual(full)

        try:
            fit = fit_log_parameters(alone, [keys[i]], [start[i]], [""], 1.0, starts=[[values[i]]], max_nfev=30)
        except IdentificationError:
            continue
        values[i] = fit.parameters[0].fitted
    return values


def _sum_of_squares(r: np.ndarray) -> float:
    return float(r @ r) if np.all(np.isfinite(r)) else math.inf


def _plain_fit(r: np.ndarray, data_variance: float) -> LogFit:
    """A :class:`LogFit` of no continuous parameter (the loop delay alone)."""
    n = r.size
    return LogFit(
        [],
        r,
        np.zeros((n, 0)),
        0.5 * _sum_of_squares(r),
        float(np.sqrt(np.mean(r**2))) if n else math.nan,
        math.nan,
        1.0 - float(r @ r) / (n * data_variance) if data_variance > 0 else math.nan,
        np.zeros((0, 3)),
    )


def _delay_estimate(profile: dict[int, float], best: int, tau: float, prior: int, unit: str) -> Estimate:
    """The loop delay from its profile: determined when both neighbours of ``best`` (within
    0..:data:`MAX_DELAY`) are worse by :data:`DELAY_CHI2` over the autocorrelation time ``tau``;
    its interval the delays within that of the best."""
    within = [d for d, c in profile.items() if (c - profile[best]) / tau <= DELAY_CHI2]
    ci = (float(min(within)), float(max(within)))
    if len(within) > 1:
        reason = f"delays {', '.join(str(d) for d in sorted(within))} fit alike"
        return Estimate(
            DELAY_KEY, float(prior), unit, ci95=ci, identified=False, reason=reason, prior=prior, fitted=best
        )
    return Estimate(DELAY_KEY, float(best), unit, std_error=0.0, ci95=ci, prior=prior, fitted=best)


@renamed_keywords(plant_file="plant", preset_name="preset", controller_file="controller")
def identify_greybox(
    logs: Sequence[str | Path],
    fit: Sequence[str],
    mapping: Any = None,
    *,
    out: str | Path | None = None,
    plant: str | Path | None = None,
    controller: str | Path | None = None,
    preset: str = "sobczyk2016",
    keep_undetermined: bool = False,
    scheduler: str = SERIAL,
    workers: int | None = None,
) -> GreyboxIdentification:
    """Fit the plant parameters ``fit`` (TOML names) to recorded runs by predicting them from their commands.

    Parameters
    ----------
    logs : list of paths
        Recorded runs (MCAP, CSV, Parquet) with the valve command, the position and, where
        recorded, the pressures; each carries its controller (its control period is the
        samples'; logs from ``lugretool simulate`` do) or ``controller`` gives it.
    fit : list of str
        Plant parameters to fit, e.g. ``["sigma0", "valve.fill_1.max_flow"]``;
        ``sensors.loop_delay`` (an integer) is profiled over 0..:data:`MAX_DELAY`.
    mapping : optional
        Channel mapping for :func:`lugretool.logs.read_log`.
    out : path, optional
        Plant file to write. The report is written by
        :func:`lugretool.report.dynamicreport.write_greybox_report` from the result.
    plant : path, optional
        Base plant (start values and every value not fitted); else the first log's parameters,
        else ``preset``.
    preset : str
        Built-in parameter set of the base when neither ``plant`` nor the logs give one.
    controller : path, optional
        Controller that ran the logs (instead of theirs).
    keep_undetermined : bool
        Write the plant file even when a parameter is not determined (it keeps its prior).
    scheduler : str
        Where each log is read and prepared for its prediction (:func:`prepare_run`: the
        setup, command, segments and noise levels), one task per log: ``serial`` (the
        default, in this process), ``local`` or ``tcp://HOST:PORT`` (see
        :func:`lugretool.executor.executor`; one log always runs in this process). The fit and
        every prediction it asks for run here: the optimizer's evaluations come one after
        another, each predicting every run once, and sending them to the workers would add
        a round trip (and the wait for the slowest run) to every evaluation. The result is the
        same on every scheduler.
    workers : int, optional
        Worker threads of the local cluster (default: the cores).

    Raises
    ------
    IdentificationError
        When a parameter is not determined and ``keep_undetermined`` is False (nothing is
        written; its ``result`` holds the fit, for a report).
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
        resolved = resolve_names(base, list(fit))
        runs = per_log(ex, _log_run, [(log, base, controller) for log in logs], names_in)
    keys = [k for k, _ in resolved]
    units = dict(resolved)
    table = {k: v for k, v, _ in flatten(base, PLANT_GROUPS)}
    names = [k for k in keys if k != DELAY_KEY]
    priors = np.array([float(table[k]) for k in names])
    prior_delay = int(base.plant.sensors.loop_delay)
    size = sum(r.size for r in runs)
    blocks = residual_blocks(runs)
    count = int(np.unique(blocks).size)
    centred = np.concatenate([(v - v.mean()) / r.scales[name] for r in runs for name, v in r.measured.items()])
    variance = float(np.mean(centred**2))

    def residual_at(delay: int) -> Callable[[np.ndarray], np.ndarray]:
        def residual(values: np.ndarray) -> np.ndarray:
            try:
                plant = with_values(base, names, values)
            except LugretoolError:  # an invalid record
                return np.full(size, np.inf)
            return safe_residuals(plant, runs, delay)

        return residual

    estimates: dict[str, Estimate] = {}
    response = _responds(residual_at(prior_delay), priors) if names else np.zeros(0)
    for j, name in enumerate(names):
        if response[j] == 0.0:
            estimates[name] = _not_determined(
                name, units[name], float(priors[j]), "the prediction does not depend on it at the base's values"
            )
    free = [j for j in range(len(names)) if names[j] not in estimates]
    free_names = [names[j] for j in free]

    def partial_at(delay: int) -> Callable[[np.ndarray], np.ndarray]:
        residual = residual_at(delay)

        def partial(values: np.ndarray) -> np.ndarray:
            full = priors.copy()
            full[free] = values
            return residual(full)

        return partial

    def evaluate(delay: int, start: np.ndarray) -> LogFit:
        if not free:
            return _plain_fit(residual_at(delay)(priors), variance)
        if delay != best and DELAY_KEY in keys:  # a neighbour of the best delay: a failure is a poor fit
            try:
                return fit_at(delay, start)
            except IdentificationError:
                return _plain_fit(np.full(size, np.inf), variance)
        return fit_at(delay, start)

    def fit_at(delay: int, start: np.ndarray) -> LogFit:
        return fit_determined(
            partial_at(delay),
            free_names,
            [float(v) for v in priors[free]],
            [units[n] for n in free_names],
            variance,
            starts=[start],
            blocks=blocks,
        )

    best = prior_delay
    if DELAY_KEY in keys:  # a coarse profile at the base's values, then fits near its minimum
        coarse = {d: _sum_of_squares(residual_at(d)(priors)) for d in range(MAX_DELAY + 1)}
        best = min(coarse, key=lambda d: coarse[d])
    start = priors[free]
    if len(free) > 1:  # one at a time, the most sensitive first, then jointly
        order = sorted(range(len(free)), key=lambda i: -np.nan_to_num(response[free[i]], nan=np.inf))
        start = _staged(partial_at(best), free_names, start, order)
    fits = {best: evaluate(best, start)}
    while DELAY_KEY in keys:
        here = np.array([p.fitted for p in fits[best].parameters]) if free else start
        for d in (best - 1, best + 1):
            if 0 <= d <= MAX_DELAY and d not in fits:
                fits[d] = evaluate(d, here)
        lowest = min(fits, key=lambda d: fits[d].cost)
        if lowest == best:
            break
        best = lowest
    result_fit = fits[best]
    profile = {d: 2.0 * f.cost for d, f in fits.items()}
    for p in result_fit.parameters:
        estimates[p.name] = p
    if count < MIN_BLOCKS:
        for name in free_names:
            p = estimates[name]
            if p.identified:
                estimates[name] = _not_determined(
                    name,
                    p.unit,
                    p.prior,
                    f"{count} blocks of 0.5 s are too few for an interval (at least {MIN_BLOCKS}: record longer runs)",
                    p.fitted,
                )
    if DELAY_KEY in keys:
        tau = autocorrelation_time(result_fit.residuals)
        estimates[DELAY_KEY] = _delay_estimate(profile, best, tau, prior_delay, units[DELAY_KEY])
    parameters = [estimates[k] for k in keys]
    setup = with_values(base, keys, [p.value for p in parameters])
    result = GreyboxIdentification(
        sources=names_in,
        base=base_text,
        names=free_names,
        setup=setup,
        prior=base,
        runs=runs,
        fit=result_fit,
        parameters=parameters,
        warnings=notes,
        delay=int(setup.plant.sensors.loop_delay) if DELAY_KEY in keys else best,
        delay_profile=profile,
    )
    try:
        refuse_undetermined(result.parameters, keep_undetermined, lambda p: GREYBOX_REMEDY, result.warnings)
    except IdentificationError as err:
        err.result = result  # for a report of the refusal
        raise
    if out is not None:
        result.files.append(write_fitted_plant(setup, Path(out), "greybox", names_in, result.parameters, keys, origin))
    return result
