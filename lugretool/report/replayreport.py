"""Files of a replay: replay.json, a Markdown summary, an HTML report with plots, result MCAPs."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import write_json
from lugretool.report import plots
from lugretool.report.interactive import Panel, Trace, XYPanel
from lugretool.report.pages import Page
from lugretool.report.reportpage import ReportPage

ESTIMATES = ("sigma0_hat", "sigma1_hat", "sigma2_hat")
ADAPTIVE = 2  # the adaptive compensation mode (lugretool.control.Mode.ADAPTIVE)
UNITS = {"sigma0_hat": "N/m", "sigma1_hat": "N s/m", "sigma2_hat": "N s/m"}


def _plot_estimates(results: dict, path: Path) -> Path:
    plt = plots._pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for law, result in results.items():
        for ax, name in zip(axes, ESTIMATES, strict=True):
            plots.line(ax, result.time, result.estimates[name], lw=1, label=law)
    for ax, name in zip(axes, ESTIMATES, strict=True):
        ax.set_ylabel(f"{name} [{UNITS[name]}]")
        ax.grid(alpha=0.3)
    plots.legend_outside(axes[0])
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return plots.save_figure(fig, path, vector=True)


def _plot_friction(results: dict, path: Path, seconds: float = 6.0) -> Path:
    plt = plots._pyplot()
    first = next(iter(results.values()))
    t = first.time
    sel = t >= t[-1] - seconds
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [2, 1]})
    if first.measured_friction is not None:
        plots.line(axes[0], t[sel], first.measured_friction[sel], color="0.6", lw=0.8, label="measured A(p1-p2) - M a")
    adaptive = first.inputs.modes == ADAPTIVE
    # the adaptive phase only, when there is one: before it friction_hat is not adapted (kN)
    keep = np.nonzero(adaptive)[0] if np.any(adaptive) else np.arange(t.size)
    keep = keep[:: max(1, keep.size // 4000)]
    for law, result in results.items():
        plots.line(axes[0], t[sel], result.estimates["friction_hat"][sel], lw=1, label=f"{law}")
        if result.measured_friction is not None:
            velocity = result.inputs.columns["velocity"]
            axes[1].plot(velocity[keep], result.estimates["friction_hat"][keep], ".", ms=1, label=law)
    if first.measured_friction is not None:
        velocity = first.inputs.columns["velocity"]
        axes[1].plot(velocity[keep], first.measured_friction[keep], ".", ms=1, color="0.6", label="measured")
    axes[0].set_title(f"friction, last {seconds:g} s")
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("friction [N]")
    axes[1].set_title("friction against velocity" + (", adaptive phase" if np.any(adaptive) else ""))
    axes[1].set_xlabel("velocity [m/s]")
    axes[1].set_ylabel("friction [N]")
    handles, labels = axes[0].get_legend_handles_labels()  # below the panels, off the curves
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=len(labels), fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return plots.save_figure(fig, path, vector=True)


def _plot_drift(results: dict, path: Path) -> Path:
    plt = plots._pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for law, result in results.items():
        adaptive = [w for w in result.windows if w.get("mode") == ADAPTIVE]
        mid = [0.5 * (w["start"] + w["stop"]) for w in adaptive]
        for ax, name in zip(axes, ESTIMATES, strict=True):
            ax.plot(mid, [w[name]["mean"] for w in adaptive], "o-", ms=3, label=law)
    for ax, name in zip(axes, ESTIMATES, strict=True):
        ax.set_title(f"adaptive windows: mean of {name}", fontsize=10)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"[{UNITS[name]}]")
        ax.grid(alpha=0.3)
    plots.legend_outside(axes[-1])
    fig.tight_layout()
    return plots.save_figure(fig, path, vector=True)


def mode_name(mode: Any) -> str:
    """The name of a compensation mode (0, 1, 2: none, fixed, adaptive); other values as given."""
    from lugretool.control import Mode

    try:
        return Mode(int(mode)).name.lower()
    except (TypeError, ValueError):
        return str(mode)


def span(start: float, stop: float) -> str:
    """A time span as people write it: ``0-2 s`` for 0 to 1.999 s (centiseconds)."""
    return f"{round(float(start), 2):g}-{round(float(stop), 2):g} s"


def coinciding_laws(results: dict) -> list[tuple[str, str]]:
    """Pairs of laws whose estimates agree to 1e-9 of their scale all along: drawn one over the
    other, only one would show."""
    laws = list(results)
    pairs = []
    for i, a in enumerate(laws):
        for b in laws[i + 1 :]:
            same = True
            for name in (*ESTIMATES, "friction_hat"):
                x, y = np.asarray(results[a].estimates[name]), np.asarray(results[b].estimates[name])
                scale = float(np.nanmax(np.abs(x))) if x.size and np.isfinite(x).any() else 0.0
                if x.shape != y.shape or not np.allclose(
                    x, y, rtol=0.0, atol=1e-9 * max(scale, 1e-300), equal_nan=True
                ):
                    same = False
                    break
            if same:
                pairs.append((a, b))
    return pairs


def _law_traces(results: dict, name: str, unit: str) -> list[Trace]:
    """One trace per law, each with its colour and dash pattern (coinciding laws stay apart)."""
    from lugretool.report._plotly import DASHES, PALETTE

    return [
        Trace(law, r.estimates[name], unit, "line", color=PALETTE[i % len(PALETTE)], dash=DASHES[i % len(DASHES)])
        for i, (law, r) in enumerate(results.items())
    ]


def _interactive(page: ReportPage, results: dict) -> None:
    """The linked time panels, the friction map and the drift of a replay."""
    first = next(iter(results.values()))
    pairs = coinciding_laws(results)
    if pairs:
        page.text(
            "; ".join(f"Laws {a} and {b} coincide" for a, b in pairs)
            + " (their estimates agree to 1e-9 of their scale): each law has its own colour and dash pattern."
        )
    friction = _law_traces(results, "friction_hat", "N")
    if first.measured_friction is not None:
        friction.insert(0, Trace("measured A(p1-p2) - M a", first.measured_friction, "N", "measured", color="#888888"))
    panels = [Panel("friction", "friction [N]", friction, height=190)]
    panels += [Panel(n, f"{n} [{UNITS[n]}]", _law_traces(results, n, UNITS[n]), height=120) for n in ESTIMATES]
    page.time_panels(panels, first.time)
    if first.measured_friction is not None:
        from lugretool.report._plotly import PALETTE

        adaptive = first.inputs.modes == ADAPTIVE
        keep = adaptive if np.any(adaptive) else np.ones(first.time.size, dtype=bool)
        velocity = np.asarray(first.inputs.columns["velocity"])[keep]
        traces = [Trace("measured", first.measured_friction[keep], "N", "markers", x=velocity, color="#888888")]
        traces += [
            Trace(law, r.estimates["friction_hat"][keep], "N", "markers", x=velocity, color=PALETTE[i % len(PALETTE)])
            for i, (law, r) in enumerate(results.items())
        ]
        title = "friction against velocity" + (", adaptive phase" if np.any(adaptive) else "")
        page.xy_panel(XYPanel(title, "velocity [m/s]", "m/s", "friction [N]", traces))
    drift = []
    for name in ESTIMATES:
        traces = []
        for law, result in results.items():
            adaptive_windows = [w for w in result.windows if w.get("mode") == ADAPTIVE]
            mid = [0.5 * (w["start"] + w["stop"]) for w in adaptive_windows]
            traces.append(Trace(law, [w[name]["mean"] for w in adaptive_windows], UNITS[name], "markers", x=mid))
        if any(np.size(t.x) for t in traces):
            drift.append(Panel(f"adaptive windows: mean of {name}", f"{name} [{UNITS[name]}]", traces, height=110))
    if drift:
        page.heading("Drift: window means of the adaptive phase", 3)
        page.time_panels(drift, np.asarray(drift[0].traces[0].x, dtype=float))


def _summary(result: Any) -> dict:
    inputs = result.inputs
    return {
        "log": inputs.source,
        "law": result.law,
        "samples": int(result.time.size),
        "duration": float(result.time[-1] - result.time[0]),
        "notes": inputs.notes,
        "controller": {
            "law": result.law,
            "adaptation_gains": [
                inputs.setup.controller.adaptation_gain_sigma0,
                inputs.setup.controller.adaptation_gain_sigma1,
                inputs.setup.controller.adaptation_gain_sigma2,
            ],
            "observer_gain": inputs.setup.controller.observer_gain,
        },
        "window": result.window,
        "window_notes": result.notes,
        "friction_rms_gap_adaptive": result.friction_rms_gap_adaptive,
        "by_mode": result.by_mode,
        "windows": result.windows,
        "drift": result.drift,
    }


def output_directories(paths: Sequence[str | Path], out: str | Path) -> list[Path]:
    """Where the outputs of each log go: ``out`` for one log, ``out/<log stem>`` for several
    (numbered when two logs share a stem)."""
    out = Path(out)
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) != len(stems):
        stems = [f"{i + 1}_{stem}" for i, stem in enumerate(stems)]
    return [out if len(paths) == 1 else out / stem for stem in stems]


def output_files(paths: Sequence[str | Path], out: str | Path, laws: Sequence[str | None]) -> list[Path]:
    """Every file :func:`write_replay_report` may write under ``out`` (a ``None`` law: the
    controller's own, known once the log is read: any of them)."""
    from lugretool.params import ADAPTATION_LAWS

    named = list(dict.fromkeys(name for law in laws for name in ((law,) if law else ADAPTATION_LAWS)))
    files = [f for d in output_directories(paths, out) for f in replay_files(d, named)]
    return files + (overview_files(Path(out)) if len(paths) > 1 else [])


def write_replay_report(outcome: Any, out: str | Path, figures: str = "none") -> list[Path]:
    """Write the outputs of a replay (a :class:`~lugretool.replay.run.ReplayOutcome`) under ``out``.

    With one log they go to ``out``; with several, to ``out/<log stem>/`` each, and
    ``out/overview.md`` / ``overview.json`` compare them. Per log: ``report.html`` /
    ``report.md`` with figures, ``replay.json`` and the results MCAP of each law, on the log's
    own time stamps. ``figures`` (``none``, ``png``, ``svg``) adds static figures under
    ``figures/``. The files are added to ``outcome.files``; returns them.
    """
    files: list[Path] = []
    for per_law, target in zip(outcome.results.values(), output_directories(outcome.paths, out), strict=True):
        files.extend(write_replay_outputs(per_law, target, figures))
    if len(outcome.paths) > 1:
        files.extend(write_overview(outcome.overview, Path(out)))
    outcome.files.extend(files)
    return files


def write_monitor_report(outcome: Any, out: str | Path, figures: str = "none") -> list[Path]:
    """Write the outputs of a monitor (a :class:`~lugretool.monitor.MonitorOutcome`) into
    ``out``: the files :func:`write_replay_report` writes for a replay of the one recording
    with the same laws (and ``figures``), byte for byte. The files are added to
    ``outcome.files``; returns them."""
    files = write_replay_outputs(outcome.results, Path(out), figures)
    outcome.files.extend(files)
    return files


#: the MCAP topic of the results of a law (``/lugretool/replay/paper``): the results of several
#: laws, and the log replayed, open side by side in a viewer without merging
RESULTS_TOPIC = "/lugretool/replay/{law}"


def results_log_name(law: str, laws: int) -> str:
    """The results log of ``law`` (one name whatever the number of ``laws``: ``results_paper.mcap``)."""
    return f"results_{law}.mcap"


def replay_files(out: Path, laws: list[str]) -> list[Path]:
    """Every file :func:`write_replay_outputs` may write under ``out`` for ``laws``."""
    out = Path(out)
    logs = [out / results_log_name(law, len(laws)) for law in laws]
    figures = [f for name in ("estimates", "friction", "drift") for f in plots.figure_files(out / "figures" / name)]
    return [*logs, out / "replay.json", *ReportPage.files(out, "report"), *figures]


def overview_files(out: Path) -> list[Path]:
    """The files :func:`write_overview` writes under ``out``."""
    return [Path(out) / "overview.json", *Page.files(out, "overview")]


def write_replay_outputs(results: dict, out: Path, figures: str = "none") -> list[Path]:
    """Write everything for one log replayed with one or more laws (static figures: ``figures``)."""
    from lugretool.logs import write_log

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    directory = out / "figures"
    files = []
    for law, result in results.items():
        name = results_log_name(law, len(results))
        columns = {"time_ns": result.inputs.time_ns, **result.estimates}
        if result.measured_friction is not None:
            columns["measured_friction"] = result.measured_friction
        columns["mode"] = result.inputs.modes.astype(float)
        files.append(write_log(columns, out / name, topic=RESULTS_TOPIC.format(law=law), stem="ReplayResult"))
    files.append(write_json({law: _summary(r) for law, r in results.items()}, out / "replay.json"))
    first = next(iter(results.values()))
    page = ReportPage(f"lugretool replay: {Path(first.inputs.source).name}", figures)
    page.text(
        f"Log {first.inputs.source}, {first.time.size} samples over "
        f"{first.time[-1]:.4g} s. " + "; ".join(first.inputs.notes + first.notes) + "."
    )
    page.heading("Per compensation mode")
    page.text(
        "rms(friction_hat - measured) and the change of each estimate within each mode. Before "
        "compensation starts, and with fixed estimates, friction_hat is not adapted to the bench: "
        "only the adaptive phase judges the adaptation."
    )
    rows = []
    for law, result in results.items():
        for mode, entry in result.by_mode.items():
            gap = entry["friction_rms_gap"]
            rows.append(
                [
                    law,
                    mode_name(mode),
                    span(entry["start"], entry["stop"]),
                    f"{gap:.4g}" if gap is not None else "n/a",
                    *(f"{entry[f'{name}_change']:+.4g}" for name in ESTIMATES),
                ]
            )
    page.table(
        [
            "law",
            "mode",
            "span",
            "rms(friction_hat - measured) [N]",
            "sigma0_hat change [N/m]",
            "sigma1_hat change [N s/m]",
            "sigma2_hat change [N s/m]",
        ],
        rows,
    )
    page.heading("Drift diagnostics (adaptive windows)")
    rows = []
    for law, result in results.items():
        for name in ESTIMATES:
            d = result.drift[name]
            slopes = d["slope_per_window"]
            rows.append(
                [
                    law,
                    name,
                    f"{d['initial']:.5g}",
                    f"{d['final']:.5g}",
                    f"{100 * d['relative_change']:+.1f} %" if d["relative_change"] is not None else "n/a",
                    f"{np.median(slopes):.3g}" if slopes else "n/a",
                    "yes" if d["monotonic_drift"] else "no",
                    d["direction"],
                    f"{d['first_time_at_bound']:.4g} s" if d["first_time_at_bound"] is not None else "never",
                ]
            )
    page.table(
        ["law", "estimate", "initial", "final", "change", "median slope [1/s]", "monotonic", "direction", "at a bound"],
        rows,
    )
    page.heading("Windows")
    for law, result in results.items():
        page.heading(f"law {law}", 3)
        rows = []
        for w in result.windows:
            cells = [span(w["start"], w["stop"]), mode_name(w.get("mode", ""))]
            for name in ESTIMATES:
                cells.append(f"{w[name]['mean']:.5g} [{w[name]['min']:.4g}, {w[name]['max']:.4g}]")
            cells.append(f"{w['friction_rms_gap']:.3g}" if "friction_rms_gap" in w else "n/a")
            rows.append(cells)
        page.table(
            [
                "window",
                "mode",
                "sigma0_hat mean [min, max]",
                "sigma1_hat mean [min, max]",
                "sigma2_hat mean [min, max]",
                "rms(friction_hat - measured) [N]",
            ],
            rows,
        )
    page.heading("Against time (zoom to a window: every panel follows)")
    _interactive(page, results)
    page.draw(lambda path: _plot_estimates(results, path), directory / "estimates", "estimates against time")
    page.draw(lambda path: _plot_friction(results, path), directory / "friction", "estimated against measured friction")
    page.draw(lambda path: _plot_drift(results, path), directory / "drift", "window means of the adaptive phase: drift")
    files.extend(page.write_report(out, stem="report"))
    return files


def write_overview(rows: list[dict], out: Path) -> list[Path]:
    """One table over several logs (and laws)."""
    page = Page("lugretool replay: overview")
    header = (
        ["log", "law"]
        + [f"{n} final" for n in ESTIMATES]
        + ["monotonic drift", "at bound", "rms(friction_hat - measured), adaptive [N]"]
    )
    table = []
    for r in rows:
        monotonic = ", ".join(n for n in ESTIMATES if r[f"{n}_monotonic"]) or "none"
        bound = ", ".join(n for n in ESTIMATES if r[f"{n}_at_bound"] is not None) or "none"
        table.append(
            [Path(r["log"]).name, r["law"]]
            + [f"{r[f'{n}_final']:.5g}" for n in ESTIMATES]
            + [
                monotonic,
                bound,
                "n/a" if r.get("friction_rms_gap_adaptive") is None else f"{r['friction_rms_gap_adaptive']:.4g}",
            ]
        )
    page.table(header, table)
    out = Path(out)
    return [write_json({"runs": rows}, out / "overview.json"), *page.write(out, stem="overview")]
