"""The servovalve's spool dynamics and the loop delay from blocked-piston valve tests.

After the static flow fit (:mod:`lugretool.identify.valvefit`), the chamber pressures of each
valve test are predicted from its recorded command (:mod:`lugretool.identify.prediction`, the
simulator's own plant step, piston held) with the fitted flows, over segments of
:data:`HORIZON`, reset to the recorded pressures: over a short horizon the flows' small error
(a fraction of a percent of qmax) does not integrate into kPa, and the spool's lag does show.
Only the samples within :data:`WINDOW` after each fast command change, and the windows of a
fast command sweep (:func:`~lugretool.identify.spoolsteps.sweep_windows`), are compared, where
the spool's lag and the loop delay dominate; each window is one block of the interval's sandwich.

The loop delay is profiled over 0..:data:`MAX_DELAY`: a coarse profile over the frequency at
damping 0.7 for each delay (every :data:`COARSE_EVERY`-th window), with the base's rate limit
and with limits at :data:`LIMIT_SHARES` of the fastest speed a spool without one reaches after
the changes (:func:`~lugretool.identify.spoolsteps.fastest_speed`); then the frequency and
damping (and the limit) fitted at the best delay and its neighbours until the best beats both.

The rate limit (``valve.spool_rate_limit``, normalized stroke per second) is fitted jointly
with the frequency and the damping when a limit the steps reach fits better than the base's:
first, when a coarse one halves the coarse misfit (:data:`LIMIT_FIRST`), else when the best
coarse one, or one at shares of the fitted spool's fastest speed, beats the fit at the base's
limit by :data:`DELAY_CHI2` after the residuals' autocorrelation time. It is determined only
when the joint fit beats the fit at the base's limit (same delay) by that margin, and its
interval passes the rules of every fit and lies below the fastest speed of the steps. Else the
base's is kept (a limit no step reaches changes no prediction) and frequency, damping and
delay are those of the profile at the base's limit.

The intervals are the block jackknife's (one block per window) on t quantiles of each
parameter's own effective degrees of freedom (:func:`effective_intervals`). The spool is
determined only when all of these hold, otherwise the base is kept (an instant valve,
typically) with a note:

- at least :data:`MIN_CHANGES` fast command changes
  (:func:`~lugretool.identify.spoolsteps.fast_changes`);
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
from lugretool.identify.determinacy import undetermined_reason
from lugretool.identify.lsqfit import LogFit, autocorrelation_time, block_shifts, fit_log_parameters
from lugretool.identify.prediction import PredictionRun, safe_residuals
from lugretool.identify.results import Estimate, t95
from lugretool.identify.spoolsteps import (
    HORIZON,
    SWEEP_FREQUENCY,
    WINDOW,
    fast_changes,
    fastest_speed,
    spool_runs,
    thinned,
)
from lugretool.params import Setup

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
LIMIT_KEY = "valve.spool_rate_limit"
DELAY_KEY = "sensors.loop_delay"
#: the estimates of :class:`SpoolFit`, in its order
ALL_KEYS = (*SPOOL_KEYS, LIMIT_KEY, DELAY_KEY)
#: rate limits of the coarse profile, as shares of the fastest speed a spool without a limit
#: reaches after the fast changes [-]
LIMIT_SHARES = (0.15, 0.3, 0.5, 0.75)
#: the coarse profile compares every this many windows
COARSE_EVERY = 4
#: a coarse limit whose misfit is below this share of the coarse misfit at the base's limit is fitted first
LIMIT_FIRST = 0.5

#: what data determine the spool's dynamics
SPOOL_HINT = (
    f"record fast command steps, or a command sweep (chirp) above {SWEEP_FREQUENCY:g} Hz, between open-valve "
    "levels with the pressures mid-range (lugretool simulate --scenario valve-test appends such a block: 192 "
    "steps held 20 ms)"
)

#: what data determine the spool's rate limit
RATE_HINT = (
    "record command steps large enough that the spool would move faster than the limit (the valve-test "
    "block's largest steps, +0.9 to -0.2, drive a 40 Hz spool of damping 0.7 at about 130 /s)"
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
        shown = [p for p in self.parameters if p.identified]
        text = "spool: " + ", ".join(
            f"{p.name.split('.')[-1]} {p.value:.4g} {p.unit} (95 % CI {p.ci95[0]:.4g} .. {p.ci95[1]:.4g})"
            for p in shown
        )
        for p in self.parameters:
            if not p.identified:
                text += f"; {p.name.split('.')[-1]} not determined ({p.reason}): kept the base's {p.value:.4g} {p.unit}"
        return text


def _with(
    setup: Setup, frequency: float, damping: float, delay: int | None = None, limit: float | None = None
) -> Setup:
    valve = setup.plant.valve
    valve = dataclasses.replace(
        valve,
        spool_frequency=float(frequency),
        spool_damping=float(damping),
        spool_rate_limit=valve.spool_rate_limit if limit is None else float(limit),
    )
    plant = dataclasses.replace(setup.plant, valve=valve)
    if delay is not None:
        plant = dataclasses.replace(plant, sensors=dataclasses.replace(plant.sensors, loop_delay=int(delay)))
    return setup.replace(plant=plant)


@dataclass
class _Profile:
    """The fits of one delay profile (:func:`_delay_profile`)."""

    best: int
    fits: dict[int, Any]
    profile: dict[int, float]


def fit_spool(runs: list[PredictionRun], setup: Setup) -> SpoolFit:
    """The spool's frequency, damping and rate limit and the loop delay of ``setup`` (its fitted
    flows) from the valve tests ``runs`` (:func:`~lugretool.identify.spoolsteps.spool_runs`),
    whose blocks (one per fast change or sweep window) count as the fast changes (the steps of
    the method: the module's docstring).
    """
    changes = sum(int(np.unique(run.blocks).size) for run in runs)
    prior = setup.plant
    units = {"valve.spool_frequency": "Hz", "valve.spool_damping": "1", LIMIT_KEY: "1/s", DELAY_KEY: "periods"}
    priors = {
        "valve.spool_frequency": prior.valve.spool_frequency,
        "valve.spool_damping": prior.valve.spool_damping,
        LIMIT_KEY: prior.valve.spool_rate_limit,
        DELAY_KEY: float(prior.sensors.loop_delay),
    }
    base_limit = prior.valve.spool_rate_limit

    def kept(key: str, reason: str, fitted: float = math.nan) -> Estimate:
        return Estimate(key, priors[key], units[key], identified=False, reason=reason, prior=priors[key], fitted=fitted)

    def refused(reason: str, profile: dict[int, float] | None = None, fitted: Any = None) -> SpoolFit:
        values = fitted or {}
        estimates = [kept(k, reason, values.get(k, math.nan)) for k in ALL_KEYS]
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

    def residual_at(delay: int, limit: float | None) -> Any:
        """Residuals of (frequency, damping[, limit]) at ``delay``; ``limit`` held when given."""

        def residual(values: np.ndarray) -> np.ndarray:
            try:
                trial = _with(setup, values[0], values[1], limit=values[2] if limit is None else limit)
            except Exception:  # an invalid record: the optimizer steps back
                return np.full(size, np.inf)
            return safe_residuals(trial, runs, delay)

        return residual

    def squares(r: np.ndarray) -> float:
        return float(r @ r) if np.all(np.isfinite(r)) else math.inf

    coarse_runs = [thinned(r, COARSE_EVERY) for r in runs]

    def cost(delay: int, frequency: float, limit: float) -> float:
        trial = _with(setup, frequency, START_DAMPING, limit=limit)
        return squares(safe_residuals(trial, coarse_runs, delay))

    # the coarse profile: each delay and frequency at the base's limit, and with limits the
    # steps reach (shares of the fastest speed of a spool without one)
    coarse: dict[int, tuple[float, float]] = {}
    limited: tuple[float, int, float, float] = (math.inf, 0, START_DAMPING, math.inf)
    for d in range(MAX_DELAY + 1):
        costs = [cost(d, f, base_limit) for f in COARSE_FREQUENCIES]
        i = int(np.argmin(costs))
        coarse[d] = (costs[i], COARSE_FREQUENCIES[i])
        for f in COARSE_FREQUENCIES:
            top = fastest_speed(coarse_runs, f, START_DAMPING, d)
            for limit in (share * top for share in LIMIT_SHARES if 0.0 < share * top < base_limit):
                c = cost(d, f, limit)
                if c < limited[0]:
                    limited = (c, d, f, limit)
    instant = min(cost(d, math.inf, base_limit) for d in range(MAX_DELAY + 1))
    if instant <= min(limited[0], *(c for c, _ in coarse.values())):
        low, high = COARSE_FREQUENCIES[0], COARSE_FREQUENCIES[-1]
        return refused(f"an instant valve predicts the pressures as well as a spool of {low:g}-{high:g} Hz")

    def fit_at(d: int, start: Sequence[float], limit: float | None) -> Any:
        fit = fit_log_parameters(
            residual_at(d, limit),
            list(SPOOL_KEYS) + ([LIMIT_KEY] if limit is None else []),
            list(start),
            list(units[k] for k in SPOOL_KEYS) + (["1/s"] if limit is None else []),
            variance,
            starts=[start],
            blocks=blocks,
        )
        fit.parameters = effective_intervals(fit, blocks)
        return fit

    def delay_profile(best: int, start: Sequence[float], limit: float | None) -> _Profile:
        """Fits at ``best`` and its neighbours until the best delay beats both."""
        fits = {best: fit_at(best, start, limit)}
        profile = {best: 2.0 * fits[best].cost}
        while True:
            here = [p.fitted for p in fits[best].parameters]
            for d in (best - 1, best + 1):
                if 0 <= d <= MAX_DELAY and d not in profile:
                    try:
                        fits[d] = fit_at(d, here, limit)
                        profile[d] = 2.0 * fits[d].cost
                    except IdentificationError:  # a neighbour whose prediction fails fits worse
                        profile[d] = math.inf
            lowest = min(profile, key=lambda d: profile[d])
            if lowest == best:
                return _Profile(best, fits, profile)
            best = lowest

    start = min(coarse, key=lambda d: coarse[d][0])
    chosen, tried = None, False
    limit_estimate = kept(LIMIT_KEY, "")
    if math.isfinite(limited[3]) and limited[0] < LIMIT_FIRST * coarse[start][0]:
        # a limit the steps reach halves the coarse misfit: fitted first
        tried = True
        try:
            joint = delay_profile(limited[1], [limited[2], START_DAMPING, limited[3]], None)
            limit_estimate = _judge_limit(joint, None, runs, fit_at, base_limit)
        except IdentificationError as err:
            limit_estimate = kept(LIMIT_KEY, str(err))
        if limit_estimate.identified:
            chosen = joint
    if chosen is None:
        try:  # frequency, damping and delay at the base's limit
            chosen = delay_profile(start, [coarse[start][1], START_DAMPING], base_limit)
        except IdentificationError as err:  # the prediction failed everywhere
            return refused(str(err))
        held = chosen.fits[chosen.best]
        f0, z0 = (p.fitted for p in held.parameters)
        top = fastest_speed(runs, f0, z0, chosen.best)
        if not tried:
            limit_estimate = kept(LIMIT_KEY, f"no step reaches a rate limit: {_not_reached(top)}")
            # a limit the steps reach, fitted jointly when the coarse profile's best or one at the
            # fitted spool (shares of its fastest speed without one) beats the fit at the base's
            # limit by the margin of the delay's rule
            starts = [(chosen.best, [f0, z0, share * top]) for share in LIMIT_SHARES if 0.0 < share * top < base_limit]
            if math.isfinite(limited[3]):
                starts.append((limited[1], [limited[2], START_DAMPING, limited[3]]))
            trials = [squares(residual_at(d, x[2])(np.array(x[:2]))) for d, x in starts]
            if (2.0 * held.cost - min(trials, default=math.inf)) / autocorrelation_time(held.residuals) > DELAY_CHI2:
                d0, x0 = starts[int(np.argmin(trials))]
                try:
                    joint = delay_profile(d0, x0, None)
                    limit_estimate = _judge_limit(joint, chosen, runs, fit_at, base_limit)
                except IdentificationError as err:
                    limit_estimate = kept(LIMIT_KEY, str(err))
                if limit_estimate.identified:
                    chosen = joint
    fit, best, profile = chosen.fits[chosen.best], chosen.best, chosen.profile
    frequency, damping = fit.parameters[:2]
    fitted = {"valve.spool_frequency": frequency.fitted, "valve.spool_damping": damping.fitted, DELAY_KEY: best}
    if limit_estimate.identified:
        fitted[LIMIT_KEY] = limit_estimate.fitted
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
    limit_estimate = dataclasses.replace(limit_estimate, prior=priors[LIMIT_KEY])
    if not limit_estimate.identified:
        limit_estimate = dataclasses.replace(limit_estimate, value=priors[LIMIT_KEY])
    return SpoolFit(
        [frequency, damping, limit_estimate, dataclasses.replace(delay, fitted=best)], changes, True, "", profile
    )


def effective_intervals(fit: LogFit, blocks: np.ndarray) -> list[Estimate]:
    """The parameters of ``fit`` with their block-jackknife intervals (:func:`block_shifts`) on t
    quantiles of each parameter's own effective degrees of freedom, then judged again
    (:func:`~lugretool.identify.determinacy.undetermined_reason`).

    The jackknife variance is a sum of the squared leave-one-block-out shifts a_g; when a few
    windows carry a parameter (the small steps the rate limit does not hold carry the
    frequency), that sum has fewer degrees of freedom than G - 1: Satterthwaite's
    (sum a_g)^2 / sum a_g^2 [1]_.

    References
    ----------
    .. [1] Bell and McCaffrey (2002), Bias reduction in standard errors for linear regression
       with multi-stage samples. Survey Methodology 28(2), 169-181.
    """
    try:
        shifts = block_shifts(fit.jacobian, fit.residuals, blocks)
    except np.linalg.LinAlgError:
        return fit.parameters
    count = shifts.shape[0]
    out = []
    for j, p in enumerate(fit.parameters):
        a = (shifts[:, j] - shifts[:, j].mean()) ** 2
        dof = float(a.sum() ** 2 / np.sum(a**2)) if a.sum() > 0 else math.nan
        t = t95(min(dof, count - 1)) if dof > 0 else math.nan
        std = p.fitted * math.sqrt((count - 1) / count * a.sum())
        ci = (p.fitted - t * std, p.fitted + t * std)
        reason = undetermined_reason(
            p.fitted, ci, unit=p.unit, condition_number=fit.condition_number, r_squared=fit.r_squared
        )
        value = p.fitted if reason is None else p.prior
        out.append(
            dataclasses.replace(p, value=value, std_error=std, ci95=ci, identified=reason is None, reason=reason or "")
        )
    return out


def _not_reached(top: float) -> str:
    return (
        f"the steps drive the fitted spool without a limit at up to {top:.4g} /s, and a limit above that "
        "does not change the prediction"
    )


def _judge_limit(
    joint: _Profile, held: _Profile | None, runs: Sequence[PredictionRun], fit_at: Any, base_limit: float
) -> Estimate:
    """The rate limit of the ``joint`` fit at its best delay, determined when the fit at the
    base's limit (``held``; inf: none) at that delay is worse by :data:`DELAY_CHI2` after the
    residuals' autocorrelation time and the limit's interval lies below the fastest speed a
    spool without a limit reaches in the windows."""
    fit = joint.fits[joint.best]
    frequency, damping, limit = fit.parameters
    if held is not None and joint.best in held.profile:
        other = 0.5 * held.profile[joint.best]
    else:
        try:
            other = fit_at(joint.best, [frequency.fitted, damping.fitted], base_limit).cost
        except IdentificationError:
            other = math.inf
    loss = (2.0 * other - 2.0 * fit.cost) / autocorrelation_time(fit.residuals)
    top = fastest_speed(runs, frequency.fitted, damping.fitted, joint.best)
    reason = ""
    if not limit.identified:
        reason = limit.reason
    elif not loss > DELAY_CHI2:
        reason = f"the base's limit fits as well (loss {loss:.3g} < {DELAY_CHI2:g}); {_not_reached(top)}"
    elif not limit.ci95[1] < top:
        reason = (
            f"its 95 % interval {limit.ci95[0]:.4g}..{limit.ci95[1]:.4g} /s reaches the fastest speed "
            f"of the steps, {top:.4g} /s"
        )
    if reason:
        return dataclasses.replace(limit, identified=False, reason=reason, value=base_limit)
    return limit


def _profile_text(profile: dict[int, float]) -> str:
    return ", ".join(f"{d}: {v:.6g}" for d, v in sorted(profile.items()))


def with_spool(setup: Setup, fit: SpoolFit) -> Setup:
    """``setup`` with the spool and delay of ``fit`` when it is determined (else unchanged)."""
    if not fit.identified:
        return setup
    values = {p.name: p.value for p in fit.parameters}
    limit = next(p for p in fit.parameters if p.name == LIMIT_KEY)
    return _with(
        setup,
        values["valve.spool_frequency"],
        values["valve.spool_damping"],
        int(values[DELAY_KEY]),
        limit.value if limit.identified else None,
    )


__all__ = [
    "HORIZON",
    "WINDOW",
    "SpoolFit",
    "effective_intervals",
    "fast_changes",
    "fit_spool",
    "spool_runs",
    "with_spool",
]
