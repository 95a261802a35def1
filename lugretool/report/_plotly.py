"""plotly.js for :mod:`lugretool.report.interactive`: figure specifications and the bundle.

Figures are written as plotly.js figure JSON (``data``, ``layout``, ``config``), arrays as
base64 typed arrays (``{"dtype": "f4", "bdata": ...}``), without plotly's Python figure
classes: they validate every property in Python, which costs more than the page's budget
(``benchmarks/bench_report.py``). The plotly package supplies plotly.js, the version its
Python side is tested with.

plotly.js is 4.8 MB, which alone would take most of a page's 5 MB. Inlined, it is gzipped and
base64-encoded (2.0 MB) and the page unpacks it with the browser's ``DecompressionStream``;
the packed bundle is made once per plotly.js version and kept in the user's cache directory.
"""

from __future__ import annotations

import base64
import functools
import gzip
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

#: colours of plain lines, in turn (matplotlib's tab10, which the static figures use)
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")

#: how each style of trace is drawn; "predicted" is drawn over the others of its panel, dashed
#: and translucent, so that the measured line under it stays visible
STYLES: dict[str, dict] = {
    "line": {"mode": "lines", "width": 1.1, "dash": "solid", "opacity": 0.9, "color": None},
    "measured": {"mode": "lines", "width": 1.0, "dash": "solid", "opacity": 0.9, "color": "#1f77b4"},
    "predicted": {"mode": "lines", "width": 1.7, "dash": "dash", "opacity": 0.75, "color": "#d62728"},
    "reference": {"mode": "lines", "width": 1.0, "dash": "dot", "opacity": 0.9, "color": "#333333"},
    "markers": {"mode": "markers", "size": 3, "opacity": 0.45, "color": None},
}

#: dash patterns given in turn to lines that may coincide (the laws of a replay)
DASHES = ("solid", "dash", "dot", "dashdot", "longdash", "longdashdot")

#: margins of a figure [px]: the legends sit in the right one
MARGIN = {"l": 72, "r": 200, "t": 16, "b": 44}
#: height above each time panel for its title, and below it for its tick labels [px]
TITLE_GAP = 22
TICK_GAP = 24

AXIS = {"showline": True, "linecolor": "#888", "mirror": True, "gridcolor": "#e6e6e6", "zeroline": False, "ticks": ""}
CONFIG = {
    "displaylogo": False,
    "modeBarButtonsToRemove": ["lasso2d", "select2d"],
    "toImageButtonOptions": {"format": "png", "scale": 2},
}


def typed_array(values: np.ndarray, double: bool = False) -> dict:
    """``values`` as a plotly.js typed array: float32 (or float64 with ``double``), base64."""
    array = np.ascontiguousarray(values, dtype=np.float64 if double else np.float32)
    return {"dtype": "f8" if double else "f4", "bdata": base64.b64encode(array.tobytes()).decode("ascii")}


def needs_double(x: np.ndarray, columns: int) -> bool:
    """Whether float32 abscissae would be coarser than 1/100 of a pixel column of ``x``'s span."""
    finite = x[np.isfinite(x)]
    if finite.size < 2:
        return False
    span = float(finite.max() - finite.min())
    return float(np.abs(finite).max()) * 2.0**-24 > span / (100.0 * max(columns, 1))


def needs_double_values(y: np.ndarray) -> bool:
    """Whether ``y`` holds values float32 cannot hold (beyond about 3e38)."""
    finite = y[np.isfinite(y)]
    return bool(finite.size) and float(np.abs(finite).max()) > 1e37


def trace_spec(
    trace: Any, x: np.ndarray, y: np.ndarray, index: int, axis: str, legend: str, x_hover: str, columns: int
) -> dict:
    """plotly.js trace of ``trace`` (:class:`lugretool.report.interactive.Trace`) on axes
    ``x{axis}``/``y{axis}`` with legend ``legend``, ``columns`` pixel columns wide."""
    style = STYLES[trace.style]
    color = trace.color or style["color"] or PALETTE[index % len(PALETTE)]
    spec: dict = {
        "type": "scatter",
        "mode": style["mode"],
        "name": trace.name,
        "x": typed_array(x, needs_double(x, columns)),
        "y": typed_array(y, needs_double_values(y)),
        "xaxis": f"x{axis}",
        "yaxis": f"y{axis}",
        "legend": legend,
        "opacity": style["opacity"],
        "hovertemplate": f"{trace.name}: %{{y:.5g}} {trace.unit}<extra></extra>"
        if not x_hover
        else f"{x_hover}<br>%{{y:.5g}} {trace.unit}<extra>{trace.name}</extra>",
        "connectgaps": False,
    }
    if style["mode"] == "lines":
        spec["line"] = {"color": color, "width": style["width"], "dash": trace.dash or style["dash"]}
    else:
        spec["marker"] = {"color": color, "size": style["size"]}
    return spec


def time_figure(
    panels: list, drawn: list[list[tuple[np.ndarray, np.ndarray]]], width: int, time_label: str, columns: int
) -> dict:
    """One figure of stacked ``panels`` on one time axis: every panel's x axis matches the
    first (zoom and pan on one move all), each panel has its title and its own legend."""
    rows = []
    cursor = 0
    for panel in panels:
        cursor += TITLE_GAP
        top = cursor
        cursor += panel.height
        rows.append((top, cursor))
        cursor += TICK_GAP
    paper = cursor
    layout: dict = {
        "width": width,
        "height": paper + MARGIN["t"] + MARGIN["b"],
        "margin": MARGIN,
        "autosize": False,
        "hovermode": "x unified",
        "dragmode": "zoom",
        "font": {"size": 11},
        "plot_bgcolor": "white",
        "paper_bgcolor": "white",
        "annotations": [],
    }
    data = []
    for k, (panel, (top, bottom), lines) in enumerate(zip(panels, rows, drawn, strict=True), start=1):
        axis = "" if k == 1 else str(k)
        layout[f"xaxis{axis}"] = {
            **AXIS,
            "anchor": f"y{axis}",
            "unifiedhovertitle": {"text": "t = %{x:.4f} s"},
            **({"matches": "x"} if k > 1 else {}),
            **({"title": {"text": time_label}} if k == len(panels) else {}),
        }
        layout[f"yaxis{axis}"] = {
            **AXIS,
            "anchor": f"x{axis}",
            "domain": [1 - bottom / paper, 1 - top / paper],
            "title": {"text": panel.y_label},
        }
        legend = "legend" if k == 1 else f"legend{k}"
        layout[legend] = {
            "x": 1.01,
            "xanchor": "left",
            "y": 1 - top / paper,
            "yanchor": "top",
            "xref": "paper",
            "yref": "paper",
            "bgcolor": "rgba(255,255,255,0)",
            "tracegroupgap": 0,
        }
        layout["annotations"].append(
            {
                "text": f"<b>{_escape(panel.title)}</b>",
                "xref": "paper",
                "yref": "paper",
                "x": 0,
                "y": 1 - (top - 3) / paper,
                "xanchor": "left",
                "yanchor": "bottom",
                "showarrow": False,
                "font": {"size": 12},
            }
        )
        for i, (trace, (x, y)) in _on_top(panel.traces, lines):
            data.append(trace_spec(trace, x, y, i, axis, legend, "", columns))
    return {"data": data, "layout": layout, "config": CONFIG, "fit_y": True}


def xy_figure(panel: Any, drawn: list[tuple[np.ndarray, np.ndarray]], columns: int) -> dict:
    """One x-y figure (a friction map: points and fitted curves)."""
    layout: dict = {
        "width": panel.width,
        "height": panel.height,
        "margin": {**MARGIN, "t": 36},
        "autosize": False,
        "hovermode": "closest",
        "dragmode": "zoom",
        "font": {"size": 11},
        "plot_bgcolor": "white",
        "paper_bgcolor": "white",
        "title": {"text": f"<b>{_escape(panel.title)}</b>", "font": {"size": 12}, "x": 0.01, "xanchor": "left"},
        "xaxis": {**AXIS, "title": {"text": panel.x_label}},
        "yaxis": {**AXIS, "title": {"text": panel.y_label}},
        "legend": {"x": 1.01, "xanchor": "left", "y": 1, "yanchor": "top"},
    }
    x_hover = f"%{{x:.5g}} {panel.x_unit}"
    ticks = getattr(panel, "x_ticks", None)
    if ticks:
        layout["xaxis"].update(tickmode="array", tickvals=list(range(len(ticks))), ticktext=[_escape(t) for t in ticks])
        x_hover = f"{_escape(panel.x_label)} level %{{x}}"
    data = [trace_spec(t, x, y, i, "", "legend", x_hover, columns) for i, (t, (x, y)) in _on_top(panel.traces, drawn)]
    return {"data": data, "layout": layout, "config": CONFIG}


def _on_top(traces: Any, lines: Any) -> Any:
    """(index, (trace, line)) with the "predicted" traces last, so they are drawn on top."""
    pairs = list(enumerate(zip(traces, lines, strict=True)))
    return sorted(pairs, key=lambda p: p[1][0].style == "predicted")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def figure_json(figure: dict) -> str:
    """``figure`` as JSON safe to place inside a ``<script>`` element."""
    return json.dumps(figure, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


# ---------------------------------------------------------------------------- the bundle


def _package_file(*parts: str) -> Path:
    """A file of the installed plotly package, found without importing it: importing plotly
    adds a process-wide warnings filter (``plotly.tools``), which a report written beside
    other threads must not do."""
    import importlib.util

    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the plotly package is not installed: pip install plotly")
    return Path(next(iter(spec.submodule_search_locations)), *parts)


def plotly_js_version() -> str:
    """The version of the plotly.js the installed plotly package ships."""
    text = _package_file("offline", "_plotlyjs_version.py").read_text(encoding="utf-8")
    for line in text.splitlines():
        if line.startswith("__plotlyjs_version__"):
            return line.split("=", 1)[1].strip().strip("'\"")
    raise ModuleNotFoundError("the plotly package does not state its plotly.js version")


def plotly_js() -> tuple[str, str]:
    """(version, source) of the plotly.js that the installed plotly package ships."""
    return plotly_js_version(), _package_file("package_data", "plotly.min.js").read_text(encoding="utf-8")


def _cache_directory() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "lugretool" / "plotly"


def _bundle_size() -> int:
    """Size of the plotly package's ``plotly.min.js`` [bytes] (0 if it is not a plain file):
    with the version, it tells a cached pack from one of another build."""
    try:
        return _package_file("package_data", "plotly.min.js").stat().st_size
    except (OSError, ModuleNotFoundError):
        return 0


@functools.lru_cache(maxsize=2)
def packed_plotly_js() -> tuple[str, str]:
    """(version, base64 of gzipped plotly.js): read from the cache directory, or packed once
    (about 0.5 s) and stored there; a cache that cannot be written is skipped."""
    from lugretool._io import atomic_write_text
    from lugretool.errors import LugretoolError

    version = plotly_js_version()
    cached = _cache_directory() / f"plotly-{version}-{_bundle_size()}.min.js.gz.b64"
    try:
        text = cached.read_text(encoding="ascii")
        if text and text.startswith("H4sI"):  # a gzip stream's first bytes in base64
            return version, text
    except (OSError, UnicodeDecodeError):
        pass
    _, source = plotly_js()
    text = base64.b64encode(gzip.compress(source.encode("utf-8"), 9, mtime=0)).decode("ascii")
    try:
        atomic_write_text(cached, text)
    except LugretoolError:  # read-only home: pack again next time
        pass
    return version, text


#: draws the figures once plotly.js is there; links the time axes of figures with one key
LOADER = r"""
(function () {
  "use strict";
  const body = document.body;
  const status = document.getElementById("lugretool-status");
  function fail(error) {
    body.dataset.lugretool = "error";
    status.hidden = false;
    status.className = "status error";
    status.textContent = "The figures could not be drawn: " + (error && error.message ? error.message : error);
    console.error(error);
  }
  async function loadPlotly() {
    if (window.Plotly) return;
    const packed = document.getElementById("lugretool-plotly");
    if (!packed) throw new Error("plotly.js is missing: expected " + body.dataset.plotly + " beside this page");
    if (typeof DecompressionStream === "undefined") {
      throw new Error("this browser cannot unpack the inlined plotly.js (it needs DecompressionStream: " +
        "Chrome 80, Firefox 113, Safari 16.4 or later)");
    }
    const raw = atob(packed.textContent.trim());
    const bytes = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    const script = document.createElement("script");
    script.textContent = await new Response(stream).text();
    document.head.appendChild(script);
  }
  function timeUpdate(event) {
    for (const key of Object.keys(event)) {
      const axis = key.split(".")[0];
      if (!/^xaxis\d*$/.test(axis)) continue;
      if (key === axis + ".range[0]") return {"xaxis.range": [event[key], event[axis + ".range[1]"]]};
      if (key === axis + ".range") return {"xaxis.range": event[key].slice()};
      if (key === axis + ".autorange" && event[key]) return {"xaxis.autorange": true};
    }
    return null;
  }
  function link(figures) {
    const groups = new Map();
    for (const div of figures) {
      const key = div.dataset.link;
      if (!key) continue;
      if (!groups.has(key)) groups.set(key, []);
      groups.get(key).push(div);
    }
    for (const divs of groups.values()) {
      let busy = false;
      for (const div of divs) {
        div.on("plotly_relayout", (event) => {
          const update = busy ? null : timeUpdate(event);
          if (!update) return;
          busy = true;
          Promise.all(divs.filter((d) => d !== div).map((d) => Plotly.relayout(d, update)))
            .finally(() => { busy = false; });
        });
      }
    }
  }
  function fitY(div) {
    // after a change of the time range: every panel's y range to the points it now shows
    const layout = div._fullLayout;
    const spans = new Map();
    for (const trace of div._fullData) {
      if (trace.visible !== true) continue;
      const xa = layout["xaxis" + trace.xaxis.slice(1)], key = "yaxis" + trace.yaxis.slice(1);
      const [t0, t1] = xa.range.map(Number);
      const x = trace.x, y = trace.y;
      let lo = Infinity, hi = -Infinity;
      for (let i = 0; i < x.length; i++) {
        // the points inside, and the neighbours of the edges (their segments cross into view)
        const inside = x[i] >= t0 && x[i] <= t1;
        const edge = (i + 1 < x.length && x[i] < t0 && x[i + 1] >= t0) || (i > 0 && x[i] > t1 && x[i - 1] <= t1);
        if ((inside || edge) && Number.isFinite(y[i])) {
          if (y[i] < lo) lo = y[i];
          if (y[i] > hi) hi = y[i];
        }
      }
      const span = spans.get(key) || [Infinity, -Infinity];
      spans.set(key, [Math.min(span[0], lo), Math.max(span[1], hi)]);
    }
    const update = {};
    for (const [key, [lo, hi]] of spans) {
      if (!(lo <= hi)) continue;
      const pad = hi > lo ? 0.05 * (hi - lo) : Math.abs(lo) * 0.05 || 1;
      update[key + ".range"] = [lo - pad, hi + pad];
    }
    return Plotly.relayout(div, update);
  }
  function fitted(div) {
    div.on("plotly_relayout", (event) => {
      const change = timeUpdate(event);
      if (!change) return;
      if (change["xaxis.autorange"]) {
        const update = {};
        for (const key of Object.keys(div._fullLayout)) if (/^yaxis\d*$/.test(key)) update[key + ".autorange"] = true;
        Plotly.relayout(div, update);
      } else {
        fitY(div);
      }
    });
  }
  async function draw() {
    await loadPlotly();
    const figures = [];
    for (const spec of document.querySelectorAll("script[data-figure]")) {
      const figure = JSON.parse(spec.textContent);
      const div = document.getElementById(spec.dataset.figure);
      await Plotly.newPlot(div, figure.data, figure.layout, figure.config);
      if (figure.fit_y) fitted(div);
      figures.push(div);
    }
    link(figures);
    status.hidden = true;
    body.dataset.lugretool = "rendered";
  }
  window.addEventListener("error", (event) => fail(event.error || event.message));
  draw().catch(fail);
})();
"""
