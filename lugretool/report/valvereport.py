"""The report of a valve identification: the flow cubics against the data, as plots (static and
interactive), Markdown and HTML pages, and a JSON summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import write_json
from lugretool.identify.determinacy import R2_LIMIT_REGRESSION
from lugretool.model.valve import cubic_values
from lugretool.report.identifyreport import _BLUE, _num
from lugretool.report.interactive import Trace, XYPanel
from lugretool.report.plots import _pyplot, figure_files, save_figure
from lugretool.report.reportpage import ReportPage


def valve_plot(identification: Any, path: Path) -> Path:
    """Per process: flow against pb for each command (data and the fitted family), and fu."""
    plt = _pyplot()
    fit = identification.fit
    fig, axes = plt.subplots(4, 2, figsize=(10, 12))
    for row, (name, p) in enumerate(fit.processes.items()):
        ax, bx = axes[row]
        levels = np.array(p.commands)
        cmap = plt.get_cmap("viridis")
        grid = np.linspace(0.0, 1.0, 200)
        fp = np.maximum(cubic_values(p.process.pressure_cubic, grid), 0.0)
        step = max(p.pb.size // 3000, 1)
        for k, level in enumerate(levels):
            color = cmap(k / max(len(levels) - 1, 1))
            sel = np.abs(np.round(p.command, 3) - level) < 5e-4
            ax.plot(p.pb[sel][::step], 1e3 * p.flow[sel][::step], ".", ms=1.5, color=color, alpha=0.5)
            fu = max(float(cubic_values(p.process.command_cubic, level)), 0.0)
            ax.plot(grid, 1e3 * p.process.max_flow * fp * fu, "-", color=color, lw=1, label=f"|ub| = {level:g}")
        ax.set_title(f"{name}: qm = qmax fp(pb) fu(|ub|)", fontsize=9)
        ax.set_xlabel("normalized pressure pb")
        ax.set_ylabel("flow [g/s]")
        ax.grid(alpha=0.3)
        if row == 0:  # beside the axes, off the curves
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(0.0, -0.3), ncol=4, frameon=False)
        # fu: implied per-level value (median of q / (qmax fp)) against the cubic
        ugrid = np.linspace(0.0, 1.0, 200)
        bx.plot(ugrid, cubic_values(p.process.command_cubic, ugrid), "C1-", lw=1.2, label="fu cubic")
        fps = np.maximum(cubic_values(p.process.pressure_cubic, p.pb), 1e-9)
        implied = [
            float(np.median((p.flow / (p.process.max_flow * fps))[np.abs(np.round(p.command, 3) - level) < 5e-4]))
            for level in levels
        ]
        bx.plot(levels, implied, "o", ms=4, label="data (median per command)")
        for r in p.command_roots:
            bx.axvline(r, color="0.5", lw=0.8, ls=":")
        bx.axhline(0, color="k", lw=0.6)
        bx.set_xlabel("|ub|")
        bx.set_ylabel("fu")
        bx.set_title(
            f"{name}: fu, real roots in [0, 1]: " + (", ".join(f"{r:.3f}" for r in p.command_roots) or "none"),
            fontsize=9,
        )
        bx.grid(alpha=0.3)
        if row == 0:
            bx.legend(fontsize=6, loc="upper left", bbox_to_anchor=(0.0, -0.3), ncol=2, frameon=False)
    fig.tight_layout()
    return save_figure(fig, path)


def valve_panels(identification: Any) -> list[XYPanel]:
    """Per process: flow against pb, the data per command (points) and the fitted family (lines
    of the same colour); and fu against |ub|, the cubic and the data's median per command."""
    from lugretool.report._plotly import PALETTE

    panels = []
    grid = np.linspace(0.0, 1.0, 200)
    for name, p in identification.fit.processes.items():
        fp = np.maximum(cubic_values(p.process.pressure_cubic, grid), 0.0)
        traces = []
        for k, level in enumerate(p.commands):
            color = PALETTE[k % len(PALETTE)]
            sel = np.abs(np.round(p.command, 3) - level) < 5e-4
            traces.append(
                Trace(f"data |ub| = {level:g}", 1e3 * p.flow[sel], "g/s", "markers", x=p.pb[sel], color=color)
            )
            fu = max(float(cubic_values(p.process.command_cubic, level)), 0.0)
            traces.append(
                Trace(f"fit |ub| = {level:g}", 1e3 * p.process.max_flow * fp * fu, "g/s", "line", x=grid, color=color)
            )
        panels.append(
            XYPanel(f"{name}: qm = qmax fp(pb) fu(|ub|)", "normalized pressure pb [1]", "1", "flow [g/s]", traces)
        )
        fps = np.maximum(cubic_values(p.process.pressure_cubic, p.pb), 1e-9)
        levels = np.array(p.commands)
        implied = [
            float(np.median((p.flow / (p.process.max_flow * fps))[np.abs(np.round(p.command, 3) - level) < 5e-4]))
            for level in levels
        ]
        roots = ", ".join(f"{r:.3f}" for r in p.command_roots) or "none"
        panels.append(
            XYPanel(
                f"{name}: fu, real roots in [0, 1]: {roots}",
                "|ub| [1]",
                "1",
                "fu [1]",
                [
                    Trace("fu cubic", cubic_values(p.process.command_cubic, grid), "1", "predicted", x=grid),
                    Trace("data (median per command)", implied, "1", "markers", x=levels, color=_BLUE),
                ],
                height=320,
            )
        )
    return panels


def spool_rows(spool: Any) -> list[list[str]]:
    """One row per spool parameter of a :class:`lugretool.identify.spoolfit.SpoolFit`: name,
    value written, 95 % interval, verdict (identified, or not determined and why)."""
    rows = []
    for p in spool.parameters:
        interval = f"{p.ci95[0]:.5g}..{p.ci95[1]:.5g}" if p.identified else "-"
        verdict = "identified" if p.identified else f"not determined ({p.reason}): the base's kept"
        rows.append([p.name, f"{p.value:.5g}", p.unit, interval, verdict])
    return rows


def valve_report_files(directory: Path) -> list[Path]:
    """Every file :func:`write_valve_report` may write in ``directory``."""
    directory = Path(directory)
    return [*figure_files(directory / "valve_flows"), directory / "valve.json", *ReportPage.files(directory, "report")]


def write_valve_report(identification: Any, directory: Path, figures: str = "none") -> list[Path]:
    """``report.html``, ``report.md``, ``valve.json`` and, with ``figures`` png or svg,
    ``valve_flows.<png|svg>`` in ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    page = ReportPage("Valve flow identification", figures)
    page.text("Logs: " + ", ".join(identification.sources))
    page.text(f"Cylinder, air and command scaling from {identification.base}.")
    rows = []
    for name, p in identification.fit.processes.items():
        rows.append(
            [
                name,
                _num(p.process.max_flow, 5),
                f"{p.max_flow_ci95[0]:.5g}..{p.max_flow_ci95[1]:.5g}",
                f"{p.r_squared:.5f}",
                str(p.samples),
                f"{p.pressure_range[0]:.2f}..{p.pressure_range[1]:.2f}",
                ", ".join(f"{c:g}" for c in p.commands),
                _num(100 * p.rms_relative, 3),
                _num(100 * p.worst_relative, 3),
                ", ".join(f"{r:.4f}" for r in p.command_roots) or "none",
                "yes" if p.one_root else "NO",
            ]
        )
    page.heading("Processes")
    page.table(
        [
            "process",
            "qmax [kg/s]",
            "qmax 95 % CI [kg/s]",
            f"R^2 (limit {R2_LIMIT_REGRESSION:g})",
            "samples",
            "pb range",
            "|ub| tested",
            "rms error [% qmax]",
            "worst [% qmax]",
            "fu roots in [0, 1]",
            "one root",
        ],
        rows,
    )
    rows = [
        [
            name,
            ", ".join(f"{c:.5g}" for c in p.process.pressure_cubic),
            ", ".join(f"{c:.5g}" for c in p.process.command_cubic),
        ]
        for name, p in identification.fit.processes.items()
    ]
    page.heading("Cubics (x^3, x^2, x, 1)")
    page.table(["process", "fp(pb)", "fu(|ub|)"], rows)
    spool = identification.spool
    if spool is not None:
        page.heading("Spool dynamics and loop delay")
        page.text(
            f"From {spool.changes} fast command changes: "
            + ("determined." if spool.identified else f"not determined ({spool.reason}); the base's kept.")
        )
        page.table(["parameter", "value", "unit", "95 % CI", "verdict"], spool_rows(spool))
    page.heading("Flows per process")
    for panel in valve_panels(identification):
        page.xy_panel(panel)
    page.draw(
        lambda path: valve_plot(identification, path),
        directory / "valve_flows",
        "flow against normalized pressure per command (data dots, fitted family lines) and fu against |ub|",
    )
    files: list[Path] = []
    if identification.warnings:
        page.heading("Warnings")
        for w in identification.warnings:
            page.text(w)
    data = {
        "sources": identification.sources,
        "base": identification.base,
        "warnings": identification.warnings,
        **identification.fit.to_dict(),
    }
    if spool is not None:
        data["spool"] = {
            "identified": spool.identified,
            "reason": spool.reason,
            "changes": spool.changes,
            "parameters": [p.to_dict() for p in spool.parameters],
        }
    files.append(write_json(data, directory / "valve.json"))
    return [*page.static_files, *files, *page.write_report(directory, "report")[:2]]
