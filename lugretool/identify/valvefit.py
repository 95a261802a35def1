"""Fit of the separable valve flow model qm = qmax fp(pb) fu(|ub|) (the paper's Appendix A).

The flows of a fitted valve are evaluated by :func:`lugretool.model.valve.process_flow`, i.e.
exactly as the simulator does (dead zone, no flow once the source is exhausted); the cubics by
:func:`lugretool.model.valve.cubic`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lugretool._jit import jit
from lugretool.control import valve_arrays
from lugretool.errors import IdentificationError
from lugretool.identify.determinacy import R2_LIMIT_REGRESSION, undetermined_reason
from lugretool.identify.lsqfit import autocorrelation_time
from lugretool.identify.results import t95
from lugretool.model.valve import PROCESSES, cubic_values
from lugretool.model.valve import process_flow as _process_flow
from lugretool.params import Valve, ValveProcess

#: chamber of each process, in the order of PROCESSES
CHAMBER = {"fill_1": 1, "exhaust_1": 1, "fill_2": 2, "exhaust_2": 2}


@jit
def _process_flow_into(
    process, pressure, magnitude, max_flow, pressure_coefficients, command_coefficients, supply, atmosphere, out
):
    for i in range(pressure.size):
        out[i] = _process_flow(
            process,
            pressure[i],
            magnitude[i],
            max_flow,
            pressure_coefficients,
            command_coefficients,
            supply,
            atmosphere,
        )


def process_flow(valve: Valve, process: str, pressure, command_magnitude, air) -> np.ndarray:
    """Flow magnitude of one process of ``valve`` at ``pressure`` [Pa] and ``|ub|``. [kg/s]

    Evaluated by :func:`lugretool.model.valve.pressure_factor` and
    :func:`~lugretool.model.valve.command_factor`, i.e. exactly as the simulator does
    (dead zone, no flow once the source is exhausted).
    """
    max_flow, pc, cc = valve_arrays(valve)
    p = np.ascontiguousarray(pressure, dtype=np.float64)
    u = np.ascontiguousarray(command_magnitude, dtype=np.float64)
    out = np.empty_like(p)
    _process_flow_into(
        PROCESSES.index(process), p, u, max_flow, pc, cc, air.supply_pressure, air.atmospheric_pressure, out
    )
    return out


def _single_process_flow(name: str, process: ValveProcess, pressure, command_magnitude, supply, atmosphere):
    """Flow of one :class:`~lugretool.params.ValveProcess` as the simulator evaluates it. [kg/s]"""
    k = PROCESSES.index(name)
    max_flow = np.zeros(4)
    max_flow[k] = process.max_flow
    pc, cc = np.zeros((4, 4)), np.zeros((4, 4))
    pc[k], cc[k] = process.pressure_cubic, process.command_cubic
    p = np.ascontiguousarray(pressure, dtype=np.float64)
    out = np.empty_like(p)
    _process_flow_into(
        k, p, np.ascontiguousarray(command_magnitude, dtype=np.float64), max_flow, pc, cc, supply, atmosphere, out
    )
    return out


# ------------------------------------------------------------------------------ results


@dataclass(frozen=True)
class ProcessFit:
    """Fit of one flow process."""

    name: str
    process: ValveProcess
    samples: int
    pressure_range: tuple[float, float]  #: normalized pressure pb covered [-]
    commands: tuple[float, ...]  #: distinct |ub| levels tested (rounded to 1e-3) [-]
    rms_error: float  #: rms of measured - fitted flow [kg/s]
    worst_error: float  #: largest |measured - fitted| [kg/s]
    command_roots: tuple[float, ...]  #: real roots of fu in [0, 1]
    pb: np.ndarray
    command: np.ndarray  #: |ub| of each sample
    pressure: np.ndarray  #: absolute pressure of each sample [Pa]
    flow: np.ndarray  #: measured flow magnitude [kg/s]
    fitted: np.ndarray  #: fitted flow magnitude [kg/s]
    iterations: int = 0
    #: 95 % interval of qmax (delta method on the cubics' covariance, see :func:`max_flow_interval`) [kg/s]
    max_flow_ci95: tuple[float, float] = (math.nan, math.nan)
    r_squared: float = math.nan  #: of the fitted flow samples [-]
    reason: str = ""  #: why the data do not determine qmax ("" when they do)

    @property
    def identified(self) -> bool:
        """Whether the data determine this process (:mod:`lugretool.identify.determinacy`)."""
        return not self.reason

    @property
    def one_root(self) -> bool:
        """Whether fu has exactly one real root in [0, 1] (what the inversion needs)."""
        return len(self.command_roots) == 1

    @property
    def rms_relative(self) -> float:
        """rms error over qmax. [-]"""
        return self.rms_error / self.process.max_flow

    @property
    def worst_relative(self) -> float:
        return self.worst_error / self.process.max_flow


@dataclass(frozen=True)
class ValveFit:
    """Result of :func:`fit_valve_flows`: ``valve`` is the :class:`~lugretool.params.Valve`
    record the model takes (command scaling from the base valve)."""

    valve: Valve
    processes: dict[str, ProcessFit]
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        processes: dict[str, dict] = {}
        out = {"valve": dataclasses.asdict(self.valve), "warnings": list(self.warnings), "processes": processes}
        for name, p in self.processes.items():
            processes[name] = {
                "samples": p.samples,
                "pressure_range": list(p.pressure_range),
                "commands": list(p.commands),
                "rms_error": p.rms_error,
                "worst_error": p.worst_error,
                "rms_relative": p.rms_relative,
                "worst_relative": p.worst_relative,
                "command_roots": list(p.command_roots),
                "one_root": p.one_root,
                "iterations": p.iterations,
                "max_flow_ci95": list(p.max_flow_ci95),
                "r_squared": p.r_squared,
                "identified": p.identified,
                "reason": p.reason,
            }
        return out


# ------------------------------------------------------------------------------ fitting


def _vander(x: np.ndarray) -> np.ndarray:
    return np.column_stack([x**3, x**2, x, np.ones_like(x)])


def real_roots(coefficients, low: float = 0.0, high: float = 1.0) -> tuple[float, ...]:
    """Real roots of the cubic ``coefficients`` (x^3, x^2, x, 1) in [low, high]."""
    c = np.asarray(coefficients, float)
    nz = np.flatnonzero(np.abs(c) > 0)
    if nz.size == 0:
        return ()
    roots = np.roots(c[nz[0] :])
    scale = max(1.0, float(np.max(np.abs(roots)))) if roots.size else 1.0
    real = sorted(float(r.real) for r in roots if abs(r.imag) <= 1e-9 * scale)
    return tuple(r for r in real if low - 1e-12 <= r <= high + 1e-12)


def fit_separable_cubics(
    pb, command, flow, *, iterations: int = 200, tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray, int]:
    """Alternating least squares for ``flow = fp(pb) fu(command)``, fp and fu cubics.

    Returns the coefficients (x^3, x^2, x, 1) of fp and fu (their product is unique, the split
    of the scale is not) and the number of iterations. Starts from fp = 1.
    """
    pb, u, q = (np.asarray(x, float) for x in (pb, command, flow))
    xp, xu = _vander(pb), _vander(u)
    cu, *_ = np.linalg.lstsq(xu, q, rcond=None)
    cp = np.array([0.0, 0.0, 0.0, 1.0])
    last = math.inf
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 - the count is returned
        hu = xu @ cu
        cp, *_ = np.linalg.lstsq(xp * hu[:, None], q, rcond=None)
        gp = xp @ cp
        cu, *_ = np.linalg.lstsq(xu * gp[:, None], q, rcond=None)
        # keep the scale split fixed: fp(max pb) ~ 1 during the iteration (no drift)
        ssr = float(np.sum((q - (xp @ cp) * (xu @ cu)) ** 2))
        if last - ssr <= tol * max(ssr, 1e-300):
            break
        last = ssr
    return cp, cu, done


def max_flow_interval(pb, command, flow, cp, cu) -> tuple[float, float]:
    """95 % interval of qmax = max fp(pb) fu(|ub|) over the samples of a separable fit. [kg/s]

    First order (delta method): the covariance of the eight cubic coefficients is
    s^2 tau (J^T J)^+, with J the Jacobian of fp(pb) fu(|ub|) in them, s^2 the residual variance
    and tau the residuals' integrated autocorrelation time (the flow samples come from a
    filtered derivative and are not independent); the pseudo-inverse drops the one direction
    (fp times c, fu over c) the product does not see. qmax's gradient is the Jacobian's row of
    the sample where the fitted flow is largest.
    """
    xp, xu = _vander(np.asarray(pb, float)), _vander(np.asarray(command, float))
    gp, hu = xp @ cp, xu @ cu
    jac = np.hstack([xp * hu[:, None], xu * gp[:, None]])
    residuals = np.asarray(flow, float) - gp * hu
    dof = residuals.size - 7  # eight coefficients, one scale redundant
    if dof <= 0:
        return (math.nan, math.nan)
    s2 = float(residuals @ residuals) / dof * autocorrelation_time(residuals)
    top = int(np.argmax(gp * hu))
    grad = jac[top]
    var = float(grad @ np.linalg.pinv(jac.T @ jac) @ grad) * s2
    qmax = float(gp[top] * hu[top])
    half = t95(dof) * math.sqrt(max(var, 0.0))
    return (qmax - half, qmax + half)


def _fit_process(
    name: str, pb, u, q, pressure, min_samples: int, notes: list[str], supply: float, atmosphere: float
) -> ProcessFit:
    levels = tuple(float(x) for x in np.unique(np.round(u, 3)))
    if q.size < min_samples:
        raise IdentificationError(
            f"valve process {name}: {q.size} usable samples (need {min_samples}): the log holds "
            f"too little of this process (command {'> 0' if name in ('fill_1', 'exhaust_2') else '< 0'}"
            f", chamber {CHAMBER[name]} away from its source pressure); run longer or more steps"
        )
    if len(levels) < 4:
        raise IdentificationError(
            f"valve process {name}: {len(levels)} distinct command magnitude(s) "
            f"({', '.join(f'{x:g}' for x in levels)}): the cubic fu(|ub|) needs at least 4; the "
            f"fit is singular"
        )
    span = float(pb.max() - pb.min())
    if span < 0.2:
        raise IdentificationError(
            f"valve process {name}: the normalized pressure covers only {pb.min():.3f}.."
            f"{pb.max():.3f}: the cubic fp(pb) is not determined (singular); let the chamber "
            f"pressure sweep between atmosphere and supply"
        )
    cp, cu, its = fit_separable_cubics(pb, u, q)
    u_top = max(levels)
    top = float(cubic_values(cu, u_top))
    if not (top > 0):
        raise IdentificationError(
            f"valve process {name}: the fitted fu is not positive at the largest command {u_top:g} (no flow seen)"
        )
    cu_n = cu / top
    fitted_raw = cubic_values(cp, pb) * cubic_values(cu, u)
    qmax = float(np.max(fitted_raw))
    if not (qmax > 0):
        raise IdentificationError(f"valve process {name}: no positive flow fitted")
    cp_n = cp * top / qmax
    process = ValveProcess(qmax, tuple(float(c) for c in cp_n), tuple(float(c) for c in cu_n))
    fitted = _single_process_flow(name, process, pressure, u, supply, atmosphere)
    err = q - fitted
    ci = max_flow_interval(pb, u, q, cp, cu)
    spread = float(np.sum((q - q.mean()) ** 2))
    r2 = 1.0 - float(np.sum(err**2)) / spread if spread > 0 else math.nan
    # the product of two cubics has an exact scale redundancy: its raw condition number is
    # infinite by construction, so the interval and R^2 judge it
    reason = undetermined_reason(qmax, ci, unit="kg/s", r_squared=r2, r2_limit=R2_LIMIT_REGRESSION) or ""
    roots = real_roots(cu_n)
    if len(roots) != 1:
        notes.append(
            f"valve process {name}: fu has {len(roots)} real roots in [0, 1] "
            f"({', '.join(f'{r:.4g}' for r in roots) or 'none'}); the inversion needs "
            f"exactly one"
        )
    return ProcessFit(
        name,
        process,
        int(q.size),
        (float(pb.min()), float(pb.max())),
        levels,
        float(np.sqrt(np.mean(err**2))),
        float(np.max(np.abs(err))),
        roots,
        pb,
        u,
        pressure,
        q,
        fitted,
        its,
        ci,
        r2,
        reason,
    )


@dataclass(frozen=True)
class FlowSamples:
    """Flow samples of one log, per process (what :func:`fit_valve_flows` fits)."""

    pb: dict[str, np.ndarray]
    command: dict[str, np.ndarray]
    pressure: dict[str, np.ndarray]
    flow: dict[str, np.ndarray]
    motion: float  #: peak-to-peak filtered position [m]
    supply_pressure: float  #: Ps of the plant [Pa]
    atmospheric_pressure: float  #: P0 of the plant [Pa]


def fit_valve_flows(samples: FlowSamples | Sequence[FlowSamples], *, base: Valve, min_samples: int = 200) -> ValveFit:
    """Fit the four processes' cubics to flow samples (one or several logs).

    Parameters
    ----------
    samples : FlowSamples or list of them
        From :func:`flow_samples`.
    base : Valve
        Supplies the command scaling (closed and half-span voltage).
    min_samples : int
        Fewest usable samples per process.

    Returns
    -------
    ValveFit
        ``.valve`` is the Valve record; per process the rms and worst error and the real
        roots of fu in [0, 1] (exactly one is expected).
    """
    if isinstance(samples, FlowSamples):
        samples = [samples]
    notes: list[str] = []
    fits = {}
    for name in PROCESSES:
        pb = np.concatenate([s.pb[name] for s in samples])
        u = np.concatenate([s.command[name] for s in samples])
        q = np.concatenate([s.flow[name] for s in samples])
        pr = np.concatenate([s.pressure[name] for s in samples])
        fits[name] = _fit_process(
            name, pb, u, q, pr, min_samples, notes, samples[0].supply_pressure, samples[0].atmospheric_pressure
        )
    changes: dict = {name: fits[name].process for name in PROCESSES}
    valve = dataclasses.replace(base, **changes)
    return ValveFit(valve, fits, tuple(notes))


def flow_error_against(truth: Valve, fitted: Valve, process: str, pressure, command_magnitude, air) -> float:
    """rms difference of two valves' flows of ``process`` over samples, relative to the rms of
    the first (``truth``) valve's flow there. [-]"""
    with np.errstate(all="ignore"):  # numpy's error state is the thread's own, not the process's
        a = process_flow(truth, process, pressure, command_magnitude, air)
        b = process_flow(fitted, process, pressure, command_magnitude, air)
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a**2)))
