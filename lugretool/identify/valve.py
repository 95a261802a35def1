"""Servovalve flow identification from blocked-piston tests (MODEL.md sections 2 and 7).

Flow is not measured on such rigs. With the piston blocked, the mass flow into each chamber
follows from its pressure rate, eqs. (2)-(3) solved for qm
(:func:`lugretool.model.pneumatics.chamber_flow_from_pressure`, which adds the motion term
``r A v p`` when the piston creeps). Samples are grouped by process from the sign of the
command (``ub > 0`` fills chamber 1 and exhausts chamber 2, ``ub < 0`` the reverse) and each
process is fitted by the separable model of Appendix A,

    qm = qmax fp(pb) fu(|ub|),     fp, fu cubics,

by alternating least squares (for a fixed fu the model is linear in the coefficients of fp, and
the other way round), normalized so that ``fu(largest tested |ub|) = 1`` and ``qmax`` is the
largest flow the fitted model gives over the data ("scaled by the largest flow seen").

References
----------
.. [1] Sobczyk et al. (2016), Appendix A. doi:10.1016/j.jfranklin.2016.06.003
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._jit import jit
from lugretool.control import valve_arrays
from lugretool.errors import IdentificationError, UsageError
from lugretool.identify.friction import sample_rate, zero_phase_derivatives, zero_phase_lowpass
from lugretool.model.pneumatics import chamber_flow_from_pressure
from lugretool.model.valve import (
    PROCESSES,
    command_factor,
    normalized_pressure,
    pressure_factor,
)
from lugretool.params import Setup, Valve, ValveProcess

#: chamber of each process, in the order of PROCESSES
CHAMBER = {"fill_1": 1, "exhaust_1": 1, "fill_2": 2, "exhaust_2": 2}


# ------------------------------------------------------------------------------ kernels


@jit
def _flows_into(
    position,
    velocity,
    pressure,
    pressure_rate,
    chamber,
    area,
    stroke,
    dead_1,
    dead_2,
    heat_ratio,
    gas_constant,
    temperature,
    out,
):
    for i in range(pressure.size):
        out[i] = chamber_flow_from_pressure(
            position[i],
            velocity[i],
            pressure[i],
            pressure_rate[i],
            chamber,
            area,
            stroke,
            dead_1,
            dead_2,
            heat_ratio,
            gas_constant,
            temperature,
        )


@jit
def _normalized_into(pressure, supply, atmosphere, out):
    for i in range(pressure.size):
        out[i] = normalized_pressure(pressure[i], supply, atmosphere)


@jit
def _process_flow_into(
    process, pressure, magnitude, max_flow, pressure_coefficients, command_coefficients, supply, atmosphere, out
):
    for i in range(pressure.size):
        out[i] = (
            max_flow[process]
            * pressure_factor(process, pressure[i], pressure_coefficients, supply, atmosphere)
            * command_factor(process, magnitude[i], command_coefficients)
        )


def chamber_mass_flow(position, velocity, pressure, pressure_rate, chamber: int, cylinder, air) -> np.ndarray:
    """Mass flow into ``chamber`` (1 or 2) from its pressure rate, eqs. (2)-(3). [kg/s]

    Parameters
    ----------
    position, velocity : array
        Piston position [m] and velocity [m/s] (zero for a blocked piston).
    pressure, pressure_rate : array
        Absolute chamber pressure [Pa] and its rate [Pa/s].
    cylinder, air : records
        :class:`lugretool.params.Cylinder` and :class:`lugretool.params.Air`.
    """
    arrays = [np.ascontiguousarray(x, dtype=np.float64) for x in (position, velocity, pressure, pressure_rate)]
    out = np.empty_like(arrays[2])
    _flows_into(
        arrays[0],
        arrays[1],
        arrays[2],
        arrays[3],
        int(chamber),
        cylinder.area,
        cylinder.stroke,
        cylinder.dead_volume_1,
        cylinder.dead_volume_2,
        air.heat_ratio,
        air.gas_constant,
        air.temperature,
        out,
    )
    return out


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
        out: dict[str, Any] = {
            "valve": dataclasses.asdict(self.valve),
            "warnings": list(self.warnings),
            "processes": {},
        }
        for name, p in self.processes.items():
            out["processes"][name] = {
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
            }
        return out


# ------------------------------------------------------------------------------ fitting


def _vander(x: np.ndarray) -> np.ndarray:
    return np.column_stack([x**3, x**2, x, np.ones_like(x)])


def _cubic_values(coefficients, x) -> np.ndarray:
    return np.polyval(np.asarray(coefficients, float), x)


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


def _fit_process(name: str, pb, u, q, pressure, min_samples: int, notes: list[str]) -> ProcessFit:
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
    top = float(_cubic_values(cu, u_top))
    if not (top > 0):
        raise IdentificationError(
            f"valve process {name}: the fitted fu is not positive at the largest command {u_top:g} (no flow seen)"
        )
    cu_n = cu / top
    fitted_raw = _cubic_values(cp, pb) * _cubic_values(cu, u)
    qmax = float(np.max(fitted_raw))
    if not (qmax > 0):
        raise IdentificationError(f"valve process {name}: no positive flow fitted")
    cp_n = cp * top / qmax
    process = ValveProcess(qmax, tuple(float(c) for c in cp_n), tuple(float(c) for c in cu_n))
    fitted = qmax * np.maximum(_cubic_values(cp_n, pb), 0.0) * np.maximum(_cubic_values(cu_n, u), 0.0)
    err = q - fitted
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
    )


@dataclass(frozen=True)
class FlowSamples:
    """Flow samples of one log, per process (what :func:`fit_valve_flows` fits)."""

    pb: dict[str, np.ndarray]
    command: dict[str, np.ndarray]
    pressure: dict[str, np.ndarray]
    flow: dict[str, np.ndarray]
    motion: float  #: peak-to-peak filtered position [m]


def flow_samples(
    time,
    pressure_1,
    pressure_2,
    command,
    *,
    cylinder,
    air,
    position=None,
    blocked_position: float | None = None,
    cutoff: float = 40.0,
    guard: float | None = None,
    saturation: float = 0.03,
    step_threshold: float = 0.01,
    dead_band: float = 1e-3,
    max_motion: float = 1e-3,
    source: str = "",
) -> FlowSamples:
    """Chamber mass flows of a blocked-piston test, grouped by process.

    The pressures are differentiated by a zero-phase Butterworth filter (``cutoff`` [Hz]);
    samples within ``guard`` [s] (default 2 / cutoff) of a command step larger than
    ``step_threshold`` or of a chamber at its source pressure (within ``saturation`` of pb = 1
    when filling, of 0 when exhausting: no flow there, the model cuts it) are left out, as are
    commands within ``dead_band`` of zero.

    Raises
    ------
    IdentificationError
        When the piston moves by more than ``max_motion`` [m] (not a blocked-piston test).
    """
    t = np.asarray(time, float)
    rate = sample_rate(t)
    n = t.size
    if position is not None:
        y, v, _ = zero_phase_derivatives(t, position, min(cutoff, 20.0))
        motion = float(np.ptp(y))
        if motion > max_motion:
            i = int(np.argmax(np.abs(y - y[0]) > max_motion))
            raise IdentificationError(
                f"{source}: the piston moves by {1e3 * motion:.3g} mm during the valve test "
                f"(first beyond {1e3 * max_motion:g} mm at {t[i]:.3f} s): the flow "
                f"identification needs a blocked piston; block it, or raise max_motion to use "
                f"the motion term"
            )
    else:
        if blocked_position is None:
            raise IdentificationError(
                f"{source}: no position channel: give the blocked position (it sets the chamber volumes)"
            )
        y, v, motion = np.full(n, float(blocked_position)), np.zeros(n), 0.0
    guard = 2.0 / cutoff if guard is None else guard
    n_guard = max(int(round(guard * rate)), 0)
    p = [zero_phase_lowpass(np.asarray(x, float), cutoff, rate) for x in (pressure_1, pressure_2)]
    pd = [np.gradient(x, t) for x in p]
    q = [chamber_mass_flow(y, v, p[i], pd[i], i + 1, cylinder, air) for i in range(2)]
    pbs = []
    for x in p:
        out = np.empty_like(x)
        _normalized_into(np.ascontiguousarray(x), air.supply_pressure, air.atmospheric_pressure, out)
        pbs.append(out)
    u = np.asarray(command, float)
    step = np.zeros(n, bool)
    step[1:] = np.abs(np.diff(u)) > step_threshold
    step[0] = True
    step[-1] = True

    def dilate(mask):
        if n_guard == 0:
            return mask
        kernel = np.ones(2 * n_guard + 1)
        return np.convolve(mask.astype(float), kernel, mode="same") > 0

    near_step = dilate(step)
    samples: dict[str, dict[str, np.ndarray]] = {k: {} for k in ("pb", "command", "pressure", "flow")}
    for name in PROCESSES:
        chamber = CHAMBER[name] - 1
        fill = name.startswith("fill")
        fills_chamber_1 = u > dead_band
        active = fills_chamber_1 if (name in ("fill_1", "exhaust_2")) else (u < -dead_band)
        pb = pbs[chamber]
        at_source = pb >= 1.0 - saturation if fill else pb <= saturation
        keep = active & ~near_step & ~dilate(at_source)
        sign = 1.0 if fill else -1.0
        samples["pb"][name] = pb[keep]
        samples["command"][name] = np.abs(u[keep])
        samples["pressure"][name] = p[chamber][keep]
        samples["flow"][name] = sign * q[chamber][keep]
    return FlowSamples(samples["pb"], samples["command"], samples["pressure"], samples["flow"], motion)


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
        fits[name] = _fit_process(name, pb, u, q, pr, min_samples, notes)
    processes: dict[str, Any] = {name: fits[name].process for name in PROCESSES}
    valve = dataclasses.replace(base, **processes)
    return ValveFit(valve, fits, tuple(notes))


# ------------------------------------------------------------------------------ library entry


@dataclass
class ValveIdentification:
    """What :func:`identify_valve` found and wrote."""

    sources: list[str]
    base: str
    setup: Setup
    fit: ValveFit
    warnings: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    out: Path | None = None

    @property
    def valve(self) -> Valve:
        return self.setup.plant.valve

    def summary(self) -> str:
        lines = []
        for name, p in self.fit.processes.items():
            root = ", ".join(f"{r:.3f}" for r in p.command_roots) or "none"
            lines.append(
                f"{name}: qmax {p.process.max_flow:.4g} kg/s, {p.samples} samples, "
                f"pb {p.pressure_range[0]:.2f}..{p.pressure_range[1]:.2f}, rms error "
                f"{100 * p.rms_relative:.2f} % of qmax, worst {100 * p.worst_relative:.2f} %"
                f", fu roots in [0, 1]: {root}" + ("" if p.one_root else " (expected exactly one)")
            )
        return "\n".join(lines)


def identify_valve(
    paths: Sequence[str | Path],
    mapping=None,
    *,
    out: str | Path | None = None,
    report: str | Path | None = None,
    plant_file: str | Path | None = None,
    preset_name: str = "sobczyk2016",
    cutoff: float = 40.0,
    guard: float | None = None,
    saturation: float = 0.03,
    max_motion: float = 1e-3,
    min_samples: int = 200,
    blocked_position: float | None = None,
) -> ValveIdentification:
    """Identify the valve flows from blocked-piston logs and write a plant parameter file.

    Each log needs ``pressure_1``, ``pressure_2`` and ``valve_command`` (normalized, or in V
    with the ``V`` unit), and ``position`` (or ``blocked_position`` [m]). The cylinder and air
    (volumes, r, R, T, Ps, P0) come from the base setup: the log's own parameters, else
    ``plant_file``, else the preset. See :func:`flow_samples` for ``cutoff`` [Hz], ``guard``
    [s], ``saturation`` and ``max_motion`` [m].
    """
    from lugretool.identify.friction import _read, base_setup
    from lugretool.params import PLANT_GROUPS, save_setup

    log_paths = [str(p) for p in paths]
    if not log_paths:
        raise UsageError("give at least one log")
    if not (cutoff > 0):
        raise UsageError(f"--cutoff {cutoff:g} Hz must be positive")
    notes: list[str] = []
    logs = []
    for p in log_paths:
        log, caught = _read(p, mapping)
        notes += caught
        logs.append(log)
    setup, base_text, more = base_setup(logs, plant_file, preset_name)
    notes += more
    cylinder, air = setup.plant.cylinder, setup.plant.air
    samples = []
    for log in logs:
        log.require("pressure_1", "pressure_2", "valve_command", command="to identify the valve")
        if len(log) < 50:
            raise IdentificationError(f"{log.source}: {len(log)} samples are too few")
        top = max(float(np.max(log["pressure_1"])), float(np.max(log["pressure_2"])))
        if top > 1.05 * air.supply_pressure:
            notes.append(
                f"{log.source}: pressures reach {top:.4g} Pa, above the supply "
                f"pressure {air.supply_pressure:.4g} Pa of {base_text}"
            )
        samples.append(
            flow_samples(
                log.time_s,
                log["pressure_1"],
                log["pressure_2"],
                log["valve_command"],
                cylinder=cylinder,
                air=air,
                position=log["position"] if "position" in log.columns else None,
                blocked_position=blocked_position,
                cutoff=cutoff,
                guard=guard,
                saturation=saturation,
                max_motion=max_motion,
                source=log.source,
            )
        )
    fit = fit_valve_flows(samples, base=setup.plant.valve, min_samples=min_samples)
    notes += list(fit.warnings)
    new = setup.replace(plant=dataclasses.replace(setup.plant, valve=fit.valve))
    result = ValveIdentification(log_paths, base_text, new, fit, notes)
    if out is not None:
        out = Path(out)
        names = ", ".join(Path(s).name for s in log_paths)
        from lugretool.params import flatten

        sources = {key: "kept from the base" for key, _, _ in flatten(new)}
        for name, process_fit in fit.processes.items():
            for key in ("max_flow", "pressure_cubic", "command_cubic"):
                sources[f"valve.{name}.{key}"] = (
                    f"identified from {names}, rms error {100 * process_fit.rms_relative:.2f} % of qmax"
                )
        header = (
            f"Plant identified by lugretool identify valve from {names}.\n"
            f"Identified: valve.fill_1, exhaust_1, fill_2, exhaust_2 (max_flow, "
            f"pressure_cubic, command_cubic) from blocked-piston pressure rates.\n"
            f"Base (every other value: command scaling, cylinder, air, friction, "
            f"sensors): {base_text}."
        )
        result.files.append(save_setup(new, out, groups=PLANT_GROUPS, sources=sources, header=header))
        result.out = out
    if report is not None:
        from lugretool.identify.report import write_valve_report

        result.files += write_valve_report(result, Path(report))
    return result


def flow_error_against(truth: Valve, fitted: Valve, process: str, pressure, command_magnitude, air) -> float:
    """rms difference of two valves' flows of ``process`` over samples, relative to the rms of
    the first (``truth``) valve's flow there. [-]"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        a = process_flow(truth, process, pressure, command_magnitude, air)
        b = process_flow(fitted, process, pressure, command_magnitude, air)
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a**2)))
