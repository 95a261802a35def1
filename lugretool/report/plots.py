"""Plots of runs and identifications (matplotlib, Agg backend, PNG files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


DPI = 110


def save_figure(fig, path: Path) -> Path:
    """Write ``fig`` as PNG (atomically) and close it. The figure is drawn once: its layout
    comes from the ``tight_layout`` its maker ran, not from a second, cropping draw."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    from lugretool._io import atomic_path

    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):  # left by tight_layout();
        fig.set_layout_engine(None)  # it would make savefig draw everything twice
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=DPI, format="png")
    _pyplot().close(fig)
    return path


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


def line(ax, x, y, *args, **kwargs):
    """``ax.plot`` of a line decimated to the figure's pixel width (:func:`envelope`)."""
    columns = int(np.ceil(ax.figure.get_figwidth() * DPI))
    xd, yd = envelope(x, y, columns)
    return ax.plot(xd, yd, *args, **kwargs)


def tracking_cycles(runs: list[tuple[str, object]], path: Path, period: float = np.pi) -> Path:
    """First and last reference cycles of each run: position and reference (paper's Fig. 4)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 2.2 * len(runs) + 0.6), squeeze=False, sharey=True)
    for row, (label, result) in enumerate(runs):
        t = result.time
        for col, (name, start) in enumerate((("first cycle", t[0]), ("last cycle", t[-1] - period))):
            sel = (t >= start) & (t <= start + period)
            ax = axes[row, col]
            line(ax, t[sel], result["position_ref"][sel], "k--", lw=1, label="reference")
            line(ax, t[sel], result["position"][sel], lw=1.2, label="position")
            ax.set_title(f"{label}: {name}", fontsize=9)
            ax.set_ylabel("position [m]")
            ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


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
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def estimates(runs: list[tuple[str, object]], path: Path) -> Path:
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
    axes[0].legend(fontsize=8, ncol=5)
    fig.tight_layout()
    return save_figure(fig, path)


def command_and_pressures(label: str, result, path: Path, seconds: float = 10.0) -> Path:
    """Valve command and chamber pressures of one run, over its last ``seconds``."""
    plt = _pyplot()
    t = result.time
    sel = t >= t[-1] - seconds
    fig, axes = plt.subplots(2, 1, figsize=(10, 4.6), sharex=True)
    line(axes[0], t[sel], result["valve_command"][sel], lw=0.8)
    axes[0].set_ylabel("valve command [-]")
    line(axes[1], t[sel], result["pressure_1"][sel] / 1e5, lw=0.8, label="pressure_1")
    line(axes[1], t[sel], result["pressure_2"][sel] / 1e5, lw=0.8, label="pressure_2")
    axes[1].set_ylabel("absolute pressure [bar]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{label}: last {seconds:g} s")
    fig.tight_layout()
    return save_figure(fig, path)
