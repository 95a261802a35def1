"""The servovalve's spool dynamics and the loop delay from blocked-piston valve tests.

After the static flow fit (:mod:`lugretool.identify.valvefit`), the chamber pressures of each
valve test are predicted from its recorded command (:mod:`lugretool.identify.prediction`, the
simulator's own plant step, piston held) with the fitted flows, over segments of
:data:`HORIZON`, reset to the recorded pressures: over a short horizon the flows' small error
(a fraction of a percent of qmax) does not integrate into kPa, and the spool's lag does show.
Only the samples within :data:`WINDOW` after each fast command change are compared, where the
spool's lag and the loop delay dominate; each window is one block of the interval's sandwich.

The loop delay is profiled over 0..:data:`MAX_DELAY` (a coarse profile over the frequency at
damping 0.7 for each delay, then the frequency and damping fitted at the best delay and its
neighbours). The spool is determined only when all of these hold, otherwise the base is kept
(an instant valve, typically) with a note:

- at least :data:`MIN_CHANGES` fast command changes (:func:`fast_changes`);
- a spool of the coarse profile predicts them better than an instant valve;
- both neighbours of the best delay worse by :data:`DELAY_CHI2` (after the residuals'
  autocorrelation time);
- the frequency's and the damping's intervals pass the rules of every fit
  (:mod:`lugretool.identify.determinacy`), and the frequency's upper end lies below
  :data:`RESOLVABLE` times the sample rate.

A slow programme (steps filtered, ramps) cannot tell a spool lag from an error of the static
flows: the rules refuse it on the first count, before any fit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError
from lugretool.identify.lsqfit import autocorrelation_time, fit_log_parameters
from lugretool.identify.prediction import PredictionRun, prepare_prediction, safe_residuals
from lugretool.identify.results import Estimate
from lugretool.params import Setup

#: a command change at least this large within one sample is a fast change [-]
FAST_CHANGE = 0.02
#: ... when the command then holds (within :data:`HOLD_TOLERANCE`) this long [s]
HOLD = 0.02
HOLD_TOLERANCE = 0.005
#: ... and both chambers' normalized pressures lie within this range at the change
PRESSURE_RANGE = (0.03, 0.97)
#: samples compared after each fast change [s]
WINDOW = 0.03
#: segment length: pressures reset to the record this often [s]
HORIZON = 0.01
#: fewest fast changes that can determine the spool
MIN_CHANGES = 20
#: largest loop delay profiled [samples]
MAX_DELAY = 4
#: chi-square quantile (95 %, 1 degree of freedom) both neighbours of the best delay must lose by
DELAY_CHI2 = 3.84
#: a spool frequency is resolved when its interval's upper end is below this share of the sample rate
RESOLVABLE = 0.3
#: frequencies of the coarse profile [Hz]
COARSE_FREQUENCIES = (10.0, 17.0, 28.0, 45.0, 75.0, 125.0, 210.0, 400.0)
#: damping of the coarse profile and start of the fit [-]
START_DAMPING = 0.7
#: the plant keys of the spool fit
SPOOL_KEYS = ("valve.spool_frequency", "valve.spool_damping")
DELAY_KEY = "sensors.loop_delay"

#: what data determine the spool's dynamics
SPOOL_HINT = (
    "record fast command steps between open-valve levels with the pressures mid-range (lugretool simulate "
    "--scenario valve-test appends such a block: 192 steps held 20 ms)"
)


@dataclass
class SpoolFit:
    """What :func:`fit_spool` found: the spool's frequency [Hz] and damping [-] and the loop
    delay [control periods], whether the data determine them, and why not."""

    parameters: list[Estimate]
    changes: int  #: fast command changes of the logs
    identified: bool
    reason: str = ""
    #: weighted sum of squares of the fit at each delay tried [-]
    delay_profile: dict[int, float] = field(default_factory=dict)

    def line(self) -> str:
        """One line for a summary or a note."""
        if not self.identified:
            return f"spool dynamics not determined ({self.reason}): kept the base's"
        return "spool: " + ", ".join(
            f"{p.name.split('.')[-1]} {p.value:.4g} {p.unit} (95 % CI {p.ci95[0]:.4g} .. {p.ci95[1]:.4g})"
            for p in self.parameters
        )


def fast_changes(command: np.ndarray, pressures: Sequence[np.ndarray], period: float) -> np.ndarray:
    """Samples at which the command jumps by :data:`FAST_CHANGE` or more within one sample and then
    holds :data:`HOLD`, both normalized pressures (``pressures``, [-]) within
    :data:`PRESSURE_RANGE`."""
    u = np.asarray(command, float)
    hold = max(1, int(round(HOLD / period)))
    jumps = np.flatnonzero(np.abs(np.diff(u)) >= FAST_CHANGE) + 1
    low, high = PRESSURE_RANGE
    kept = []
    for k in jumps:
        if k + hold > u.size or np.max(np.abs(u[k : k + hold] - u[k])) > HOLD_TOLERANCE:
            continue
        if all(low <= p[k] <= high for p in pressures):
            kept.append(k)
    return np.asarray(kept, dtype=np.int64)


def spool_run(source: str, setup: Setup, command: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> PredictionRun:
    """A valve test prepared for :func:`fit_spool`: segments of :data:`HORIZON`, the windows
    after each fast change compared, one block each."""
    period = setup.controller.control_period
    run = prepare_prediction(
        source,
        setup,
        command,
        {"pressure_1": p1, "pressure_2": p2},
        blocked=True,
        horizon=HORIZON,
    )
    air = setup.plant.air
    span = air.supply_pressure - air.atmospheric_pressure
    changes = fast_changes(command, [(p - air.atmospheric_pressure) / span for p in (p1, p2)], period)
    n = run.command.size
    window = np.zeros(n, bool)
    width = max(2, int(round(WINDOW / period)))
    for k in changes:
        window[k : k + width] = True
    keep = run.keep & window
    owner = np.searchsorted(changes, np.arange(n), side="right") - 1
    # the plant is stepped from the reset before each window to its end; elsewhere the spool only
    active = window.copy()
    for k in changes:
        first = run.starts[np.searchsorted(run.starts, k, side="right") - 1]
        active[first:k] = True
    return dataclasses.replace(run, keep=keep, blocks=owner[keep], active=active)


def _with(setup: Setup, frequency: float, damping: float, delay: int | None = None) -> Setup:
    valve = dataclasses.replace(setup.plant.valve, spool_frequency=float(frequency), spool_damping=float(damping))
    plant = dataclasses.replace(setup.plant, valve=valve)
    if delay is not None:
        plant = dataclasses.replace(plant, sensors=dataclasses.replace(plant.sensors, loop_delay=int(delay)))
    return setup.replace(plant=plant)


def fit_spool(runs: list[PredictionRun], setup: Setup, changes: int) -> SpoolFit:
    """The spool's frequency and damping and the loop delay of ``setup`` (its fitted flows)
    from the valve tests ``runs`` (:func:`spool_run`) with ``changes`` fast changes in all."""
    prior = setup.plant
    units = {"valve.spool_frequency": "Hz", "valve.spool_damping": "1", DELAY_KEY: "periods"}
    priors = {
        "valve.spool_frequency": prior.valve.spool_frequency,
        "valve.spool_damping": prior.valve.spool_damping,
        DELAY_KEY: float(prior.sensors.loop_delay),
    }

    def refused(reason: str, profile: dict[int, float] | None = None, fitted: Any = None) -> SpoolFit:
        values = fitted or {}
        estimates = [
            Estimate(
                k,
                priors[k],
                units[k],
                identified=False,
                reason=reason,
                prior=priors[k],
                fitted=values.get(k, math.nan),
            )
            for k in (*SPOOL_KEYS, DELAY_KEY)
        ]
        return SpoolFit(estimates, changes, False, reason, profile or {})

    if changes < MIN_CHANGES:
        return refused(f"{changes} fast command changes, at least {MIN_CHANGES} needed")
    size = sum(r.size for r in runs)
    if size == 0:
        return refused("no samples after the fast command changes")
    blocks = np.concatenate([np.tile(r.blocks + 10**6 * i, len(r.measured)) for i, r in enumerate(runs)])
    centred = np.concatenate(
        [(v[r.keep] - v[r.keep].mean()) / r.scales[name] for r in runs for name, v in r.measured.items()]
    )
    variance = float(np.mean(centred**2))

    def residual_at(delay: int) -> Any:
        def residual(values: np.ndarray) -> np.ndarray:
            try:
                trial = _with(setup, values[0], values[1])
            except Exception:  # an invalid record: the optimizer steps back
                return np.full(size, np.inf)
            return safe_residuals(trial, runs, delay)

        return residual

    def squares(r: np.ndarray) -> float:
        return float(r @ r) if np.all(np.isfinite(r)) else math.inf

    coarse: dict[int, tuple[float, float]] = {}
    for d in range(MAX_DELAY + 1):
        costs = [squares(residual_at(d)(np.array([f, START_DAMPING]))) for f in COARSE_FREQUENCIES]
        i = int(np.argmin(costs))
        coarse[d] = (costs[i], COARSE_FREQUENCIES[i])
    best = min(coarse, key=lambda d: coarse[d][0])
    instant = min(squares(residual_at(d)(np.array([math.inf, START_DAMPING]))) for d in range(MAX_DELAY + 1))
    if instant <= coarse[best][0]:
        low, high = COARSE_FREQUENCIES[0], COARSE_FREQUENCIES[-1]
        return refused(f"an instant valve predicts the pressures as well as a spool of {low:g}-{high:g} Hz")
    fits = {}

    def fit_at(d: int, start: Sequence[float]) -> Any:
        return fit_log_parameters(
            residual_at(d),
            list(SPOOL_KEYS),
            [coarse[d][1], START_DAMPING],
            ["Hz", "1"],
            variance,
            starts=[start],
            blocks=blocks,
        )

    try:
        fits[best] = fit_at(best, [coarse[best][1], START_DAMPING])
    except IdentificationError as err:  # the prediction failed everywhere
        return refused(str(err))
    profile = {best: 2.0 * fits[best].cost}
    while True:
        here = [p.fitted for p in fits[best].parameters]
        for d in (best - 1, best + 1):
            if 0 <= d <= MAX_DELAY and d not in profile:
                try:
                    fits[d] = fit_at(d, here)
                    profile[d] = 2.0 * fits[d].cost
                except IdentificationError:  # a neighbour whose prediction fails fits worse
                    profile[d] = math.inf
        lowest = min(profile, key=lambda d: profile[d])
        if lowest == best:
            break
        best = lowest
    fit = fits[best]
    frequency, damping = fit.parameters
    fitted = {"valve.spool_frequency": frequency.fitted, "valve.spool_damping": damping.fitted, DELAY_KEY: best}
    tau = autocorrelation_time(fit.residuals)
    worse = [(profile[d] - profile[best]) / tau for d in (best - 1, best + 1) if d in profile]
    if not all(w > DELAY_CHI2 for w in worse):
        return refused(f"delay {best} fits like its neighbours (profile {_profile_text(profile)})", profile, fitted)
    for p in (frequency, damping):
        if not p.identified:
            return refused(f"{p.name}: {p.reason}", profile, fitted)
    rate = 1.0 / setup.controller.control_period
    if not frequency.ci95[1] < RESOLVABLE * rate:
        return refused(
            f"the frequency's interval reaches {frequency.ci95[1]:.4g} Hz, above {RESOLVABLE:g} x the sample rate",
            profile,
            fitted,
        )
    delay = Estimate(DELAY_KEY, float(best), "periods", std_error=0.0, ci95=(best, best), prior=priors[DELAY_KEY])
    return SpoolFit([frequency, damping, dataclasses.replace(delay, fitted=best)], changes, True, "", profile)


def _profile_text(profile: dict[int, float]) -> str:
    return ", ".join(f"{d}: {v:.6g}" for d, v in sorted(profile.items()))


def with_spool(setup: Setup, fit: SpoolFit) -> Setup:
    """``setup`` with the spool and delay of ``fit`` when it is determined (else unchanged)."""
    if not fit.identified:
        return setup
    values = {p.name: p.value for p in fit.parameters}
    return _with(setup, values["valve.spool_frequency"], values["valve.spool_damping"], int(values[DELAY_KEY]))
