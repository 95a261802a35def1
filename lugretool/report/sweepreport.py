"""The report of a sweep: the question's answer, and how each metric and finding moves with each
parameter, as tables and interactive figures (HTML, and Markdown; static figures on request)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.report.interactive import Trace, XYPanel
from lugretool.report.plots import _pyplot, figure_files, save_figure
from lugretool.report.reportpage import ReportPage
from lugretool.sweep.entries import controller_provenance
from lugretool.sweep.sensitivity import (
    CONTRIBUTES,
    DECIDES,
    RELEVANT,
    is_boolean,
    levels,
    metric_columns,
    numeric,
    reached,
    summary_lines,
)
from lugretool.sweep.spec import SweepSpec

#: metrics plotted against every parameter when the table has them (plus targets and findings)
HEADLINE = (
    "peak_error",
    "rms_error",
    "last_window.peak_error",
    "last_window.rms_error",
    "last_window.valve_saturation_fraction",
    "estimates.sigma0_hat.final_over_initial",
    "estimates.sigma1_hat.final_over_initial",
    "estimates.sigma2_hat.final_over_initial",
)


def _label(metric: str) -> tuple[str, float]:
    """Axis label and scale factor of a column (errors in mm)."""
    if metric.endswith("_error"):
        return f"{metric} [mm]", 1e3
    if metric.startswith("finding.") or metric.endswith("_holds"):
        return f"{metric} [share holding]", 1.0
    return metric, 1.0


def _varies(table: Any, column: str) -> bool:
    values = numeric(table[column])
    values = values[np.isfinite(values)]
    return values.size > 0 and values.max() > values.min()


def _level_positions(table: Any, name: str, spec: Any) -> Any:
    labels, order = levels(table, name, spec)
    position = {label: i for i, (label, _) in enumerate(order)}
    return labels.map(position).to_numpy(dtype=float), [label for label, _ in order]


def parameter_figure(table: Any, name: str, metrics: list[str], spec: SweepSpec, path: Path) -> Path:
    """Each metric against the levels of parameter ``name``: every run, and the per-level median
    (share holding for true/false columns)."""
    plt = _pyplot()
    x, ticks = _level_positions(table, name, spec)
    columns = 3
    rows = (len(metrics) + columns - 1) // columns
    fig, axes = plt.subplots(rows, columns, figsize=(11, 2.6 * rows + 0.4), squeeze=False)
    for ax, metric in zip(axes.flat, metrics, strict=False):
        ylabel, scale = _label(metric)
        y = numeric(table[metric]) * scale
        boolean = is_boolean(table[metric])
        if not boolean:
            ax.plot(x, y, "o", ms=3, alpha=0.35, color="tab:blue")
        centre = []
        for i in range(len(ticks)):
            members = y[(x == i) & np.isfinite(y)]
            centre.append(np.nan if members.size == 0 else (members.mean() if boolean else np.median(members)))
        ax.plot(range(len(ticks)), centre, "-", color="k" if not boolean else "tab:red", lw=1.5, marker="s", ms=4)
        if boolean:
            ax.set_ylim(-0.05, 1.05)
        ax.set_xticks(range(len(ticks)))
        ax.set_xticklabels(ticks, rotation=30, fontsize=7, ha="right")
        ax.set_title(ylabel, fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.axis("off")
    fig.suptitle(f"metrics against {name}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def effect_heatmap(sensitivity: Any, metrics: list[str], parameters: list[str], path: Path) -> Path:
    """Effect (0..1) of each parameter on each metric, one row per metric."""
    plt = _pyplot()
    grid = np.full((len(metrics), len(parameters)), np.nan)
    for _, row in sensitivity.iterrows():
        if row["metric"] in metrics and row["parameter"] in parameters:
            grid[metrics.index(row["metric"]), parameters.index(row["parameter"])] = row["effect"]
    fig, ax = plt.subplots(figsize=(2.2 + 1.3 * len(parameters), 0.8 + 0.22 * len(metrics)))
    image = ax.imshow(grid, aspect="auto", cmap="viridis", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(len(parameters)))
    ax.set_xticklabels(parameters, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(metrics)))
    ax.set_yticklabels(metrics, fontsize=7)
    for i in range(len(metrics)):
        for j in range(len(parameters)):
            if np.isfinite(grid[i, j]):
                ax.text(
                    j,
                    i,
                    f"{grid[i, j]:.2f}",
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="k" if grid[i, j] > 0.6 else "w",
                )
    fig.colorbar(image, ax=ax, label="effect (spread of level medians / spread of the metric)")
    fig.tight_layout()
    return save_figure(fig, path)


def target_figure(table: Any, spec: SweepSpec, parameters: list[str], path: Path) -> Path:
    """Share of runs reaching each target at each level of each parameter."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(parameters), figsize=(3.3 * len(parameters) + 0.5, 3.0), squeeze=False)
    for ax, name in zip(axes[0], parameters, strict=True):
        x, ticks = _level_positions(table, name, spec)
        for target in spec.targets:
            if target.metric not in table.columns:
                continue
            hit = reached(table, target.metric, target.min, target.max)
            shares = [hit[x == i].mean() if np.any(x == i) else np.nan for i in range(len(ticks))]
            ax.plot(range(len(ticks)), shares, "o-", ms=4, label=target.name)
        ax.set_xticks(range(len(ticks)))
        ax.set_xticklabels(ticks, rotation=30, fontsize=7, ha="right")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("share of runs reaching the target")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def target_panels(table: Any, spec: SweepSpec, parameters: list[str]) -> list[XYPanel]:
    """Per parameter: the share of runs reaching each target at each of its levels (one
    page-wide figure each, so that every level's name can be read)."""
    panels = []
    for name in parameters:
        x, ticks = _level_positions(table, name, spec)
        traces = []
        for target in spec.targets:
            if target.metric not in table.columns:
                continue
            hit = reached(table, target.metric, target.min, target.max)
            shares = [100 * hit[x == i].mean() if np.any(x == i) else np.nan for i in range(len(ticks))]
            traces.append(Trace(target.name, shares, "%", "line", x=np.arange(len(ticks), dtype=float)))
        if traces:
            panels.append(XYPanel(f"targets against {name}", name, "", "runs reaching it [%]", traces, 900, 300, ticks))
    return panels


def parameter_panels(table: Any, name: str, metrics: list[str], spec: SweepSpec) -> list[XYPanel]:
    """Each metric against the levels of ``name``: every run (points) and the level's median
    (share holding for true/false columns), one small figure per metric."""
    x, ticks = _level_positions(table, name, spec)
    positions = np.arange(len(ticks), dtype=float)
    panels = []
    for metric in metrics:
        label, scale = _label(metric)
        y = numeric(table[metric]) * scale
        boolean = is_boolean(table[metric])
        centre = []
        for i in range(len(ticks)):
            members = y[(x == i) & np.isfinite(y)]
            centre.append(np.nan if members.size == 0 else (members.mean() if boolean else np.median(members)))
        unit = label.split("[")[-1].rstrip("]") if "[" in label else ""
        traces = [] if boolean else [Trace("run", y, unit, "markers", x=x)]
        traces.append(
            Trace(
                "share holding" if boolean else "median per level", centre, unit, "line", x=positions, color="#333333"
            )
        )
        panels.append(XYPanel(metric, name, "", label, traces, 900, 260, ticks))
    return panels


def _describe_axes(spec: SweepSpec) -> list[list[str]]:
    rows = []
    for axis in spec.grid:
        values = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in axis.values)
        rows.append([axis.name, "grid", values])
    for dist in spec.distributions:
        rows.append([dist.name, "Monte Carlo", f"{dist.describe()}, {spec.samples} samples, seed {spec.sample_seed}"])
    return rows


def sweep_report_files(out: Path) -> list[Path]:
    """Every file :func:`write_sweep_report` may write under ``out`` (``parameter_*``: one figure per parameter)."""
    figures = Path(out) / "figures"
    names = ("targets", "sensitivity", "parameter_*")
    return [*ReportPage.files(out), *(f for name in names for f in figure_files(figures / name))]


def write_sweep_report(outcome: Any, out: Path | None = None, figures: str = "none") -> list[Path]:
    """Write the report of a sweep (a :class:`~lugretool.sweep.run.SweepOutcome`) under ``out``
    (default: beside its table); return the paths.

    The files (``report.html``, ``report.md`` and, with ``figures`` png or svg, the static
    figures) are added to ``outcome.files`` and the first becomes ``outcome.report``.
    """
    target = Path(out) if out is not None else outcome.out
    files = sweep_pages(outcome.spec, outcome.table, outcome.sensitivity, outcome.answer, target, figures)
    outcome.files.extend(files)
    outcome.report = files[0]
    return files


def sweep_pages(
    spec: SweepSpec, table: Any, sensitivity: Any, verdicts: list[dict], out: Path, figures: str = "none"
) -> list[Path]:
    """Write ``report.html`` and ``report.md`` (static figures: ``figures``) under ``out``; return the paths."""
    out = Path(out)
    directory = out / "figures"
    parameters = list(spec.swept)
    ok = table[table["status"] == "ok"]
    diverged = len(table) - len(ok)
    page = ReportPage(f"lugretool sweep: {spec.path.name}", figures)
    if spec.question:
        page.text(f"Question: {spec.question}")
    duration = "default length" if spec.duration is None else f"{spec.duration:g} s"
    page.text(
        f"{len(table)} runs of the {spec.scenario} scenario ({duration} each, preset {spec.preset}"
        + (f", parameter file {spec.parameters.name}" if spec.parameters else "")
        + f", sensor noise {'on' if spec.noise else 'off'}); {diverged} diverged and are left out of the "
        "statistics. Each run is one row of runs.parquet / runs.csv."
    )
    line = controller_provenance(spec)["line"]  # which controller and schedule, and what the sweep varies of it
    page.text(line[0].upper() + line[1:] + ".")
    page.table(["parameter", "swept as", "values"], _describe_axes(spec))

    page.heading("Answer")
    if not spec.targets:
        page.text("The sweep file names no [[target]]; the sensitivities below are the result.")
    for line in summary_lines(verdicts):
        page.text(line)
    page.text(
        f"A parameter decides a target when the share of runs reaching it moves by {DECIDES:.0%} or more "
        f"between the parameter's levels, contributes from {CONTRIBUTES:.0%}, else has no clear effect. "
        "Other swept parameters vary within each level; a Monte Carlo parameter's levels are quantile bins."
    )
    for entry in verdicts:
        if "error" in entry:
            continue
        rows = [
            [p["parameter"], level["level"], f"{100 * level['share']:.0f}"]
            for p in entry["parameters"]
            for level in p["levels"]
        ]
        page.heading(f"{entry['target']}: {entry['criterion']}", 3)
        page.table(["parameter", "level", "runs reaching it [%]"], rows)
    if spec.targets and parameters and len(ok):
        for panel in target_panels(ok, spec, parameters):
            page.xy_panel(panel)
        page.draw(
            lambda path: target_figure(ok, spec, parameters, path),
            directory / "targets",
            "share of runs reaching each target",
        )

    metrics = metric_columns(ok, parameters)
    varying = [m for m in metrics if _varies(ok, m)]
    summary = [m for m in varying if not m.startswith("windows.")]
    if parameters and summary:
        page.heading("Sensitivity of each metric and finding to each parameter")
        page.text(
            "Effect: the spread of the metric's per-level median (findings: of the share of runs in "
            "which it holds) over the spread of the metric in the whole sweep; 0 = no effect, 1 = the "
            "parameter alone spans the metric's range. The per-window columns (windows.<k>.*) are in "
            f"sensitivity.csv. Metrics that did not vary: {len(metrics) - len(varying)}. Inputs a run "
            "echoes back (the gains of a gain set, the duration) are no metrics and are left out. Rows are "
            f"ranked by relevance: the effect, scaled down where the level medians differ by less than "
            f"{RELEVANT:.0%} of their size, so that a tiny difference does not rank high."
        )
        page.draw(
            lambda path: effect_heatmap(sensitivity, summary, parameters, path),
            directory / "sensitivity",
            "effect of each parameter on each metric",
        )
        rows = []
        for _, row in sensitivity[sensitivity["metric"].isin(summary)].iterrows():
            rows.append(
                [
                    row["metric"],
                    row["parameter"],
                    f"{row['relevance']:.2f}",
                    f"{row['effect']:.2f}",
                    "" if not np.isfinite(row["rank_correlation"]) else f"{row['rank_correlation']:+.2f}",
                    f"{row['lowest']:.4g} at {row['level_of_lowest']}",
                    f"{row['highest']:.4g} at {row['level_of_highest']}",
                ]
            )
        rows.sort(key=lambda r: (-float(r[2]), -float(r[3])))
        page.table(
            ["metric", "parameter", "relevance", "effect", "rank correlation", "lowest level", "highest level"],
            rows[:40],
        )
        plotted = [m for m in HEADLINE if m in summary]
        plotted += [t.metric for t in spec.targets if t.metric in summary and t.metric not in plotted]
        plotted += [m for m in summary if m.startswith("finding.")]
        page.heading("Metrics and findings against each parameter")
        for i, name in enumerate(parameters):
            page.heading(f"against {name}", 3)
            for panel in parameter_panels(ok, name, plotted, spec):
                page.xy_panel(panel)
            page.draw(
                functools.partial(parameter_figure, ok, name, plotted, spec),
                directory / f"parameter_{i}",
                f"metrics against {name}",
            )
    return page.write_report(out)
