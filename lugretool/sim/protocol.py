"""The paper's test protocol and single scenario runs, with their files on disk.

``run_protocol`` runs the tracking test for Table 1's gain sets under the schedule and writes,
per gain set, a bench log and ``metrics.json``, then one report (HTML, Markdown, PNGs).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lugretool._io import json_safe, write_json
from lugretool.control import Mode
from lugretool.errors import UsageError
from lugretool.params import Setup, load_setup, preset, setup_to_dict
from lugretool.presets import GAIN_SETS, with_gain_set
from lugretool.report.metrics import (
    monotonic_fraction,
    stability_conditions,
    tracking_windows,
    window_edges,
)
from lugretool.sim import scenarios
from lugretool.sim.run import SimulationResult, simulate

LOG_FORMATS = ("mcap", "csv", "parquet")
ESTIMATES = ("sigma0_hat", "sigma1_hat", "sigma2_hat")


def log_parameters(result: SimulationResult, gain_set: int | None = None) -> dict:
    """What a simulated log carries: every parameter group, and how the run was made."""
    parameters = json_safe(setup_to_dict(result.setup), infinity_as_text=True)
    parameters["run"] = {
        "scenario": result.scenario.name,
        "description": result.scenario.description,
        "seed": result.seed,
        "noise": result.noise,
        "kind": int(result.scenario.kind),
        "pi_gains": [float(g) for g in result.scenario.pi_gains],
    }
    if gain_set is not None:
        parameters["run"]["gain_set"] = gain_set
    return parameters


def write_run_log(result: SimulationResult, path: Path, gain_set: int | None = None) -> Path:
    """Write a run as a bench log in the canonical signals (format from the suffix)."""
    from lugretool.logs import write_log

    columns = {"time": result.time, **result.data}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_log(columns, path, parameters=log_parameters(result, gain_set))


def run_metrics(result: SimulationResult, gain_set: int | None = None) -> dict:
    """Machine-readable metrics of a run: windows, final estimates, stability conditions."""
    setup = result.setup
    time, error = result.time, result.tracking_error
    edges = window_edges(time)
    windows = tracking_windows(time, error, {n: result[n] for n in ESTIMATES})
    saturated = np.abs(result["valve_command"]) >= 0.999
    for row, (start, stop) in zip(windows, edges, strict=True):
        row["valve_saturation_fraction"] = float(np.mean(saturated[start:stop]))
    controller, truth = setup.controller, setup.plant.friction
    stability = {
        "bench_truth": stability_conditions(
            result["true_velocity"],
            truth.sigma0,
            truth.sigma1,
            truth.coulomb_friction,
            truth.static_friction,
            truth.stribeck_velocity,
            controller.friction.kv,
            controller.observer_gain,
            controller.damping_gain,
        ),
        "final_estimates": stability_conditions(
            result["velocity"],
            max(result["sigma0_hat"][-1], 1e-300),
            result["sigma1_hat"][-1],
            controller.friction.coulomb_friction,
            controller.friction.static_friction,
            controller.friction.stribeck_velocity,
            controller.friction.kv,
            controller.observer_gain,
            controller.damping_gain,
        ),
    }
    # drift is judged over the windows in which adaptation ran throughout
    adaptive_edges = [(a, b) for a, b in edges if np.all(result["mode"][a:b] == Mode.ADAPTIVE)]
    estimates = {}
    for name in ESTIMATES:
        values = result[name]
        index = ESTIMATES.index(name)
        lower = controller.lower_bounds[index]
        at_lower = np.nonzero(values <= lower)[0]
        estimates[name] = {
            "initial": float(values[0]),
            "final": float(values[-1]),
            "min": float(values.min()),
            "max": float(values.max()),
            "rising_window_fraction": monotonic_fraction(values, adaptive_edges),
            "first_time_at_lower_bound": float(time[at_lower[0]]) if at_lower.size else None,
        }
    return {
        "scenario": result.scenario.name,
        "description": result.scenario.description,
        "gain_set": gain_set,
        "sliding_gain": controller.sliding_gain,
        "damping_gain": controller.damping_gain,
        "duration": float(time[-1] - time[0] + controller.control_period),
        "seed": result.seed,
        "noise": result.noise,
        "peak_error": float(np.max(np.abs(error))),
        "rms_error": float(np.sqrt(np.mean(error * error))),
        "windows": windows,
        "estimates": estimates,
        "stability": stability,
    }


@dataclass
class ProtocolOutcome:
    """What :func:`run_protocol` produced."""

    results: dict[int, SimulationResult]
    metrics: dict[int, dict]
    findings: list[dict]
    report: Path | None
    files: list[Path]


def _simulate_gain_set(args, progress: Callable[[float], None] | None = None):
    setup, number, duration, seed, noise, trajectory = args
    scenario = scenarios.tracking(duration=duration, period=setup.controller.control_period, trajectory=trajectory)
    return number, simulate(
        with_gain_set(setup, number), scenario, seed=seed, noise=noise, progress=_increments(progress)
    )


def _increments(progress: Callable[[float], None] | None):
    """Turn a callback of simulated seconds done so far into one of increments."""
    if progress is None:
        return None
    done = [0.0]

    def step(t: float) -> None:
        progress(t - done[0])
        done[0] = t

    return step


def paper_findings(metrics: dict[int, dict], results: dict[int, SimulationResult]) -> list[dict]:
    """Each finding of the paper (MODEL.md section 6) with the simulated figure and a verdict."""
    findings = []
    numbers = sorted(metrics)

    def window(number, index):
        rows = metrics[number]["windows"]
        return rows[min(index, len(rows) - 1)]

    # 1. no compensation: the piston stops short of the reference at reversals
    shortfalls = []
    for n in numbers:
        r = results[n]
        sel = r.time < r.setup.controller.compensation_start
        if not np.any(sel):
            continue
        ref, pos = r["position_ref"][sel], r["position"][sel]
        shortfalls.append(float(max(ref.max() - pos.max(), pos.min() - ref.min())))
    if shortfalls:
        findings.append(
            {
                "finding": "without compensation, stiction stops the piston short at reversals",
                "paper": "qualitative (Sec. 5)",
                "simulated": f"turning points short by {1e3 * min(shortfalls):.1f} to "
                f"{1e3 * max(shortfalls):.1f} mm (0-15 s)",
                "holds": bool(min(shortfalls) > 1e-3),
            }
        )
    # 2. nominal estimates overcompensate: errors grow in the fixed window
    if all(len(metrics[n]["windows"]) >= 2 for n in numbers):
        grow = [window(n, 1)["rms_error"] > window(n, 0)["rms_error"] for n in numbers]
        findings.append(
            {
                "finding": "compensation with the nominal estimates overcompensates: errors grow",
                "paper": "rms error grows from 0-15 s to 15-30 s",
                "simulated": "; ".join(
                    f"set {n}: {1e3 * window(n, 0)['rms_error']:.1f} -> {1e3 * window(n, 1)['rms_error']:.1f} mm rms"
                    for n in numbers
                ),
                "holds": bool(all(grow)),
            }
        )
    # 3. smallest peak with adaptation (last window)
    if all(len(metrics[n]["windows"]) >= 3 for n in numbers):
        last_peaks = {n: window(n, -1)["peak_error"] for n in numbers}
        best = min(last_peaks, key=last_peaks.get)
        findings.append(
            {
                "finding": "with adaptation, the smallest peak error is 2.9 cm (7.3 % of amplitude)",
                "paper": "29 mm",
                "simulated": f"{1e3 * last_peaks[best]:.1f} mm (gain set {best}, last window)",
                "holds": bool(abs(last_peaks[best] - 0.029) <= 0.5 * 0.029),
            }
        )
    # 4. largest errors at reversals (the start-up transient of the first cycle left out)
    at_reversal = []
    for n in numbers:
        r = results[n]
        settled = r.time >= r.time[0] + np.pi
        if np.count_nonzero(settled) < 100:
            continue
        speed = np.abs(r["velocity_ref"][settled])
        error = np.abs(r.tracking_error[settled])
        worst = error >= np.quantile(error, 0.99)
        at_reversal.append(float(np.mean(speed[worst] < 0.5 * speed.max())))
    if at_reversal:
        findings.append(
            {
                "finding": "largest errors occur at reversals",
                "paper": "qualitative (Sec. 5)",
                "simulated": "share of the worst 1 % errors at |v_ref| < half its peak: "
                + ", ".join(f"{100 * f:.0f} %" for f in at_reversal),
                "holds": bool(min(at_reversal) > 0.5),
            }
        )
    # 5. sigma1_hat rises monotonically in every gain set
    fractions = [metrics[n]["estimates"]["sigma1_hat"]["rising_window_fraction"] for n in numbers]
    if all(f == f for f in fractions):  # NaN: fewer than two adaptive windows to compare
        findings.append(
            {
                "finding": "sigma1_hat rises monotonically in every gain set",
                "paper": "monotonic rise (Fig. 6)",
                "simulated": "share of adaptive windows whose mean rose over the previous one: "
                + ", ".join(f"{100 * f:.0f} %" for f in fractions),
                "holds": bool(min(fractions) == 1.0),
            }
        )
    # 6. gain set 5: sigma2_hat falls to its lower bound
    if 5 in metrics:
        est = metrics[5]["estimates"]["sigma2_hat"]
        findings.append(
            {
                "finding": "for gain set 5, sigma2_hat falls to its lower bound 0",
                "paper": "reaches 0",
                "simulated": f"final {est['final']:.3g} N s/m, minimum {est['min']:.3g} N s/m",
                "holds": bool(est["first_time_at_lower_bound"] is not None),
            }
        )
    return findings


def run_protocol(
    setup: Setup,
    out: Path,
    gain_sets=None,
    duration: float = 300.0,
    seed: int = 0,
    noise: bool = True,
    jobs: int = 1,
    log_format: str = "mcap",
    trajectory: str = "sine",
    progress: Callable[[float], None] | None = None,
    write_report: bool = True,
    status: Callable[[str], None] | None = None,
) -> ProtocolOutcome:
    """Run the paper's tracking test for ``gain_sets`` (default all of Table 1) and write it all.

    Files: ``<out>/gain_set_<n>/log.<format>``, ``<out>/gain_set_<n>/metrics.json``,
    ``<out>/metrics.json`` (all runs and the findings) and the report
    ``<out>/report.html`` / ``report.md`` with PNGs. ``status`` is told what is being written.
    """
    say = status or (lambda message: None)
    if log_format not in LOG_FORMATS:
        raise UsageError(f"unknown log format {log_format!r}; expected {', '.join(LOG_FORMATS)}")
    numbers = list(range(1, len(GAIN_SETS) + 1)) if gain_sets is None else list(gain_sets)
    for n in numbers:
        with_gain_set(setup, n)  # validates the number
    out = Path(out)
    tasks = [(setup, n, duration, seed, noise, trajectory) for n in numbers]
    results: dict[int, SimulationResult] = {}
    if jobs > 1 and len(tasks) > 1:
        from lugretool.executor import executor

        advance = None if progress is None else (lambda _done: progress(duration))
        with executor("local", min(jobs, len(tasks))) as ex:
            names = [f"gain set {n}" for n in numbers]
            for number, result in ex.map(_simulate_gain_set, tasks, names=names, progress=advance):
                results[number] = result
    else:  # in this process: progress per simulated chunk, errors as they are
        for task in tasks:
            number, result = _simulate_gain_set(task, progress)
            results[number] = result
    files: list[Path] = []
    metrics = {}
    for n in numbers:
        metrics[n] = run_metrics(results[n], gain_set=n)
        directory = out / f"gain_set_{n}"
        say(f"writing {directory / f'log.{log_format}'}")
        files.append(write_run_log(results[n], directory / f"log.{log_format}", gain_set=n))
        files.append(write_json(metrics[n], directory / "metrics.json"))
    findings = paper_findings(metrics, results)
    files.append(
        write_json({"runs": {str(n): metrics[n] for n in numbers}, "findings": findings}, out / "metrics.json")
    )
    report = None
    if write_report:
        from lugretool.report.simreport import write_protocol_report

        say(f"writing the report under {out}")
        report_files = write_protocol_report(results, metrics, findings, out)
        files.extend(report_files)
        report = report_files[0]
    return ProtocolOutcome(results, metrics, findings, report, files)


def run_scenario(
    setup: Setup,
    scenario: scenarios.Scenario,
    out: Path,
    seed: int = 0,
    noise: bool = True,
    log_format: str = "mcap",
    progress: Callable[[float], None] | None = None,
) -> tuple[SimulationResult, list[Path]]:
    """Run one scenario and write ``<out>/log.<format>`` and ``<out>/metrics.json``."""
    if log_format not in LOG_FORMATS:
        raise UsageError(f"unknown log format {log_format!r}; expected {', '.join(LOG_FORMATS)}")
    result = simulate(setup, scenario, seed=seed, noise=noise, progress=_increments(progress))
    out = Path(out)
    files = [write_run_log(result, out / f"log.{log_format}")]
    metrics = run_metrics(result) if scenario.name == "tracking" else scenario_metrics(result)
    files.append(write_json(metrics, out / "metrics.json"))
    return result, files


def scenario_metrics(result: SimulationResult) -> dict:
    """Summary of an identification run (friction sweep or valve test)."""
    data = result.data
    summary = {
        "scenario": result.scenario.name,
        "description": result.scenario.description,
        "duration": float(result.time[-1] + result.setup.controller.control_period),
        "seed": result.seed,
        "noise": result.noise,
        "pressure_1_range": [float(data["true_pressure_1"].min()), float(data["true_pressure_1"].max())],
        "pressure_2_range": [float(data["true_pressure_2"].min()), float(data["true_pressure_2"].max())],
    }
    if result.scenario.name == "friction-sweep":
        plateaus = []
        for start, stop in result.scenario.segments:
            settle = start + (stop - start) // 3  # drop the first third: transients
            v = data["true_velocity"][settle:stop]
            plateaus.append(
                {
                    "velocity_ref": float(result["velocity_ref"][start]),
                    "velocity_mean": float(v.mean()),
                    "velocity_std": float(v.std()),
                }
            )
        summary["plateaus"] = plateaus
    return summary


def load_run_setup(
    preset_name: str = "sobczyk2016", plant_file: Path | None = None, controller_file: Path | None = None
) -> Setup:
    """The preset with the plant groups of ``plant_file`` and the controller of
    ``controller_file`` (either may hold any groups; the controller file is read last)."""
    setup = preset(preset_name)
    for path in (plant_file, controller_file):
        if path is not None:
            setup = load_setup(path, base=setup)
    return setup


@dataclass
class SimulateOutcome:
    """What :func:`simulate_bench` produced.

    ``metrics`` maps each gain set of a protocol run to its metrics (empty for a single
    scenario); ``result`` is the run of a single scenario (None for a protocol run, whose runs
    are in ``protocol.results``).
    """

    report: Path | None
    files: list[Path]
    findings: list[dict]
    metrics: dict[int, dict]
    result: SimulationResult | None = None
    protocol: ProtocolOutcome | None = None


def simulate_bench(
    setup: Setup,
    out: Path,
    scenario: str = "tracking",
    gain_sets: list[int] | None = None,
    duration: float | None = None,
    seed: int = 0,
    noise: bool = True,
    jobs: int = 1,
    log_format: str = "mcap",
    trajectory: str = "sine",
    trajectory_file: Path | None = None,
    speeds: tuple[float, ...] | None = None,
    commands: tuple[float, ...] | None = None,
    progress_factory: Callable[[float], contextlib.AbstractContextManager] | None = None,
    status: Callable[[str], None] | None = None,
) -> SimulateOutcome:
    """Run a scenario on the simulated bench of ``setup`` and write its files under ``out``.

    The ``tracking`` scenario with the sine trajectory is the paper's protocol
    (:func:`run_protocol`) over ``gain_sets`` (None: all of Table 1), ``duration`` [s] each
    (default 300). A step or CSV trajectory (``trajectory_file``) runs one gain set (None:
    set 1) for ``duration`` (default 30 s). ``friction-sweep`` holds the piston at ``speeds``
    [m/s] and ``valve-test`` steps the blocked valve through ``commands`` in (0, 1]; for them
    ``duration`` cuts the programme short.

    ``progress_factory(total_seconds)`` returns a context manager whose value is called with
    each increment of simulated time [s].
    """
    period = setup.controller.control_period
    if jobs < 1:
        raise UsageError(f"jobs = {jobs} must be >= 1")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"duration {duration:g} s must be a positive number")
    if scenario not in scenarios.SCENARIOS:
        raise UsageError(f"unknown scenario {scenario!r}; expected one of {', '.join(scenarios.SCENARIOS)}")

    def bar(total):
        if progress_factory is None:
            return contextlib.nullcontext(None)
        return progress_factory(total)

    if scenario == "tracking" and trajectory == "sine" and trajectory_file is None:
        numbers = list(range(1, len(GAIN_SETS) + 1)) if gain_sets is None else list(gain_sets)
        length = 300.0 if duration is None else duration
        with bar(length * len(numbers)) as advance:
            outcome = run_protocol(
                setup, out, numbers, length, seed, noise, jobs, log_format, trajectory, progress=advance, status=status
            )
        return SimulateOutcome(outcome.report, outcome.files, outcome.findings, outcome.metrics, protocol=outcome)
    if scenario == "tracking":
        numbers = [1] if gain_sets is None else list(gain_sets)
        if len(numbers) != 1:
            raise UsageError("a step or CSV trajectory runs one gain set")
        program = scenarios.tracking(
            duration=30.0 if duration is None else duration,
            period=period,
            trajectory="csv" if trajectory_file else trajectory,
            csv_path=trajectory_file,
        )
        setup = with_gain_set(setup, numbers[0])
    elif scenario == "friction-sweep":
        program = scenarios.friction_sweep(speeds or scenarios.DEFAULT_SWEEP_SPEEDS, period=period)
    elif scenario == "presliding":
        program = scenarios.presliding(setup.plant.friction.static_friction, setup.plant.cylinder.area, period=period)
    else:
        program = scenarios.valve_test(commands or scenarios.DEFAULT_VALVE_COMMANDS, period=period)
    if duration is not None and scenario != "tracking":
        keep = int(round(duration / period))
        if keep < 2:
            raise UsageError(f"duration {duration:g} s is shorter than two control periods")
        program = scenarios.Scenario(
            program.name,
            program.times[:keep],
            program.references[:keep],
            program.kind,
            program.initial_position,
            program.pi_gains,
            program.description,
            [s for s in program.segments if s[1] <= keep],
            program.reference_columns,
        )
    with bar(program.times.size * period) as advance:
        result, files = run_scenario(setup, program, out, seed, noise, log_format, progress=advance)
    return SimulateOutcome(None, files, [], {}, result=result)
