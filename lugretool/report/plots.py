"""Plots of runs and identifications (matplotlib, Agg backend, PNG files)."""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np


class Run(Protocol):
    """What the run plots read: a time base [s] and signals by canonical name."""

    @property
    def time(self) -> np.ndarray: ...

    def __getitem__(self, name: str) -> np.ndarray: ...


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path) -> Path:
    from lugretool._io import atomic_path

    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=110, format="png", bbox_inches="tight")
    _pyplot().close(fig)
    return path


def tracking_cycles(runs: list[tuple[str, Run]], path: Path, period: float = np.pi) -> Path:
    """First and last reference cycles of each run: position and reference (paper's Fig. 4)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 2.2 * len(runs) + 0.6), squeeze=False, sharey=True)
    for row, (label, result) in enumerate(runs):
        t = result.time
        for col, (name, start) in enumerate((("first cycle", t[0]), ("last cycle", t[-1] - period))):
            sel = (t >= start) & (t <= start + period)
            ax = axes[row, col]
            ax.plot(t[sel], result["position_ref"][sel], "k--", lw=1, label="reference")
            ax.plot(t[sel], result["position"][sel], lw=1.2, label="position")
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


def estimates(runs: list[tuple[str, Run]], path: Path) -> Path:
    """sigma0_hat, sigma1_hat and sigma2_hat against time (paper's Fig. 6, unaveraged)."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for label, result in runs:
        for ax, name in zip(axes, ("sigma0_hat", "sigma1_hat", "sigma2_hat"), strict=True):
            ax.plot(result.time, result[name], lw=1, label=label)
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
    axes[0].plot(t[sel], result["valve_command"][sel], lw=0.8)
    axes[0].set_ylabel("valve command [-]")
    axes[1].plot(t[sel], result["pressure_1"][sel] / 1e5, lw=0.8, label="pressure_1")
    axes[1].plot(t[sel], result["pressure_2"][sel] / 1e5, lw=0.8, label="pressure_2")
    axes[1].set_ylabel("absolute pressure [bar]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{label}: last {seconds:g} s")
    fig.tight_layout()
    return save_figure(fig, path)
