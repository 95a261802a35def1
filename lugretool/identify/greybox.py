"""Grey-box fit of recorded runs: named plant parameters from re-simulated closed-loop logs.

Each recorded run is simulated again on the plant, noise-free, with the reference, the
controller and its schedule the log carries (the ``controller`` group and the ``run`` record
that ``lugretool simulate`` writes, or ``--controller``), from the recorded initial position and
pressures. The named plant parameters (their TOML names, e.g. ``friction.sigma0`` or
``valve.fill_1.max_flow``; a bare name such as ``sigma0`` when it is unique) are fitted, jointly
over all logs, to the recorded position and chamber pressures.

The re-simulated sensors carry the *recorded* noise: each channel minus its zero-phase low-pass
(:data:`NOISE_CUTOFF`). A noise-free controller would command a cleaner valve than the one that
ran, and through the valve's nonlinear flow curves the mean flows, hence the chamber pressures,
would differ by tens of kPa: the fit would bend the valve parameters to make up for it. The
residuals compare the recorded channels with the simulated plant state, each channel weighted by
the level of that noise, so that metres and pascals weigh alike. Intervals and the refusal rules are those of every fit
(:mod:`lugretool.identify.lsqfit`, :mod:`lugretool.identify.determinacy`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lugretool.errors import LogError, LugretoolError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.identify.lsqfit import FitIdentification, LogFit, fit_determined, parameter_lines, refuse_undetermined
from lugretool.identify.plantfile import base_setup, per_log, preset_note, read_logs, write_fitted_plant
from lugretool.params import PLANT_GROUPS, Setup, checked_log_parameters, flatten, setup_from_dict, setup_to_dict
from lugretool.sim.scenarios import Scenario

#: channels compared with the re-simulation, with the simulation's own names
CHANNELS = ("position", "pressure_1", "pressure_2")
#: scenario names of logs written by lugretool and the loop each ran (when the log does not say)
SCENARIO_KINDS = {"tracking": 0, "friction-sweep": 1, "valve-test": 2, "presliding": 3}
#: zero-phase low-pass cutoff that splits a recorded channel into signal and sensor noise [Hz]
NOISE_CUTOFF = 50.0
#: velocity-loop gains of a friction-sweep log that does not carry them (the scenario's defaults)
DEFAULT_PI_GAINS = (550.0, 15000.0)


#: what data determine a greybox parameter
GREYBOX_REMEDY = (
    "record runs whose position or pressures depend on it "
    "(e.g. reversals and stops for friction, fast pressure transients for the valve)"
)


@dataclass
class GreyboxRun:
    """One recorded run prepared for re-simulation."""

    source: str
    setup: Setup  #: controller and simulation of the log, plant of the base
    scenario: Scenario
    initial_state: np.ndarray
    measured: dict[str, np.ndarray]
    scales: dict[str, float]
    sensor_noise: np.ndarray  #: (n, 3) recorded noise of position [m], pressure_1, pressure_2 [Pa]


@dataclass(kw_only=True)
class GreyboxIdentification(FitIdentification):
    """What :func:`identify_greybox` found (and wrote)."""

    names: list[str]
    runs: list[GreyboxRun]
    fit: LogFit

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
        if isinstance(value, bool) or not isinstance(value, float):
            raise UsageError(f"--fit {name!r}: {key} = {value!r} is not a number that can be fitted")
        if key in [k for k, _ in out]:
            raise UsageError(f"--fit names {key} twice")
        out.append((key, rows[key][1]))
    if not out:
        raise UsageError("--fit needs at least one parameter name, e.g. --fit sigma0,valve.fill_1.max_flow")
    return out


def with_values(setup: Setup, keys: Sequence[str], values: Sequence[float] | np.ndarray) -> Setup:
    """``setup`` with the plant parameters ``keys`` set to ``values`` (validated)."""
    data = setup_to_dict(setup, PLANT_GROUPS)
    for key, value in zip(keys, values, strict=True):
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node[part]
        node[parts[-1]] = float(value)
    return setup_from_dict(data, setup, "the grey-box fit")


def recorded_noise(values: np.ndarray, period: float) -> np.ndarray:
    """The sensor noise of a recorded channel: the channel minus its zero-phase low-pass."""
    from scipy import signal

    nyquist = 0.5 / period
    if NOISE_CUTOFF >= nyquist or values.size < 16:
        return np.zeros_like(values)
    b, a = signal.butter(2, NOISE_CUTOFF / nyquist)
    return values - signal.filtfilt(b, a, values)


def _references(log, kind: int, period: float) -> np.ndarray:
    n = len(log)
    refs = np.zeros((n, 4))

    def column(name: str) -> np.ndarray:
        log.require(name, command=f"to re-simulate the run ({_KIND_TEXT[kind]})")
        return np.array(log[name], float)

    if kind == 0:
        refs[:, 0] = column("position_ref")
        for i, name in enumerate(("velocity_ref", "acceleration_ref", "jerk_ref"), start=1):
            refs[:, i] = log[name] if name in log.columns else np.gradient(refs[:, i - 1], period)
    elif kind == 1:
        refs[:, 1] = column("velocity_ref")
        if "position_ref" in log.columns:
            refs[:, 0] = log["position_ref"]
    elif kind == 2:
        refs[:, 0] = column("valve_command")
    else:
        refs[:, 0] = column("differential_pressure_ref")
        refs[:, 1] = np.gradient(refs[:, 0], period)
    return refs


_KIND_TEXT = {0: "cascade controller", 1: "velocity loop", 2: "open-loop command", 3: "differential-pressure loop"}


def prepare_run(log, base: Setup, controller_file=None) -> GreyboxRun:
    """The setup, scenario and initial state that re-simulate ``log`` on the ``base`` plant."""
    from lugretool.identify.dynamic import uniform_period
    from lugretool.params import load_setup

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
    kind = int(kind)
    if kind not in _KIND_TEXT:
        raise LogError(f"{log.source}: run kind {kind!r} is none of {sorted(_KIND_TEXT)}")
    pi_gains = tuple(float(g) for g in run.get("pi_gains", DEFAULT_PI_GAINS if kind == 1 else (0.0, 0.0)))
    time = log.time_s
    period = uniform_period(time, log.source)
    control = setup.controller.control_period
    if abs(period - control) > 1e-6 * control:
        raise LogError(
            f"{log.source}: samples every {period:.6g} s, but the controller's control period is {control:.6g} s "
            "(the re-simulation runs on the control grid; expected one sample per control period)"
        )
    log.require("position", command="for a grey-box fit")
    refs = _references(log, kind, control)
    scenario = Scenario(
        str(run.get("scenario", "recorded")),
        np.arange(len(log)) * control,
        refs,
        kind,
        float(log["position"][0]),
        pi_gains,  # type: ignore[arg-type]
        f"re-simulation of {Path(log.source).name}",
    )
    air = setup.plant.air
    middle = 0.5 * (air.supply_pressure + air.atmospheric_pressure)
    p1 = float(log["pressure_1"][0]) if "pressure_1" in log.columns else middle
    p2 = float(log["pressure_2"][0]) if "pressure_2" in log.columns else middle
    state = np.array([float(log["position"][0]), 0.0, p1, p2, 0.0])
    measured, scales = {}, {}
    noise = np.zeros((len(log), 3))
    for i, name in enumerate(CHANNELS):
        if name in log.columns:
            values = np.array(log[name], float)
            noise[:, i] = recorded_noise(values, control)
            scale = float(np.std(noise[:, i]))
            spread = float(np.std(values))
            if not (scale > 1e-6 * spread):  # a noise-free log: weigh by the spread instead
                scale = spread if spread > 0 else 1.0
            measured[name], scales[name] = values, scale
    return GreyboxRun(log.source, setup, scenario, state, measured, scales, noise)


def run_residuals(plant_setup: Setup, run: GreyboxRun) -> np.ndarray:
    """Weighted measured-minus-simulated residuals of one run on ``plant_setup``'s plant."""
    from lugretool.sim.run import simulate

    setup = run.setup.replace(plant=plant_setup.plant)
    result = simulate(setup, run.scenario, initial_state=run.initial_state, sensor_noise=run.sensor_noise)
    return np.concatenate(
        [(values - result["true_" + name]) / run.scales[name] for name, values in run.measured.items()]
    )


def _log_run(task) -> GreyboxRun:
    """:func:`prepare_run` of one log (one task of :func:`identify_greybox`)."""
    log, base, controller_file = task
    return prepare_run(log, base, controller_file)


def identify_greybox(
    paths: Sequence[str | Path],
    fit: Sequence[str],
    mapping=None,
    *,
    out: str | Path | None = None,
    report: str | Path | None = None,
    plant_file: str | Path | None = None,
    controller_file: str | Path | None = None,
    preset_name: str = "sobczyk2016",
    keep_undetermined: bool = False,
    scheduler: str = SERIAL,
    workers: int | None = None,
) -> GreyboxIdentification:
    """Fit the plant parameters ``fit`` (TOML names) to recorded runs by re-simulating them.

    Parameters
    ----------
    paths : list of paths
        Recorded runs (MCAP, CSV, Parquet) with position and, where recorded, the pressures;
        each carries its controller (logs from ``lugretool simulate`` do) or ``controller_file``
        gives it.
    fit : list of str
        Plant parameters to fit, e.g. ``["sigma0", "valve.fill_1.max_flow"]``.
    out, report : path, optional
        Plant file to write and report directory.
    plant_file : path, optional
        Base plant (start values and every value not fitted); else the first log's parameters,
        else ``preset_name``.
    controller_file : path, optional
        Controller that ran the logs (instead of theirs).
    keep_undetermined : bool
        Write the plant file even when a parameter is not determined (it keeps its prior).
    scheduler : str
        Where each log is read and prepared for its re-simulation (:func:`prepare_run`: the
        setup, reference, initial state and recorded noise), one task per log: ``serial`` (the
        default, in this process), ``local`` or ``tcp://HOST:PORT`` (see
        :func:`lugretool.executor.executor`; one log always runs in this process). The fit and
        every re-simulation it asks for run here: the optimizer's evaluations come one after
        another, each re-simulating every run once, and sending them to the workers would add
        a round trip (and the wait for the slowest run) to every evaluation. The result is the
        same on every scheduler.
    workers : int, optional
        Worker threads of the local cluster (default: the cores).

    Raises
    ------
    IdentificationError
        When a parameter is not determined and ``keep_undetermined`` is False (nothing written
        but the report).
    """
    names_in = [str(p) for p in paths]
    if not names_in:
        raise UsageError("give at least one log")
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(names_in), threads=True) as ex:
        logs, notes = read_logs(names_in, mapping, ex)
        origin, more = base_setup(logs, plant_file, preset_name)
        notes += more + preset_note(origin)
        base, base_text = origin.setup, origin.description
        resolved = resolve_names(base, list(fit))
        runs = per_log(ex, _log_run, [(log, base, controller_file) for log in logs], names_in)
    keys = [k for k, _ in resolved]
    units = [u for _, u in resolved]
    table = {k: v for k, v, _ in flatten(base, PLANT_GROUPS)}
    priors = [float(table[k]) for k in keys]
    sizes = [sum(v.size for v in r.measured.values()) for r in runs]

    def residual(values: np.ndarray) -> np.ndarray:
        try:
            plant = with_values(base, keys, values)
            return np.concatenate([run_residuals(plant, r) for r in runs])
        except LugretoolError:  # an invalid record or a diverged simulation
            return np.full(sum(sizes), np.inf)

    centred = np.concatenate([(v - v.mean()) / r.scales[name] for r in runs for name, v in r.measured.items()])
    result_fit = fit_determined(
        residual, keys, priors, units, float(np.mean(centred**2)), starts=[priors], correlated=True
    )
    values = [p.value for p in result_fit.parameters]
    setup = with_values(base, keys, values)
    result = GreyboxIdentification(
        sources=names_in,
        base=base_text,
        names=keys,
        setup=setup,
        prior=base,
        runs=runs,
        fit=result_fit,
        parameters=result_fit.parameters,
        warnings=notes,
    )
    if report is not None:
        from lugretool.report.dynamicreport import write_greybox_report

        result.files += write_greybox_report(result, Path(report))
    refuse_undetermined(result.parameters, keep_undetermined, lambda p: GREYBOX_REMEDY, result.warnings)
    if out is not None:
        result.files.append(write_fitted_plant(setup, Path(out), "greybox", names_in, result.parameters, keys, origin))
    return result
