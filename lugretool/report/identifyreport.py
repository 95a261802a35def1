"""Reports of an identification: plots (PNG), Markdown and HTML pages, and a JSON summary."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import write_json
from lugretool.identify.determinacy import CONDITION_LIMIT, R2_LIMIT_REGRESSION
from lugretool.identify.levels import levels_trend
from lugretool.identify.mapfit import FrictionFit, static_map
from lugretool.report.interactive import Panel, Trace, XYPanel
from lugretool.report.plots import _pyplot, figure_files, save_figure
from lugretool.report.reportpage import ReportPage

#: colours of the interactive figures (matplotlib's tab10)
_BLUE, _ORANGE, _GREEN, _RED, _GREY = "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#888888"


def _num(x: float, digits: int = 5) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


# ------------------------------------------------------------------------------ friction plots


def static_map_plot(identification: Any, path: Path) -> Path:
    """Plateau means with their spread, the fitted map and the prior (the paper's Fig. 2)."""
    plt = _pyplot()
    fit = identification.fit
    prior = identification.prior
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    if isinstance(fit, FrictionFit):
        plateaus = identification.plateaus
        v = np.array([p.velocity for p in plateaus])
        f = np.array([p.friction for p in plateaus])
        s = np.array([p.friction_std for p in plateaus])
        ax.errorbar(v, f, yerr=s, fmt="o", ms=4, capsize=3, label="plateau mean +- std")
        if identification.rejected:
            ax.plot(
                [p.velocity for p in identification.rejected],
                [p.friction for p in identification.rejected],
                "x",
                color="0.5",
                label="unsteady plateau (left out)",
            )
        vmax = 1.1 * float(np.max(np.abs(v)))
        for branch in fit.branches:
            if branch.branch == "positive":
                grid = np.linspace(1e-6, vmax, 400)
            elif branch.branch == "negative":
                grid = np.linspace(-vmax, -1e-6, 400)
            else:
                grid = np.concatenate([np.linspace(-vmax, -1e-6, 400), np.linspace(1e-6, vmax, 400)])
            curve = (
                static_map(
                    grid, branch.coulomb_friction, branch.static_friction, branch.stribeck_velocity, branch.sigma2
                )
                + branch.offset
            )
            ax.plot(grid[grid < 0], curve[grid < 0], "C1-", lw=1.5)
            ax.plot(
                grid[grid > 0],
                curve[grid > 0],
                "C1-",
                lw=1.5,
                label="fitted map" if branch is fit.branches[0] else None,
            )
        grid = np.linspace(1e-6, vmax, 400)
        for sign in (1.0, -1.0):
            ax.plot(
                sign * grid,
                static_map(
                    sign * grid, prior.coulomb_friction, prior.static_friction, prior.stribeck_velocity, prior.sigma2
                ),
                "k--",
                lw=0.8,
                label="prior" if sign > 0 else None,
            )
        ax.set_title("static friction map: F(v) = sign(v)(Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v", fontsize=9)
    else:
        v, d, model = fit.velocity, fit.friction_samples, fit.friction_model
        order = np.argsort(v)
        step = max(v.size // 4000, 1)
        ax.plot(v[::step], d[::step], ".", ms=1.5, alpha=0.4, label="friction samples: drive - M a (decimated)")
        ax.plot(
            v[order], model[order], "C1.", ms=1, label="fitted: Fv v + Fc sign(v)" + (" + offset" if fit.offset else "")
        )
        ax.set_title(
            f"inverse dynamics: drive = M a + Fv v + Fc sign(v){' + offset' if fit.offset else ''}, "
            f"M = {fit.mass:.4g} kg",
            fontsize=9,
        )
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set_xlabel("velocity [m/s]")
    ax.set_ylabel("friction [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def residual_plot(identification: Any, path: Path) -> Path:
    """Residuals (measured - fitted friction) against velocity."""
    plt = _pyplot()
    fit = identification.fit
    fig, ax = plt.subplots(figsize=(7.5, 3.2))
    if isinstance(fit, FrictionFit):
        ax.plot(fit.velocity, fit.residuals, "o", ms=4)
        ax.set_ylabel("plateau residual [N]")
    else:
        step = max(fit.velocity.size // 4000, 1)
        ax.plot(fit.velocity[::step], fit.residuals[::step], ".", ms=1.5, alpha=0.4)
        ax.set_ylabel("sample residual [N]")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("velocity [m/s]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def sweep_plot(identification: Any, path: Path) -> Path:
    """Velocity against time of each log, with the plateaus used (green) and left out (red)."""
    plt = _pyplot()
    traces = identification.traces
    fig, axes = plt.subplots(len(traces), 1, figsize=(9, 2.8 * len(traces)), squeeze=False)
    for ax, (source, t, v) in zip(axes[:, 0], traces, strict=True):
        step = max(t.size // 20000, 1)
        ax.plot(t[::step], v[::step], "k-", lw=0.6)
        for plateaus, color in ((identification.plateaus, "tab:green"), (identification.rejected, "tab:red")):
            for p in plateaus:
                if p.source == source:
                    ax.axvspan(p.t_start, p.t_stop, color=color, alpha=0.3, lw=0)
        for k, p in enumerate(p for p in identification.rejected if p.source == source):
            ax.annotate(
                f"{k + 1}", (0.5 * (p.t_start + p.t_stop), p.velocity), color="tab:red", fontsize=8, ha="center"
            )
        ax.set_title(
            f"{Path(source).name}: plateaus used (green) and left out (red, numbered as in the table)", fontsize=9
        )
        ax.set_xlabel("time [s]")
        ax.set_ylabel("velocity [m/s]")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def levels_plot(levels: Any, path: Path) -> Path:
    """Coulomb level per direction against supply pressure."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    p = np.array([lv.pressure / 1e5 for lv in levels])
    ax.errorbar(
        p,
        [lv.positive for lv in levels],
        yerr=[lv.positive_std for lv in levels],
        fmt="o-",
        capsize=3,
        label="positive direction",
    )
    ax.errorbar(
        p,
        [lv.negative for lv in levels],
        yerr=[lv.negative_std for lv in levels],
        fmt="s-",
        capsize=3,
        label="negative direction",
    )
    ax.axhline(0, color="0.7", lw=0.6)
    ax.set_xlabel("pressure [bar gauge]")
    ax.set_ylabel("Coulomb level [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _map_curve(branch: Any, grid: np.ndarray) -> np.ndarray:
    return (
        static_map(grid, branch.coulomb_friction, branch.static_friction, branch.stribeck_velocity, branch.sigma2)
        + branch.offset
    )


def static_map_panel(identification: Any) -> XYPanel:
    """The interactive friction map: plateau means (or the samples), the fitted map, the prior."""
    fit = identification.fit
    prior = identification.prior
    if not isinstance(fit, FrictionFit):
        order = np.argsort(fit.velocity)
        traces = [
            Trace("friction samples: drive - M a", fit.friction_samples, "N", "markers", x=fit.velocity),
            Trace(
                "fitted: Fv v + Fc sign(v)",
                np.asarray(fit.friction_model)[order],
                "N",
                "predicted",
                x=fit.velocity[order],
            ),
        ]
        return XYPanel("inverse dynamics: friction against velocity", "velocity [m/s]", "m/s", "friction [N]", traces)
    plateaus = identification.plateaus
    v = np.array([p.velocity for p in plateaus])
    traces = [Trace("plateau mean", [p.friction for p in plateaus], "N", "markers", x=v, color=_BLUE)]
    if identification.rejected:
        traces.append(
            Trace(
                "unsteady plateau (left out)",
                [p.friction for p in identification.rejected],
                "N",
                "markers",
                x=[p.velocity for p in identification.rejected],
                color=_GREY,
            )
        )
    vmax = 1.1 * float(np.max(np.abs(v))) if v.size else 1.0
    for branch in fit.branches:
        sides = {"positive": (1.0,), "negative": (-1.0,)}.get(branch.branch, (-1.0, 1.0))
        for sign in sides:
            grid = np.sort(sign * np.linspace(1e-6, vmax, 400))
            name = (
                "fitted map"
                + ("" if len(fit.branches) == 1 else f" ({branch.branch})")
                + (" v < 0" if sign < 0 else " v > 0")
            )
            traces.append(Trace(name, _map_curve(branch, grid), "N", "predicted", x=grid))
    for sign in (-1.0, 1.0):
        grid = np.sort(sign * np.linspace(1e-6, vmax, 400))
        curve = static_map(grid, prior.coulomb_friction, prior.static_friction, prior.stribeck_velocity, prior.sigma2)
        traces.append(Trace("prior" + (" v < 0" if sign < 0 else " v > 0"), curve, "N", "reference", x=grid))
    return XYPanel("static friction map (Fig. 2)", "velocity [m/s]", "m/s", "friction [N]", traces)


def residual_panel(identification: Any) -> XYPanel:
    fit = identification.fit
    what = "plateau residual" if isinstance(fit, FrictionFit) else "sample residual"
    return XYPanel(
        f"{what}s: measured - fitted friction",
        "velocity [m/s]",
        "m/s",
        f"{what} [N]",
        [Trace(what, fit.residuals, "N", "markers", x=fit.velocity)],
        height=300,
    )


def sweep_panels(identification: Any) -> list[tuple[str, list[Panel], np.ndarray]]:
    """Velocity against time of each log, with the plateaus used and left out at their means."""
    out = []
    for source, t, v in identification.traces:
        traces = [Trace("velocity", v, "m/s", "measured", color="#333333")]
        for plateaus, name, color in (
            (identification.plateaus, "plateau used", _GREEN),
            (identification.rejected, "plateau left out", _RED),
        ):
            mine = [p for p in plateaus if p.source == source]
            if mine:
                mid = [0.5 * (p.t_start + p.t_stop) for p in mine]
                traces.append(Trace(name, [p.velocity for p in mine], "m/s", "markers", x=mid, color=color))
        out.append((Path(source).name, [Panel(f"{Path(source).name}: velocity", "velocity [m/s]", traces, 200)], t))
    return out


def levels_panel(levels: Any) -> XYPanel:
    order = np.argsort([lv.pressure for lv in levels])
    p = np.array([levels[i].pressure / 1e5 for i in order])
    traces = [
        Trace("positive direction", [levels[i].positive for i in order], "N", "line", x=p, color=_BLUE),
        Trace("negative direction", [levels[i].negative for i in order], "N", "line", x=p, color=_ORANGE),
    ]
    return XYPanel(
        "Coulomb level per direction", "pressure [bar gauge]", "bar", "Coulomb level [N]", traces, height=340
    )


def friction_report_files(directory: Path) -> list[Path]:
    """Every file :func:`write_friction_report` may write in ``directory``."""
    directory = Path(directory)
    names = ("static_map", "residuals", "sweep", "levels")
    figures = [f for name in names for f in figure_files(directory / name)]
    return [*figures, directory / "friction.json", *ReportPage.files(directory, "report")]


def write_friction_report(identification: Any, directory: Path, figures: str = "none") -> list[Path]:
    """``report.html``, ``report.md``, ``friction.json`` and, with ``figures`` png or svg, the
    static figures in ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    page = ReportPage(f"Friction identification ({identification.method})", figures)
    page.text("Logs: " + ", ".join(identification.sources))
    axis = getattr(identification, "axis", None)
    if axis is not None:  # a force-driven axis: no piston, and nothing taken from a base but what it says
        page.text(
            f"Force-driven axis (base: {identification.base}). Moving mass {_num(identification.mass)} kg, "
            f"drive force {identification.drive}."
        )
    else:
        page.text(
            f"Values not identified are from {identification.base}. Moving mass "
            f"{_num(identification.mass)} kg, piston area {_num(identification.area)} m^2, "
            f"drive force {identification.drive}."
        )
    files: list[Path] = []
    fit = identification.fit
    data: dict = {
        "method": identification.method,
        "sources": identification.sources,
        "base": identification.base,
        "warnings": identification.warnings,
        "friction": {
            k: getattr(identification.friction, k)
            for k in (
                "model",
                "sigma0",
                "sigma1",
                "sigma2",
                "coulomb_friction",
                "static_friction",
                "stribeck_velocity",
                "kv",
            )
        },
    }
    if axis is not None:  # the friction the force-driven plant file holds (no bristles, no Stribeck velocity)
        data["friction"] = {
            k: v for k, v in dataclasses.asdict(axis.friction).items() if not (isinstance(v, float) and math.isnan(v))
        }
        data["mechanics"] = dataclasses.asdict(axis.mechanics)
        if axis.identification is not None:
            data["identification"] = dataclasses.asdict(axis.identification)
    if fit is not None:
        page.heading("Estimates")
        rows = []
        for e in fit.estimates:
            rows.append(
                [
                    e.label,
                    _num(e.value, 6),
                    e.unit,
                    f"{_num(e.ci95[0], 6)} .. {_num(e.ci95[1], 6)}",
                    "yes" if e.identified else "no (base value kept)",
                    "; ".join(x for x in (e.reason, e.hint) if x) or "-",
                ]
            )
        page.table(["parameter", "value", "unit", "95 % CI", "identified", "why not / what data would"], rows)
        relative = getattr(fit, "relative_error", None)
        page.text(
            f"R^2 {fit.r_squared:.6f} (limit {R2_LIMIT_REGRESSION:g}); "
            f"condition number {_num(fit.condition_number, 4)} "
            f"(limit {CONDITION_LIMIT:g}); rms residual {_num(fit.rms_residual, 4)} N"
            + (f"; relative error 100 ||y - X b|| / ||y|| = {relative:.4f} %." if relative is not None else ".")
        )
        data["fit"] = fit.to_dict()
        page.xy_panel(static_map_panel(identification))
        if isinstance(fit, FrictionFit):
            caption = "static friction map: plateau means with spread, fitted curve (solid), prior (dashed)"
        else:
            caption = (
                "inverse dynamics: decimated friction samples (drive - M a, dots) and the fitted friction "
                "Fv v + Fc sign(v)" + (" + offset" if fit.offset else "") + " (orange) against velocity"
            )
        page.draw(lambda path: static_map_plot(identification, path), directory / "static_map", caption)
        page.xy_panel(residual_panel(identification))
        page.draw(
            lambda path: residual_plot(identification, path),
            directory / "residuals",
            "plateau residuals (measured - fitted friction) against velocity"
            if isinstance(fit, FrictionFit)
            else "sample residuals (measured - modelled drive, decimated) against velocity",
        )
    if identification.plateaus:
        page.heading("Plateaus")
        rows = [
            [
                f"{p.t_start:.2f}-{p.t_stop:.2f}",
                _num(p.velocity, 5),
                _num(p.velocity_std, 3),
                _num(p.friction, 6),
                _num(p.friction_std, 3),
                str(p.samples),
                Path(p.source).name,
            ]
            for p in identification.plateaus
        ]
        page.table(["time [s]", "velocity [m/s]", "std [m/s]", "friction [N]", "std [N]", "samples", "log"], rows)
        data["plateaus"] = [
            {
                "source": p.source,
                "t_start": p.t_start,
                "t_stop": p.t_stop,
                "velocity": p.velocity,
                "velocity_std": p.velocity_std,
                "friction": p.friction,
                "friction_std": p.friction_std,
                "samples": p.samples,
            }
            for p in identification.plateaus
        ]
    if identification.rejected:
        page.heading("Plateaus left out")
        rows = [
            [
                str(k + 1),
                f"{p.t_start:.2f}-{p.t_stop:.2f}",
                _num(p.velocity, 5),
                _num(100 * p.velocity_std / abs(p.velocity), 3),
                _num(p.friction, 6),
                p.reason,
                Path(p.source).name,
            ]
            for k, p in enumerate(identification.rejected)
        ]
        page.table(["#", "time [s]", "velocity [m/s]", "ripple [%]", "friction [N]", "reason", "log"], rows)
        data["rejected"] = [
            {
                "source": p.source,
                "t_start": p.t_start,
                "t_stop": p.t_stop,
                "velocity": p.velocity,
                "velocity_std": p.velocity_std,
                "friction": p.friction,
                "reason": p.reason,
            }
            for p in identification.rejected
        ]
    if identification.traces:
        page.heading("Velocity against time")
        for _, panels, t in sweep_panels(identification):
            page.time_panels(panels, t, link=None)
        page.draw(
            lambda path: sweep_plot(identification, path),
            directory / "sweep",
            "velocity against time: plateaus used (green) and left out (red)",
        )
    if identification.levels:
        page.heading("Coulomb levels per direction")
        rows = [
            [
                Path(lv.source).name,
                _num(lv.pressure / 1e5, 4),
                _num(lv.positive, 5),
                _num(lv.negative, 5),
                _num(lv.coulomb, 5),
                _num(lv.offset, 4),
                f"{_num(lv.settled_positive, 5)} ({_num(lv.positive_ci95[0], 5)} .. {_num(lv.positive_ci95[1], 5)})",
                f"{_num(lv.settled_negative, 5)} ({_num(lv.negative_ci95[0], 5)} .. {_num(lv.negative_ci95[1], 5)})",
            ]
            for lv in identification.levels
        ]
        page.table(
            [
                "log",
                "pressure [bar g]",
                "positive [N]",
                "negative [N]",
                "mean |Fc| [N]",
                "offset [N]",
                "settled positive, strokes' middle 60 % (95 % CI) [N]",
                "settled negative (95 % CI) [N]",
            ],
            rows,
        )
        if len(identification.levels) > 1:
            page.text(levels_trend(identification.levels))
        page.xy_panel(levels_panel(identification.levels))
        page.draw(
            lambda path: levels_plot(identification.levels, path),
            directory / "levels",
            "Coulomb level per direction against pressure",
        )
        data["levels"] = [
            {
                "source": lv.source,
                "pressure": lv.pressure,
                "positive": lv.positive,
                "negative": lv.negative,
                "coulomb": lv.coulomb,
                "offset": lv.offset,
                "settled_positive": lv.settled_positive,
                "settled_negative": lv.settled_negative,
                "positive_ci95": list(lv.positive_ci95),
                "negative_ci95": list(lv.negative_ci95),
            }
            for lv in identification.levels
        ]
    if identification.warnings:
        page.heading("Warnings")
        for w in identification.warnings:
            page.text(w)
    files.append(write_json(data, directory / "friction.json"))
    return [*page.static_files, *files, *page.write_report(directory, "report")[:2]]
