"""The report of the paper's test protocol: tables, findings, stability, plots."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.report import plots
from lugretool.report.interactive import Panel, Trace
from lugretool.report.reportpage import ReportPage
from lugretool.sim.findings import verdict


def _mm(value: float) -> str:
    return f"{1e3 * value:.2f}"


def protocol_panels(result: Any) -> list[Panel]:
    """The linked time-series panels of one gain set: position and reference, tracking error,
    chamber pressures, valve command, the three estimates, and true against estimated friction."""
    d = result.data
    return [
        Panel(
            "position",
            "position [m]",
            [
                Trace("position", d["position"], "m", "measured"),
                Trace("reference", d["position_ref"], "m", "reference"),
            ],
        ),
        Panel("tracking error", "error [mm]", [Trace("error", 1e3 * result.tracking_error, "mm")]),
        Panel(
            "chamber pressures",
            "pressure [bar]",
            [Trace("p1", d["pressure_1"] / 1e5, "bar"), Trace("p2", d["pressure_2"] / 1e5, "bar")],
        ),
        Panel("valve command", "command [1]", [Trace("command", d["valve_command"], "1")], height=110),
        Panel("sigma0_hat", "sigma0_hat [N/m]", [Trace("sigma0_hat", d["sigma0_hat"], "N/m")], height=90),
        Panel("sigma1_hat", "sigma1_hat [N s/m]", [Trace("sigma1_hat", d["sigma1_hat"], "N s/m")], height=90),
        Panel("sigma2_hat", "sigma2_hat [N s/m]", [Trace("sigma2_hat", d["sigma2_hat"], "N s/m")], height=90),
        Panel(
            "friction",
            "friction [N]",
            [
                Trace("true", d["true_friction"], "N", "measured"),
                Trace("estimate", d["friction_hat"], "N", "predicted"),
            ],
        ),
    ]


def _window_panels(metrics: dict, numbers: list[int]) -> tuple[list[Panel], np.ndarray]:
    """Peak and rms error per window of every gain set (Fig. 5), at the windows' midpoints."""
    panels = []
    for key, title in (("peak_error", "peak error per window"), ("rms_error", "rms error per window")):
        traces = []
        for n in numbers:
            rows = metrics[n]["windows"]
            mid = [0.5 * (r["start"] + r["stop"]) for r in rows]
            traces.append(Trace(f"set {n}", [1e3 * r[key] for r in rows], "mm", "markers", x=mid))
        panels.append(Panel(title, f"{key.split('_')[0]} [mm]", traces, height=160))
    first = metrics[numbers[0]]["windows"]
    return panels, np.array([0.5 * (r["start"] + r["stop"]) for r in first])


def write_simulation_report(outcome: Any, progress: Any = None, figures: str = "none") -> list[Path]:
    """The report of a run of the paper's protocol (a :class:`~lugretool.sim.protocol.SimulateOutcome`
    or :class:`~lugretool.sim.protocol.ProtocolOutcome` with its runs) beside its logs.

    Its files are added to ``outcome.files`` and the first (``report.html``) becomes
    ``outcome.report``; ``progress`` (:class:`lugretool.progress.Progress`) is told the phase
    "writing the report". ``figures`` (``none``, ``png``, ``svg``) adds static figures under
    ``figures/``. A single scenario has no report: nothing is written.
    """
    from lugretool.progress import SILENT

    protocol = getattr(outcome, "protocol", outcome)
    if protocol is None or not getattr(protocol, "results", None) or protocol.out is None:
        return []
    runs = len(protocol.results)
    with (progress or SILENT).phase("writing the report", protocol_figure_count(runs), "figures") as advance:
        files = write_protocol_report(
            protocol.results,
            protocol.metrics,
            protocol.findings,
            protocol.out,
            advance,
            figures=figures,
            provenance=getattr(protocol, "provenance", None),
        )
    for target in {id(outcome): outcome, id(protocol): protocol}.values():
        target.files.extend(files)
        target.report = files[0]
    return files


def protocol_figure_count(runs: int) -> int:
    """Steps of :func:`write_protocol_report` for ``runs`` gain sets: its figures and the pages."""
    return 3 + runs + 1


def protocol_report_files(out: Path, numbers: Any) -> list[Path]:
    """Every file :func:`write_protocol_report` may write under ``out`` for the gain sets ``numbers``."""
    figures = Path(out) / "figures"
    names = ["windows", "tracking", "estimates", *(f"command_pressures_{n}" for n in numbers)]
    return [*ReportPage.files(out), *(f for name in names for f in plots.figure_files(figures / name))]


def write_protocol_report(
    results: dict,
    metrics: dict,
    findings: list[dict],
    out: Path,
    progress: Callable[[float], None] | None = None,
    figures: str = "none",
    provenance: str | None = None,
) -> list[Path]:
    """Write ``report.html`` (interactive) and ``report.md`` under ``out``, with static figures
    under ``out/figures`` if ``figures`` is ``png`` or ``svg``; return the paths. ``provenance``
    says which controller and schedule the runs used and where they came from.

    ``progress`` is called with 1 after each figure and after the pages
    (:func:`protocol_figure_count` calls in all).
    """
    advance = progress or (lambda amount: None)
    out = Path(out)
    directory = out / "figures"
    numbers = sorted(results)
    labelled = [(f"gain set {n}", results[n]) for n in numbers]
    first = results[numbers[0]]
    setup = first.setup
    c = setup.controller
    title = "the paper's test" if "paper's test" in first.scenario.description else "tracking"
    page = ReportPage(f"lugretool simulate: adaptive LuGre compensation, {title}", figures)
    if findings:
        from lugretool.report.answer import lead

        lead(page, findings, setup)
    page.text(
        f"Scenario: {first.scenario.description}, {metrics[numbers[0]]['duration']:g} s per gain "
        f"set, control period {1e3 * c.control_period:g} ms, {setup.simulation.substeps} RK4 "
        f"substeps, seed {first.seed}, sensor noise {'on' if first.noise else 'off'}. Schedule: "
        f"no compensation before {c.compensation_start:g} s, fixed estimates until "
        f"{c.adaptation_start:g} s, then adaptation ({c.law} law). Bench friction: "
        f"{setup.plant.friction.model} LuGre, sigma0 {setup.plant.friction.sigma0:g} N/m, "
        f"sigma1 {setup.plant.friction.sigma1:g} N s/m; controller initial estimates sigma0 "
        f"{c.friction.sigma0:g} N/m, sigma1 {c.friction.sigma1:g} N s/m, sigma2 "
        f"{c.friction.sigma2:g} N s/m."
    )
    if provenance is not None:
        page.text(provenance[0].upper() + provenance[1:] + ".")
    page.heading("Findings of the paper, simulated")
    if findings:
        page.text(
            "Each finding the paper reports (docs/model.md section 6) with the simulated figure. "
            "The bench is not tuned to agree. A finding is not judged when the run lacks the phase "
            "of the schedule it needs. Finding 4 is judged in each phase of the schedule apart."
        )
        page.table(
            ["finding", "paper", "simulated", "holds"],
            [[f["finding"], f["paper"], f["simulated"], verdict(f)] for f in findings],
        )
    else:
        page.text(
            "The paper's findings are about its sine reference, y_ref = 0.5 + 0.4 sin(2 t) m; "
            "they are not judged on this reference."
        )
    page.heading("Summary per gain set")
    rows = []
    for n in numbers:
        m = metrics[n]
        last = m["windows"][-1]
        est = m["estimates"]
        rows.append(
            [
                str(n),
                f"{m['sliding_gain']:g}",
                f"{m['damping_gain']:g}",
                _mm(m["peak_error"]),
                _mm(m["rms_error"]),
                _mm(last["peak_error"]),
                _mm(last["rms_error"]),
                f"{est['sigma0_hat']['final']:.4g}",
                f"{est['sigma1_hat']['final']:.4g}",
                f"{est['sigma2_hat']['final']:.4g}",
            ]
        )
    page.table(
        [
            "set",
            "lambda [1/s]",
            "KD [N s/m]",
            "peak [mm]",
            "rms [mm]",
            "last peak [mm]",
            "last rms [mm]",
            "sigma0_hat end [N/m]",
            "sigma1_hat end [N s/m]",
            "sigma2_hat end [N s/m]",
        ],
        rows,
    )
    page.heading("Stability conditions (33)")
    rows = []
    for n in numbers:
        for basis, s in metrics[n]["stability"].items():
            rows.append(
                [
                    str(n),
                    basis.replace("_", " "),
                    f"{s['observer_gain']:g}",
                    f"{s['observer_gain_bound']:.4g}",
                    "yes" if s["observer_condition_holds"] else "no",
                    f"{s['damping_gain']:g}",
                    f"{s['damping_gain_needed']:.4g}",
                    "yes" if s["damping_condition_holds"] else "no",
                ]
            )
    page.text(
        "mu0 < 2 sigma0/sigma1 and KD > sigma1 (S2/(2g) - mu0) over the velocities of the "
        "run, with the bench's true sigma0, sigma1 and with the final estimates. The paper "
        "(Remark 2) expects the KD bound to be of order 1e3 N s/m, far above Table 1."
    )
    page.table(
        ["set", "basis", "mu0 [1/s]", "mu0 bound [1/s]", "holds", "KD [N s/m]", "KD needed [N s/m]", "holds"], rows
    )
    page.heading("Tracking error and estimates per 15 s window (Figs. 5 and 6)")
    panels, mid = _window_panels(metrics, numbers)
    page.time_panels(panels, mid)
    page.draw(
        lambda path: plots.window_metrics({f"set {n}": metrics[n]["windows"] for n in numbers}, path),
        directory / "windows",
        "peak and rms error per window",
    )
    advance(1)
    for n in numbers:
        rows = [
            [
                f"{w['start']:g}-{w['stop']:g}",
                _mm(w["peak_error"]),
                _mm(w["rms_error"]),
                f"{w['mean_sigma0_hat']:.5g}",
                f"{w['mean_sigma1_hat']:.5g}",
                f"{w['mean_sigma2_hat']:.5g}",
                f"{100 * w['valve_saturation_fraction']:.0f}",
            ]
            for w in metrics[n]["windows"]
        ]
        page.heading(f"Gain set {n}", 3)
        page.table(
            [
                "window [s]",
                "peak [mm]",
                "rms [mm]",
                "mean sigma0_hat [N/m]",
                "mean sigma1_hat [N s/m]",
                "mean sigma2_hat [N s/m]",
                "valve saturated [% of time]",
            ],
            rows,
        )
    page.heading("Runs against time (Figs. 4 and 6, zoom to a window: every gain set follows)")
    for n in numbers:
        page.heading(f"Gain set {n}", 3)
        page.time_panels(protocol_panels(results[n]), results[n].time)
        page.draw(
            functools.partial(plots.command_and_pressures, f"gain set {n}", results[n]),
            directory / f"command_pressures_{n}",
            f"gain set {n}: valve command (min/max envelope per bin) and chamber pressures, last 10 s",
        )
        advance(1)
    cycle = first.scenario.cycle or math.pi
    page.draw(
        lambda path: plots.tracking_cycles(labelled, path, period=cycle),
        directory / "tracking",
        f"position, reference and tracking error over the first and the last {cycle:.3g} s",
    )
    advance(1)
    page.draw(
        lambda path: plots.estimates(labelled, path), directory / "estimates", "sigma0_hat, sigma1_hat, sigma2_hat"
    )
    advance(1)
    written = page.write_report(out)
    advance(1)
    return written
