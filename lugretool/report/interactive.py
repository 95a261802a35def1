"""Interactive HTML report pages: linked time-series panels, x-y plots, tables and text.

A page is a list of blocks. :meth:`InteractivePage.time_panels` adds one figure of stacked
panels on one time axis: zoom or pan in one panel and every panel follows, and so do the other
figures of the page with the same ``link`` key (the gain sets of a protocol). Hovering reads the
values out with their units, clicking a legend entry hides its trace, and a "predicted" trace
is drawn dashed and translucent over the "measured" one, so both stay visible.

Lines are decimated for display to min/max envelopes per pixel column
(:mod:`lugretool.report.decimate`): no peak is lost, and the page says how far each series was
decimated. Exact data stay in the logs.

The page is one self-contained file that works from ``file://`` without a network: plotly.js
is inlined, packed (about 2 MB of the page), or written once beside the page
(``javascript="beside"``). plotly is imported only when a page is written.

    page = InteractivePage("lugretool simulate")
    page.time_panels([Panel("position", "position [m]", [Trace("position", y, "m", "measured"),
                                                          Trace("reference", r, "m", "reference")])], t)
    page.write(out / "report.html")
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from lugretool.report.decimate import Envelope, envelope, envelopes, thin_scatter

#: how a trace is drawn (see ``lugretool.report._plotly.STYLES``)
Style = Literal["line", "measured", "predicted", "reference", "markers"]
STYLE_NAMES = ("line", "measured", "predicted", "reference", "markers")

#: default figure width [px]; the plotting area is this less the margins for axis and legends
WIDTH = 1100
#: side of the cell a scatter keeps one point of [px]
SCATTER_CELL = 3.0


@dataclass(frozen=True)
class Trace:
    """One series of a panel.

    Attributes
    ----------
    name : str
        Legend entry and hover label.
    y : array_like
        Values, in ``unit``; NaN or +-inf leave a gap. [unit]
    unit : str
        Unit of ``y``, shown on hover (``"1"`` for a plain number).
    style : str
        ``line`` (the next colour), ``measured`` (thin, solid), ``predicted`` (dashed,
        translucent, drawn on top), ``reference`` (dotted, dark) or ``markers`` (points).
    x : array_like, optional
        Own abscissae: in a time panel, times when the trace has another time base than the
        figure's [s]; in an x-y panel, required, in the panel's ``x_unit``. [unit]
    color : str, optional
        CSS colour instead of the style's.
    dash : str, optional
        Dash pattern of a line instead of the style's: ``solid``, ``dot``, ``dash``,
        ``longdash``, ``dashdot``, ``longdashdot`` or lengths in px such as ``"6px,3px"``; lines
        that coincide stay apart by their patterns.
    """

    name: str
    y: Any
    unit: str
    style: Style = "line"
    x: Any = None
    color: str | None = None
    dash: str | None = None

    def __post_init__(self) -> None:
        if self.style not in STYLE_NAMES:
            raise ValueError(f"trace {self.name!r}: unknown style {self.style!r}; expected one of {STYLE_NAMES}")


@dataclass(frozen=True)
class Panel:
    """A time-series panel: a title, the y axis label with its unit, and the traces.

    Attributes
    ----------
    title : str
        Shown above the panel.
    y_label : str
        Axis label with its unit, such as ``"pressure [bar]"``.
    traces : sequence of Trace
        What the panel draws.
    height : int
        Height of the plotting area. [px]
    """

    title: str
    y_label: str
    traces: Sequence[Trace]
    height: int = 150


@dataclass(frozen=True)
class XYPanel:
    """An x-y figure, such as a friction map: force against velocity with a fitted curve.

    Attributes
    ----------
    title : str
        Shown above the figure.
    x_label, y_label : str
        Axis labels with their units.
    x_unit : str
        Unit of the abscissae, shown on hover (each trace carries its own y unit).
    traces : sequence of Trace
        Each with its ``x``; ``markers`` are thinned to one point per 3 px cell, lines on a
        non-decreasing ``x`` decimated like time series, other lines drawn whole.
    width, height : int
        Size of the figure. [px]
    x_ticks : sequence of str, optional
        Names of the abscissae 0, 1, 2, ... (the levels of a swept parameter), shown as the
        axis' tick labels and on hover.
    """

    title: str
    x_label: str
    x_unit: str
    y_label: str
    traces: Sequence[Trace]
    width: int = 760
    height: int = 440
    x_ticks: Sequence[str] | None = None


@dataclass(frozen=True)
class Decimation:
    """How far one series of a figure was decimated for display.

    Attributes
    ----------
    figure : str
        Titles of the figure's panels.
    trace : str
        Panel title and trace name.
    samples : int
        Length of the series given.
    points : int
        Points drawn.
    method : str
        ``envelope`` (min/max per pixel column), ``scatter`` (one point per cell) or ``none``.
    """

    figure: str
    trace: str
    samples: int
    points: int
    method: str

    @property
    def factor(self) -> float:
        """Samples per point drawn. [1]"""
        return self.samples / self.points if self.points else 1.0


@dataclass
class _Figure:
    spec: dict
    link: str | None
    title: str
    decimation: list[Decimation] = field(default_factory=list)


def _columns(width: int, columns: int | None) -> int:
    from lugretool.report._plotly import MARGIN

    return int(columns) if columns else max(width - MARGIN["l"] - MARGIN["r"], 1)


class InteractivePage:
    """A report page of headings, text, tables, images and interactive figures.

    Parameters
    ----------
    title : str
        Page title (the ``<title>`` and the first heading).
    width : int
        Width of the time-series figures. [px]
    columns : int, optional
        Pixel columns a time series is decimated to; default: the plotting width of the
        figures, so that a panel in full view draws exactly what the full series would. More
        keep more detail when zoomed in, and weigh more.
    """

    def __init__(self, title: str, width: int = WIDTH, columns: int | None = None) -> None:
        self.title = title
        self.width = int(width)
        self.columns = _columns(self.width, columns)
        self.blocks: list[tuple[str, Any]] = []
        #: the directory the HTML page is written to (set by :meth:`write`): static figures are
        #: linked relative to it
        self.directory: Path | None = None

    # ------------------------------------------------------------------------- blocks

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("heading", (int(level), text)))

    def text(self, text: str) -> None:
        """A paragraph (plain text, escaped)."""
        self.blocks.append(("text", text))

    def table(self, header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
        self.blocks.append(("table", ([str(h) for h in header], [[str(c) for c in row] for row in rows])))

    def image(self, path: str | Path, caption: str) -> None:
        """A static figure (PNG or SVG), embedded in the HTML page, linked from the Markdown."""
        self.blocks.append(("image", (Path(path), caption)))

    def static(self, path: str | Path, caption: str) -> None:
        """A static figure written beside the page (``--figures png|svg``): linked from the HTML
        page (not embedded, so the page stays light) and shown in the Markdown."""
        self.blocks.append(("static", (Path(path), caption)))

    def time_panels(
        self, panels: Sequence[Panel], time: Any, *, time_label: str = "time [s]", link: str | None = "time"
    ) -> list[Decimation]:
        """Add one figure of ``panels`` stacked on the time axis ``time``.

        Parameters
        ----------
        panels : sequence of Panel
            Top to bottom; their x axes are one (zoom and pan together).
        time : array_like
            Time of every trace without its own ``x``, finite and non-decreasing. [s]
        time_label : str
            Label of the time axis, with its unit.
        link : str or None
            Figures of the page with the same key zoom and pan together; ``None`` links this
            figure to no other.

        Returns
        -------
        list of Decimation
            How far each trace was decimated (also stated on the page).
        """
        from lugretool.report import _plotly

        if not panels:
            raise ValueError("time_panels needs at least one panel")
        t = np.asarray(time, dtype=np.float64)
        drawn: list[list[tuple[np.ndarray, np.ndarray]]] = []
        record: list[Decimation] = []
        name = "; ".join(p.title for p in panels)
        for panel in panels:
            shared = [tr for tr in panel.traces if tr.x is None]
            for tr in shared:
                if np.shape(tr.y) != t.shape:
                    raise ValueError(
                        f"panel {panel.title!r}: trace {tr.name!r} has shape {np.shape(tr.y)}, the time {t.shape}"
                    )
            kept = dict(
                zip((id(tr) for tr in shared), envelopes(t, [tr.y for tr in shared], self.columns), strict=True)
            )
            lines = []
            for tr in panel.traces:
                e = kept[id(tr)] if tr.x is None else envelope(tr.x, tr.y, self.columns)
                lines.append((e.x, e.y))
                record.append(Decimation(name, f"{panel.title}: {tr.name}", e.samples, e.points, "envelope"))
            drawn.append(lines)
        spec = _plotly.time_figure(list(panels), drawn, self.width, time_label, self.columns)
        self.blocks.append(("figure", _Figure(spec, link, name, record)))
        return record

    def xy_panel(self, panel: XYPanel) -> list[Decimation]:
        """Add an x-y figure (see :class:`XYPanel`); return how far each trace was thinned."""
        from lugretool.report import _plotly

        margin = _plotly.MARGIN
        width = max(panel.width - margin["l"] - margin["r"], 1)
        height = max(panel.height - 36 - margin["b"], 1)
        drawn, record = [], []
        for tr in panel.traces:
            if tr.x is None:
                raise ValueError(f"x-y panel {panel.title!r}: trace {tr.name!r} has no x")
            e, method = _xy_points(tr, width, height)
            drawn.append((e.x, e.y))
            record.append(Decimation(panel.title, f"{panel.title}: {tr.name}", e.samples, e.points, method))
        spec = _plotly.xy_figure(panel, drawn, width)
        self.blocks.append(("figure", _Figure(spec, None, panel.title, record)))
        return record

    @property
    def decimation(self) -> list[Decimation]:
        """How far every series of the page's figures was decimated, figure by figure."""
        return [d for kind, value in self.blocks if kind == "figure" for d in value.decimation]

    # ------------------------------------------------------------------------- output

    def html(self, javascript: Literal["inline", "beside"] = "inline") -> str:
        """The page as one HTML document.

        With ``javascript="inline"`` plotly.js is inside it (packed); with ``"beside"`` the
        page loads ``plotly-<version>.min.js`` from its own directory (see :meth:`write`).
        """
        from lugretool.report import _plotly

        if javascript not in ("inline", "beside"):
            raise ValueError(f"javascript must be 'inline' or 'beside'; got {javascript!r}")
        version, packed = _plotly.packed_plotly_js() if javascript == "inline" else (_plotly.plotly_js()[0], "")
        bundle = f"plotly-{version}.min.js"
        parts = [
            "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
            f"<meta name='generator' content='lugretool, plotly.js {html.escape(version)}'>",
            f"<title>{html.escape(self.title)}</title><style>{CSS}</style></head>",
            f"<body data-lugretool='loading' data-plotly='{html.escape(bundle)}'>",
            f"<h1>{html.escape(self.title)}</h1>",
            "<noscript><p class='status error'>The figures of this page are drawn by JavaScript.</p></noscript>",
            "<p id='lugretool-status' class='status'>Drawing the figures...</p>",
        ]
        count = 0
        for kind, value in self.blocks:
            if kind == "heading":
                level, text = value
                parts.append(f"<h{level}>{html.escape(text)}</h{level}>")
            elif kind == "text":
                parts.append(f"<p>{html.escape(value)}</p>")
            elif kind == "table":
                parts.append(_table_html(*value))
            elif kind == "image":
                parts.append(_image_html(*value))
            elif kind == "static":
                path, caption = value
                parts.append(
                    f"<p class='static'>Static figure: <a href='{html.escape(_relative(path, self.directory))}'>"
                    f"{html.escape(caption)}</a></p>"
                )
            elif kind == "figure":
                figure_id = f"figure-{count}"
                count += 1
                spec = {**value.spec}
                parts.append(f"<div class='figure' id='{figure_id}' data-link='{html.escape(value.link or '')}'></div>")
                parts.append(
                    f"<script type='application/json' data-figure='{figure_id}'>{_plotly.figure_json(spec)}</script>"
                )
                parts.append(_decimation_html(value.decimation, self.columns))
        if javascript == "inline":
            parts.append(f"<script type='application/octet-stream' id='lugretool-plotly'>{packed}</script>")
        else:
            parts.append(f"<script src='{html.escape(bundle)}'></script>")
        parts.append(f"<script>{_plotly.LOADER}</script></body></html>")
        return "\n".join(parts)

    def markdown(self, base: str | Path | None = None) -> str:
        """The page's text, tables and images as Markdown; each interactive figure becomes a line
        that names it (it is drawn in the HTML page). Image links are relative to ``base``."""
        lines = [f"# {self.title}", ""]
        for kind, value in self.blocks:
            if kind == "heading":
                level, text = value
                lines += ["#" * level + " " + text, ""]
            elif kind == "text":
                lines += [value, ""]
            elif kind == "table":
                header, rows = value
                lines.append("| " + " | ".join(header) + " |")
                lines.append("|" + "---|" * len(header))
                lines += ["| " + " | ".join(row) + " |" for row in rows]
                lines.append("")
            elif kind in ("image", "static"):
                path, caption = value
                lines += [f"![{caption}]({_relative(path, base)})", ""]
            elif kind == "figure":
                lines += [f"*Interactive figure in the HTML report: {value.title}.*", ""]
        return "\n".join(lines)

    def write(self, path: str | Path, javascript: Literal["inline", "beside"] = "inline") -> list[Path]:
        """Write the HTML page to ``path`` atomically; return the files written.

        With ``javascript="beside"``, ``plotly-<version>.min.js`` is also written to the page's
        directory, unless a file of that name and size is there already (several pages share it).
        """
        from lugretool._io import atomic_write_text
        from lugretool.report import _plotly

        path = Path(path)
        self.directory = path.parent
        written = [atomic_write_text(path, self.html(javascript))]
        if javascript == "beside":
            version, source = _plotly.plotly_js()
            bundle = path.parent / f"plotly-{version}.min.js"
            data = source.encode("utf-8")
            if not (bundle.is_file() and bundle.stat().st_size == len(data)):
                written.append(atomic_write_text(bundle, source))
        return written


def _relative(path: Path, base: str | Path | None) -> str:
    """``path`` relative to ``base`` where it lies under it, else as given (POSIX separators)."""
    if base is not None:
        try:
            return path.relative_to(base).as_posix()
        except ValueError:
            pass
    return path.as_posix()


def _xy_points(trace: Trace, width: int, height: int) -> tuple[Envelope, str]:
    x = np.asarray(trace.x, dtype=np.float64)
    y = np.asarray(trace.y, dtype=np.float64)
    if trace.style == "markers":
        return thin_scatter(x, y, width, height, SCATTER_CELL), "scatter"
    if x.size > 1 and bool(np.all(x[1:] >= x[:-1])) and np.isfinite(x[[0, -1]]).all():
        return envelope(x, y, width), "envelope"
    return Envelope(x, y, int(y.size), np.arange(y.size, dtype=np.int64)), "none"


def _cell(text: str) -> str:
    numeric = text.strip() != "" and all(ch in "0123456789.,eE+-% []" for ch in text)
    return f"<td class='num'>{html.escape(text)}</td>" if numeric else f"<td>{html.escape(text)}</td>"


def _table_html(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(_cell(c) for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _image_html(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    mime = "image/svg+xml" if path.suffix.lower() == ".svg" else "image/png"
    return (
        f"<figure><img alt='{html.escape(caption)}' src='data:{mime};base64,{data}'>"
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _decimation_html(record: list[Decimation], columns: int) -> str:
    """One sentence on how far the figure's series were decimated, the details per series."""
    if not record:
        return ""
    most = max(record, key=lambda d: d.factor)
    if most.factor <= 1.0:
        summary = "Every sample is drawn."
    else:
        how = {
            "envelope": f"min/max envelopes of {columns} pixel columns, every column's extremes kept",
            "scatter": f"one point per {SCATTER_CELL:g} px cell",
            "none": "not decimated",
        }
        methods = sorted({d.method for d in record if d.factor > 1.0})
        summary = (
            f"Decimated for display ({'; '.join(how[m] for m in methods)}): up to {most.factor:.0f}x, "
            f"{most.samples} samples drawn as {most.points} points. The exact data are in the logs."
        )
    rows = "".join(
        f"<tr><td>{html.escape(d.trace)}</td><td class='num'>{d.samples}</td><td class='num'>{d.points}</td>"
        f"<td class='num'>{d.factor:.1f}</td></tr>"
        for d in record
    )
    return (
        f"<details class='decimation'><summary>{html.escape(summary)}</summary><table><tr><th>series</th>"
        f"<th>samples</th><th>points drawn</th><th>samples per point</th></tr>{rows}</table></details>"
    )


CSS = (
    "body{font-family:sans-serif;max-width:1180px;margin:1.5em auto;padding:0 1em;color:#222}"
    "table{border-collapse:collapse;margin:0.8em 0;font-size:90%}"
    "td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}th{background:#eee}"
    "td.num{text-align:right;font-variant-numeric:tabular-nums}img{max-width:100%}"
    "figcaption{color:#555;font-size:90%}.figure{margin:0.5em 0}"
    ".decimation{color:#555;font-size:85%;margin:0 0 1.5em}.decimation summary{cursor:pointer}"
    ".status{color:#555}.status.error{color:#b00;font-weight:bold}"
)
