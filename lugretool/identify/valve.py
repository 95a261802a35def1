"""Servovalve flow identification from blocked-piston tests (docs/model.md sections 2 and 7).

Flow is not measured on such rigs. With the piston blocked, the mass flow into each chamber
follows from its pressure rate, eqs. (2)-(3) solved for qm
(:func:`lugretool.model.pneumatics.chamber_flow_from_pressure`, which adds the motion term
``r A v p`` when the piston creeps). Samples are grouped by process from the sign of the
command (``ub > 0`` fills chamber 1 and exhausts chamber 2, ``ub < 0`` the reverse) and each
process is fitted by the separable model of Appendix A,

    qm = qmax fp(pb) fu(|ub|),     fp, fu cubics,

by alternating least squares (:mod:`lugretool.identify.valvefit`; for a fixed fu the model is
linear in the coefficients of fp, and the other way round), normalized so that
``fu(largest tested |ub|) = 1`` and ``qmax`` is the largest flow the fitted model gives over
the data ("scaled by the largest flow seen").

References
----------
.. [1] Sobczyk et al. (2016), Appendix A. doi:10.1016/j.jfranklin.2016.06.003
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._compat import renamed_keywords
from lugretool._jit import jit
from lugretool.errors import IdentificationError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.filters.zero_phase import sample_rate, zero_phase_derivatives, zero_phase_lowpass
from lugretool.identify.inputs import per_log, read_logs
from lugretool.identify.plantfile import (
    base_lines,
    base_setup,
    plant_sources,
    source_names,
    write_plant,
)
from lugretool.identify.spoolfit import RATE_HINT, SPOOL_HINT, fit_spool, spool_runs, with_spool
from lugretool.identify.valvefit import (
    CHAMBER,
    FlowSamples,
    ProcessFit,
    ValveFit,
    fit_separable_cubics,
    fit_valve_flows,
    flow_error_against,
    process_flow,
    real_roots,
)
from lugretool.model.pneumatics import chamber_flow_from_pressure
from lugretool.model.valve import PROCESSES, cubic_values, normalized_pressure
from lugretool.params import Setup, Valve
from lugretool.results import ResultMethods

__all__ = [
    "CHAMBER",
    "FlowSamples",
    "ProcessFit",
    "ValveFit",
    "ValveIdentification",
    "chamber_mass_flow",
    "cubic_values",
    "fit_separable_cubics",
    "fit_valve_flows",
    "flow_error_against",
    "flow_samples",
    "identify_valve",
    "process_flow",
    "real_roots",
]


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
    position, velocity, pressure, pressure_rate = (
        np.ascontiguousarray(x, dtype=np.float64) for x in (position, velocity, pressure, pressure_rate)
    )
    out = np.empty_like(pressure)
    _flows_into(
        position,
        velocity,
        pressure,
        pressure_rate,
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
    return FlowSamples(
        samples["pb"],
        samples["command"],
        samples["pressure"],
        samples["flow"],
        motion,
        air.supply_pressure,
        air.atmospheric_pressure,
    )


# ------------------------------------------------------------------------------ library entry


@dataclass
class ValveIdentification(ResultMethods):
    """What :func:`identify_valve` found and wrote."""

    sources: list[str]
    base: str
    setup: Setup
    fit: ValveFit
    warnings: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    out: Path | None = None
    spool: Any = None  #: :class:`lugretool.identify.spoolfit.SpoolFit`: the spool's dynamics and the delay

    @property
    def valve(self) -> Valve:
        return self.setup.plant.valve

    def summary(self) -> str:
        lines = [f"base: {self.base} (every value not identified)"]
        for name, p in self.fit.processes.items():
            root = ", ".join(f"{r:.3f}" for r in p.command_roots) or "none"
            lines.append(
                f"{name}: qmax {p.process.max_flow:.4g} kg/s (95 % CI {p.max_flow_ci95[0]:.4g} .. "
                f"{p.max_flow_ci95[1]:.4g}), {p.samples} samples, "
                f"pb {p.pressure_range[0]:.2f}..{p.pressure_range[1]:.2f}, rms error "
                f"{100 * p.rms_relative:.2f} % of qmax, worst {100 * p.worst_relative:.2f} %"
                f", fu roots in [0, 1]: {root}" + ("" if p.one_root else " (expected exactly one)")
            )
        if self.spool is not None:
            lines.append(self.spool.line())
        return "\n".join(lines)

    def to_pandas(self) -> Any:
        """One row per valve process: qmax with its 95 % interval, samples, errors, whether identified."""
        import pandas as pd

        rows = [
            {
                "process": name,
                "max_flow": p.process.max_flow,
                "max_flow_ci95_low": p.max_flow_ci95[0],
                "max_flow_ci95_high": p.max_flow_ci95[1],
                "samples": p.samples,
                "rms_relative": p.rms_relative,
                "worst_relative": p.worst_relative,
                "identified": p.identified,
            }
            for name, p in self.fit.processes.items()
        ]
        return pd.DataFrame(rows)


#: what data determine a valve process
VALVE_HINT = (
    "step the command over more magnitudes and let the chamber pressure sweep between atmosphere "
    "and supply (blocked piston)"
)


def _log_flows(task) -> tuple[FlowSamples, list[str]]:
    """The flow samples of one blocked-piston log and a note when its pressures exceed the
    supply (one task of :func:`identify_valve`)."""
    log, options, base_text = task
    log.require("pressure_1", "pressure_2", "valve_command", command="to identify the valve")
    if len(log) < 50:
        raise IdentificationError(f"{log.source}: {len(log)} samples are too few")
    notes = []
    supply = options["air"].supply_pressure
    top = max(float(np.max(log["pressure_1"])), float(np.max(log["pressure_2"])))
    if top > 1.05 * supply:
        notes.append(
            f"{log.source}: pressures reach {top:.4g} Pa, above the supply pressure {supply:.4g} Pa of {base_text}"
        )
    found = flow_samples(
        log.time_s,
        log["pressure_1"],
        log["pressure_2"],
        log["valve_command"],
        position=log["position"] if "position" in log.columns else None,
        source=log.source,
        **options,
    )
    return found, notes


def _valve_kind(setup: Setup) -> str:
    valve = setup.plant.valve
    if valve.spool_frequency == float("inf"):
        return "an instant valve"
    return f"spool {valve.spool_frequency:g} Hz, damping {valve.spool_damping:g}"


def _spool(logs: Sequence[Any], setup: Setup) -> Any:
    """:func:`lugretool.identify.spoolfit.fit_spool` on the logs' pressures and commands."""
    from lugretool.identify.dynamic import uniform_period

    per_log_runs = []
    for log in logs:
        period = uniform_period(log.time_s, log.source)
        own = setup.replace(controller=dataclasses.replace(setup.controller, control_period=period))
        per_log_runs.append(
            (own, spool_runs(log.source, own, log["valve_command"], log["pressure_1"], log["pressure_2"]))
        )
    periods = {own.controller.control_period for own, _ in per_log_runs}
    # the fit runs on one grid
    chosen = per_log_runs if len(periods) == 1 else per_log_runs[:1]
    runs = [run for _, pieces in chosen for run in pieces]
    return fit_spool(runs, chosen[0][0])


@renamed_keywords(plant_file="plant", preset_name="preset")
def identify_valve(
    logs: Sequence[str | Path],
    mapping=None,
    *,
    out: str | Path | None = None,
    plant: str | Path | None = None,
    preset: str = "sobczyk2016",
    cutoff: float = 40.0,
    guard: float | None = None,
    saturation: float = 0.03,
    max_motion: float = 1e-3,
    min_samples: int = 200,
    blocked_position: float | None = None,
    keep_undetermined: bool = False,
    scheduler: str = SERIAL,
    workers: int | None = None,
) -> ValveIdentification:
    """Identify the valve flows from blocked-piston logs and write a plant parameter file.

    The report is written by :func:`lugretool.report.valvereport.write_valve_report` from
    the returned result.

    ``logs`` are the bench logs, ``mapping`` their channel mapping
    (:func:`lugretool.logs.read_log`), ``out`` the plant parameter file to write (nothing when
    None) and ``min_samples`` the fewest usable samples of a process.

    Each log needs ``pressure_1``, ``pressure_2`` and ``valve_command`` (normalized, or in V
    with the ``V`` unit), and ``position`` (or ``blocked_position`` [m]). The cylinder and air
    (volumes, r, R, T, Ps, P0) come from the base setup: the log's own parameters, else
    ``plant``, else ``preset``. See :func:`flow_samples` for ``cutoff`` [Hz], ``guard``
    [s], ``saturation`` and ``max_motion`` [m].

    A process whose qmax the data do not determine (:mod:`lugretool.identify.determinacy`: its
    95 % interval, or the R^2 of its flow fit below
    :data:`~lugretool.identify.determinacy.R2_LIMIT_REGRESSION`) is not written: the call
    raises :class:`~lugretool.errors.IdentificationError` naming it, unless
    ``keep_undetermined``, which keeps the base's values of that process and says so.

    Each log is read and its flow samples computed as one task on ``scheduler`` (``serial``, the
    default, ``local`` or ``tcp://HOST:PORT``, with ``workers``: see
    :func:`lugretool.executor.executor`; one log always runs in this process); the joint fit of
    the flows runs here. The result is the same on every scheduler.
    """
    logs_given: list[str] = [str(p) for p in logs]
    if not logs_given:
        raise UsageError("give at least one log")
    if not (cutoff > 0):
        raise UsageError(f"cutoff {cutoff:g} Hz must be positive")
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(logs_given), threads=True) as ex:
        logs, notes = read_logs(logs_given, mapping, ex)
        base, more = base_setup(logs, plant, preset)
        notes += more
        setup, base_text = base.setup, base.description
        if base.kind == "preset":
            notes.append(
                f"the logs carry no parameters and no plant file is given: the cylinder volumes and the "
                f"air (Ps, P0, r, R, T) come from the {base_text}"
            )
        options = {
            "cylinder": setup.plant.cylinder,
            "air": setup.plant.air,
            "blocked_position": blocked_position,
            "cutoff": cutoff,
            "guard": guard,
            "saturation": saturation,
            "max_motion": max_motion,
        }
        samples = []
        for found, note in per_log(ex, _log_flows, [(log, options, base_text) for log in logs], logs_given):
            notes += note
            samples.append(found)
    fit = fit_valve_flows(samples, base=setup.plant.valve, min_samples=min_samples)
    notes += list(fit.warnings)
    undetermined = [p for p in fit.processes.values() if not p.identified]
    if undetermined and not keep_undetermined:
        raise IdentificationError(
            "the data do not determine "
            + "; ".join(f"valve.{p.name}: {p.reason}; to determine it, {VALVE_HINT}" for p in undetermined)
            + "; no plant file written; keep_undetermined writes the rest and keeps the base values of these"
        )
    valve = fit.valve
    for p in undetermined:
        valve = dataclasses.replace(valve, **{p.name: getattr(setup.plant.valve, p.name)})
        notes.append(f"valve.{p.name} is not determined ({p.reason}): kept the base values; {VALVE_HINT}")
    new = setup.replace(plant=dataclasses.replace(setup.plant, valve=valve))
    spool = _spool(logs, new)
    new = with_spool(new, spool)
    if not spool.identified:
        notes.append(f"{spool.line()} ({_valve_kind(setup)}); to determine it, {SPOOL_HINT}")
    else:
        notes += [
            f"{p.name} is not determined ({p.reason}): kept the base's {p.value:.4g} {p.unit}; to determine it, "
            f"{RATE_HINT}"
            for p in spool.parameters
            if not p.identified
        ]
    result = ValveIdentification(logs_given, base_text, new, fit, notes, spool=spool)
    if out is not None:
        out = Path(out)
        names = source_names(logs_given)
        changed = {}
        for name, p in fit.processes.items():
            lo, hi = p.max_flow_ci95
            for key in ("max_flow", "pressure_cubic", "command_cubic"):
                changed[f"valve.{name}.{key}"] = (
                    f"identified, valve, qmax 95 % CI {lo:.4g}..{hi:.4g}, rms error "
                    f"{100 * p.rms_relative:.2f} % of qmax, from {names}"
                    if p.identified
                    else f"not determined by {names}: kept from the base"
                )
        for p in spool.parameters if spool.identified else ():
            if not p.identified:
                continue  # the rate limit the steps do not reach: the base's
            changed[p.name] = f"identified, valve, 95 % CI {p.ci95[0]:.4g}..{p.ci95[1]:.4g}, from {names}"
        ided = [n for n, p in fit.processes.items() if p.identified]
        kept = [p.name for p in undetermined]
        header = "\n".join(
            [
                f"Plant identified by lugretool identify valve from {names}.",
                f"Identified: {'valve.' + ', '.join(ided) if ided else 'none'} (max_flow, "
                "pressure_cubic, command_cubic) from blocked-piston pressure rates.",
                *([f"Not determined by the data (base value kept): valve.{', '.join(kept)}."] if kept else []),
                *([f"Identified from fast command changes: {spool.line()[7:]}."] if spool.identified else []),
                *base_lines(base),
                f"Base (every other value): {base_text}.",
            ]
        )
        result.files.append(write_plant(new, out, header, plant_sources(new, changed, base)))
        result.out = out
    return result
