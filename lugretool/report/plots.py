"""Plots of runs and identifications (matplotlib figures on their own Agg canvas, PNG and SVG files)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from contextvars import ContextVar
from pathlib import Path
from typing import Any, Protocol

import numpy as np


class Run(Protocol):
    """What the run plots read: a time base [s] and signals by canonical name."""

    @property
    def time(self) -> np.ndarray: ...

    @property
    def tracking_error(self) -> np.ndarray: ...

    def __getitem__(self, name: str) -> np.ndarray: ...


class _Figures:
    """What the reports took from pyplot, on matplotlib's object API: each figure has its own
    Agg canvas and belongs to no global figure manager, so drawing switches no backend of the
    process (``matplotlib.use``) and touches no state shared between threads."""

    @staticmethod
    def subplots(nrows: int = 1, ncols: int = 1, *, figsize: Any = None, **kwargs: Any) -> Any:
        """``(figure, axes)`` like ``pyplot.subplots``."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig, fig.subplots(nrows, ncols, **kwargs)

    @staticmethod
    def get_cmap(name: str) -> Any:
        import matplotlib

        return matplotlib.colormaps[name]

    @staticmethod
    def close(fig: Any) -> None:
        """Nothing to release: the figure goes with its last reference."""


def _pyplot() -> _Figures:
    """The figure maker of the reports (:class:`_Figures`)."""
    return _Figures()


#: the most points a figure may draw to be considered for SVG; above it the SVG gets too heavy
SVG_MAX_POINTS = 20_000
#: the largest SVG [bytes] a report embeds; a larger figure is written as PNG
SVG_BUDGET = 400_000
#: resolution of PNG figures [dots per inch]
PNG_DPI = 150


def tidy_axes(fig: Any) -> None:
    """The house style of every axis: plain tick labels, no offset (``+4.5004e3``) and no
    scientific multiplier above the axis, so each tick reads as the value itself."""
    from matplotlib.ticker import ScalarFormatter

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            formatter = axis.get_major_formatter()
            if isinstance(formatter, ScalarFormatter):
                formatter.set_useOffset(False)
                formatter.set_scientific(False)


def legend_outside(ax: Any, **kwargs: Any) -> None:
    """A legend to the right of ``ax``, off the curves."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **{"fontsize": 8, **kwargs})


def _points(fig: Any) -> int:
    return sum(len(line.get_xdata()) for ax in fig.axes for line in ax.get_lines()) + sum(
        len(c.get_offsets()) for ax in fig.axes for c in ax.collections if hasattr(c, "get_offsets")
    )


#: pixels per inch that :func:`line` decimates to (the PNG resolution)
DPI = PNG_DPI


def _layout_bbox(fig: Any) -> Any:
    """The tight bounding box [in] of ``fig`` padded like ``bbox_inches="tight"``, measured
    without drawing the figure (matplotlib's "tight" draws it once more before saving)."""
    import matplotlib

    renderer = fig.canvas.get_renderer()
    pad = matplotlib.rcParams["savefig.pad_inches"]
    return fig.get_tightbbox(renderer).padded(pad)


#: the format the figures drawn in this context are written in (``png`` or ``svg``); ``None``
#: lets :func:`save_figure` choose. A context variable, so threads drawing at once do not mix.
_FORMAT: ContextVar[str | None] = ContextVar("lugretool_figure_format", default=None)


@contextlib.contextmanager
def figure_format(fmt: str) -> Iterator[None]:
    """Within the block, :func:`save_figure` writes every figure as ``fmt`` (``png`` or ``svg``)."""
    if fmt not in ("png", "svg"):
        raise ValueError(f"figure format must be png or svg; got {fmt!r}")
    token = _FORMAT.set(fmt)
    try:
        yield
    finally:
        _FORMAT.reset(token)


def figure_files(path: Path) -> list[Path]:
    """The files :func:`save_figure` may write for ``path``: its PNG and its SVG."""
    path = Path(path)
    return [path.with_suffix(".png"), path.with_suffix(".svg")]


def save_figure(fig: Any, path: Path, vector: bool = False) -> Path:
    """Write ``fig`` in the house style (atomically), close it and return the path written.

    With ``vector``, a figure of at most :data:`SVG_MAX_POINTS` points whose SVG fits
    :data:`SVG_BUDGET` is written as ``<path>.svg``; otherwise (and by default) as
    ``<path>.png`` at :data:`PNG_DPI`. Each write draws the figure once: its layout comes from
    the ``tight_layout`` its maker ran, and the crop to the drawn artists is measured without
    a draw. Within :func:`figure_format`, the figure is written in that format whatever its size.
    """
    import io

    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    from lugretool._io import atomic_path

    tidy_axes(fig)
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):  # left by tight_layout();
        fig.set_layout_engine(None)  # it would make savefig draw everything twice
    path = Path(path)
    fmt = _FORMAT.get()
    try:
        bbox = _layout_bbox(fig)
        if fmt == "svg" or (fmt is None and vector and _points(fig) <= SVG_MAX_POINTS):
            import matplotlib

            buffer = io.BytesIO()
            # text as text (smaller, searchable); no date and element ids from their content, so
            # that the same figure gives the same bytes on every run
            with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "lugretool"}):
                fig.savefig(buffer, format="svg", bbox_inches=bbox, metadata={"Date": None})
            if fmt == "svg" or buffer.tell() <= SVG_BUDGET:
                target = path.with_suffix(".svg")
                with atomic_path(target) as temporary:
                    Path(temporary).write_bytes(buffer.getvalue())
                return target
        target = path.with_suffix(".png")
        with atomic_path(target) as temporary:
            fig.savefig(temporary, dpi=PNG_DPI, format="png", bbox_inches=bbox)
        return target
    finally:
        _pyplot().close(fig)


def envelope(x: np.ndarray, y: np.ndarray, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Min/max decimation of a line to about ``columns`` pixel columns.

    The samples are cut into ``columns`` consecutive runs of equal count; each run keeps its
    smallest and largest sample, in their order, so every peak of the line survives and the
    drawn envelope is the one the full line would paint. Lines with no more than
    ``2 columns`` samples, or with NaN (gaps), are returned unchanged.

    Parameters
    ----------
    x, y : numpy.ndarray
        The line's abscissae (increasing) and ordinates, the same length.
    columns : int
        Pixel columns the line spans (an upper bound is fine).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        At most ``2 columns + 2`` points of the line.
    """
    x = np.asarray(x)
    y = np.asarray(y)
    n = y.size
    columns = max(int(columns), 1)
    if n <= 2 * columns or np.isnan(y).any():
        return x, y
    per = -(-n // columns)  # samples per run, rounded up
    full = n // per
    runs = y[: full * per].reshape(full, per)
    base = np.arange(full) * per
    lo = base + np.argmin(runs, axis=1)
    hi = base + np.argmax(runs, axis=1)
    if full * per < n:  # the shorter last run
        tail = y[full * per :]
        lo = np.append(lo, full * per + int(np.argmin(tail)))
        hi = np.append(hi, full * per + int(np.argmax(tail)))
    keep = np.sort(np.concatenate((lo, hi)))
    keep = keep[np.concatenate(([True], keep[1:] != keep[:-1]))]  # a flat run gives one index
    return x[keep], y[keep]


def line(ax: Any, x: Any, y: Any, *args: Any, **kwargs: Any) -> Any:
    """``ax.plot`` of a line decimated to the figure's pixel width (:func:`envelope`)."""
    columns = int(np.ceil(ax.figure.get_figwidth() * DPI))
    xd, yd = envelope(x, y, columns)
    return ax.plot(xd, yd, *args, **kwargs)


def tracking_cycles(runs: list[tuple[str, Run]], path: Path, period: float = np.pi) -> Path:
    """First and last reference cycles of each run: position and reference (paper's Fig. 4),
    with the tracking error on a second axis."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(runs), 2, figsize=(11, 2.3 * len(runs) + 0.6), squeeze=False, sharey=True)
    for row, (label, result) in enumerate(runs):
        t = result.time
        for col, (name, start) in enumerate((("first cycle", t[0]), ("last cycle", t[-1] - period))):
            sel = (t >= start) & (t <= start + period)
            ax = axes[row, col]
            line(ax, t[sel], result["position_ref"][sel], "k--", lw=1, label="reference")
            line(ax, t[sel], result["position"][sel], lw=1.2, label="position")
            error = ax.twinx()
            line(error, t[sel], 1e3 * result.tracking_error[sel], color="tab:red", lw=0.8, label="tracking error")
            error.set_ylabel("error [mm]", color="tab:red", fontsize=8)
            error.tick_params(axis="y", labelcolor="tab:red", labelsize=8)
            ax.set_title(f"{label}: {name}", fontsize=9)
            ax.set_ylabel("position [m]")
            ax.grid(alpha=0.3)
            if row == 0 and col == 1:
                handles = ax.get_legend_handles_labels()[0] + error.get_legend_handles_labels()[0]
                labels = ax.get_legend_handles_labels()[1] + error.get_legend_handles_labels()[1]
                error.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.12, 1.0), fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.tight_layout()
    return save_figure(fig, path, vector=True)


def window_metrics(table: dict[str, list[dict]], path: Path) -> Path:
    """Peak and rms error per window for each run (paper's Fig. 5)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for label, rows in table.items():
        mid = [0.5 * (r["start"] + r["stop"]) for r in rows]
        axes[0].plot(mid, [1e3 * r["peak_error"] for r in rows], "o-", ms=3, label=label)
        axes[1].plot(mid, [1e3 * r["rms_error"] for r in rows], "o-", ms=3, label=label)
    for ax, title in zip(axes, ("peak error", "rms error"), strict=True):
        ax.set_title(title)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("[mm]")
        ax.set_yscale("log")  # errors span orders of magnitude across the schedule
        ax.grid(alpha=0.3, which="both")
    legend_outside(axes[1])
    fig.tight_layout()
    return save_figure(fig, path, vector=True)


def estimates(runs: list[tuple[str, Run]], path: Path) -> Path:
    """sigma0_hat, sigma1_hat and sigma2_hat against time (paper's Fig. 6, unaveraged)."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for label, result in runs:
        for ax, name in zip(axes, ("sigma0_hat", "sigma1_hat", "sigma2_hat"), strict=True):
            line(ax, result.time, result[name], lw=1, label=label)
    for ax, (name, unit) in zip(
        axes, (("sigma0_hat", "N/m"), ("sigma1_hat", "N s/m"), ("sigma2_hat", "N s/m")), strict=True
    ):
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    legend_outside(axes[0])
    fig.tight_layout()
    return save_figure(fig, path, vector=True)


def binned_envelope(
    time: np.ndarray, values: np.ndarray, bins: int = 400
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bin centres [s], minimum, maximum and mean of ``values`` over ``bins`` equal runs of samples."""
    edges = np.linspace(0, time.size, min(bins, time.size) + 1).astype(int)
    starts = edges[:-1]
    low = np.minimum.reduceat(values, starts)
    high = np.maximum.reduceat(values, starts)
    mean = np.add.reduceat(values, starts) / np.diff(edges)
    centres = 0.5 * (time[starts] + time[np.maximum(edges[1:] - 1, starts)])
    return centres, low, high, mean


def command_and_pressures(label: str, result: Any, path: Path, seconds: float = 10.0, zoom: float = 0.25) -> Path:
    """Valve command and chamber pressures of one run over its last ``seconds``: the command as
    its min/max envelope and mean per bin of samples (a chattering command otherwise fills the
    plot), and its samples over the last ``zoom`` seconds at a readable scale."""
    plt = _pyplot()
    t = result.time
    sel = t >= t[-1] - seconds
    fig, axes = plt.subplots(3, 1, figsize=(10, 6.6), gridspec_kw={"height_ratios": [2, 2, 1.4]})
    centres, low, high, mean = binned_envelope(t[sel], np.asarray(result["valve_command"])[sel])
    axes[0].fill_between(centres, low, high, color="tab:blue", alpha=0.2, lw=0, label="min/max per bin")
    axes[0].plot(centres, mean, color="tab:blue", lw=0.9, label="mean per bin")
    axes[0].set_ylabel("valve command [-]")
    axes[0].set_title(f"{label}: last {seconds:g} s")
    for name in ("pressure_1", "pressure_2"):
        c, lo, hi, m = binned_envelope(t[sel], np.asarray(result[name])[sel] / 1e5)
        drawn = axes[1].plot(c, m, lw=0.8, label=name)[0]
        axes[1].fill_between(c, lo, hi, color=drawn.get_color(), alpha=0.3, lw=0)
    axes[1].set_ylabel("absolute pressure [bar]")
    axes[1].set_xlabel("time [s]")
    axes[1].sharex(axes[0])
    near = t >= t[-1] - zoom
    axes[2].plot(t[near], np.asarray(result["valve_command"])[near], ".-", ms=2, lw=0.6, color="tab:blue")
    axes[2].set_ylabel("valve command [-]")
    axes[2].set_xlabel("time [s]")
    axes[2].set_title(f"valve command samples, last {1e3 * zoom:g} ms", fontsize=9)
    for ax in axes:
        ax.grid(alpha=0.3)
    legend_outside(axes[0])
    legend_outside(axes[1])
    fig.tight_layout()
    return save_figure(fig, path, vector=True)
