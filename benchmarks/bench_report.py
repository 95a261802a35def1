"""Interactive report pages: Bokeh against Plotly on the paper's protocol, and lugretool's builder.

The protocol (Table 1's five gain sets, 300 s each at 1 kHz) is simulated once, not timed. Each
variant then builds the same page from it: per gain set 8 panels on one linked time axis
(position and reference, tracking error, pressures, valve command, sigma0_hat, sigma1_hat,
sigma2_hat, true and estimated friction; 11 lines), each line decimated to a min/max envelope of
1000 pixel columns (``lugretool.report.decimate``), hover read-outs with units, legends that hide
a line on click, the library's JavaScript inlined, and writes it to one HTML file. Timed warm
(imports and the first build not counted), variants alternating, median of ``--repeats``:

- ``bokeh``: one figure per panel, the x range shared by all 40;
- ``plotly``: one figure of 8 rows with shared x axes per gain set (plotly.graph_objects);
- ``plotly, dicts``: the same figures as plain dicts, serialized without validation (the
  fastest way plotly offers);
- ``lugretool``: :class:`lugretool.report.interactive.InteractivePage`, the builder the
  reports use;
- ``matplotlib (static)``: the PNG/SVG report of earlier releases
  (:func:`lugretool.report.simreport.write_protocol_report`), with ``--static``.

Printed per variant: median wall time with its range, median CPU time (what a loaded machine
inflates least), the page's weight and how much of it is JavaScript, and the ratios to
``bokeh``; with ``--browser``, the median time headless Chromium takes to open and draw each
page (tests/browser.py). Targets (issue 27): a protocol report written in <= 0.5 s warm, <= 5 MB.

    python benchmarks/bench_report.py [--repeats 7] [--duration 300] [--static] [--browser]
"""

from __future__ import annotations

import argparse
import re
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

COLUMNS = 1000  # pixel columns of a panel (its plotting width)
WIDTH = 1100  # figure width [px]
HEIGHT = 150  # panel height [px]
TARGET_SECONDS = 0.5
TARGET_BYTES = 5_000_000


def simulate_protocol(duration: float) -> dict:
    from lugretool.params import preset
    from lugretool.params.presets import GAIN_SETS, with_gain_set
    from lugretool.sim import scenarios
    from lugretool.sim.run import simulate

    setup = preset("sobczyk2016")
    results = {}
    for n in range(1, len(GAIN_SETS) + 1):
        scenario = scenarios.tracking(duration=duration, period=setup.controller.control_period)
        results[n] = simulate(with_gain_set(setup, n), scenario, seed=0, noise=True)
    return results


def panels_of(result) -> list[tuple[str, str, list[tuple[str, str, str, np.ndarray]]]]:
    """(title, y label, [(name, unit, style, values)]) of the 8 panels of one run."""
    d = result.data
    return [
        (
            "position",
            "position [m]",
            [("position", "m", "measured", d["position"]), ("reference", "m", "reference", d["position_ref"])],
        ),
        ("tracking error", "error [mm]", [("error", "mm", "line", 1e3 * result.tracking_error)]),
        (
            "pressures",
            "pressure [bar]",
            [("p1", "bar", "line", d["pressure_1"] / 1e5), ("p2", "bar", "line", d["pressure_2"] / 1e5)],
        ),
        ("valve command", "command [1]", [("command", "1", "line", d["valve_command"])]),
        ("sigma0_hat", "sigma0_hat [N/m]", [("sigma0_hat", "N/m", "line", d["sigma0_hat"])]),
        ("sigma1_hat", "sigma1_hat [N s/m]", [("sigma1_hat", "N s/m", "line", d["sigma1_hat"])]),
        ("sigma2_hat", "sigma2_hat [N s/m]", [("sigma2_hat", "N s/m", "line", d["sigma2_hat"])]),
        (
            "friction",
            "friction [N]",
            [("true", "N", "measured", d["true_friction"]), ("estimate", "N", "predicted", d["friction_hat"])],
        ),
    ]


def decimated(result):
    """The panels of :func:`panels_of` with each line as float32 (x, y) of its envelope."""
    from lugretool.report.decimate import envelopes

    out = []
    for title, label, traces in panels_of(result):
        kept = envelopes(result.time, [t[3] for t in traces], COLUMNS)
        out.append(
            (
                title,
                label,
                [
                    (name, unit, style, e.x.astype(np.float32), e.y.astype(np.float32))
                    for (name, unit, style, _), e in zip(traces, kept, strict=True)
                ],
            )
        )
    return out


STYLE = {
    "measured": {"color": "#1f77b4", "width": 1.0, "dash": "solid", "alpha": 0.9},
    "predicted": {"color": "#d62728", "width": 1.5, "dash": "dashed", "alpha": 0.75},
    "reference": {"color": "#333333", "width": 1.0, "dash": "dashed", "alpha": 0.8},
    "line": {"color": None, "width": 1.0, "dash": "solid", "alpha": 0.9},
}
PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd"]


def _color(style: str, i: int) -> str:
    return STYLE[style]["color"] or PALETTE[i % len(PALETTE)]


def bokeh_page(results: dict, path: Path) -> None:
    from bokeh.embed import file_html
    from bokeh.layouts import column
    from bokeh.models import ColumnDataSource, HoverTool, Legend, Range1d
    from bokeh.plotting import figure
    from bokeh.resources import INLINE

    time_range = Range1d(0.0, float(results[1].time[-1]))
    children = []
    for n, result in results.items():
        for title, label, traces in decimated(result):
            p = figure(
                width=WIDTH,
                height=HEIGHT,
                x_range=time_range,
                title=f"gain set {n}: {title}",
                tools="xpan,xwheel_zoom,box_zoom,reset,save",
                active_scroll="xwheel_zoom",
                output_backend="canvas",
            )
            p.yaxis.axis_label = label
            items = []
            for i, (name, unit, style, x, y) in enumerate(traces):
                s = STYLE[style]
                r = p.line(
                    "x",
                    "y",
                    source=ColumnDataSource({"x": x, "y": y}),
                    line_color=_color(style, i),
                    line_width=s["width"],
                    line_dash=s["dash"],
                    line_alpha=s["alpha"],
                )
                p.add_tools(HoverTool(renderers=[r], tooltips=[(name, f"@y{{0.[0000]}} {unit}"), ("t", "@x{0.000} s")]))
                items.append((name, [r]))
            legend = Legend(items=items, click_policy="hide")
            p.add_layout(legend, "right")
            children.append(p)
    html = file_html(column(children), resources=INLINE, title="protocol")
    path.write_text(html, encoding="utf-8")


def _plotly_figures(results: dict) -> list[dict]:
    figures = []
    for n, result in results.items():
        panels = decimated(result)
        rows = len(panels)
        layout: dict = {"height": HEIGHT * rows + 80, "width": WIDTH, "title": {"text": f"gain set {n}"}}
        data = []
        gap = 0.02
        for row, (title, label, traces) in enumerate(panels, start=1):
            axis = "" if row == 1 else str(row)
            top = 1 - (row - 1) / rows
            layout[f"yaxis{axis}"] = {"title": {"text": label}, "domain": [top - 1 / rows + gap, top]}
            layout[f"xaxis{axis}"] = {"matches": None if row == 1 else "x", "anchor": f"y{axis}"}
            for i, (name, unit, style, x, y) in enumerate(traces):
                s = STYLE[style]
                data.append(
                    {
                        "type": "scatter",
                        "mode": "lines",
                        "x": x,
                        "y": y,
                        "xaxis": f"x{axis}",
                        "yaxis": f"y{axis}",
                        "name": f"{title}: {name}",
                        "opacity": s["alpha"],
                        "line": {"color": _color(style, i), "width": s["width"], "dash": s["dash"].replace("ed", "")},
                        "hovertemplate": f"%{{y:.4g}} {unit}<br>t %{{x:.3f}} s<extra>{name}</extra>",
                    }
                )
        for key in list(layout):
            if key.startswith("xaxis") and layout[key]["matches"] is None:
                del layout[key]["matches"]
        figures.append({"data": data, "layout": layout})
    return figures


def plotly_page(results: dict, path: Path) -> None:
    import plotly.graph_objects as go

    parts = []
    for i, spec in enumerate(_plotly_figures(results)):
        fig = go.Figure(spec)
        parts.append(fig.to_html(full_html=False, include_plotlyjs=(i == 0)))
    path.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'></head><body>" + "\n".join(parts) + "</body></html>"
    )


def plotly_dict_page(results: dict, path: Path) -> None:
    import plotly.io as pio

    parts = []
    for i, spec in enumerate(_plotly_figures(results)):
        parts.append(pio.to_html(spec, full_html=False, include_plotlyjs=(i == 0), validate=False))
    path.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'></head><body>" + "\n".join(parts) + "</body></html>"
    )


def lugretool_page(results: dict, path: Path) -> None:
    from lugretool.report.interactive import InteractivePage, Panel, Trace

    page = InteractivePage("protocol", columns=COLUMNS)
    for n, result in results.items():
        page.heading(f"gain set {n}")
        page.time_panels(
            [
                Panel(title, label, [Trace(name, values, unit, style) for name, unit, style, values in traces])
                for title, label, traces in panels_of(result)
            ],
            result.time,
        )
    page.write(path)


def static_page(results: dict, path: Path) -> None:
    from lugretool.sim.findings import paper_findings
    from lugretool.sim.runmetrics import run_metrics

    metrics = {n: run_metrics(r, gain_set=n) for n, r in results.items()}
    from lugretool.report.simreport import write_protocol_report

    write_protocol_report(results, metrics, paper_findings(metrics, results), path.parent / path.stem)


#: per variant: a JavaScript expression that is true once the page has drawn its figures
DRAWN = {
    "bokeh": "window.Bokeh && Bokeh.index && Object.keys(Bokeh.index).length > 0",
    "plotly": "Array.from(document.querySelectorAll('.js-plotly-plot')).filter(d => d._fullLayout).length == 5",
    "lugretool": "document.body && document.body.dataset.lugretool == 'rendered'",
    "matplotlib (static)": "document.readyState == 'complete'",
}
DRAWN["plotly, dicts"] = DRAWN["plotly"]


def draw_times(pages: dict[str, Path], repeats: int) -> dict[str, float]:
    """Median seconds from opening each page in headless Chromium (tests/browser.py) until it
    has drawn its figures, pages alternating."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from browser import Browser

    seconds: dict[str, list[float]] = {k: [] for k in pages}
    with Browser(timeout=300) as browser:
        for _ in range(repeats):
            for k, path in pages.items():
                view = browser.open(path, ready=f"(({DRAWN[k]}) ? 'drawn' : 'loading')")
                seconds[k].append(view.seconds if view.state == "drawn" else float("nan"))
    return {k: statistics.median(v) for k, v in seconds.items()}


def javascript_bytes(path: Path) -> int:
    """Bytes of the page inside ``<script>`` elements that carry no data (the library)."""
    text = path.read_text(encoding="utf-8")
    scripts = re.findall(r"<script([^>]*)>(.*?)</script>", text, flags=re.S)
    return sum(
        len(body.encode())
        for attributes, body in scripts
        if len(body) > 100_000 and "application/json" not in attributes and "PLOTLYENV" not in body[:200]
    )


def weight(path: Path) -> int:
    if path.exists():
        return path.stat().st_size
    directory = path.parent / path.stem  # the static report: a directory of pages and figures
    return sum(p.stat().st_size for p in directory.rglob("*") if p.is_file() and p.suffix != ".md")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--duration", type=float, default=300.0, help="seconds per gain set")
    parser.add_argument("--static", action="store_true", help="also time the matplotlib report")
    parser.add_argument("--browser", action="store_true", help="also time drawing each page in headless Chromium")
    args = parser.parse_args()

    start = time.perf_counter()
    results = simulate_protocol(args.duration)
    samples = sum(r.time.size for r in results.values())
    print(f"simulated {len(results)} x {args.duration:g} s ({samples} samples) in {time.perf_counter() - start:.1f} s")
    variants = {"bokeh": bokeh_page, "plotly": plotly_page, "plotly, dicts": plotly_dict_page}
    try:
        import lugretool.report.interactive  # noqa: F401

        variants["lugretool"] = lugretool_page
    except ImportError:
        pass
    if args.static:
        variants["matplotlib (static)"] = static_page
    wall: dict[str, list[float]] = {k: [] for k in variants}
    cpu: dict[str, list[float]] = {k: [] for k in variants}
    sizes: dict[str, int] = {}
    js: dict[str, int] = {}
    last: dict[str, Path] = {}
    with tempfile.TemporaryDirectory() as d:
        for build in variants.values():  # warm-up: imports, numba, the libraries' first calls
            build(results, Path(d) / "warm.html")
        for i in range(args.repeats):
            for k, build in variants.items():
                path = Path(d) / f"{i}-{len(wall[k])}-{k.replace(' ', '_').replace(',', '')}.html"
                t0, c0 = time.perf_counter(), time.process_time()
                build(results, path)
                wall[k].append(time.perf_counter() - t0)
                cpu[k].append(time.process_time() - c0)
                sizes[k] = weight(path)
                js[k] = javascript_bytes(path) if path.exists() else 0
                last[k] = path if path.exists() else path.parent / path.stem / "report.html"
        drawn = draw_times(last, 3) if args.browser else {}
    print(f"page of {len(results)} gain sets x 8 linked panels, {COLUMNS} columns; warm, median of {args.repeats}")
    print(
        f"  {'variant':20s} {'wall [s]':>8s} {'range [s]':>13s} {'CPU [s]':>8s} {'page [MB]':>9s} {'JS [MB]':>7s}"
        f"   {'to bokeh: wall':>14s} {'CPU':>6s} {'weight':>6s}" + ("   drawn in Chromium [s]" if drawn else "")
    )
    base, base_cpu = statistics.median(wall["bokeh"]), statistics.median(cpu["bokeh"])
    for k in variants:
        m, c = statistics.median(wall[k]), statistics.median(cpu[k])
        print(
            f"  {k:20s} {m:8.3f} {min(wall[k]):6.3f}-{max(wall[k]):6.3f} {c:8.3f} {sizes[k] / 1e6:9.2f} "
            f"{js[k] / 1e6:7.2f}   {m / base:14.3f} {c / base_cpu:6.3f} {sizes[k] / sizes['bokeh']:6.2f}"
            + (f"   {drawn[k]:6.2f}" if drawn else "")
        )
    print(f"  targets: <= {TARGET_SECONDS:g} s warm, <= {TARGET_BYTES / 1e6:g} MB")


if __name__ == "__main__":
    main()
