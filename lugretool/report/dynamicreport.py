"""Reports of ``identify dynamic`` and ``identify greybox``: overlays, loops, residuals, CIs, trace."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import atomic_write_text
from lugretool.errors import LugretoolError
from lugretool.report.interactive import Panel, Trace, XYPanel
from lugretool.report.plots import _pyplot, figure_files, save_figure
from lugretool.report.reportpage import ReportPage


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


def parameter_table(page: ReportPage, parameters: Any) -> None:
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


def trace_panels(fit: Any, names: Any) -> tuple[list[Panel], np.ndarray]:
    """The optimizer trace: log10 of the cost and each parameter at every residual evaluation,
    one colour per start."""
    trace = fit.trace
    # every evaluation in the order made: the rounds of a refit count their evaluations anew
    evaluation = np.arange(trace.shape[0], dtype=float)
    starts = np.unique(trace[:, 0])
    panels = [
        Panel(
            "cost",
            "log10 cost [1]",
            [
                Trace(
                    f"start {int(k)}",
                    np.log10(np.maximum(trace[trace[:, 0] == k, 2], 1e-300)),
                    "1",
                    "markers",
                    x=evaluation[trace[:, 0] == k],
                )
                for k in starts
            ],
            height=140,
        )
    ]
    for j, name in enumerate(names):
        panels.append(
            Panel(
                name,
                name,
                [
                    Trace(
                        f"start {int(k)}",
                        trace[trace[:, 0] == k, 3 + j],
                        "1",
                        "markers",
                        x=evaluation[trace[:, 0] == k],
                    )
                    for k in starts
                ],
                height=110,
            )
        )
    return panels, evaluation


def _joined(parts: list[np.ndarray], time: bool = False) -> np.ndarray:
    """``parts`` one after the other with a NaN between each (a gap in the line); for a
    ``time`` base the gap repeats the previous part's last time, so it stays non-decreasing."""
    out: list[np.ndarray] = []
    for part in parts:
        if out:
            out.append(np.array([out[-1][-1] if time else np.nan]))
        out.append(np.asarray(part, dtype=float))
    return np.concatenate(out) if out else np.zeros(0)


def dynamic_report_files(directory: Path) -> list[Path]:
    """Every file :func:`write_dynamic_report` may write in ``directory``."""
    directory = Path(directory)
    figures = [f for name in ("dynamic_fit", "dynamic_trace") for f in figure_files(directory / name)]
    return [*figures, *ReportPage.files(directory, "report"), directory / "dynamic.json"]


def write_dynamic_report(result: Any, directory: Path, figures: str = "none") -> list[Path]:
    """Report of :func:`lugretool.identify.dynamic.identify_dynamic` under ``directory``
    (static figures: ``figures``, none, png or svg)."""
    from lugretool.control import plant_vector
    from lugretool.identify.presliding import BURN_IN, PARAMETERS, simulate_segment

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    page = ReportPage("Dynamic friction: sigma0 and sigma1 from pre-sliding displacement", figures)
    page.text(f"Logs: {', '.join(Path(s).name for s in result.sources)}. Base: {result.base}.")
    page.text(
        "The piston's displacement is simulated with the plant's LuGre model driven by the measured force "
        f"({', '.join(sorted({r.drive for r in result.records}))}), continuously from rest in each stick stretch "
        f"(the log is cut only at gross slides); the first {BURN_IN:g} s of a stretch are left out, and each "
        "piece of it (a new one begins at each creep or ringing event) has its own mean offset removed."
    )
    page.heading("Parameters")
    parameter_table(page, result.parameters)
    if result.fit is not None:
        page.text(
            f"rms residual {1e6 * result.fit.rms_residual:.4g} um, R^2 {result.fit.r_squared:.6f}, condition number "
            f"{result.fit.condition_number:.4g}. Intervals: s^2 (J^T J)^-1 at the optimum, s^2 scaled by the "
            "residuals' integrated autocorrelation time, plus the noise of the measured force propagated through "
            "the fit, first order in each value."
        )
    for note in result.warnings:
        page.text(f"Note: {note}")
    page.heading("Stick stretches")
    page.table(
        ["log", "start [s]", "stop [s]", "force range [N]", "pieces", "pre-sliding content"],
        [
            [
                Path(result.records[s.log].source).name,
                f"{s.start * result.records[s.log].period:.3f}",
                f"{s.stop * result.records[s.log].period:.3f}",
                f"{s.force_range:.3g}",
                f"{len(s.pieces(result.records[s.log].period))}",
                "yes" if s.content else "no",
            ]
            for s in result.segments
        ],
    )
    used = [s for s in result.segments if s.content]
    if used:
        vector = plant_vector(result.setup.plant)
        prior_vector = plant_vector(result.prior.plant)
        # per piece of a stretch: time [s], measured, fitted, prior displacement about the mean [mm],
        # force [N], residual [um]; the stretch is simulated whole, as the fit simulates it
        curves = []
        for seg in used:
            record = result.records[seg.log]
            whole = simulate_segment(vector, record, seg)[0]
            whole_prior = simulate_segment(prior_vector, record, seg)[0]
            for a, b in seg.pieces(record.period):
                a, b = seg.start + a, seg.start + b
                t, y = record.time[a:b], record.position[a:b]
                fitted = whole[a - seg.start : b - seg.start]
                prior = whole_prior[a - seg.start : b - seg.start]
                offset = np.mean(y - fitted)
                curves.append(
                    (
                        seg.log,
                        t,
                        1e3 * (y - y.mean()),
                        1e3 * (fitted + offset - y.mean()),
                        1e3 * (prior + np.mean(y - prior) - y.mean()),
                        record.force[a:b],
                        1e6 * (y - fitted - offset),
                    )
                )
        page.heading("Measured and fitted displacement, hysteresis loops, residuals")
        for log in sorted({c[0] for c in curves}):
            mine = [c[1:] for c in curves if c[0] == log]
            t = _joined([c[0] for c in mine], time=True)
            measured, fitted, prior, force, residual = (_joined([c[k] for c in mine]) for k in range(1, 6))
            page.text(f"{Path(result.records[log].source).name}: {len(mine)} pieces of stick stretches.")
            _segment_figures(page, t, measured, fitted, prior, force, residual)
        page.draw(
            lambda path: _dynamic_figure([c[1:] for c in curves], path),
            directory / "dynamic_fit",
            "pre-sliding displacement (each piece about its mean), force against displacement, residual",
        )
    if result.fit is not None and result.fit.trace.size:
        page.heading("Optimizer trace")
        page.time_panels(*trace_panels(result.fit, PARAMETERS), time_label="residual evaluation", link=None)
        page.draw(
            lambda path: optimizer_trace(result.fit, PARAMETERS, path),
            directory / "dynamic_trace",
            "cost and parameters at each residual evaluation",
        )
    files = [*page.static_files, *page.write_report(directory, "report")[:2]]
    files.append(atomic_write_text(directory / "dynamic.json", _json(result.to_dict())))
    return files


def _segment_figures(
    page: ReportPage, t: Any, measured: Any, fitted: Any, prior: Any, force: Any, residual: Any
) -> None:
    """Displacement and residual against time, and the hysteresis loop, of one log's pieces."""
    page.time_panels(
        [
            Panel(
                "pre-sliding displacement, each piece about its mean",
                "displacement [mm]",
                [
                    Trace("measured", measured, "mm", "measured", color="#333333"),
                    Trace("prior", prior, "mm", "reference"),
                    Trace("fitted", fitted, "mm", "predicted"),
                ],
                height=200,
            ),
            Panel("residual: measured - fitted", "residual [um]", [Trace("residual", residual, "um", color="#d62728")]),
        ],
        t,
        link=None,
    )
    page.xy_panel(
        XYPanel(
            "force-displacement hysteresis",
            "displacement [mm]",
            "mm",
            "force [N]",
            [
                Trace("measured", force, "N", "measured", x=measured, color="#333333"),
                Trace("fitted", force, "N", "predicted", x=fitted),
            ],
        )
    )


def _dynamic_figure(curves: list[tuple], path: Path) -> Path:
    """The static figure of :func:`write_dynamic_report`."""
    fig, axes = _pyplot().subplots(3, 1, figsize=(10, 8))
    for t, measured, fitted, prior, force, residual in curves:
        axes[0].plot(t, measured, "k", lw=0.5)
        axes[0].plot(t, fitted, "C1", lw=1.0)
        axes[0].plot(t, prior, "C0--", lw=0.7)
        axes[1].plot(measured, force, "k", lw=0.3)
        axes[1].plot(fitted, force, "C1", lw=0.8)
        axes[2].plot(t, residual, "C3", lw=0.4)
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
    return save_figure(fig, path)


def greybox_report_files(directory: Path) -> list[Path]:
    """Every file :func:`write_greybox_report` may write in ``directory`` (``greybox_run_*``: one figure per log)."""
    directory = Path(directory)
    figures = [f for name in ("greybox_run_*", "greybox_trace") for f in figure_files(directory / name)]
    return [*figures, *ReportPage.files(directory, "report"), directory / "greybox.json"]


def write_greybox_report(result: Any, directory: Path, figures: str = "none") -> list[Path]:
    """Report of :func:`lugretool.identify.greybox.identify_greybox` under ``directory``
    (static figures: ``figures``, none, png or svg)."""
    from lugretool.identify.prediction import predict

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    page = ReportPage("Grey-box fit of recorded runs", figures)
    page.text(f"Logs: {', '.join(Path(s).name for s in result.sources)}. Base: {result.base}.")
    page.text(
        "Each run's plant is driven by its recorded valve command (delayed by the loop delay, "
        f"{result.delay} control periods), with no controller, over segments of 0.1 s reset to the recorded "
        "position and pressures; residuals are weighted by each channel's white-noise level ("
        + "; ".join(", ".join(f"{k} {v:.3g}" for k, v in r.scales.items()) for r in result.runs)
        + ")."
    )
    page.heading("Parameters")
    parameter_table(page, result.parameters)
    page.text(
        f"rms weighted residual {result.fit.rms_residual:.4g}, R^2 {result.fit.r_squared:.6f}, condition number "
        f"{result.fit.condition_number:.4g}. Intervals: cluster (block) jackknife sandwich covariance of the "
        "prediction-error scores over blocks of 0.5 s, t quantiles of (blocks - 1) degrees of freedom."
    )
    if len(result.delay_profile) > 1:
        page.text(
            "Loop delay profile (weighted sum of squares): "
            + ", ".join(f"{d}: {v:.6g}" for d, v in sorted(result.delay_profile.items()))
            + "."
        )
    for note in result.warnings:
        page.text(f"Note: {note}")
    prior_delay = result.prior.plant.sensors.loop_delay
    for i, run in enumerate(result.runs):
        fitted = predict(result.setup, run, result.delay)
        try:
            prior = predict(result.prior, run, prior_delay)
        except LugretoolError:  # the prior's prediction may diverge
            prior = None
        page.heading(f"{Path(run.source).name}: measured, fitted and prior predictions; residuals")
        t = np.arange(run.command.size) * run.setup.controller.control_period
        panels = []
        for name in run.measured:
            scale, unit = (1e3, "mm") if name == "position" else (1e-5, "bar")
            measured, fit_ = scale * np.asarray(run.measured[name]), scale * np.asarray(fitted[name])
            traces = [Trace("measured", measured, unit, "measured", color="#333333")]
            if prior is not None:
                traces.append(Trace("prior", scale * np.asarray(prior[name]), unit, "reference"))
            traces.append(Trace("fitted", fit_, unit, "predicted"))
            panels.append(Panel(name, f"{name} [{unit}]", traces))
            panels.append(
                Panel(
                    f"{name}: residual, measured - fitted",
                    f"residual [{unit}]",
                    [Trace("residual", measured - fit_, unit, color="#d62728")],
                    height=100,
                )
            )
        page.time_panels(panels, t, link=None)
        page.draw(
            functools.partial(_greybox_figure, run, fitted, prior),
            directory / f"greybox_run_{i}",
            f"{Path(run.source).name}: recorded channels against the 0.1 s segment predictions",
        )
    if result.fit.trace.size and result.fit.trace.shape[1] == 3 + len(result.names):
        page.heading("Optimizer trace")
        page.time_panels(*trace_panels(result.fit, result.names), time_label="residual evaluation", link=None)
        page.draw(
            lambda path: optimizer_trace(result.fit, result.names, path),
            directory / "greybox_trace",
            "cost and parameters at each residual evaluation",
        )
    files = [*page.static_files, *page.write_report(directory, "report")[:2]]
    files.append(atomic_write_text(directory / "greybox.json", _json(result.to_dict())))
    return files


def _greybox_figure(run: Any, fitted: Any, prior: Any, path: Path) -> Path:
    """The static figure of one run of :func:`write_greybox_report`."""
    names = list(run.measured)
    fig, axes = _pyplot().subplots(2 * len(names), 1, figsize=(10, 2.2 * 2 * len(names)), sharex=True)
    t = np.arange(run.command.size) * run.setup.controller.control_period
    for j, name in enumerate(names):
        scale = 1e3 if name == "position" else 1e-5
        unit = "mm" if name == "position" else "bar"
        ax = axes[2 * j]
        ax.plot(t, scale * run.measured[name], "k", lw=0.5, label="measured")
        ax.plot(t, scale * fitted[name], "C1", lw=0.8, label="fitted")
        if prior is not None:
            ax.plot(t, scale * prior[name], "C0--", lw=0.6, label="prior")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.legend(fontsize=7)
        axes[2 * j + 1].plot(t, scale * (run.measured[name] - fitted[name]), "C3", lw=0.4)
        axes[2 * j + 1].set_ylabel(f"residual [{unit}]")
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)
