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
from scipy import stats

from lugretool._jit import jit
from lugretool.errors import IdentificationError
from lugretool.identify.determinacy import undetermined_reason
from lugretool.identify.lsqfit import LogFit, autocorrelation_time, block_shifts, fit_log_parameters
from lugretool.identify.prediction import PredictionRun, prepare_prediction, safe_residuals
from lugretool.identify.results import Estimate
from lugretool.model.valve import spool_motion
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
LIMIT_KEY = "valve.spool_rate_limit"
DELAY_KEY = "sensors.loop_delay"
#: the estimates of :class:`SpoolFit`, in its order
ALL_KEYS = (*SPOOL_KEYS, LIMIT_KEY, DELAY_KEY)
#: rate limits of the coarse profile, as shares of the fastest speed a spool without a limit
#: reaches after the fast changes [-]
LIMIT_SHARES = (0.15, 0.3, 0.5, 0.75)
#: a piece of a valve test starts this long before a fast change the command held still for as long [s]
SETTLE = 0.2
#: the coarse profile compares every this many windows
COARSE_EVERY = 4
#: a coarse limit whose misfit is below this share of the coarse misfit at the base's limit is fitted first
LIMIT_FIRST = 0.5
#: substeps per sample of the free spool whose fastest speed sets those limits
SPEED_SUBSTEPS = 10

#: what data determine the spool's dynamics
SPOOL_HINT = (
    "record fast command steps between open-valve levels with the pressures mid-range (lugretool simulate "
    "--scenario valve-test appends such a block: 192 steps held 20 ms)"
)

#: what data determine the spool's rate limit
RATE_HINT = (
    "record command steps large enough that the spool would move faster than the limit (the valve-test "
    "block's largest steps, +0.9 to -0.2, drive a 40 Hz spool at about 150 /s)"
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


def spool_runs(source: str, setup: Setup, command: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> list[PredictionRun]:
    """A valve test prepared for :func:`fit_spool`: segments of :data:`HORIZON`, the windows
    after each fast change compared, one block each.

    The record is cut into pieces (:func:`pieces`) that start :data:`SETTLE` before a fast
    change the command held still for at least as long, and end with the last window before
    the next such change; the rest of the record (long holds) is left out. The prediction
    starts each piece's spool at rest at zero: over the held command it settles where the
    valve's did.
    """
    period = setup.controller.control_period
    air = setup.plant.air
    span = air.supply_pressure - air.atmospheric_pressure
    command, p1, p2 = (np.asarray(x, float) for x in (command, p1, p2))
    changes = fast_changes(command, [(p - air.atmospheric_pressure) / span for p in (p1, p2)], period)
    width = max(2, int(round(WINDOW / period)))
    runs = []
    for first, stop in pieces(command, changes, width, period):
        inside = changes[(changes >= first) & (changes < stop)] - first
        run = prepare_prediction(
            source,
            setup,
            command[first:stop],
            {"pressure_1": p1[first:stop], "pressure_2": p2[first:stop]},
            blocked=True,
            horizon=HORIZON,
        )
        n = run.command.size
        window = np.zeros(n, bool)
        for k in inside:
            window[k : k + width] = True
        keep = run.keep & window
        owner = np.searchsorted(inside, np.arange(n), side="right") - 1
        # the plant is stepped from the reset before each window to its end; elsewhere the spool only
        active = window.copy()
        for k in inside:
            start = run.starts[np.searchsorted(run.starts, k, side="right") - 1]
            active[start:k] = True
        runs.append(dataclasses.replace(run, keep=keep, blocks=owner[keep], active=active))
    return runs


def pieces(command: np.ndarray, changes: np.ndarray, width: int, period: float) -> list[tuple[int, int]]:
    """The pieces (first sample, end) of a record for :func:`spool_runs`.

    A piece starts :data:`SETTLE` [s] before the end of a hold of the command at least that
    long (the spool is at rest at its end), the latest one before a fast change, and ends
    ``width`` samples after the last change before the next such start; with no such hold
    before it, a change belongs to the piece before (or the first piece starts at the record's
    start).
    """
    u = np.asarray(command, float)
    m = max(1, int(round(SETTLE / period)))
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(u)) + 1, [u.size]])
    ends = bounds[1:][np.diff(bounds) >= m]  # ends of the holds of at least SETTLE
    out: list[tuple[int, int]] = []
    for k in (int(c) for c in changes):
        i = int(np.searchsorted(ends, k, side="right")) - 1
        start = int(ends[i]) - m if i >= 0 else -1
        if not out:
            out.append((max(start, 0), k + width))
        elif start >= out[-1][1]:
            out.append((start, k + width))
        else:  # the spool carries on from the piece before
            out[-1] = (out[-1][0], k + width)
    return [(a, min(b, u.size)) for a, b in out]


def _with(
    setup: Setup, frequency: float, damping: float, delay: int | None = None, limit: float | None = None
) -> Setup:
    changes = {"spool_frequency": float(frequency), "spool_damping": float(damping)}
    if limit is not None:
        changes["spool_rate_limit"] = float(limit)
    plant = dataclasses.replace(setup.plant, valve=dataclasses.replace(setup.plant.valve, **changes))
    if delay is not None:
        plant = dataclasses.replace(plant, sensors=dataclasses.replace(plant.sensors, loop_delay=int(delay)))
    return setup.replace(plant=plant)


@jit
def _free_speeds(
    applied: np.ndarray, period: float, substeps: int, natural_frequency: float, damping_ratio: float, out: np.ndarray
) -> None:
    """The fastest |xs'| [1/s] within each sample of a spool without a rate limit driven by
    ``applied`` [-] (the simulator's :func:`~lugretool.model.valve.spool_motion`, ``substeps``
    per ``period`` [s]), from rest at the first command; wn [rad/s], zeta [1]."""
    h = period / substeps
    xs = min(max(applied[0], -1.0), 1.0)
    xr = 0.0
    for k in range(applied.size):
        top = 0.0
        for _ in range(substeps):
            xs, xr = spool_motion(applied[k], xs, xr, h, natural_frequency, damping_ratio, math.inf)
            top = max(top, abs(xr))
        out[k] = top


def fastest_speed(runs: Sequence[PredictionRun], frequency: float, damping: float, delay: int) -> float:
    """The fastest speed a spool of ``frequency`` [Hz] and ``damping`` [1] without a rate limit
    reaches in the compared windows of ``runs`` under their commands delayed by ``delay``
    [samples]: a rate limit above it is not seen. [1/s]"""
    from lugretool.sim.command_driven import applied_command

    top = 0.0
    for run in runs:
        applied = np.ascontiguousarray(applied_command(run.command, delay))
        speeds = np.empty(applied.size)
        period = run.setup.controller.control_period
        _free_speeds(applied, period, SPEED_SUBSTEPS, 2.0 * math.pi * frequency, damping, speeds)
        if np.any(run.keep):
            top = max(top, float(np.max(speeds[run.keep])))
    return top


@dataclass
class _Profile:
    """The fits of one delay profile (:func:`_delay_profile`)."""

    best: int
    fits: dict[int, Any]
    profile: dict[int, float]


def fit_spool(runs: list[PredictionRun], setup: Setup, changes: int) -> SpoolFit:
    """The spool's frequency, damping and rate limit and the loop delay of ``setup`` (its fitted
    flows) from the valve tests ``runs`` (:func:`spool_runs`) with ``changes`` fast changes in all.

    The rate limit is fitted jointly with the frequency and the damping when the coarse profile
    prefers a limit the steps reach; it is determined only when a spool without a limit (the
    same profile with the limit off) fits worse by :data:`DELAY_CHI2` after the residuals'
    autocorrelation time and its interval lies below the fastest speed the steps drive a
    spool without a limit to. Otherwise it keeps the base's, and frequency, damping and delay
    are those of the profile with the base's limit held.
    """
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

    coarse_runs = [_thinned(r, COARSE_EVERY) for r in runs]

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
            for limit in (share * top for share in LIMIT_SHARES if share * top < base_limit):
                c = cost(d, f, limit)
                if c < limited[0]:
                    limited = (c, d, f, limit)
    instant = min(cost(d, math.inf, base_limit) for d in range(MAX_DELAY + 1))
    if instant <= min(c for c, _ in coarse.values()):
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
            starts = [(chosen.best, [f0, z0, share * top]) for share in LIMIT_SHARES if share * top < base_limit]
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
        t = float(stats.t.ppf(0.975, min(dof, count - 1))) if dof > 0 else math.nan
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


def _thinned(run: PredictionRun, every: int) -> PredictionRun:
    """``run`` comparing every ``every``-th of its windows (blocks) only, the plant stepped only there."""
    dropped = np.zeros(run.command.size, bool)
    dropped[run.keep] = run.blocks % every != 0
    active = None if run.active is None else run.active & ~dropped
    return dataclasses.replace(run, keep=run.keep & ~dropped, blocks=run.blocks[run.blocks % every == 0], active=active)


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
