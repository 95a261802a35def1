"""Machine-readable metrics of a simulated run (``metrics.json``): the tracking test's windows,
estimates and stability conditions, and the summary of an identification scenario."""

from __future__ import annotations

import numpy as np

from lugretool.control import Mode
from lugretool.metrics import monotonic_fraction, stability_conditions, tracking_windows, window_edges
from lugretool.sim.run import SimulationResult

#: the adaptive estimates of a run, in the order of the controller's bounds
ESTIMATES = ("sigma0_hat", "sigma1_hat", "sigma2_hat")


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
