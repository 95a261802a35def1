"""Files of a validation: validation.json, a report (HTML, Markdown, PNGs) and a predictions MCAP.

The MCAP holds the predictions on the log's own time stamps, one ROS 2 CDR message per sample
on the topic :data:`VALIDATION_TOPIC`, a nested message per level with one field per predicted
channel (``closed_loop.position``), so that it can be opened beside the recording in Foxglove
or PlotJuggler; its schema, profile and metadata are those of lugretool's logs.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import write_json
from lugretool.report import plots
from lugretool.report.interactive import Panel, Trace
from lugretool.report.reportpage import ReportPage
from lugretool.validate.table import HEADER, TITLES, table_rows

VALIDATION_TOPIC = "/lugretool/validation"
#: the start of the predictions' schema name (:func:`lugretool.logs.cdr.schema_name`)
SCHEMA_STEM = "Validation"


def _plot_level(result: Any, level: Any, path: Path) -> Path:
    plt = plots._pyplot()
    channels = list(level.predicted)
    fig, axes = plt.subplots(len(channels), 2, figsize=(12, 2.4 * len(channels) + 0.6), squeeze=False)
    t = result.time
    step = max(1, t.size // 4000)  # plotting more points than pixels only costs time
    for row, channel in enumerate(channels):
        measured, predicted = level.measured[channel], level.predicted[channel]
        unit = _unit(channel)
        ax = axes[row, 0]
        ax.plot(t[::step], measured[::step], color="0.55", lw=0.8, label="measured")
        ax.plot(t[::step], predicted[::step], lw=0.9, label="predicted")
        ax.axvspan(t[0], t[0] + result.init_window, color="0.9", lw=0)
        ax.set_ylabel(f"{channel} [{unit}]")
        ax.grid(alpha=0.3)
        ax = axes[row, 1]
        ax.plot(t[::step], (measured - predicted)[::step], lw=0.7, color="C3")
        ax.axvspan(t[0], t[0] + result.init_window, color="0.9", lw=0)
        ax.set_ylabel(f"residual [{unit}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("measured and predicted (grey band: initialization window)", fontsize=9)
    axes[0, 1].set_title("residual: measured - predicted", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.tight_layout()
    return plots.save_figure(fig, path)


def level_panels(result: Any, level: Any) -> list[Panel]:
    """Per predicted channel: measured (thin, solid) and predicted (dashed, translucent, on top:
    the measured line stays visible), then the residual."""
    panels = []
    for channel in level.predicted:
        measured, predicted = np.asarray(level.measured[channel]), np.asarray(level.predicted[channel])
        unit = _unit(channel)
        panels.append(
            Panel(
                channel,
                f"{channel} [{unit}]",
                [Trace("measured", measured, unit, "measured"), Trace("predicted", predicted, unit, "predicted")],
            )
        )
        panels.append(
            Panel(
                f"{channel}: residual, measured - predicted",
                f"residual [{unit}]",
                [Trace("residual", measured - predicted, unit, color="#d62728")],
                height=100,
            )
        )
    return panels


def _unit(channel: str) -> str:
    from lugretool.validate import UNITS

    return UNITS[channel]


def predictions_columns(result: Any) -> dict[str, np.ndarray]:
    """``<level>.<channel>``: the predictions of every level that ran."""
    columns = {}
    for level in result.levels.values():
        for channel, predicted in level.predicted.items():
            columns[f"{level.name}.{channel}"] = np.asarray(predicted, dtype=float)
    return columns


def write_predictions_mcap(result: Any, path: Path) -> Path:
    """The predictions on the log's own time stamps, on :data:`VALIDATION_TOPIC`: ROS 2 CDR
    messages with a ros2msg schema (profile ros2), as lugretool's logs are, one nested
    message per level (``closed_loop.position`` is field ``position`` of field ``closed_loop``);
    the log validated is the ``log`` of the ``lugretool.log`` metadata record."""
    from lugretool.logs import cdr
    from lugretool.logs.mcap.samples import write_mcap

    columns = predictions_columns(result)
    groups: dict[str, list[str]] = {}
    for name in columns:
        level, channel = name.split(".", 1)
        groups.setdefault(level, []).append(channel)
    msgdef, _ = cdr.nested_msgdef(groups, "lugretool validation: the predictions of each level, SI units", SCHEMA_STEM)
    flat = {
        f"{level}__{channel}": columns[f"{level}.{channel}"] for level, names in groups.items() for channel in names
    }
    write_mcap(
        np.asarray(result.time_ns, dtype=np.int64),
        flat,
        path,
        topic=VALIDATION_TOPIC,
        stem=SCHEMA_STEM,
        msgdef=msgdef,
        metadata={"log": str(result.source)},
        units={name: _unit(name.split(".", 1)[1]) for name in columns},
    )
    return Path(path)


def output_files(paths: Sequence[str | Path], out: str | Path) -> list[Path]:
    """Every file :func:`write_validation_report` may write under ``out`` for ``paths``."""
    files_in = [Path(p) for p in paths]
    return [f for target in output_directories(files_in, out) for f in validation_files(target)]


def output_directories(paths: Sequence[str | Path], out: str | Path) -> list[Path]:
    """Where the outputs of each log go: ``out`` for one log, ``out/<log stem>`` for several
    (numbered when two share a stem)."""
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) != len(stems):
        stems = [f"{i + 1}_{stem}" for i, stem in enumerate(stems)]
    return [Path(out)] if len(stems) == 1 else [Path(out) / stem for stem in stems]


def write_validation_report(outcome: Any, out: str | Path, figures: str = "none") -> list[Path]:
    """Write the outputs of a validation (a :class:`~lugretool.validate.runs.ValidationOutcome`)
    under ``out``: with one log there, with several under ``out/<log stem>/`` each; per log
    ``validation.json``, ``predictions.mcap`` and ``report.html`` / ``report.md`` with figures.

    ``figures`` (``none``, ``png``, ``svg``) adds static figures under ``figures/``. The files
    are added to ``outcome.files`` and ``outcome.out`` becomes ``out``; returns them.
    """
    files: list[Path] = []
    targets = output_directories(outcome.paths, out)
    for (label, result), target in zip(outcome.results.items(), targets, strict=True):
        extra = {"sources": outcome.log_sources.get(label, []), "min_fit": outcome.min_fit}
        files.extend(write_validation_outputs(result, target, extra, figures))
    outcome.files.extend(files)
    outcome.out = Path(out)
    return files


def validation_files(out: Path) -> list[Path]:
    """Every file :func:`write_validation_outputs` may write under ``out``."""
    from lugretool.validate import LEVELS

    out = Path(out)
    figures = [f for name in LEVELS for f in plots.figure_files(out / "figures" / name)]
    return [out / "validation.json", out / "predictions.mcap", *ReportPage.files(out, "report"), *figures]


def write_validation_outputs(result: Any, out: Path, extra: dict | None = None, figures: str = "none") -> list[Path]:
    """validation.json, predictions.mcap and report.html / report.md (static figures: ``figures``),
    under ``out``."""
    out = Path(out)
    directory = out / "figures"
    files = [write_json({**result.to_dict(), **(extra or {})}, out / "validation.json")]
    files.append(write_predictions_mcap(result, out / "predictions.mcap"))
    page = ReportPage(f"lugretool validate: {Path(result.source).name}", figures)
    text = f"Log {result.source}, {result.time.size} samples over {result.time[-1]:.4g} s. " + "; ".join(result.notes)
    if extra and extra.get("sources"):
        text += ". Parameters: " + "; ".join(extra["sources"])
    page.text(text + ".")
    page.heading("Scores")
    page.table(HEADER, table_rows(result))
    page.text(
        "fit = 100 (1 - ||y - y_hat|| / ||y - mean(y)||); NRMSE = RMSE / std(y); relative error = "
        "100 ||y - y_hat|| / ||y||. A fit of n/a belongs to a constant channel."
    )
    for name, level in result.levels.items():
        page.heading(TITLES[name])
        if not level.ran:
            page.text(f"Not run: it {level.skipped}.")
            continue
        page.text(
            "; ".join(level.notes) + f". The first {result.init_window:g} s initialize the prediction. "
            "Zoom to a window: every panel follows."
        )
        page.time_panels(level_panels(result, level), result.time)
        page.draw(
            functools.partial(_plot_level, result, level),
            directory / name,
            f"{TITLES[name]}: measured and predicted",
        )
    files.extend(page.write_report(out, stem="report"))
    return files
