"""Reports of ``identify dynamic`` and ``identify greybox``: overlays, loops, residuals, CIs, trace."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import atomic_write_text
from lugretool.report.pages import Page
from lugretool.report.plots import _pyplot, figure_files, save_figure


def _json(data: Any) -> str:
    def clean(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        return value

    return json.dumps(clean(data), indent=2, allow_nan=False) + "\n"


def parameter_table(page: Page, parameters: Any) -> None:
    """One row per fitted parameter: value, prior, what the optimizer found, CI, verdict."""
    rows = []
    for p in parameters:
        ci = "nan" if not all(math.isfinite(c) for c in p.ci95) else f"{p.ci95[0]:.5g} .. {p.ci95[1]:.5g}"
        verdict = "identified" if p.identified else f"not determined: {p.reason}; prior kept"
        rows.append([p.name, f"{p.value:.6g}", p.unit, f"{p.prior:.6g}", f"{p.fitted:.6g}", ci, verdict])
    page.table(["parameter", "value", "unit", "prior", "fitted", "95 % CI", "verdict"], rows)


def optimizer_trace(fit: Any, names: Any, path: Path) -> Path:
    """Cost and parameter values at every residual evaluation, one colour per start."""
    plt = _pyplot()
    trace = fit.trace
    fig, axes = plt.subplots(1 + len(names), 1, figsize=(9, 2.0 * (1 + len(names)) + 0.5), sharex=True)
    for start in np.unique(trace[:, 0]):
        sel = trace[:, 0] == start
        axes[0].semilogy(
            trace[sel, 1], np.maximum(trace[sel, 2], 1e-300), ".-", ms=3, lw=0.8, label=f"start {int(start)}"
        )
        for j, _ in enumerate(names):
            axes[1 + j].semilogy(trace[sel, 1], trace[sel, 3 + j], ".-", ms=3, lw=0.8)
    axes[0].set_ylabel("cost")
    axes[0].legend(fontsize=8)
    for j, name in enumerate(names):
        axes[1 + j].set_ylabel(name)
    axes[-1].set_xlabel("residual evaluation")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return save_figure(fig, path)


def dynamic_report_files(directory: Path) -> list[Path]:
    """Every file :func:`write_dynamic_report` may write in ``directory``."""
    directory = Path(directory)
    figures = [f for name in ("dynamic_fit", "dynamic_trace") for f in figure_files(directory / name)]
    return [*figures, *Page.files(directory, "report"), directory / "dynamic.json"]


def write_dynamic_report(result: Any, directory: Path) -> list[Path]:
    """Report of :func:`lugretool.identify.dynamic.identify_dynamic` under ``directory``."""
    from lugretool.control import plant_vector
    from lugretool.identify.presliding import BURN_IN, PARAMETERS, simulate_segment

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    page = Page("Dynamic friction: sigma0 and sigma1 from pre-sliding displacement")
    page.text(f"Logs: {', '.join(Path(s).name for s in result.sources)}. Base: {result.base}.")
    page.text(
        "The piston's displacement is simulated with the plant's LuGre model driven by the measured force "
        f"({', '.join(sorted({r.drive for r in result.records}))}), from rest in each stick segment; the first "
        f"{BURN_IN:g} s of a segment and its mean offset are left out of the residual."
    )
    page.heading("Parameters")
    parameter_table(page, result.parameters)
    if result.fit is not None:
        page.text(
            f"rms residual {1e6 * result.fit.rms_residual:.4g} um, R^2 {result.fit.r_squared:.6f}, condition number "
            f"{result.fit.condition_number:.4g}. Intervals: s^2 (J^T J)^-1 at the optimum plus the noise of the "
            "measured force propagated through the fit, first order in each value."
        )
    for note in result.warnings:
        page.text(f"Note: {note}")
    files: list[Path] = []
    page.heading("Stick segments")
    page.table(
        ["log", "start [s]", "stop [s]", "force swing [N]", "pre-sliding content"],
        [
            [
                Path(result.records[s.log].source).name,
                f"{s.start * result.records[s.log].period:.3f}",
                f"{s.stop * result.records[s.log].period:.3f}",
                f"{s.force_swing:.3g}",
                "yes" if s.content else "no",
            ]
            for s in result.segments
        ],
    )
    used = [s for s in result.segments if s.content]
    if used:
        vector = plant_vector(result.setup.plant)
        prior_vector = plant_vector(result.prior.plant)
        fig, axes = plt.subplots(3, 1, figsize=(10, 8))
        for seg in used:
            record = result.records[seg.log]
            a, b = seg.start, seg.stop
            burn = int(round(BURN_IN / record.period))
            t = record.time[a:b][burn:]
            y = record.position[a:b][burn:]
            fitted = simulate_segment(vector, record, seg)[0][burn:]
            prior = simulate_segment(prior_vector, record, seg)[0][burn:]
            offset = np.mean(y - fitted)
            axes[0].plot(t, 1e3 * (y - y.mean()), "k", lw=0.5)
            axes[0].plot(t, 1e3 * (fitted + offset - y.mean()), "C1", lw=1.0)
            axes[0].plot(t, 1e3 * (prior + np.mean(y - prior) - y.mean()), "C0--", lw=0.7)
            axes[1].plot(1e3 * (y - y.mean()), record.force[a:b][burn:], "k", lw=0.3)
            axes[1].plot(1e3 * (fitted + offset - y.mean()), record.force[a:b][burn:], "C1", lw=0.8)
            axes[2].plot(t, 1e6 * (y - fitted - offset), "C3", lw=0.4)
        axes[0].set_ylabel("displacement [mm]")
        axes[0].set_xlabel("time [s]")
        axes[0].legend(["measured", "fitted", "prior"], fontsize=8)
        axes[1].set_xlabel("displacement [mm]")
        axes[1].set_ylabel("force [N]")
        axes[1].set_title("force-displacement hysteresis (black measured, orange fitted)", fontsize=9)
        axes[2].set_ylabel("residual [um]")
        axes[2].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        image = save_figure(fig, directory / "dynamic_fit.png")
        files.append(image)
        page.heading("Measured and fitted displacement, hysteresis loops, residuals")
        page.image(
            image, "pre-sliding displacement (each segment about its mean), force against displacement, residual"
        )
    if result.fit is not None and result.fit.trace.size:
        image = optimizer_trace(result.fit, PARAMETERS, directory / "dynamic_trace.png")
        files.append(image)
        page.heading("Optimizer trace")
        page.image(image, "cost and parameters at each residual evaluation")
    files += page.write(directory, "report")
    files.append(atomic_write_text(directory / "dynamic.json", _json(result.to_dict())))
    return files


def greybox_report_files(directory: Path) -> list[Path]:
    """Every file :func:`write_greybox_report` may write in ``directory`` (``greybox_run_*``: one figure per log)."""
    directory = Path(directory)
    figures = [f for name in ("greybox_run_*", "greybox_trace") for f in figure_files(directory / name)]
    return [*figures, *Page.files(directory, "report"), directory / "greybox.json"]


def write_greybox_report(result: Any, directory: Path) -> list[Path]:
    """Report of :func:`lugretool.identify.greybox.identify_greybox` under ``directory``."""
    from lugretool.sim.run import simulate

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    page = Page("Grey-box fit of recorded runs")
    page.text(f"Logs: {', '.join(Path(s).name for s in result.sources)}. Base: {result.base}.")
    page.text(
        "Each run is simulated again, noise-free, with its reference, controller and schedule; residuals are "
        "weighted by each channel's noise level ("
        + "; ".join(", ".join(f"{k} {v:.3g}" for k, v in r.scales.items()) for r in result.runs)
        + ")."
    )
    page.heading("Parameters")
    parameter_table(page, result.parameters)
    page.text(
        f"rms weighted residual {result.fit.rms_residual:.4g}, R^2 {result.fit.r_squared:.6f}, condition number "
        f"{result.fit.condition_number:.4g}. Intervals: s^2 (J^T J)^-1 at the optimum scaled by the residuals' "
        "autocorrelation time, first order in each value; the re-simulation drifts from the record, so they are "
        "optimistic."
    )
    for note in result.warnings:
        page.text(f"Note: {note}")
    files: list[Path] = []
    for i, run in enumerate(result.runs):
        fitted = simulate(
            run.setup.replace(plant=result.setup.plant), run.scenario, noise=False, initial_state=run.initial_state
        )
        prior = simulate(
            run.setup.replace(plant=result.prior.plant), run.scenario, noise=False, initial_state=run.initial_state
        )
        names = list(run.measured)
        fig, axes = plt.subplots(2 * len(names), 1, figsize=(10, 2.2 * 2 * len(names)), sharex=True)
        t = run.scenario.times
        for j, name in enumerate(names):
            scale = 1e3 if name == "position" else 1e-5
            unit = "mm" if name == "position" else "bar"
            ax = axes[2 * j]
            ax.plot(t, scale * run.measured[name], "k", lw=0.5, label="measured")
            ax.plot(t, scale * fitted["true_" + name], "C1", lw=0.8, label="fitted")
            ax.plot(t, scale * prior["true_" + name], "C0--", lw=0.6, label="prior")
            ax.set_ylabel(f"{name} [{unit}]")
            ax.legend(fontsize=7)
            axes[2 * j + 1].plot(t, scale * (run.measured[name] - fitted["true_" + name]), "C3", lw=0.4)
            axes[2 * j + 1].set_ylabel(f"residual [{unit}]")
        axes[-1].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        image = save_figure(fig, directory / f"greybox_run_{i}.png")
        files.append(image)
        page.heading(f"{Path(run.source).name}: measured, fitted and prior; residuals")
        page.image(image, f"{Path(run.source).name}: recorded channels against the re-simulation")
    if result.fit.trace.size:
        image = optimizer_trace(result.fit, result.names, directory / "greybox_trace.png")
        files.append(image)
        page.heading("Optimizer trace")
        page.image(image, "cost and parameters at each residual evaluation")
    files += page.write(directory, "report")
    files.append(atomic_write_text(directory / "greybox.json", _json(result.to_dict())))
    return files
